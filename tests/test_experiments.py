"""Experiments 2 and 3 on the embedded clip: gait phases, timing against the clip itself, locks.

One module-scoped run of experiment 3 (which runs experiment 2 on the same trial as its
baseline) over 5 strides; about 10 s.
"""

import json

import numpy as np
import pytest

from gaitlab import experiments
from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS, SAGITTAL_LOCK
from gaitlab.output.record import verify_recording
from reference_clip import clip_contact_timing

STRIDES = 5


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp3") / "run"
    from no_figures import figures_off
    with figures_off():  # no test here reads a figure
        result = experiments.experiment_3(strides=STRIDES, out=out)
    return result.extra["baseline"], result


def test_both_runs_complete_and_are_recorded(runs):
    for run in runs:
        assert run.status == "ok"
        metrics = json.loads((run.run_dir / "metrics.json").read_text())
        assert metrics["status"] == "ok" and not (run.run_dir / "RUNNING").exists()
        assert metrics["sim"]["steps"] == metrics["sim"]["steps_planned"]
        verify_recording(run.run_dir / "recording.rrd")
    comparison = json.loads((runs[1].run_dir / "comparison.json").read_text())
    assert comparison["locked_joints"] == list(SAGITTAL_LOCK)
    row = comparison["metrics"]["cog.lateral_rms_m"]
    assert row["difference"] == pytest.approx(row["experiment_3"] - row["experiment_2"])


def test_each_foot_goes_heel_flat_pushoff_swing(runs):
    for run in runs:
        for side in ("left", "right"):
            g = run.metrics["gait"][side]
            assert g["strides"] >= STRIDES - 2
            assert g["hfps_fraction"] >= 0.9, (run.metrics["experiment"], side, g["phases_seen"])


def test_replay_timing_agrees_with_the_clips_own_contacts(runs):
    """The plan takes its stance timing from the clip's own feet (2 cm above its ground: 52 / 52 / 4.7 %,
    independently computed here through PyBullet); the simulation realises it. Percentage points:
    the plan's stance within 3 of the clip's (its 50 ms debounce closes the clip's brief lifts),
    the simulated phases within 3 of the plan's, double support in the 2–15 % of a brisk walk."""
    clip = clip_contact_timing()
    gait = runs[0].metrics["gait"]
    planned = runs[0].metrics["retarget"]
    for side in ("left", "right"):
        assert abs(planned["stance_pct"][side] - clip[f"{side}_stance_pct"]) < 3.0
        assert abs(gait[side]["stance_pct"] - planned["stance_pct"][side]) < 3.0
        assert 51.0 <= gait[side]["stance_pct"] <= 62.0
    assert abs(gait["double_support_pct"] - planned["double_support_pct"]) < 3.0
    assert 2.0 <= gait["double_support_pct"] <= 15.0  # % (the switch-only phases read 0 here)
    # the clip's cadence: 2 steps per 1.2666 s cycle
    assert gait["cadence_steps_per_min"] == pytest.approx(120 / 1.2666, rel=0.02)


def test_phases_agree_with_the_loaded_masks(runs):
    """Phase-derived stance and double support against the raw per-foot loaded masks (any sphere
    above the threshold) over the same strides: within 1 percentage point, free and locked."""
    for run in runs:
        gait = run.metrics["gait"]
        for side in ("left", "right"):
            assert abs(gait[side]["stance_pct"] - gait[side]["loaded_stance_pct"]) < 1.0, (run.run_dir, side)
        assert abs(gait["double_support_pct"] - gait["loaded_double_support_pct"]) < 1.0


def test_locking_the_frontal_and_transverse_joints_steadies_the_cog(runs):
    free, locked = (r.metrics for r in runs)
    assert locked["cog"]["lateral_rms_m"] < free["cog"]["lateral_rms_m"]
    # the free replay shifts its CoM over each stance foot (retargeted and balanced: the frame holds little
    # roll); locked, the legs cannot, so the frame holds the body's roll over the stance foot
    assert locked["rig"]["moment_rms_nm"][0] > free["rig"]["moment_rms_nm"][0]
    q = runs[1].log.q_target_rad
    for name in ("l_hip_roll", "r_hip_yaw", "l_ankle_roll"):
        assert np.all(q[:, ACTUATED_JOINTS.index(name)] == 0.0)


def test_a_looped_clip_repeats_to_its_last_stride(runs):
    """The clip loops, so every simulated cycle carries the same joint torques: the last cycle's
    peak |torque| per joint within 5 % (or 2 N·m) of the cycle before it. (A feed-forward
    computed on the cut plan ends in its smoothing's edge: the last heel strike's hip moment
    was 25 % high.)"""
    for run in runs:
        log = run.log
        period = int(round(run.metrics["gait"]["left"]["stride_time_s"] / log.dt_s))
        n_joints = log.q_target_rad.shape[1]
        tau = np.abs(log.torque_nm[: log.n_filled, :n_joints])
        last = tau[-period:].max(axis=0)
        before = tau[-2 * period:-period].max(axis=0)
        assert np.all(np.abs(last - before) <= np.maximum(0.05 * before, 2.0)), (
            run.metrics["experiment"], dict(zip(log.joint_names, np.round(last - before, 1))))


def test_unknown_locked_joint_is_refused():
    with pytest.raises(InputError, match="unknown joint 'knee_roll'"):
        experiments.parse_lock("hip_roll,knee_roll")


# ----------------------------------------------------------------------------------------------
# config.json / metrics.json record what the loader applied (pelvis compensation, knee sign),
# one short replay per source type
# ----------------------------------------------------------------------------------------------

def _write_gait2392_mot(path, pelvis: bool) -> None:
    """1.2 s at 100 Hz, gait2392 names, knee negative in flexion; pelvis orientation columns if asked."""
    import pandas as pd
    t = np.arange(120) / 100.0
    s = np.sin(2 * np.pi * t / 1.2)
    columns = {"time": t}
    if pelvis:
        columns.update({"pelvis_tilt": 5.0 + 2.0 * s, "pelvis_list": 3.0 * s, "pelvis_rotation": 4.0 * s})
    for side, sign in (("l", 1.0), ("r", -1.0)):
        columns.update({f"hip_flexion_{side}": 10 + 20 * sign * s, f"hip_adduction_{side}": 3 * sign * s,
                        f"hip_rotation_{side}": 3 * sign * s, f"knee_angle_{side}": -(30 + 25 * sign * s),
                        f"ankle_angle_{side}": 10 * sign * s, f"subtalar_angle_{side}": 3 * sign * s})
    with open(path, "w") as f:
        f.write(f"Coordinates\nversion=1\nnRows=120\nnColumns={len(columns)}\ninDegrees=yes\nendheader\n")
        pd.DataFrame(columns).to_csv(f, sep="\t", index=False)


def _write_csv(path) -> None:
    from gaitlab.motion.trials.csvtrial import write_csv
    from gaitlab.motion.trials.opensim import load_opensim
    mot = path.with_suffix(".mot")
    _write_gait2392_mot(mot, pelvis=False)
    write_csv(load_opensim(mot), path)


@pytest.mark.parametrize("source, option, applied, pelvis_source, knee", [
    ("opensim-with-pelvis", None, True, "auto", (-1, "auto")),
    ("opensim-with-pelvis", False, False, "option", (-1, "auto")),
    ("opensim-without-pelvis", None, False, "auto", (-1, "auto")),
    ("csv", None, False, "format", (1, "format")),
    ("deepmimic-clip", None, True, "auto", (-1, "format")),
    ("deepmimic-clip", False, False, "option", (-1, "format")),
])
def test_config_records_the_pelvis_and_knee_choices_applied(tmp_path, no_figures, source, option, applied,
                                                             pelvis_source, knee):
    trial_path = None
    if source.startswith("opensim"):
        trial_path = tmp_path / "trial.mot"
        _write_gait2392_mot(trial_path, pelvis=source == "opensim-with-pelvis")
    elif source == "csv":
        trial_path = tmp_path / "trial.csv"
        _write_csv(trial_path)
    result = experiments.experiment_2(trial_path=trial_path, duration_s=0.5, pelvis_compensation=option,
                                      out=tmp_path / "run")
    config = json.loads((result.run_dir / "config.json").read_text())["trial"]
    metrics = json.loads((result.run_dir / "metrics.json").read_text())["trial"]
    assert config["pelvis_compensation"]["option"] == ("auto" if option is None else option)
    assert config["pelvis_compensation"]["applied"] is applied
    assert config["pelvis_compensation"]["source"] == pelvis_source
    assert config["knee_sign"]["option"] == "auto"
    assert (config["knee_sign"]["applied"], config["knee_sign"]["source"]) == knee
    assert metrics["pelvis_compensation"] is applied and metrics["knee_angle_sign"] == knee[0]
    assert config["meta"]["pelvis_compensation"] is applied and "time_offset_s" in config["meta"]


def test_explicit_knee_sign_is_applied_and_recorded(tmp_path, no_figures):
    trial_path = tmp_path / "trial.mot"
    _write_gait2392_mot(trial_path, pelvis=False)
    with pytest.raises(InputError, match=r"trial\.mot: [lr]_knee reaches -\d+ deg.*sign"):  # flexion as extension
        experiments.experiment_2(trial_path=trial_path, duration_s=0.5, knee_sign="flexion-positive",
                                 out=tmp_path / "run")
    assert not (tmp_path / "run" / "metrics.json").exists()
    result = experiments.experiment_2(trial_path=trial_path, duration_s=0.5, knee_sign="flexion-negative",
                                      out=tmp_path / "run2")
    config = json.loads((result.run_dir / "config.json").read_text())["trial"]
    assert config["knee_sign"]["option"] == "flexion-negative"
    assert (config["knee_sign"]["applied"], config["knee_sign"]["source"]) == (-1, "option")
