"""Turns and curves (gaitlab.motion.retarget.heading; the replay's segmenting, gaitlab.experiments.replay_setup).

The rig holds Wilson's trunk at one heading: a heading that changes by at most 15° within a
stance is followed (folded into the stance hips' yaw); a faster turn is left out and the
longest straight stretch replayed, with the spans named. Checked on:

- headings made up to known answers: a 90° turn at 60°/s between two straight stretches (the
  turn found within half a stance of where the heading bends, the straight stretch before it
  replayed); a pelvis rotating ±8° every stride and a 6°/s drift (no turn: followed whole);
- a synthetic turn made from the embedded clip by rotating its root (the pelvis) over time,
  and its trajectory with it, written as a DeepMimic file: the loader reads the heading, the
  replay is cut to the straight stretch before the turn with a one-line warning naming the
  span, and ``gaitlab experiment 2`` writes it into metrics.json and config.json;
- the same turn told only by the feet (no pelvis heading: the stance feet keep their world
  heading, the hips' yaw turning under the trunk): the heading recovered from the feet within
  10° of the pelvis's; a slow curve told so is followed by the retarget, the hips' yaw off the
  straight plan's by under half the heading change within a stance;
- a straight walk (the development walk, the clip as a file) is untouched: the same angles,
  sample for sample, replayed whole.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from gaitlab.errors import InputError
from gaitlab.model.body import ACTUATED_JOINTS, SIDES, BodySpec
from gaitlab.motion.retarget.heading import (MAX_STANCE_TURN_DEG, Heading, segment,
                                             stance_turn_rad)
from gaitlab.motion.retarget.stance import source_timing
from gaitlab.motion.trials.resample import resample
from gaitlab.runlength import true_runs

SPEC = BodySpec(name="wilson")
DT = 0.001
DEV_WALK = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "walk_subject11" / "coordinates.sto"


def _stance(n, stride_s=1.0, stance_fraction=0.6):
    """(n, 2) alternating stance masks of a steady walk (left first), 1 ms samples."""
    t = np.arange(n) * DT
    return np.column_stack([np.mod(t - 0.5 * stride_s * k, stride_s) < stance_fraction * stride_s for k in range(2)])


def _ramp_deg(t, start_s, duration_s, total_deg):
    """A heading that turns ``total_deg`` on a half-cosine from ``start_s`` over ``duration_s``."""
    u = np.clip((t - start_s) / duration_s, 0.0, 1.0)
    return total_deg * 0.5 * (1.0 - np.cos(math.pi * u))


# ------------------------------------------------------------------------ made-up headings
def test_a_fast_turn_is_left_out_and_the_longest_straight_stretch_replayed():
    n = 10000
    t = np.arange(n) * DT
    heading = Heading(np.radians(_ramp_deg(t, 6.0, 1.5, 90.0)), "pelvis")  # 6–7.5 s, peak 94°/s
    keep, seg = segment(heading, _stance(n), DT, 1.0, time_offset_s=0.25)
    kinds = [s.kind for s in seg.segments]
    assert kinds == ["straight", "turn", "straight"]
    before, turn, after = seg.segments
    assert before.replayed and not turn.replayed and not after.replayed
    assert seg.replayed_s == (before.start_s, before.end_s) and before.start_s == pytest.approx(0.25)
    assert keep == slice(0, int(round((before.end_s - 0.25) / DT)) + 1)
    # the turn begins and ends within half a stance (0.3 s) plus the stride average of where the heading bends
    assert 0.25 + 6.0 - 0.3 - 0.5 - 0.1 <= turn.start_s <= 0.25 + 6.0
    assert 0.25 + 7.5 <= turn.end_s <= 0.25 + 7.5 + 0.3 + 0.5 + 0.1
    assert turn.heading_change_deg == pytest.approx(90.0, abs=1.0)
    assert turn.peak_stance_turn_deg > MAX_STANCE_TURN_DEG
    assert "fold" in turn.reason and "longest" in before.reason and "longest" in after.reason
    assert after.end_s == pytest.approx(0.25 + (n - 1) * DT)


def test_the_pelvis_rotating_every_stride_and_a_slow_drift_are_followed():
    n = 8000
    t = np.arange(n) * DT
    swing = np.radians(8.0) * np.sin(2 * math.pi * t / 1.0)  # the pelvis rotating ±8° every stride
    drift = np.radians(6.0) * t  # 6°/s: 3.6° within a 0.6 s stance
    for heading_rad, total in ((swing, 0.0), (swing + drift, 6.0 * 7.0)):
        keep, seg = segment(Heading(heading_rad, "pelvis"), _stance(n), DT, 1.0)
        assert keep == slice(0, n) and len(seg.segments) == 1
        whole = seg.segments[0]
        assert whole.kind == "straight" and whole.replayed and "followed" in whole.reason
        assert whole.peak_stance_turn_deg < 5.0
        assert whole.heading_change_deg == pytest.approx(total, abs=1.5)
    # the stride average takes the stride-periodic rotation out exactly
    assert np.abs(stance_turn_rad(swing, DT, 1.0, 0.6)[1000:-1000]).max() < np.radians(0.1)


def test_a_trial_that_turns_all_the_time_is_refused_with_the_turns_named():
    n = 4000
    t = np.arange(n) * DT
    heading = Heading(np.radians(60.0 * t), "feet")  # 60°/s throughout
    with pytest.raises(InputError, match=r"turns \(0\.00–4\.00 s \(\+180°\)\).*no straight stretch of a stride"):
        segment(heading, _stance(n), DT, 1.0, source="circle.mot")


def test_a_trial_shorter_than_two_strides_is_replayed_whole_unchecked():
    """1.5 s at 60°/s with 1 s strides: too short to tell a turn from the pelvis's own rotation."""
    n = 1500
    heading = Heading(np.radians(60.0 * np.arange(n) * DT), "pelvis")
    keep, seg = segment(heading, _stance(n), DT, 1.0)
    assert keep == slice(0, n) and seg.segments[0].replayed and "not checked" in seg.segments[0].reason


# ------------------------------------------------------------------------ a turn made from the clip
def _turning_clip(path: Path, total_deg: float, start_s: float, duration_s: float, cycles: int = 6) -> Path:
    """The embedded clip, ``cycles`` times over as one non-looping DeepMimic file, its root (the
    pelvis) rotated about the vertical by a half-cosine turn and its path turned with it."""
    from gaitlab.motion.trials.deepmimic import default_clip_path
    from scipy.spatial.transform import Rotation
    frames = np.asarray(json.loads(default_clip_path().read_text())["Frames"], float)
    cycle, advance = frames[:-1], frames[-1, 1:4] - frames[0, 1:4]
    rows = np.vstack([cycle + np.r_[0.0, advance * k, np.zeros(40)] for k in range(cycles)])
    t = np.arange(len(rows)) * frames[0, 0]
    psi = np.radians(_ramp_deg(t, start_s, duration_s, total_deg))
    turn = Rotation.from_euler("y", psi[:, None])  # DeepMimic is y-up: a turn about its y is a left turn about our z
    step = np.vstack([np.zeros(3), np.diff(rows[:, 1:4], axis=0)])
    rows[:, 1:4] = rows[0, 1:4] + np.cumsum(turn.apply(step), axis=0)  # the path turns with the pelvis
    root = Rotation.from_quat(rows[:, 4:8], scalar_first=True)
    rows[:, 4:8] = (turn * root).as_quat(scalar_first=True)
    path.write_text(json.dumps({"Loop": "none", "Frames": rows.tolist()}))
    return path


@pytest.fixture(scope="module")
def turn_file(tmp_path_factory):
    """A 90° left turn over 4.4–5.9 s (60°/s peak 94°/s) in 7.6 s of the clip."""
    return _turning_clip(tmp_path_factory.mktemp("turn") / "turn90.txt", 90.0, 4.4, 1.5)


def _replay_of(path, **options):
    from gaitlab.experiments.options import ReplayOptions
    from gaitlab.experiments.replay_trial import load_replay_trial
    return load_replay_trial(ReplayOptions(trial_path=path, **options), DT, SPEC)


def test_the_clip_turned_by_its_pelvis_is_cut_to_its_straight_stretch(turn_file):
    from gaitlab.motion.trials.loaders import load_trial
    trial = load_trial(turn_file)
    heading = np.degrees(trial.meta.source_heading_rad)
    assert heading[-1] - heading[0] == pytest.approx(90.0, abs=8.0)  # the clip's own yaw at its ends aside
    with pytest.warns(UserWarning, match=r"turns \+9\d° over [34]\.\d\d–[56]\.\d\d s .*replayed 0\.00–[34]\.\d\d s"):
        _, replay = _replay_of(turn_file)
    seg = replay.meta.segmented
    assert seg.heading_from == "pelvis"
    assert [s.kind for s in seg.segments] == ["straight", "turn", "straight"]
    before, turn, after = seg.segments
    assert before.replayed and not turn.replayed and not after.replayed
    assert 3.4 <= turn.start_s <= 4.4 and 5.9 <= turn.end_s <= 6.9  # within half a stance + a stride's average
    assert replay.duration_s == pytest.approx(before.end_s - before.start_s, abs=DT)
    assert replay.meta.time_offset_s == pytest.approx(0.0)
    assert any("left out" in w for w in replay.meta.warnings)
    # what is replayed is the straight clip's angles (the turn is the pelvis's heading, taken out)
    straight = resample(load_trial(_turning_clip(turn_file.with_name("straight.txt"), 0.0, 4.4, 1.5)), DT)
    np.testing.assert_allclose(replay.angles_rad, straight.angles_rad[:len(replay.time_s)], atol=1e-9)


def test_a_slow_curve_is_followed_whole(tmp_path):
    """30° over 5 s (peak 9.4°/s: 6° within a stance): replayed whole, the curve reported."""
    path = _turning_clip(tmp_path / "curve.txt", 30.0, 1.0, 5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: nothing is left out
        _, replay = _replay_of(path)
    seg = replay.meta.segmented
    assert len(seg.segments) == 1 and seg.segments[0].replayed and seg.segments[0].kind == "straight"
    assert seg.segments[0].heading_change_deg == pytest.approx(30.0, abs=6.0)
    assert seg.segments[0].peak_stance_turn_deg < MAX_STANCE_TURN_DEG


def _turn_by_the_feet(replay, straight):
    """``replay``'s angles with its turn told by the feet: each stance foot keeps its world heading
    while the trunk turns by the pelvis's heading beyond the straight clip's (its hip's yaw turns
    under it), each swing foot carried from its lift-off heading to its touch-down one."""
    turn = np.unwrap(replay.meta.source_heading_rad) - np.unwrap(straight.meta.source_heading_rad)
    stance = source_timing(replay, SPEC, DT).stance  # the clip's own feet
    q = replay.angles_rad.copy()
    for k, side in enumerate(SIDES):
        foot = turn.copy()  # the foot's heading in the world: frozen in stance, carried over in swing
        for a, b in true_runs(stance[:, k]):
            foot[a:b] = turn[a]
        for a, b in true_runs(~stance[:, k]):
            lo = foot[a - 1] if a > 0 else turn[a]
            hi = turn[b] if b < len(turn) else turn[b - 1]
            foot[a:b] = lo + (hi - lo) * (np.arange(a, b) - a + 1) / (b - a + 1)
        relative = foot - turn  # + turns the toes left (about +z)
        yaw = ACTUATED_JOINTS.index(f"{side}_hip_yaw")
        q[:, yaw] += -relative if side == "l" else relative  # internal rotation turns the left toes right
    return q


def test_the_turn_told_by_the_feet_alone(turn_file):
    """No pelvis heading: the turn told by the stance feet alone (:func:`_turn_by_the_feet`). The
    heading from the feet (Wilson's legs, the foot-velocity rule's stances) follows the pelvis's
    within 10°, and the turn is found where the pelvis says."""
    from dataclasses import replace

    from gaitlab.motion.retarget.heading import trial_heading
    from gaitlab.motion.trials.loaders import load_trial
    replay = resample(load_trial(turn_file), DT)
    straight = resample(load_trial(_turning_clip(turn_file.with_name("straight.txt"), 0.0, 4.4, 1.5)), DT)
    q = _turn_by_the_feet(replay, straight)
    no_pelvis = replace(replay, angles_rad=q, meta=replay.meta.replace(source_heading_rad=None,
                                                                        source_foot_height_m=None))
    timing = source_timing(no_pelvis, SPEC, DT)
    heading = trial_heading(no_pelvis, SPEC, timing.stance, DT)
    assert heading.source == "feet"
    pelvis = np.unwrap(replay.meta.source_heading_rad)
    error_deg = np.degrees((heading.heading_rad - heading.heading_rad[0]) - (pelvis - pelvis[0]))
    print(f"heading from the feet minus the pelvis's: {error_deg[-1]:+.1f}° at the end, "
          f"{np.abs(error_deg).max():.1f}° at most")
    assert np.abs(error_deg).max() < 10.0
    _, seg = segment(heading, timing.stance, DT, timing.stride_s)
    assert [s.kind for s in seg.segments] == ["straight", "turn", "straight"]
    assert 3.4 <= seg.segments[1].start_s <= 4.4 and 5.9 <= seg.segments[1].end_s <= 6.9


def test_a_slow_curve_told_by_the_feet_is_followed_by_the_retarget(tmp_path):
    """30° over 3 s (peak 16°/s: up to 11° within a stance) told by the feet: followed whole, and the
    retarget folds it into the stance hips' yaw, off the straight clip's plan by under 1° RMS and
    at most half the stance turn more (the planted foot keeps its stance's median heading)."""
    from dataclasses import replace

    from gaitlab.motion.retarget.pipeline import retarget
    from gaitlab.motion.trials.loaders import load_trial
    from replays import PARAMS, com_fn, rig_model
    curve = resample(load_trial(_turning_clip(tmp_path / "curve.txt", 30.0, 0.5, 3.0, cycles=3)), DT)
    straight = resample(load_trial(_turning_clip(tmp_path / "straight.txt", 0.0, 0.5, 3.0, cycles=3)), DT)
    told = replace(curve, angles_rad=_turn_by_the_feet(curve, straight),
                   meta=curve.meta.replace(source_heading_rad=None))
    timing = source_timing(told, SPEC, DT)
    from gaitlab.motion.retarget.heading import trial_heading
    keep, seg = segment(trial_heading(told, SPEC, timing.stance, DT), timing.stance, DT, timing.stride_s)
    assert keep == slice(0, len(told.time_s)) and seg.heading_from == "feet"
    stance_turn = seg.segments[0].peak_stance_turn_deg
    assert 5.0 < stance_turn < MAX_STANCE_TURN_DEG
    plans = [retarget(t, SPEC, rig_model().body_mass_kg, com_fn, params=PARAMS) for t in (straight, told)]
    change = [p.report["change_from_source_deg"] for p in plans]
    for side in SIDES:
        joint = f"{side}_hip_yaw"
        assert change[1][joint]["rms"] - change[0][joint]["rms"] < 1.0  # deg
        assert change[1][joint]["max"] - change[0][joint]["max"] < 0.5 * stance_turn + 1.0  # deg
    assert plans[1].report["leg_reach_excess_max_m"] < 0.005  # m: the legs reach as in the straight walk


# ------------------------------------------------------------------------ straight walks are untouched
def test_a_straight_walk_is_replayed_whole_and_unchanged():
    if not DEV_WALK.is_file():
        pytest.skip("development walk not present")
    from gaitlab.motion.trials.loaders import load_trial
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its locked subtalar columns
        _, replay = _replay_of(DEV_WALK)
        plain = resample(load_trial(DEV_WALK), DT)
    np.testing.assert_array_equal(replay.angles_rad, plain.angles_rad)
    assert replay.meta.time_offset_s == plain.meta.time_offset_s
    seg = replay.meta.segmented
    assert seg.heading_from == "pelvis" and len(seg.segments) == 1 and seg.segments[0].replayed
    assert seg.replayed_s == pytest.approx((0.45, 0.45 + plain.duration_s))


def test_experiment_2_on_the_turn_reports_what_it_left_out(tmp_path, capsys, no_figures):
    """``gaitlab experiment 2`` on a short turning clip: exit 0, one warning line naming the span
    replayed and those left out, metrics.json ``trial.segments`` and config.json
    ``trial.segmentation`` saying the same, the run as long as the straight stretch."""
    from cli_run import run_cli
    path = _turning_clip(tmp_path / "turn.txt", 90.0, 2.6, 1.0, cycles=3)  # 2.6–3.6 s of 3.8 s
    code, out, err = run_cli(["experiment", "2", "--trial", str(path), "--out", str(tmp_path / "run")], capsys)
    assert code == 0, err
    lines = [line for line in err.splitlines() if "left out" in line]
    assert len(lines) == 1 and lines[0].startswith("gaitlab: warning: ") and "replayed 0.00–" in lines[0]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    segments = metrics["trial"]["segments"]
    assert [s["kind"] for s in segments][:2] == ["straight", "turn"]
    assert segments[0]["replayed"] and not any(s["replayed"] for s in segments[1:])
    assert config["trial"]["segmentation"]["segments"] == segments
    assert metrics["trial"]["replayed_s"] == config["trial"]["segmentation"]["replayed_s"]
    assert metrics["trial"]["duration_s"] == pytest.approx(segments[0]["end_s"] - segments[0]["start_s"], abs=DT)
