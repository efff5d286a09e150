"""The rerun recording (``.rrd``) of a run, written in columns from a SimLog and its signals.

Everything is sent with ``send_columns`` (one call per entity, not one per step), on
its own :class:`rerun.RecordingStream` saved by rerun's file sink to a temporary name beside
the file (not flushed per entity: after a full disk stopped the sink, a flush never returned),
then renamed: the file on disk is a complete recording (footer included, it passes ``rerun rrd
verify``) or is not there. rerun's file sink only logs an OS error (a full disk) and stops,
leaving a file without its footer: the footer (``RRF2FOOT`` at the end, :data:`FOOTER_MAGIC`)
is checked before the rename and its absence raised as an ``OSError`` (``ENOSPC`` when the disk
is full). The recording is never held in memory whole (a 60 s replay's 63 MB file took 250 MB
more while rerun's binary stream held it encoded in memory). An error half-way through the
sending still writes what was sent (a shorter recording that verifies), then is raised. The
stream is always disconnected in a ``finally``. Positions, vectors, transforms are float32, the time series
float64 (rerun's own types); freed memory goes back to the OS after each entity (``output/memory.py``).

Timelines
---------
``sim_time`` (duration, s) and ``step`` (sequence) on every row; ``gait_cycle_left``
(sequence: left stride number × 1000 + gait-cycle ‰) on the rows inside a left stride,
so the viewer can lay strides end to end with equal width whatever their duration.

Entities
--------
``world/robot/<link>``   link shapes (static, from the BodySpec) placed by Transform3D
                         at 3D rate (default 100 Hz)
``world/contact/...``    spheres coloured by contact, normal-force arrows, contact ZMP,
                         model ZMP, per-foot CoP, support polygon, CoM and its ground projection;
                         ``foot_forces``: one arrow per loaded foot, its whole ground force
                         (friction and normal) from its CoP
``plots/...``            full-rate time series (ZMP, CoM, forces, basograph, switches,
                         joint angles in degrees, torques, rig moments)
``phases/<side>``        each foot's phase (S/H/F/P, one colour each) as a state lane
``states/<name>``        optional extra state lanes (``extra_states``)

A default blueprint (3D view, time-series tabs, state lanes) is embedded in the file.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gaitlab.analysis.params import SPHERE_CONTACT_BW
from gaitlab.analysis.signals import PHASE_LABELS, PHASE_NAMES, GaitSignals
from gaitlab.analysis.support import convex_hull_xy
from gaitlab.errors import GaitlabError, InputError
from gaitlab.model.body import SIDES, SWITCHES, BodySpec
from gaitlab.model.geometry import link_shapes
from gaitlab.output.memory import release_freed_memory
from gaitlab.output.rundir import atomic_path
from gaitlab.output.style import PHASE_RGB, SIDE_RGB, SIDE_RGB_LIGHT, SIDE_WORD, STATE_RGB
from gaitlab.runlength import run_starts
from gaitlab.sim.simlog import SimLog

APPLICATION_ID = "gaitlab"
RECORDING_FILE = "recording.rrd"
#: The bytes a complete ``.rrd`` ends with (its footer's magic, then its version), rerun 0.41.
FOOTER_MAGIC = b"RRF2FOOT"

#: Line spacing of the floor grid (z = 0) of the 3D view, m.
GROUND_GRID_SPACING_M = 0.5
#: Length of the normal-force arrows per newton (m/N).
ARROW_M_PER_N = 0.0005

_SKIN, _JOINT, _FOOT = (217, 184, 140), (89, 115, 191), (64, 64, 64)


def rgba(rgb, alpha: int = 255) -> int:
    """0xRRGGBBAA of an (r, g, b) 0-255 colour."""
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | alpha


def _colors(rgbs, alpha: int = 255) -> np.ndarray:
    """(k,) uint32 0xRRGGBBAA colours (the dtype tells rerun they are packed)."""
    return np.array([rgba(c, alpha) for c in rgbs], dtype=np.uint32)


class _Writer:
    """Holds the stream and the row/timeline bookkeeping shared by every send."""

    def __init__(self, stream: rr.RecordingStream, log: SimLog, signals: GaitSignals):
        self.stream = stream
        self.n = log.n_filled
        self.time_s = log.time_s[: self.n]
        stride = signals.stride_index[: self.n, 0]
        pct = signals.gait_cycle_pct[: self.n, 0]
        self.in_stride = np.isfinite(pct) & (stride >= 0)
        permille = np.round(np.nan_to_num(pct) * 10)
        self.gait_cycle = np.where(self.in_stride, stride * 1000 + permille, -1).astype(np.int64)

    def send(self, entity: str, rows: np.ndarray, columns_for) -> None:
        """Send ``columns_for(rows_subset)`` at ``rows``; rows inside a left stride carry the gait timeline."""
        rows = np.asarray(rows, dtype=np.int64)
        inside = self.in_stride[rows]
        for subset, with_cycle in ((rows[inside], True), (rows[~inside], False)):
            if subset.size == 0:
                continue
            indexes = [rr.TimeColumn("sim_time", duration=self.time_s[subset]),
                       rr.TimeColumn("step", sequence=subset)]
            if with_cycle:
                indexes.append(rr.TimeColumn("gait_cycle_left", sequence=self.gait_cycle[subset]))
            self.stream.send_columns(entity, indexes=indexes, columns=columns_for(subset))
        release_freed_memory()  # this entity's Arrow buffers (0.1 ms): the peak stays one entity's, not a pile

    def series(self, entity: str, values: np.ndarray, names, colors) -> None:
        """A full-rate multi-line time series: ``values`` (N, k) or (N,), one line per column."""
        values = np.asarray(values, dtype=np.float64)[: self.n]
        values = values if values.ndim == 2 else values[:, None]
        k = values.shape[1]
        self.stream.log(entity, rr.SeriesLines(names=list(names), colors=_colors(colors)), static=True)
        self.send(entity, np.arange(self.n),
                  lambda rows: rr.Scalars.columns(scalars=values[rows].ravel()).partition(np.full(rows.size, k)))

    def states(self, entity: str, codes: np.ndarray, values, labels, colors) -> None:
        """A state lane: ``codes`` (N,) int indices into ``values``, logged only where they change."""
        codes = np.asarray(codes)[: self.n]
        self.stream.log(entity, rr.StateConfiguration(values=list(values), labels=list(labels),
                                                      colors=_colors(colors)), static=True)
        change = run_starts(codes)
        states = np.asarray(values, dtype=object)[codes[change]]
        lookup = dict(zip(change.tolist(), states.tolist()))
        self.send(entity, change, lambda rows: rr.StateChange.columns(state=[lookup[r] for r in rows.tolist()]))


def _link_shapes(stream: rr.RecordingStream, spec: BodySpec, link_names) -> None:
    """Static link geometry in each link frame (frame at the proximal joint), from the model's
    :func:`gaitlab.model.geometry.link_shapes` (the URDF's own visuals)."""
    shapes = link_shapes(spec)
    colour = {"foot": _FOOT, "toe_link": _FOOT, "hip_yaw_link": _JOINT, "ankle_link": _JOINT}
    for link in link_names:
        entity = f"world/robot/{link}"
        base = link[2:] if link[:2] in ("l_", "r_") else link
        if base not in shapes:
            continue
        s, colours = shapes[base], _colors([colour.get(base, _SKIN)])
        if s.kind == "box":
            shape = rr.Boxes3D(half_sizes=[[x / 2 for x in s.size_m]], centers=[list(s.centre_m)],
                               colors=colours, fill_mode="solid")
        elif s.kind == "cylinder":  # a capsule runs along +z from its translation: start at the distal end
            radius, length = s.size_m
            shape = rr.Capsules3D(lengths=[length - 2 * radius], radii=[radius],
                                  translations=[[s.centre_m[0], s.centre_m[1], s.centre_m[2] - length / 2 + radius]],
                                  colors=colours)
        else:
            shape = rr.Ellipsoids3D(half_sizes=[[s.size_m[0]] * 3], centers=[list(s.centre_m)], colors=colours,
                                    fill_mode="solid")
        stream.log(entity, shape, static=True)


def _support_polygons(points_xy: np.ndarray, loaded: np.ndarray) -> list[np.ndarray]:
    """Closed outline (k+1, 3) of the contacting spheres per row, or an empty (0, 3) array."""
    out = []
    for pts, mask in zip(points_xy, loaded):
        p = convex_hull_xy(pts[mask])  # collinear: a segment's two ends; coincident: one point
        if len(p) == 0:
            out.append(np.zeros((0, 3)))
            continue
        ring = np.vstack([p, p[:1]])
        out.append(np.column_stack([ring, np.full(len(ring), 0.001)]))
    return out


def _log_time_series(w: _Writer, log: SimLog, signals: GaitSignals) -> None:
    n = w.n
    zmp_c, zmp_m = signals.zmp_contact_in_world_m[:n], signals.zmp_model_in_world_m[:n]
    for a, axis in enumerate("xy"):
        if log.rig:  # on the rig the multibody ZMP carries the rig's moments: not a ground point (kept in the table)
            w.series(f"plots/zmp_{axis}_m", zmp_c[:, a], [f"ZMP {axis} contact"], [(0, 0, 0)])
        else:
            w.series(f"plots/zmp_{axis}_m", np.column_stack([zmp_c[:, a], zmp_m[:, a]]),
                     [f"ZMP {axis} {b}" for b in ("contact", "model")], [(0, 0, 0), (127, 127, 127)])
    for a, axis in enumerate("xyz"):
        w.series(f"plots/com_{axis}_m", signals.com_in_world_m[:n, a], [f"CoG {axis}"], [(44, 160, 44)])
    w.series("plots/zmp_margin_m", signals.zmp_margin_m[:n], ["ZMP margin"], [(0, 0, 0)])
    w.series("plots/normal_force_n",
             np.column_stack([signals.foot_normal_force_n[:n], signals.total_normal_force_n[:n]]),
             ["left", "right", "total"], [SIDE_RGB["l"], SIDE_RGB["r"], (0, 0, 0)])
    w.series("plots/basograph", signals.basograph[:n], ["left", "right"], [SIDE_RGB[s] for s in SIDES])
    for s, side in enumerate(SIDES):
        w.series(f"plots/switches/{SIDE_WORD[side]}", signals.switch_closed[:n, s].astype(float),
                 [f"{side} {sw}" for sw in SWITCHES], [(230, 85, 13), (49, 163, 84), (117, 107, 177)])
    n_act = log.q_target_rad.shape[1]
    for joint in _joint_types(log.joint_names):
        angles, torques, angle_names, colors = [], [], [], []
        for side in SIDES:
            j = log.joint_index(f"{side}_{joint}")
            if j < n_act:
                angles.append(log.q_target_rad[:n, j])
                angle_names.append(f"{side}_{joint} target")
                colors.append(SIDE_RGB_LIGHT[side])
            angles.append(log.q_rad[:n, j])
            angle_names.append(f"{side}_{joint} actual")
            colors.append(SIDE_RGB[side])
            torques.append(log.torque_nm[:n, j])
        w.series(f"plots/joint_angle_deg/{joint}", np.degrees(np.column_stack(angles)), angle_names, colors)
        w.series(f"plots/torque_nm/{joint}", np.column_stack(torques), [f"{s}_{joint}" for s in SIDES],
                 [SIDE_RGB[s] for s in SIDES])
    if log.rig:
        w.series("plots/rig_moment_nm", log.rig_moment_nm[:n], ["Mx", "My", "Mz"],
                 [(214, 39, 40), (44, 160, 44), (31, 119, 180)])


def _joint_types(joint_names) -> list[str]:
    """Joint names without their side prefix, in log order (``hip_yaw``, ..., ``toe``)."""
    return list(dict.fromkeys(name[2:] for name in joint_names))


def _log_states(w: _Writer, signals: GaitSignals, extra_states: dict | None) -> None:
    labels = [f"{name} {label}" for name, label in zip(PHASE_NAMES, PHASE_LABELS)]
    for s, side in enumerate(SIDES):
        w.states(f"phases/{SIDE_WORD[side]}", signals.phase[: w.n, s], PHASE_NAMES, labels, PHASE_RGB)
    for name, values in (extra_states or {}).items():
        values = np.asarray(values)
        if values.shape[:1] != (w.n,):
            raise InputError(f"extra_states[{name!r}]: needs one value per step ({w.n}), got shape {values.shape}")
        unique, codes = np.unique(values.astype(str), return_inverse=True)
        palette = [STATE_RGB[i % len(STATE_RGB)] for i in range(len(unique))]
        w.states(f"states/{name}", codes, unique.tolist(), unique.tolist(), palette)


def _log_world(w: _Writer, log: SimLog, signals: GaitSignals, spec: BodySpec, rows: np.ndarray) -> None:
    stream = w.stream
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _link_shapes(stream, spec, log.link_names)
    pos, quat = log.link_frame_position_in_world_m, log.link_orientation_xyzw
    for l_, link in enumerate(log.link_names):
        w.send(f"world/robot/{link}", rows,
               lambda r, l_=l_: rr.Transform3D.columns(translation=pos[r, l_], quaternion=quat[r, l_]))

    n_s = len(log.sphere_names)
    force = log.sphere_normal_force_n
    loaded = force > contact_force_n(log, signals)
    touching, free = rgba((220, 30, 30)), rgba((150, 150, 150), 160)
    stream.log("world/contact/spheres", rr.Points3D.from_fields(radii=[log.sphere_radius_m]), static=True)
    w.send("world/contact/spheres", rows, lambda r: rr.Points3D.columns(
        positions=log.sphere_center_in_world_m[r].reshape(-1, 3),
        colors=np.where(loaded[r], touching, free).ravel().astype(np.uint32)).partition(np.full(r.size, n_s)))

    def arrows(r):
        mask = loaded[r]
        origins = log.sphere_contact_position_in_world_m[r][mask]
        vectors = np.zeros_like(origins)
        vectors[:, 2] = force[r][mask] * ARROW_M_PER_N
        return rr.Arrows3D.columns(origins=origins, vectors=vectors).partition(mask.sum(axis=1))
    stream.log("world/contact/forces", rr.Arrows3D.from_fields(colors=_colors([(220, 30, 30)]), radii=[0.003]),
               static=True)
    w.send("world/contact/forces", rows, arrows)

    def points(entity, xyz, colour, radius):
        ok = np.isfinite(xyz).all(axis=1)
        stream.log(entity, rr.Points3D.from_fields(colors=_colors([colour]), radii=[radius]), static=True)
        w.send(entity, rows, lambda r: rr.Points3D.columns(positions=xyz[r][ok[r]]).partition(ok[r].astype(np.int64)))

    lift = 0.002  # m above the floor so the markers are not hidden by it
    zmp = lambda xy: np.column_stack([xy, np.full(len(xy), lift)])  # noqa: E731
    points("world/contact/zmp", zmp(signals.zmp_contact_in_world_m), (0, 0, 0), 0.012)
    if not log.rig:
        points("world/contact/zmp_model", zmp(signals.zmp_model_in_world_m), (127, 127, 127), 0.008)
    for s, side in enumerate(SIDES):
        points(f"world/contact/cop_{SIDE_WORD[side]}", zmp(signals.cop_in_world_m[:, s]), SIDE_RGB[side], 0.008)
    cop = np.concatenate([signals.cop_in_world_m, np.full(signals.cop_in_world_m.shape[:2] + (1,), lift)], axis=2)
    foot_force = signals.foot_force_in_world_n
    on = np.isfinite(cop).all(axis=2) & np.isfinite(foot_force).all(axis=2)  # (N, 2): a loaded foot's arrow
    side_colour = _colors([SIDE_RGB[s] for s in SIDES])
    stream.log("world/contact/foot_forces", rr.Arrows3D.from_fields(radii=[0.006]), static=True)
    w.send("world/contact/foot_forces", rows, lambda r: rr.Arrows3D.columns(
        origins=cop[r][on[r]], vectors=foot_force[r][on[r]] * ARROW_M_PER_N,
        colors=np.broadcast_to(side_colour, on[r].shape)[on[r]]).partition(on[r].sum(axis=1)))
    com = signals.com_in_world_m
    points("world/com", com, (44, 160, 44), 0.025)
    points("world/com_ground", np.column_stack([com[:, :2], np.full(len(com), lift)]), (44, 160, 44), 0.01)

    polygons = _support_polygons(log.sphere_contact_position_in_world_m[rows, :, :2], loaded[rows])
    by_row = dict(zip(rows.tolist(), polygons))
    stream.log("world/contact/support_polygon",
               rr.LineStrips3D.from_fields(colors=_colors([(0, 90, 200)]), radii=[0.002]), static=True)
    w.send("world/contact/support_polygon", rows, lambda r: rr.LineStrips3D.columns(
        strips=[by_row[i] for i in r.tolist() if len(by_row[i])]).partition(
        np.array([1 if len(by_row[i]) else 0 for i in r.tolist()], dtype=np.int64)))


def contact_force_n(log: SimLog, signals: GaitSignals) -> float:
    """Normal force (N) above which a sphere is drawn touching and joins the support polygon: the
    analysis's per-sphere contact threshold (``signals.params["contact_threshold_n"]``, else
    :data:`gaitlab.analysis.params.SPHERE_CONTACT_BW` of the log's body weight)."""
    return float(signals.params.get("contact_threshold_n", SPHERE_CONTACT_BW * log.body_weight_n))


def default_blueprint(log: SimLog, extra_states: dict | None = None) -> rrb.Blueprint:
    """The layout embedded in the recording: 3D view and state lanes left, time series tabs right."""
    ts = rrb.TimeSeriesView
    words = [SIDE_WORD[s] for s in SIDES]
    zmp = rrb.Vertical(ts(name="ZMP x (m)", contents=["plots/zmp_x_m", "plots/com_x_m"]),
                       ts(name="ZMP y (m)", contents=["plots/zmp_y_m", "plots/com_y_m"]),
                       ts(name="ZMP margin to support polygon (m)", contents=["plots/zmp_margin_m"]), name="ZMP")
    cog = rrb.Vertical(*[ts(name=f"CoG {a} (m)", contents=[f"plots/com_{a}_m"]) for a in "xyz"], name="CoG")
    switches = rrb.Vertical(ts(name="Basograph (closed switches, low-passed)", contents=["plots/basograph"]),
                            *[ts(name=f"Foot switches {wd}", contents=[f"plots/switches/{wd}"]) for wd in words],
                            ts(name="Normal force (N)", contents=["plots/normal_force_n"]), name="Foot switches")
    joints = _joint_types(log.joint_names)
    angles = rrb.Grid(*[ts(name=f"{j} angle (deg)", contents=[f"plots/joint_angle_deg/{j}"]) for j in joints],
                      name="Joint angles")
    torques = rrb.Grid(*[ts(name=f"{j} torque (N·m)", contents=[f"plots/torque_nm/{j}"]) for j in joints],
                       name="Torques")
    tabs = [zmp, cog, switches, angles, torques]
    if log.rig:
        tabs.append(ts(name="Rig moment (N·m)", contents=["plots/rig_moment_nm"]))
    lanes = ["phases/**"] + (["states/**"] if extra_states else [])
    grid = rrb.LineGrid3D(visible=True, spacing=GROUND_GRID_SPACING_M, plane=rr.components.Plane3D.XY,
                          color=rgba((200, 200, 200)))  # the viewer's own grid: the floor z = 0
    left = rrb.Vertical(rrb.Spatial3DView(name="Robot", origin="world", line_grid=grid),
                        rrb.StateTimelineView(name="Gait phases", contents=lanes), row_shares=[3, 1])
    return rrb.Blueprint(rrb.Horizontal(left, rrb.Tabs(*tabs), column_shares=[1, 1]), collapse_panels=False)


def write_recording(path: Path | str, log: SimLog, signals: GaitSignals, spec: BodySpec, *, name: str,
                    extra_states: dict | None = None, rate_3d_hz: float = 100.0,
                    recording_id: str | None = None) -> Path:
    """Write the run's ``.rrd``: time series at full rate, the 3D scene at ``rate_3d_hz``.

    Parameters
    ----------
    path
        Output file (``recording.rrd``), written atomically (module doc): a failure leaves no file.
    log, signals, spec
        The run's log (its ``n_filled`` rows), its signals and the body it simulated.
    name
        Recording name shown in the viewer (e.g. ``"exp2 20250102T030405Z-1a2b3c"``).
    extra_states
        Optional state lanes: ``{lane_name: (N,) labels}`` (strings or ints), e.g. the
        planned support foot; shown under ``states/<lane_name>``.
    rate_3d_hz
        Rate of the 3D scene in Hz (the log's rate is used if it is lower).
    recording_id
        rerun recording id (default: a fresh UUID).
    """
    path = Path(path)
    if not (np.isfinite(rate_3d_hz) and rate_3d_hz > 0):
        raise InputError(f"recording: rate_3d_hz must be > 0 Hz, got {rate_3d_hz!r}")
    n = log.n_filled
    every = max(1, int(round(1.0 / (rate_3d_hz * log.dt_s))))
    rows_3d = np.arange(0, n, every)
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or str(uuid.uuid4()))
    failure: BaseException | None = None
    with atomic_path(path) as tmp:
        try:
            stream.save(tmp)
        except RuntimeError as exc:  # rerun's "Failed to create file: <OS error>, path: ..."
            raise OSError(errno.EACCES, f"cannot create the recording ({exc})", str(path)) from exc
        try:
            stream.send_blueprint(default_blueprint(log, extra_states), make_active=False, make_default=True)
            stream.send_recording_name(name)
            w = _Writer(stream, log, signals)
            _log_states(w, signals, extra_states)
            _log_time_series(w, log, signals)
            _log_world(w, log, signals, spec, rows_3d)
        except BaseException as exc:  # what was sent is kept (with its footer), then the error is raised
            failure = exc
        finally:
            stream.disconnect()  # writes the footer and closes the file
            release_freed_memory()
        _check_footer(tmp, path)
    if failure is not None:
        raise failure
    return path


def _check_footer(tmp: Path, path: Path) -> None:
    """Raise ``OSError`` unless ``tmp`` ends with rerun's footer (the file sink stopped early: module doc)."""
    size = tmp.stat().st_size if tmp.is_file() else 0
    with open(tmp if size else os.devnull, "rb") as f:
        tail = f.read() if size < 64 else (f.seek(size - 64), f.read())[1]
    if FOOTER_MAGIC not in tail:
        stat = os.statvfs(tmp.parent)
        full = stat.f_bavail * stat.f_frsize < (1 << 20)
        raise OSError(errno.ENOSPC if full else errno.EIO, ("No space left on device" if full else "no footer")
                      + f": rerun's file sink stopped the recording at {size / 1e6:.1f} MB", str(path))


def verify_recording(path: Path | str, *more: Path | str) -> None:
    """Run ``rerun rrd verify`` on ``path`` (and ``more`` recordings, in one call); raise :class:`GaitlabError`
    if it fails."""
    paths = [Path(p) for p in (path, *more)]
    for p in paths:
        if not p.is_file():
            raise InputError(f"recording {p}: file not found")
    result = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", *map(str, paths)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        tail = (result.stderr or result.stdout).strip().splitlines()[-3:]
        raise GaitlabError(f"recording {' '.join(map(str, paths))} fails `rerun rrd verify`: {' | '.join(tail)}")
