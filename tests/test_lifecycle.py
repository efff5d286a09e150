"""The run directory as a transaction (issue 19): one holder at a time, a dead run told from a live one, a full disk.

- Two runs, or two sweeps, on one ``--out`` at once: one proceeds, the other exits 2 naming the holder (its
  pid), and the first completes ``ok``.
- A SIGKILLed run (its marker left, its lock gone with the process) is reported as **died**, not in progress,
  by ``gaitlab validate`` and by a rerun with the same ``--out``; ``--overwrite`` replaces it.
- A run on a full disk (a 1.5 MB tmpfs when this process may mount one, and a writer made to raise ENOSPC)
  exits 2 with one line, the partial run marked ``error`` with the cause, no RUNNING, no temporary files.
- The marker itself (``gaitlab.output.runlock``): exclusive, live while its process lives, died after.

No case writes "Traceback" on standard error.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_run import run_cli
from test_interrupt import finish, marker_stage, start, temporary_files, wait_for, wait_for_stage

from gaitlab.output.rundir import RunDir, directory_state
from gaitlab.output.runlock import LockHeld, RunLock, holder_of

REPO = Path(__file__).resolve().parents[1]


def one_line_error(code: int, err: str, *needles: str) -> str:
    lines = err.splitlines()
    assert code == 2, f"exit {code}: {err}"
    assert "Traceback" not in err, err
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1 and errors[0].startswith("gaitlab"), err
    for needle in needles:
        assert needle in errors[0], f"{needle!r} not in {errors[0]}"
    return errors[0]


# ---------------------------------------------------------------------------------------- the marker
def test_the_marker_is_exclusive_live_while_held_and_died_after(tmp_path):
    lock = RunLock.acquire(tmp_path, "stand")
    holder = holder_of(tmp_path)
    assert holder.state == "live" and holder.pid == os.getpid() and holder.kind == "stand"
    with pytest.raises(LockHeld) as info:
        RunLock.acquire(tmp_path, "stand", take_over_dead=True)  # a live holder is never taken over
    assert info.value.holder.pid == os.getpid()
    lock.set_stage("simulate")
    assert holder_of(tmp_path).stage == "simulate"
    # a process that ends without releasing it: its lock goes with it, the marker stays
    child = subprocess.run([sys.executable, "-c", "import os, sys; sys.path.insert(0, sys.argv[2]); "
                            "from gaitlab.output.runlock import RunLock; RunLock.acquire(sys.argv[1], 'x'); "
                            "os._exit(0)", str(tmp_path / "other"), str(REPO)],
                           capture_output=True, text=True, cwd=tmp_path, timeout=60,
                           preexec_fn=lambda: (tmp_path / "other").mkdir())
    assert child.returncode == 0, child.stderr
    dead = holder_of(tmp_path / "other")
    assert dead.state == "died" and dead.pid != os.getpid()
    assert directory_state(tmp_path / "other").state == "died"
    with pytest.raises(LockHeld):
        RunLock.acquire(tmp_path / "other", "x")
    taken = RunLock.acquire(tmp_path / "other", "y", take_over_dead=True)
    assert holder_of(tmp_path / "other").state == "live" and holder_of(tmp_path / "other").kind == "y"
    taken.release()
    lock.release()
    assert holder_of(tmp_path) is None and not (tmp_path / "RUNNING").exists()


def test_a_finished_run_releases_its_lock_and_reads_finished(tmp_path):
    run = RunDir.create(tmp_path, "x", out=tmp_path / "run")
    assert directory_state(run.root).state == "live"
    run.finish("ok", {})
    state = directory_state(run.root)
    assert state.state == "finished" and state.status == "ok"


# --------------------------------------------------------------------------------- two on one --out
def test_two_runs_on_one_out_one_proceeds_the_other_names_the_holder(tmp_path):
    folder = tmp_path / "run"
    first = start(["stand", "--duration", "3", "--out", str(folder)], tmp_path)
    wait_for(folder / "RUNNING", first, timeout_s=120)
    second = start(["stand", "--duration", "3", "--out", str(folder)], tmp_path)
    code, out, err = finish(second, timeout_s=120)
    line = one_line_error(code, err, str(folder), "in progress", f"pid {first.pid}", "wait for it")
    assert out == "", line
    code, out, err = finish(first, timeout_s=180)
    assert code == 0, err
    assert out.splitlines()[-1] == str(folder)
    assert json.loads((folder / "metrics.json").read_text())["status"] == "ok"
    assert not temporary_files(folder)


SWEEP_TOML = """\
kind = "experiment-2"
trials = ["default"]
duration_s = 1.0
"""


def test_two_sweeps_on_one_out_one_proceeds_the_other_names_the_holder(tmp_path):
    (tmp_path / "sweep.toml").write_text(SWEEP_TOML)
    folder = tmp_path / "sweep"
    first = start(["sweep", "sweep.toml", "--out", str(folder), "--jobs", "1"], tmp_path)
    wait_for(folder / "RUNNING", first, timeout_s=120)
    second = start(["sweep", "sweep.toml", "--out", str(folder), "--jobs", "1"], tmp_path)
    code, _, err = finish(second, timeout_s=120)
    one_line_error(code, err, str(folder), "another sweep is running there", f"pid {first.pid}")
    code, out, err = finish(first, timeout_s=300)
    assert code == 0, err
    assert out.splitlines()[-1] == str(folder)
    runs = list((folder / "runs").iterdir())
    assert len(runs) == 1 and json.loads((runs[0] / "metrics.json").read_text())["status"] == "ok"
    assert not temporary_files(folder)


# ------------------------------------------------------------------------------------------ SIGKILL
def test_a_sigkilled_run_is_reported_dead_by_validate_and_a_rerun(tmp_path):
    folder = tmp_path / "run"
    proc = start(["stand", "--duration", "3", "--out", str(folder)], tmp_path)
    wait_for_stage(folder, "simulate", proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert marker_stage(folder) == "simulate"  # the marker stays, with the stage it died in
    state = directory_state(folder)
    assert state.state == "died" and state.holder.pid == proc.pid, state
    code, _, err = run_validate(tmp_path, folder)
    line = one_line_error(code, err, str(folder), "died", f"pid {proc.pid}", "--overwrite")
    assert "is in progress" not in line and "the run is in progress" not in line
    rerun = start(["stand", "--duration", "3", "--out", str(folder)], tmp_path)
    code, out, err = finish(rerun, timeout_s=120)
    line = one_line_error(code, err, str(folder), "died", "stage simulate", "pass --overwrite")
    assert "is in progress" not in line and out == ""
    assert (folder / "RUNNING").exists()  # untouched by the refused rerun
    # --overwrite replaces it: a 1 s stand is enough to finish ok over the dead run's folder
    again = start(["stand", "--duration", "1", "--out", str(folder), "--overwrite"], tmp_path)
    code, out, err = finish(again, timeout_s=180)
    assert code == 0, err
    assert json.loads((folder / "metrics.json").read_text())["status"] == "ok"
    assert not temporary_files(folder)


def run_validate(cwd: Path, folder: Path) -> tuple[int, str, str]:
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    (cwd / "grf.mot").write_text("not read: the run directory is refused first\n")
    done = subprocess.run([sys.executable, "-m", "gaitlab.cli", "validate", str(folder), "--grf", str(cwd / "grf.mot")],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    return done.returncode, done.stdout, done.stderr


# -------------------------------------------------------------------------------------- a full disk
@pytest.fixture
def small_disk(tmp_path):
    """A 1.5 MB tmpfs (needs root and mount rights; skipped otherwise)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1500k", "tmpfs", str(mount)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_run_on_a_full_disk_exits_2_with_one_line(small_disk, tmp_path):
    folder = small_disk / "run"
    code, out, err = finish(start(["stand", "--duration", "3", "--out", str(folder)], tmp_path), timeout_s=180)
    one_line_error(code, err, "No space left on device", "free some space")
    assert out == ""
    assert not (folder / "RUNNING").exists() and not temporary_files(folder)
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["status"] == "error" and "No space left on device" in metrics["error"]
    assert metrics["stopped"]["stage"] == "write"
    if (folder / "recording.rrd").exists():  # written before the disk filled: complete (atomic), and valid
        from gaitlab.output.record import verify_recording
        verify_recording(folder / "recording.rrd")


@pytest.mark.parametrize("writer", ["write_signals_table", "write_recording"])
def test_enospc_while_writing_is_one_line_and_the_run_is_marked_error(writer, tmp_path, monkeypatch, capsys):
    def full(path, *args, **kwargs):  # noqa: ARG001
        Path(path).write_bytes(b"half a file")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr({"write_signals_table": "gaitlab.output.table.write_signals_table",
                         "write_recording": "gaitlab.output.record.write_recording"}[writer], full)
    folder = tmp_path / "run"
    code, out, err = run_cli(["stand", "--duration", "1", "--out", folder], capsys)
    one_line_error(code, err, "No space left on device", "free some space, or give --out on another disk")
    assert out == ""
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["status"] == "error" and "No space left on device" in metrics["error"]
    assert metrics["stopped"] == {"stage": "write"}
    assert not (folder / "RUNNING").exists() and not temporary_files(folder), sorted(os.listdir(folder))


def test_permission_denied_is_one_line(tmp_path, monkeypatch, capsys):
    def denied(*args, **kwargs):  # noqa: ARG001
        raise PermissionError(errno.EACCES, "Permission denied", str(tmp_path / "run" / "signals.parquet"))
    monkeypatch.setattr("gaitlab.output.table.write_signals_table", denied)
    code, _, err = run_cli(["stand", "--duration", "1", "--out", tmp_path / "run"], capsys)
    one_line_error(code, err, "Permission denied", "a folder you can write to")
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"] == "error"


def test_the_figure_worker_is_stopped_and_its_files_removed_when_the_run_fails(tmp_path, monkeypatch, capsys):
    """The recording fails while the figures are drawn in the background: the worker is killed, no
    temporary file of it is left, and the run is marked error."""
    def slow_then_full(path, *args, **kwargs):  # noqa: ARG001
        time.sleep(0.5)
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr("gaitlab.output.record.write_recording", slow_then_full)  # the runner imports it then
    folder = tmp_path / "run"
    code, _, err = run_cli(["stand", "--duration", "1", "--out", folder], capsys)
    one_line_error(code, err, "No space left on device")
    assert not temporary_files(folder), sorted(os.listdir(folder))
    assert (folder / "signals.parquet").is_file()  # written before the failure: kept


def test_a_status_that_cannot_reach_metrics_json_is_kept_in_the_marker(tmp_path, monkeypatch):
    """The disk is so full that metrics.json cannot be written: the marker (rewritten in place, no new space)
    keeps the status and the cause, and the run reads as finished with it, not as in progress or died."""
    from gaitlab.output import rundir
    run = RunDir.create(tmp_path, "x", out=tmp_path / "run")

    def full(path, obj):  # noqa: ARG001
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(rundir, "write_json_atomic", full)
    with pytest.raises(OSError):
        run.finish("error", {"error": "the disk is full"})
    state = directory_state(run.root)
    assert state.state == "finished" and state.status == "error, metrics.json not written", state
    assert "No space left on device" in (run.root / "RUNNING").read_text()
    monkeypatch.undo()
    with pytest.raises(Exception, match="pass --overwrite"):
        RunDir.create(tmp_path, "x", out=run.root)
    again = RunDir.create(tmp_path, "x", out=run.root, overwrite=True)
    assert directory_state(again.root).state == "live"
