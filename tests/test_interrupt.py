"""Ctrl-C and SIGTERM at any stage of a run: status ``interrupted`` with its stage, the simulated data kept, exit 130.

The command runs as a subprocess (``python -m gaitlab.cli ...``). Its ``RUNNING`` marker says the
stage it is in (``gaitlab.output.runlock``), so a signal is sent in a known stage: two seconds
into the simulation loop (experiment 2, 10 strides: about 6 s of loop), while the plan is made, as soon as
``signals.parquet`` exists (the recording and figures being written), at ten evenly spaced
moments of a ``stand --duration 3`` (from 0.2 s to its last output), and between the two runs of
experiment 3. Wherever a step was simulated, ``signals.parquet`` exists and ``recording.rrd``
passes ``rerun rrd verify``. A sweep (``gaitlab sweep``, four runs on two workers) is interrupted
with Ctrl-C (SIGINT to its process group) and with SIGTERM to the sweep process alone (marked
``slow``: about 15 s each). The lock tests (two runs on one ``--out``, a SIGKILLed run read as
died) are in ``tests/test_lifecycle.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitlab.output.record import verify_recording

REPO = Path(__file__).resolve().parents[1]
EXIT_INTERRUPTED = 130


def marker_stage(folder: Path) -> str | None:
    """The stage in ``folder``'s RUNNING marker (None: no marker)."""
    try:
        text = (folder / "RUNNING").read_text()
    except OSError:
        return None
    return next((line.split(" ", 1)[1].strip() for line in text.splitlines() if line.startswith("stage ")), "")


def wait_for_stage(folder: Path, stage: str | tuple[str, ...], proc: subprocess.Popen,
                   timeout_s: float = 120.0) -> None:
    """Until ``folder``'s marker says ``stage`` (or one of the stages ``stage``), polled every 10 ms."""
    stages = (stage,) if isinstance(stage, str) else stage
    deadline = time.monotonic() + timeout_s
    while marker_stage(folder) not in stages:
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before stage {stage}: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"{folder} did not reach stage {stage} within {timeout_s} s")
        time.sleep(0.01)


def _blocked_until_handled() -> None:  # in the child, before exec
    signal.pthread_sigmask(signal.SIG_BLOCK, [signal.SIGINT, signal.SIGTERM])


def start(argv: list[str], cwd: Path, *, from_exec: bool = False) -> subprocess.Popen:
    """``gaitlab ARGV`` as a subprocess. ``from_exec``: SIGINT/SIGTERM blocked from the exec until gaitlab installs
    its handlers (which unblock them), so a signal sent while the interpreter itself starts (its first 0.05-0.2 s
    on a loaded machine, before any gaitlab code runs) is held for gaitlab rather than killing the process."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "MPLBACKEND": "Agg"}
    return subprocess.Popen([sys.executable, "-m", "gaitlab.cli", *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_blocked_until_handled if from_exec else None)


def wait_for(path: Path, proc: subprocess.Popen, timeout_s: float = 60.0, poll_s: float = 0.02) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before {path.name} appeared: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"{path} did not appear within {timeout_s} s")
        time.sleep(poll_s)


def finish(proc: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"the run did not end within {timeout_s} s of the signal: {err}")
    return proc.returncode, out, err


def temporary_files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.startswith(".") or p.suffix == ".tmp" or p.name == "RUNNING")


STAGES = ("load", "plan", "simulate", "analyse", "write")


def assert_interrupted_run(folder: Path, code: int, out: str, err: str) -> dict:
    assert code == EXIT_INTERRUPTED, f"exit {code}: {err}"
    assert "Traceback" not in err, err
    assert out.strip().splitlines()[-1] == str(folder), out
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["status"] == "interrupted", metrics.get("stopped") or metrics.get("error")
    assert "interrupt" in metrics["stopped"]["reason"].lower()
    assert metrics["stopped"]["stage"] in STAGES, metrics["stopped"]
    assert "RUNNING" not in os.listdir(folder)
    assert not temporary_files(folder), temporary_files(folder)
    return metrics


def assert_simulated_data_kept(folder: Path, metrics: dict) -> None:
    """Wherever a step was simulated: signals.parquet with every simulated step, and a valid recording."""
    steps = (metrics.get("sim") or {}).get("steps", 0)
    if steps >= 1:
        assert len(pd.read_parquet(folder / "signals.parquet")) == steps
        verify_recording(folder / "recording.rrd")
    else:
        assert not (folder / "signals.parquet").exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_during_the_simulation(signum, tmp_path):
    folder = tmp_path / "run"
    proc = start(["experiment", "2", "--strides", "10", "--out", str(folder)], tmp_path)
    wait_for_stage(folder, "simulate", proc)
    time.sleep(2.0)
    sent = time.monotonic()
    proc.send_signal(signum)
    code, out, err = finish(proc)
    metrics = assert_interrupted_run(folder, code, out, err)
    assert time.monotonic() - sent < 60.0  # the outputs of what was simulated; generous for a loaded machine
    assert signum.name in metrics["stopped"]["reason"], metrics["stopped"]["reason"]
    assert metrics["stopped"]["stage"] == "simulate" and metrics["stopped"]["signal"] == signum.name
    # what was simulated is all there: a part of the 20 strides, analysed, tabled and recorded
    steps = metrics["sim"]["steps"]
    assert 0 < steps < metrics["sim"]["steps_planned"]
    # the last complete step, and its time
    assert metrics["stopped"]["step"] + 1 == steps
    assert metrics["stopped"]["time_s"] == pytest.approx(steps * metrics["sim"]["dt_s"], abs=1e-9)
    assert len(pd.read_parquet(folder / "signals.parquet")) == steps
    verify_recording(folder / "recording.rrd")
    assert "gait" in metrics and metrics["outputs"]["figures"]


def test_sigint_while_the_outputs_are_written(tmp_path):
    """Interrupted after the simulation: the simulated data are written first (signals.parquet and a valid
    recording, every step), the figures left off, honest status and stage, no half-written file left behind.
    Five strides (three whole ones analysed) are enough: the outputs of any run take seconds to write."""
    folder = tmp_path / "run"
    proc = start(["experiment", "2", "--strides", "5", "--out", str(folder)], tmp_path)
    wait_for(folder / "signals.parquet", proc, timeout_s=180, poll_s=0.005)
    proc.send_signal(signal.SIGINT)
    code, out, err = finish(proc)
    metrics = assert_interrupted_run(folder, code, out, err)
    assert metrics["sim"]["steps"] == metrics["sim"]["steps_planned"]
    assert metrics["stopped"]["stage"] == "write" and metrics["stopped"]["signal"] == "SIGINT"
    assert "signals.parquet and recording.rrd written first" in metrics["stopped"]["reason"]
    assert_simulated_data_kept(folder, metrics)
    assert "gait" in metrics and metrics["gait"]["left"]["strides"] >= 3  # the metrics of what was simulated


def test_sigterm_while_the_plan_is_made(tmp_path):
    """SIGTERM while a replay is planned: exit 130 with a message, the run marked interrupted in stage plan."""
    folder = tmp_path / "run"
    proc = start(["experiment", "2", "--strides", "3", "--out", str(folder)], tmp_path)
    wait_for_stage(folder, "plan", proc)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    code, out, err = finish(proc)
    metrics = assert_interrupted_run(folder, code, out, err)
    assert metrics["stopped"] == {"reason": "interrupted (SIGTERM) while in stage plan", "stage": "plan",
                                  "signal": "SIGTERM"}
    assert err.splitlines()[-1] == f"gaitlab: interrupted (SIGTERM): the run in {folder} is marked interrupted"
    assert sorted(os.listdir(folder)) == ["metrics.json"]


def test_sigterm_at_ten_moments_of_a_stand(tmp_path):
    """Issue 19: SIGTERM at 10 evenly spaced moments of a ``stand --duration 1.5``, from 0.2 s to its last output
    (read off one uninterrupted run): exit 130 or 0, every interrupted run marked so with its stage, and wherever
    a step was simulated the data kept (signals.parquet with every step; the recordings verified in one call).
    Two runs at a time (two cores), each timed from its own start; the moments come from two uninterrupted
    runs made the same way."""
    started = time.time()
    references = [tmp_path / f"reference{k}" for k in range(2)]
    for proc in [start(["stand", "--duration", "1.5", "--out", str(r)], tmp_path) for r in references]:
        code, _, err = finish(proc, timeout_s=180)
        assert code == 0, err
    last_output_s = np.mean([max(p.stat().st_mtime for p in r.iterdir()) for r in references]) - started
    moments = np.linspace(0.2, max(last_output_s, 1.0), 10)
    seen, recordings = {}, []
    for pair in (range(k, k + 2) for k in range(0, 10, 2)):
        procs = {}
        for k in pair:
            procs[k] = (start(["stand", "--duration", "1.5", "--out", str(tmp_path / f"run{k}")], tmp_path,
                              from_exec=True), time.monotonic() + moments[k])
        for k in sorted(procs, key=lambda k: procs[k][1]):
            time.sleep(max(0.0, procs[k][1] - time.monotonic()))
            procs[k][0].send_signal(signal.SIGTERM)
        for k, (proc, _) in procs.items():
            folder = tmp_path / f"run{k}"
            code, out, err = finish(proc, timeout_s=180)
            assert code in (0, EXIT_INTERRUPTED), f"at {moments[k]:.2f} s: exit {code}: {err}"
            assert "Traceback" not in err, err
            if not folder.exists():  # before the run started (imports): nothing on disk, one message
                assert code == EXIT_INTERRUPTED and err.splitlines()[-1] == "gaitlab: interrupted (SIGTERM)", err
                seen[k] = "before the run"
                continue
            metrics = json.loads((folder / "metrics.json").read_text())
            if code == 0:
                assert metrics["status"] == "ok"
                seen[k] = "ok"
            else:
                metrics = assert_interrupted_run(folder, code, out, err)
                seen[k] = metrics["stopped"]["stage"]
            steps = (metrics.get("sim") or {}).get("steps", 0)
            if steps >= 1:
                assert len(pd.read_parquet(folder / "signals.parquet")) == steps
                recordings.append(folder / "recording.rrd")
            else:
                assert not (folder / "signals.parquet").exists()
    print("stages at the ten moments:", [seen[k] for k in range(10)])
    assert len(set(seen.values())) >= 3, seen  # the moments fall in several stages
    assert recordings, seen
    verify_recording(*recordings)


def test_experiment_3_interrupted_between_its_two_runs(tmp_path):
    """SIGTERM after the experiment-2 baseline finished, while the locked run loads or plans: both runs are
    finished (the baseline ok, experiment 3 interrupted with its stage); no RUNNING anywhere."""
    folder = tmp_path / "run"
    proc = start(["experiment", "3", "--strides", "1", "--out", str(folder)], tmp_path)
    wait_for(folder / "baseline-experiment-2" / "metrics.json", proc, timeout_s=180, poll_s=0.005)
    # the baseline's directory is finished a moment after its metrics.json: signal once this run is past it
    wait_for_stage(folder, ("load", "plan"), proc)
    proc.send_signal(signal.SIGTERM)
    code, out, err = finish(proc)
    metrics = assert_interrupted_run(folder, code, out, err)
    assert metrics["stopped"]["stage"] in ("load", "plan"), metrics["stopped"]
    baseline = json.loads((folder / "baseline-experiment-2" / "metrics.json").read_text())
    assert baseline["status"] == "ok"
    assert not list(folder.rglob("RUNNING")) and not temporary_files(folder)


SWEEP_TOML = """\
experiment = 2
trials = ["default"]
duration_s = 8.0
[grid]
toe_stiffness_nm_rad = [17.2, 34.4, 50.0, 60.0]
"""


def group_members(pgid: int) -> list[int]:
    """Live processes of process group ``pgid`` (Linux /proc)."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":  # fields: state, ppid, pgrp, ...
            members.append(int(stat.parent.name))
    return members


@pytest.mark.slow
@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_interrupted_sweep(how, tmp_path):
    """Ctrl-C (SIGINT to the whole process group, as a terminal does) or SIGTERM to the sweep process only.

    Either way: exit 130 within a minute, the sweep table lists every run, every run directory
    that exists is finished (metrics.json, no RUNNING, no temporary files, a valid recording when
    there is one), and no worker process is left behind.
    """
    (tmp_path / "sweep.toml").write_text(SWEEP_TOML)
    folder = tmp_path / "sweep"
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "gaitlab.cli", "sweep", "sweep.toml", "--out", str(folder),
                             "--jobs", "2"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not list(folder.glob("runs/*/RUNNING")):
            assert proc.poll() is None and time.monotonic() < deadline, "no run started"
            time.sleep(0.02)
        time.sleep(2.0)
        if how == "ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the sweep did not end within 90 s of {how}; still alive: {group_members(proc.pid)}")
        assert proc.returncode == EXIT_INTERRUPTED, f"exit {proc.returncode}: {err[-500:]}"
        assert "Traceback" not in err, err
        said = [line for line in err.splitlines() if line.startswith("sweep: interrupted: stopped dispatching")]
        assert len(said) == 1 and "run the same command again to resume" in said[0], err
        time.sleep(0.5)
        assert not group_members(proc.pid), "worker processes left behind"
    finally:
        if group_members(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    table = pd.read_csv(folder / "sweep.csv")
    assert len(table) == 4 and set(table["status"]) <= {"ok", "interrupted", "error"}
    assert (table["status"] == "interrupted").any() or (table["error"].fillna("").str.contains("interrupted")).any()
    for run_dir in (folder / "runs").iterdir():
        metrics = json.loads((run_dir / "metrics.json").read_text())
        assert metrics["status"] in ("ok", "interrupted"), metrics
        assert not temporary_files(run_dir), temporary_files(run_dir)
        if (run_dir / "recording.rrd").exists():
            verify_recording(run_dir / "recording.rrd")
    assert not temporary_files(folder), temporary_files(folder)


FINALIZER_SIGNAL = """
import os, signal, time
from gaitlab.experiments.interrupts import install_signal_handlers
install_signal_handlers()
class Finalized:
    def __del__(self):  # the signal arrives while a finalizer runs: its KeyboardInterrupt cannot propagate from here
        os.kill(os.getpid(), signal.SIGTERM)
        start = time.monotonic()
        while time.monotonic() - start < 0.05:
            pass
try:
    item = Finalized()
    del item
    time.sleep(2.0)
    print("lost")
except KeyboardInterrupt as exc:
    print("raised", exc)
"""


def test_a_signal_during_a_finalizer_is_not_lost():
    """A SIGTERM whose KeyboardInterrupt is raised inside a ``__del__`` (Python prints "Exception ignored" and
    drops it) is sent again and raised in the main flow within the 2 s the process then sleeps, with no
    traceback on stderr (the race a run's garbage collection can hit)."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run([sys.executable, "-c", FINALIZER_SIGNAL], env=env, capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.strip() == "raised SIGTERM", (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
