"""Tests of gaitlab.output.record, plus ``synthetic_run``: a consistent made-up walk.

``synthetic_run`` is imported by the other output tests (test_table, test_figures).
The walk: stride 1 s, each foot heel strike (heel sphere only) 0–8 %, foot flat (the 5
foot spheres) 8–40 %, push-off (met heads and the 3 toe spheres) 40–60 %, swing 60–100 %,
the right foot half a stride behind; the body weight is shared equally by the loaded
spheres of the stance feet, so Σ N = m·g at every step and the ZMP is the mean of the
loaded contact points.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.analysis.signals import PHASE_F, PHASE_H, PHASE_P, PHASE_S, GaitSignals
from gaitlab.model.body import ALL_JOINTS, SIDES, SWITCHES, BodySpec
from gaitlab.model.urdf import sphere_link_name
from gaitlab.sim.simlog import SimLog

LEG_LINKS = ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot", "toe_link")
STRIDE_S, STRIDE_M, G = 1.0, 0.6, 9.81
SWITCH_FORCE_N = 20.0


def synthetic_run(duration_s: float = 2.0, dt_s: float = 0.001, rig: bool = False):
    """(log, signals, spec) of a made-up but consistent walk (see the module docstring)."""
    spec = BodySpec(name="wilson")
    links = ("trunk",) + tuple(f"{s}_{k}" for s in SIDES for k in LEG_LINKS)
    legs = spec.legs()
    masses = [spec.trunk_mass_kg] + [getattr(legs[s], f) for s in SIDES for f in
                                     ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot", "toe")]
    spheres = [(s, sp) for s in SIDES for sp in spec.spheres]
    n = int(round(duration_s / dt_s))
    log = SimLog.empty(n, dt_s, ALL_JOINTS, links, masses, np.full((len(links), 3), 0.01),
                       [sphere_link_name(s, sp.name) for s, sp in spheres], [s for s, _ in spheres],
                       [sp.switch for _, sp in spheres], spec.sphere_radius_m, rig)
    t = np.arange(n) * dt_s
    log.time_s[:] = t
    log.n_filled = n

    phase = np.zeros((n, 2), dtype=int)
    foot_xyz = np.zeros((n, 2, 3))
    for k, (side, offset) in enumerate((("l", 0.0), ("r", 0.5))):
        c = t / STRIDE_S + offset
        stride, u = np.floor(c), c - np.floor(c)
        phase[:, k] = np.select([u < 0.08, u < 0.40, u < 0.60], [PHASE_H, PHASE_F, PHASE_P], PHASE_S)
        swing = np.clip((u - 0.6) / 0.4, 0, 1)
        foot_xyz[:, k, 0] = (stride - offset + 3 * swing ** 2 - 2 * swing ** 3) * STRIDE_M
        foot_xyz[:, k, 1] = spec.hip_y_m(side)
        foot_xyz[:, k, 2] = spec.ankle_height_m + 0.05 * np.sin(np.pi * swing)
    loaded_by_phase = {PHASE_S: set(), PHASE_H: {"heel"},
                       PHASE_F: {"heel", "mid_medial", "mid_lateral", "met1", "met5"},
                       PHASE_P: {"met1", "met5", "hallux", "toe_mid", "toe5"}}
    weight_n = log.total_mass_kg * G
    loaded = np.zeros((n, len(spheres)), dtype=bool)
    for i, (side, sp) in enumerate(spheres):
        k = SIDES.index(side)
        loaded[:, i] = [sp.name in loaded_by_phase[p] for p in phase[:, k]]
        medial = -1.0 if side == "l" else 1.0
        x_local = sp.x_m + (spec.toe_joint_x_m if sp.on_toe else 0.0)
        centre = foot_xyz[:, k] + [x_local, medial * sp.medial_m, spec.sphere_center_z_m]
        log.sphere_center_in_world_m[:, i] = centre
        log.sphere_contact_position_in_world_m[:, i] = centre * [1, 1, 0]
    log.sphere_normal_force_n[:] = np.where(loaded, weight_n / loaded.sum(axis=1, keepdims=True), 0.0)

    com = np.column_stack([t / STRIDE_S * STRIDE_M - 0.15, 0.03 * np.sin(2 * np.pi * t / STRIDE_S),
                           np.full(n, 0.9)])
    pelvis = com - [0, 0, spec.trunk_com_height_m]
    frames = {"trunk": pelvis}
    for k, side in enumerate(SIDES):
        hip = pelvis + [0, spec.hip_y_m(side), 0]
        ankle = foot_xyz[:, k] + [0, 0, 0]
        knee = (hip + ankle) / 2 + [0.05, 0, 0]
        toe = ankle + [spec.toe_joint_x_m, 0, spec.sphere_center_z_m]
        for link, xyz in zip(LEG_LINKS, (hip, hip, hip, knee, ankle, ankle, toe)):
            frames[f"{side}_{link}"] = xyz
    for l_, link in enumerate(links):
        log.link_frame_position_in_world_m[:, l_] = frames[link]
        log.link_com_position_in_world_m[:, l_] = frames[link]
    amplitude = np.linspace(0.1, 0.6, len(ALL_JOINTS))
    log.q_rad[:] = amplitude * np.sin(2 * np.pi * t[:, None] / STRIDE_S + np.arange(len(ALL_JOINTS)))
    log.q_target_rad[:] = log.q_rad[:, :12] + 0.01
    log.torque_nm[:] = 50 * np.cos(2 * np.pi * t[:, None] / STRIDE_S + np.arange(len(ALL_JOINTS)))
    if rig:
        log.rig_moment_nm[:] = [100.0, -50.0, 10.0] * np.sin(2 * np.pi * t[:, None] / STRIDE_S)

    force = log.sphere_normal_force_n
    contact_xy = log.sphere_contact_position_in_world_m[..., :2]
    zmp = (force[..., None] * contact_xy).sum(axis=1) / force.sum(axis=1)[:, None]
    foot_force = np.column_stack([force[:, log.sphere_mask(s)].sum(axis=1) for s in SIDES])
    cop = np.full((n, 2, 2), np.nan)
    for k, side in enumerate(SIDES):
        m = log.sphere_mask(side)
        with np.errstate(invalid="ignore", divide="ignore"):
            cop[:, k] = (force[:, m, None] * contact_xy[:, m]).sum(axis=1) / foot_force[:, k, None]
    closed = np.stack([np.stack([force[:, log.sphere_mask(s, sw)][:, 0] > SWITCH_FORCE_N for sw in SWITCHES], axis=1)
                       for s in SIDES], axis=1)
    heel_strikes, toe_offs = [], []
    stride_index = np.zeros((n, 2), dtype=int)
    pct = np.full((n, 2), np.nan)
    for k in range(2):
        p = phase[:, k]
        previous = np.r_[PHASE_S, p[:-1]]
        hs = np.flatnonzero((p == PHASE_H) & (previous != PHASE_H))
        heel_strikes.append(hs)
        toe_offs.append(np.flatnonzero((p == PHASE_S) & (previous == PHASE_P)))
        stride_index[:, k] = np.cumsum(np.isin(np.arange(n), hs)) - 1
        for a, b in zip(hs[:-1], hs[1:]):
            pct[a:b, k] = 100.0 * (np.arange(a, b) - a) / (b - a)
    signals = GaitSignals(
        com_in_world_m=com, com_velocity_in_world_m_s=np.gradient(com, dt_s, axis=0),
        zmp_contact_in_world_m=zmp, zmp_model_in_world_m=zmp + 0.002, cop_in_world_m=cop,
        total_normal_force_n=force.sum(axis=1), foot_normal_force_n=foot_force,
        foot_force_in_world_n=np.stack([np.column_stack([log.sphere_friction_force_n[:, log.sphere_mask(s)].sum(axis=1),
                                                         foot_force[:, k]]) for k, s in enumerate(SIDES)], axis=1),
        zmp_margin_m=np.full(n, 0.01), switch_closed=closed, basograph=closed.sum(axis=2).astype(float),
        region_loaded=np.stack([closed[..., 0], closed[..., 1:].any(axis=2), np.zeros_like(closed[..., 0])], axis=2),
        foot_loaded=closed.any(axis=2), phase=phase, heel_strike_idx=heel_strikes, toe_off_idx=toe_offs,
        stride_index=stride_index,
        gait_cycle_pct=pct, params={"force_threshold_n": SWITCH_FORCE_N},
    )
    return log, signals, spec


# ---------------------------------------------------------------------------------------------
# Tests of gaitlab.output.record

from gaitlab.errors import GaitlabError, InputError  # noqa: E402
from gaitlab.output import record  # noqa: E402
from gaitlab.output.record import verify_recording, write_recording  # noqa: E402


def _chunks(path):
    from rerun.chunk import RrdReader

    return list(RrdReader(path).store().stream())


def _temporal_rows(chunks) -> dict[str, int]:
    rows: dict[str, int] = {}
    for ch in chunks:
        if not ch.is_static:
            rows[ch.entity_path] = rows.get(ch.entity_path, 0) + ch.num_rows
    return rows


def _column(chunks, entity: str, column: str):
    """(step, values) of one component over every temporal chunk of ``entity``, sorted by step."""
    steps, values = [], []
    for ch in chunks:
        if ch.entity_path == entity and not ch.is_static:
            batch = ch.to_record_batch()
            steps.append(batch.column("step").to_numpy())
            values.extend(batch.column(column).to_pylist())
    steps = np.concatenate(steps)
    order = np.argsort(steps)
    return steps[order], [values[i] for i in order]


@pytest.fixture(scope="module")
def walk():
    return synthetic_run(duration_s=2.0, dt_s=0.001)


@pytest.fixture(scope="module")
def recording(walk, tmp_path_factory):
    log, signals, spec = walk
    path = tmp_path_factory.mktemp("rec") / "recording.rrd"
    support = np.where(signals.phase[:, 0] != PHASE_S, "left", "right")
    write_recording(path, log, signals, spec, name="synthetic walk", extra_states={"support": support})
    return path


def test_recording_verifies_and_has_one_recording_and_blueprint(recording):
    from rerun.chunk import RrdReader

    verify_recording(recording)
    reader = RrdReader(recording)
    assert [r.application_id for r in reader.recordings()] == ["gaitlab"]
    assert len(reader.blueprints()) == 1


def test_floor_is_the_viewers_line_grid_on_z_0(walk, recording):
    """The 3D view draws rerun's own LineGrid3D (0.5 m, plane z = 0); no floor entity is logged."""
    from rerun.blueprint import Spatial3DView

    log, _, _ = walk
    blueprint = record.default_blueprint(log)
    views = [v for v in blueprint.root_container.contents[0].contents if isinstance(v, Spatial3DView)]
    assert len(views) == 1
    grid = views[0].properties["LineGrid3D"]
    assert grid.spacing.as_arrow_array().to_pylist() == [record.GROUND_GRID_SPACING_M] == [0.5]
    assert grid.plane.as_arrow_array().to_pylist() == [[0.0, 0.0, 1.0, 0.0]]  # normal +z, distance 0
    assert grid.visible.as_arrow_array().to_pylist() == [True]
    assert not any(ch.entity_path.startswith("/world/ground") for ch in _chunks(recording))


def test_time_series_are_full_rate_and_3d_is_100_hz(walk, recording):
    log, signals, _ = walk
    n = log.n_filled
    rows = _temporal_rows(_chunks(recording))
    series = [e for e in rows if e.startswith("/plots/")]
    # 2 ZMP, 3 CoM, margin, forces, basograph, 2 switch sets, 7 angle and 7 torque panels
    assert len(series) == 2 + 3 + 1 + 1 + 1 + 2 + 7 + 7
    assert all(rows[e] == n for e in series)
    n_3d = len(range(0, n, 10))  # 1 kHz log -> every 10th step
    for link in log.link_names:
        assert rows[f"/world/robot/{link}"] == n_3d
    for entity in ("/world/contact/spheres", "/world/contact/forces", "/world/contact/support_polygon",
                   "/world/contact/zmp", "/world/com"):
        assert rows[entity] == n_3d
    # state lanes carry one row per phase change (plus the first step)
    for s, side in enumerate(("left", "right")):
        changes = 1 + np.count_nonzero(np.diff(signals.phase[:, s]))
        assert rows[f"/phases/{side}"] == changes
    assert rows["/states/support"] >= 2


def test_values_and_timelines_match_the_log(walk, recording):
    log, signals, _ = walk
    chunks = _chunks(recording)
    steps, zmp_y = _column(chunks, "/plots/zmp_y_m", "Scalars:scalars")
    assert np.array_equal(steps, np.arange(log.n_filled))
    np.testing.assert_allclose(np.array(zmp_y), np.column_stack(
        [signals.zmp_contact_in_world_m[:, 1], signals.zmp_model_in_world_m[:, 1]]), atol=1e-12)
    # sim_time is the log's time in ns, exactly to the ns
    for ch in chunks:
        if ch.entity_path == "/plots/zmp_y_m" and not ch.is_static:
            batch = ch.to_record_batch()
            step = batch.column("step").to_numpy()
            sim_ns = batch.column("sim_time").cast("int64").to_numpy()
            assert np.abs(sim_ns - np.round(log.time_s[step] * 1e9)).max() <= 1
    # the gait-cycle timeline exists exactly on the rows inside a left stride and is monotonic
    inside = np.isfinite(signals.gait_cycle_pct[:, 0])
    cycle_rows = sum(ch.num_rows for ch in chunks
                     if ch.entity_path == "/plots/zmp_y_m" and "gait_cycle_left" in ch.timeline_names)
    assert cycle_rows == inside.sum()
    # 3D: the foot's transform is the log's link frame at the 3D rows (within float32 precision)
    steps_3d, translation = _column(chunks, "/world/robot/l_foot", "Transform3D:translation")
    foot = log.link_names.index("l_foot")
    np.testing.assert_allclose(np.array(translation).reshape(-1, 3),
                               log.link_frame_position_in_world_m[steps_3d, foot], atol=1e-6)
    # spheres: 16 per row, coloured red exactly where the log's normal force exceeds the threshold
    steps_s, colors = _column(chunks, "/world/contact/spheres", "Points3D:colors")
    touching = np.array(colors) == record.rgba((220, 30, 30))
    assert np.array_equal(touching, log.sphere_normal_force_n[steps_s] > record.contact_force_n(log, signals))


def test_failure_midway_leaves_a_recording_that_verifies(walk, tmp_path, monkeypatch):
    log, signals, spec = walk

    def boom(*args, **kwargs):
        raise RuntimeError("simulated failure while writing the 3D scene")

    monkeypatch.setattr(record, "_log_world", boom)
    path = tmp_path / "partial.rrd"
    with pytest.raises(RuntimeError, match="simulated failure"):
        write_recording(path, log, signals, spec, name="partial")
    verify_recording(path)  # the footer was written by disconnect() in the finally
    rows = _temporal_rows(_chunks(path))
    assert rows["/plots/zmp_x_m"] == log.n_filled  # what was sent before the failure is kept
    assert not any(e.startswith("/world/robot") for e in rows)


def test_verify_rejects_a_truncated_file(recording, tmp_path):
    data = recording.read_bytes()
    broken = tmp_path / "truncated.rrd"
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(GaitlabError, match="rrd verify"):
        verify_recording(broken)


def test_a_recording_without_its_footer_is_an_os_error_and_no_file(walk, recording, tmp_path, monkeypatch):
    """rerun's file sink only logs a full disk and stops: the missing footer is raised (ENOSPC when the disk
    is full, else EIO) and the truncated temporary file is not renamed onto the recording."""
    import errno
    import os

    from gaitlab.output import record
    data = recording.read_bytes()
    assert data[-64:].find(record.FOOTER_MAGIC) >= 0  # a complete recording ends with it
    broken = tmp_path / ".broken.rrd.tmp"
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(OSError) as info:
        record._check_footer(broken, tmp_path / "recording.rrd")
    assert info.value.errno in (errno.ENOSPC, errno.EIO) and info.value.filename == str(tmp_path / "recording.rrd")

    class Full:  # statvfs of a full disk: no block left
        f_bavail, f_frsize = 0, 4096
    monkeypatch.setattr(os, "statvfs", lambda path: Full())
    with pytest.raises(OSError) as info:
        record._check_footer(broken, tmp_path / "recording.rrd")
    assert info.value.errno == errno.ENOSPC
    monkeypatch.undo()

    log, signals, spec = walk
    real_check = record._check_footer

    def truncate_then_check(tmp, path):
        tmp.write_bytes(tmp.read_bytes()[:1000])  # what the sink leaves when the disk fills
        real_check(tmp, path)
    monkeypatch.setattr(record, "_check_footer", truncate_then_check)
    with pytest.raises(OSError):
        write_recording(tmp_path / "recording.rrd", log, signals, spec, name="x")
    assert os.listdir(tmp_path) == [broken.name]  # neither the recording nor its temporary file


def test_extra_states_of_the_wrong_length_are_refused(walk, tmp_path):
    log, signals, spec = walk
    with pytest.raises(InputError, match="extra_states"):
        write_recording(tmp_path / "x.rrd", log, signals, spec, name="x", extra_states={"bad": ["a", "b"]})
