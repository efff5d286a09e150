"""Issue 19's hostile-user findings, one case each: the exit status, the one-line message, what is left on disk.

A sibling of ``tests/test_bad_input.py`` (its builders and its ``assert_refused`` are reused): trial
files read silently wrong before (duplicate columns, a time column in milliseconds, a 5 s gap, a
constant 1e6 deg column, a zero DeepMimic quaternion), options of another kind, sizes too large for the
machine, ``--out`` paths that cannot hold a run, sweep configs whose values were coerced, implausible
force plates and a damaged signals table under ``validate``, messages with internal field names or
NumPy reprs. The lifecycle findings (concurrency, signals, a full disk, SIGKILL) are in
``tests/test_lifecycle.py`` and ``tests/test_interrupt.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import synthetic_plates as sp
from cli_run import run_cli
from test_bad_input import angles_deg, assert_refused, csv_frame, write_csv, write_mot

from gaitlab.errors import InputError


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def assert_nothing_left(out: Path) -> None:
    assert not out.exists(), f"{out} was left behind: {sorted(p.name for p in out.iterdir())}"
    assert not Path("runs").exists() or not any(Path("runs").rglob("metrics.json"))


# ------------------------------------------------------------------------------------- trial files
def _duplicate_csv_column(d: Path):
    frame = csv_frame()
    frame = pd.concat([frame, frame[["l_knee_deg"]] + 5.0], axis=1)  # a second l_knee_deg, other values
    return write_csv(d / "trial.csv", frame), []


def _duplicate_mot_column(d: Path):
    path = write_mot(d / "trial.mot")
    lines = path.read_text().splitlines()
    header = lines.index("endheader") + 1
    lines[header] = lines[header].replace("hip_flexion_l", "knee_angle_r")  # two knee_angle_r
    path.write_text("\n".join(lines) + "\n")
    return path, []


def _time_in_milliseconds(d: Path):
    frame = csv_frame()
    frame["time"] = frame["time"] * 1000.0
    return write_csv(d / "trial.csv", frame), []


def _five_second_gap(d: Path):
    frame = csv_frame(angles_deg(1200)).drop(index=range(300, 801))  # 5 s without rows
    return write_csv(d / "trial.csv", frame), []


def _constant_1e6(d: Path):
    frame = csv_frame()
    frame["l_hip_yaw_deg"] = 1e6
    return write_csv(d / "trial.csv", frame), []


def _zero_quaternion(d: Path):
    from gaitlab.motion.trials.deepmimic import default_clip_path
    clip = json.loads(default_clip_path().read_text())
    clip["Frames"][5][16:20] = [0.0, 0.0, 0.0, 0.0]  # the right hip's rotation
    path = d / "clip.txt"
    path.write_text(json.dumps(clip))
    return path, []


TRIAL_CASES = {
    # id: (builder, names in the message besides the file, fix regex, words the message must not hold)
    "duplicate-csv-column": (_duplicate_csv_column, ("columns 5 and 14", "'l_knee_deg'"), r"remove or rename one",
                             (".1", "unknown unit")),
    "duplicate-mot-column": (_duplicate_mot_column, ("both named 'knee_angle_r'",), r"remove or rename one", (".1",)),
    "time-in-milliseconds": (_time_in_milliseconds, ("'time'", "10 apart"), r"in seconds \(divide it by 1000\)", ()),
    "five-second-gap": (_five_second_gap, ("rows 299-300", "5.020 s", "every 10 ms"), r"cut the trial at the gap",
                        ()),
    "constant-1e6-deg": (_constant_1e6, ("'l_hip_yaw_deg'", "1e+06 deg"), r"not a locked coordinate; fix the column",
                         ()),
    "deepmimic-zero-quaternion": (_zero_quaternion, ("frame 5", "r hip quaternion is zero"), r"fix that frame", ()),
}


@pytest.mark.parametrize("case", list(TRIAL_CASES))
def test_a_trial_read_silently_wrong_before_is_refused(case, workdir, capsys):
    build, names, fix, absent = TRIAL_CASES[case]
    trial, extra = build(workdir)
    out = workdir / "run"
    code, _, err = run_cli(["experiment", "2", "--trial", trial, "--out", out, *extra], capsys)
    assert_refused(code, err, out, (Path(trial).name, *names), fix)
    for word in absent:
        assert word not in err, err
    assert_nothing_left(out)


@pytest.mark.parametrize("suffix", [".mot", ".csv"])
def test_a_utf16_file_is_read_as_its_utf8_twin(suffix, tmp_path):
    """Windows tools save "Unicode" text as UTF-16 (with a BOM): read, not refused for a missing endheader."""
    from gaitlab.motion.trials.loaders import load_trial
    utf8 = write_mot(tmp_path / "a.mot") if suffix == ".mot" else write_csv(tmp_path / "a.csv", csv_frame())
    utf16 = tmp_path / f"b{suffix}"
    utf16.write_text(utf8.read_text(), encoding="utf-16")
    a, b = load_trial(utf8), load_trial(utf16)
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(a.angles_rad, b.angles_rad)


# --------------------------------------------------------------------------------------- options
OPTION_CASES = {
    "experiment-1-with-a-trial": (["experiment", "1", "--trial", "/nonexistent.mot", "--strides", "3"],
                                  ("--trial", "experiment-2, experiment-3"), r"experiment-1 does not take it"),
    "experiment-2-with-steps": (["experiment", "2", "--steps", "5", "--pattern", "lipm"],
                                ("--steps", "experiment-1"), r"experiment-2 does not take it"),
    "step-period-too-short": (["experiment", "1", "--step-period", "0.05"], ("--step-period 0.05",),
                              r"at least 0\.3 s"),
    "replay-of-a-millisecond": (["experiment", "2", "--duration", "0.001"], ("--duration 0.001",),
                                r"at least 0\.4 s"),
    "lowpass-below-a-stride": (["experiment", "2", "--lowpass", "1e-9"], ("--lowpass 1e-09",), r"at least 1 Hz"),
    "strides-beyond-memory": (["experiment", "2", "--strides", "100000"], ("--strides 100000", "GiB"),
                              r"give fewer strides"),
    "steps-beyond-memory": (["experiment", "1", "--steps", "100000"], ("--steps 100000", "GiB"), r"give fewer steps"),
}


@pytest.mark.parametrize("case", list(OPTION_CASES))
def test_an_option_that_cannot_apply_is_refused_before_anything_runs(case, workdir, capsys):
    argv, names, fix = OPTION_CASES[case]
    out = workdir / "run"
    code, _, err = run_cli([*argv, "--out", out], capsys)
    assert_refused(code, err, out, names, fix)
    assert not any(internal in err for internal in ("step_period_s", "double_support_s", "np.float", "roll_s")), err
    assert_nothing_left(out)


def test_stand_beyond_the_memory_it_has_is_refused_naming_the_limit(workdir, capsys, monkeypatch):
    """``stand --duration 600`` (the documented maximum) on a machine with 2 GiB free: refused before it starts."""
    monkeypatch.setattr("gaitlab.experiments.lifecycle.available_memory_bytes", lambda: 2 * 2 ** 30)
    out = workdir / "run"
    code, _, err = run_cli(["stand", "--duration", "600", "--out", out], capsys)
    assert_refused(code, err, out, ("stand", "600,000 samples", "1.6 GiB"), r"give a shorter run")
    assert not (out / "signals.parquet").exists() and not (out / "RUNNING").exists()


@pytest.mark.parametrize("where", ["proc", "sys", "under-a-file", "long-name"])
def test_an_out_that_cannot_hold_a_run_is_refused_before_loading(where, workdir, capsys, monkeypatch):
    def loaded(*args, **kwargs):  # noqa: ARG001
        raise AssertionError("the trial was loaded before --out was checked")
    monkeypatch.setattr("gaitlab.experiments.replay.load_replay_trial", loaded)
    (workdir / "a-file").write_text("keep me")
    out, needle = {"proc": (Path("/proc/gaitlab-run"), "kernel file system"),
                   "sys": (Path("/sys/gaitlab-run/x"), "kernel file system"),
                   "under-a-file": (workdir / "a-file" / "run", "is a file, not a folder"),
                   "long-name": (workdir / ("r" * 300), "300 bytes long")}[where]
    code, _, err = run_cli(["experiment", "2", "--out", out], capsys)
    # (the 300-byte name cannot even be stat'ed: runs/ stands in for the folder checked)
    assert_refused(code, err, workdir / "runs", ("--out", needle), r"give a|shorter")
    assert (workdir / "a-file").read_text() == "keep me" and sorted(p.name for p in workdir.iterdir()) == ["a-file"]


def test_experiment_3_whose_locked_run_stops_at_once_still_compares():
    """``experiment 3 --lock knee``: the locked run may stop at its first step (no signals); the comparison is
    written from the metrics, the overlays left out (it raised AttributeError before)."""
    import tempfile

    from gaitlab.experiments.runner import RunResult
    from gaitlab.output.comparison import write_comparison
    folder = Path(tempfile.mkdtemp())
    baseline = RunResult(folder / "b", "ok", {"gait": {"double_support_pct": 9.3}}, log=object(), signals=object())
    locked = RunResult(folder, "diverged", {"gait": {"double_support_pct": 8.0}}, log=object(), signals=None)
    comparison = write_comparison(folder, baseline, locked, ("knee",))
    assert comparison["gait.double_support_pct"] == pytest.approx({"experiment_2": 9.3, "experiment_3": 8.0,
                                                                   "difference": -1.3})
    assert (folder / "comparison.json").is_file() and (folder / "comparison.md").is_file()
    assert not list(folder.glob("comparison_*.png"))


# ---------------------------------------------------------------------------------------- sweeps
SWEEP_CASES = {
    "strides-zero": ('kind = "experiment-2"\nstrides = 0\n', ("strides = 0",), r"at least 1"),
    "allow-missing-as-text": ('kind = "experiment-2"\nallow_missing = "false"\n', ("allow_missing 'false'",),
                              r"give true or false"),
    "stiffness-as-a-boolean": ('kind = "experiment-2"\n[grid]\ntoe_stiffness_nm_rad = [true]\n',
                               ("toe_stiffness_nm_rad",), r"give numbers"),
    "lock-grid-of-names": ('kind = "experiment-3"\n[grid]\nlock = ["hip_roll"]\n', ('lock = "hip_roll"',),
                           r"give a list of joint names"),
    "lock-of-numbers": ('kind = "experiment-3"\nlock = [[1, 2]]\n', ("lock = [[1, 2]]",),
                        r"give a list of joint names"),
    "trials-empty": ('kind = "experiment-2"\ntrials = []\n', ("trials = []",), r"non-empty list"),
    "trials-a-number": ('kind = "experiment-2"\ntrials = [1]\n', ("trials = [1]",), r"non-empty list of paths"),
}


@pytest.mark.parametrize("case", list(SWEEP_CASES))
def test_a_sweep_value_of_the_wrong_type_is_refused_before_any_run(case, workdir, capsys):
    text, names, fix = SWEEP_CASES[case]
    config = workdir / "sweep.toml"
    config.write_text(text)
    out = workdir / "sweep"
    code, _, err = run_cli(["sweep", config, "--out", out], capsys)
    assert_refused(code, err, out, ("sweep.toml", *names), fix)
    assert "unknown joint 'h'" not in err and "--strides" not in err
    assert_nothing_left(out)


def test_a_damaged_sweep_json_is_refused_and_left_alone(workdir, capsys):
    (workdir / "sweep.toml").write_text('kind = "experiment-2"\n')
    out = workdir / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text("{not json")
    code, _, err = run_cli(["sweep", workdir / "sweep.toml", "--out", out], capsys)
    assert_refused(code, err, out, ("sweep.json", "damaged"), r"give a new --out directory")
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"] and (out / "sweep.json").read_text() == "{not json"


# -------------------------------------------------------------------------------------- validate
def _plates(d: Path, change) -> Path:
    t = sp.plate_times_s()
    force = {s: sp.foot_force_n(t, s) for s in "lr"}
    change(t, force)
    return sp.write_plates(d / "grf.mot", force=force)


def _offset(t, force):
    force["r"] = force["r"] - 200.0


def _spike(t, force):
    force["l"][len(t) // 3] = 1e9


def _duplicate_plate_column(d: Path) -> Path:
    path = sp.write_plates(d / "grf.mot")
    lines = path.read_text().splitlines()
    header = next(k for k, line in enumerate(lines) if line.startswith("time"))
    lines[header] = lines[header].replace("ground_force_l_vy", "ground_force_r_vy")  # two ground_force_r_vy
    path.write_text("\n".join(lines) + "\n")
    return path


VALIDATE_CASES = {
    "plate-duplicate-column": (lambda d: (_duplicate_plate_column(d), []), ("both named 'ground_force_r_vy'",),
                               r"remove or rename one"),
    "plate-offset": (lambda d: (_plates(d, _offset), []), ("plate ground_force_r", "-200 N"), r"zero the plate"),
    "plate-spike": (lambda d: (_plates(d, _spike), []), ("plate ground_force_l", "1e+09 N"), r"remove that sample"),
    "body-mass-of-a-ton": (lambda d: (sp.write_plates(d / "grf.mot"), ["--body-mass", "1e6"]), ("--body-mass 1e+06",),
                           r"10 to 300"),
}


@pytest.mark.parametrize("case", list(VALIDATE_CASES))
def test_implausible_plates_are_refused_with_the_number(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # assert_refused also looks at ./runs: not the checkout's own runs
    run = sp.write_run(tmp_path / "run", sim_mass_kg=sp.SUBJECT_KG)
    grf, extra = VALIDATE_CASES[case][0](tmp_path)
    code, out, err = run_cli(["validate", run, "--grf", grf, *extra], capsys)
    _, names, fix = VALIDATE_CASES[case]
    assert_refused(code, err, tmp_path / "nothing", names, fix)
    assert out == "" and not (run / "validation.json").exists()


def test_a_body_mass_the_plates_contradict_is_warned(tmp_path, capsys):
    run = sp.write_run(tmp_path / "run", sim_mass_kg=sp.SUBJECT_KG)
    code, out, err = run_cli(["validate", run, "--grf", sp.write_plates(tmp_path / "grf.mot"), "--body-mass", "150"],
                             capsys)
    assert code == 0, err
    body = json.loads((run / "validation.json").read_text())
    assert any("--body-mass 150 kg weighs 1472 N but the plates carry" in w for w in body["warnings"]), body["warnings"]


def test_a_damaged_force_column_under_validate_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # assert_refused also looks at ./runs: not the checkout's own runs
    run = sp.write_run(tmp_path / "run")
    table = pd.read_parquet(run / "signals.parquet")
    table["normal_force_l_n"] = table["normal_force_l_n"].astype(str)
    table.loc[100, "normal_force_l_n"] = "garbage"
    table.to_parquet(run / "signals.parquet")
    code, _, err = run_cli(["validate", run, "--grf", sp.write_plates(tmp_path / "grf.mot")], capsys)
    assert_refused(code, err, tmp_path / "nothing", ("signals.parquet", "'normal_force_l_n' row 100", "'garbage'"),
                   r"damaged; run the experiment again")


# -------------------------------------------------------------------------------------- messages
def test_messages_show_plain_numbers():
    """A NumPy scalar in a message reads as a number (``np.float64(0.59)`` was printed before)."""
    message = str(InputError(f"time {np.float64(0.59)!r} after {np.float64(0.6)!r}, row {np.int64(3)!r}, "
                             f"{np.True_!r}, {[np.float32(1.5)]}"))
    assert message == "time 0.59 after 0.6, row 3, True, [1.5]"
