"""``gaitlab sweep CONFIG``: many runs of one kind in parallel, one table of their metrics.

The config (:mod:`gaitlab.tools.sweep_config`) expands into runs: every combination of its
``[grid]`` lists, for every trial. The sweep directory (``--out DIR``, default
``runs/sweep/<run id>/``) holds ``sweep.json`` (the config and the expanded runs), one
complete run directory per run (``runs/<index>-<hash>/``, the hash of the run's settings),
``sweep.csv`` and ``sweep.parquet`` (:mod:`gaitlab.tools.sweep_table`: one row per run) and
``summary.png``.

A failed run is a row with its status and error, never lost. The sweep directory is held by
one sweep at a time (its ``RUNNING`` marker is a lock, :mod:`gaitlab.output.runlock`): a second
sweep on it exits 2 naming the holder. Re-running the same command with the same ``--out``
resumes: runs whose ``metrics.json`` has a final status (anything but ``interrupted``) are
kept; missing and ``interrupted`` runs, and runs that **died** (a marker whose process ended:
a killed worker, a lost node) are redone from scratch and listed; a run still held by a live
process (a worker of a sweep that was killed) is never touched — the sweep refuses until it
ends. Interrupted (Ctrl-C, SIGTERM), a sweep stops dispatching, lets its workers mark their
runs ``interrupted``, writes its table and says which runs finished. Progress goes to
standard error; the last line of standard output is the sweep directory. Exit status: 0 when
every run finished without ``error`` (a fall is a result), 1 otherwise, 2 on bad input or a
held directory, 130 when interrupted.

Executors. ``local`` (default): :class:`concurrent.futures.ProcessPoolExecutor` with
``--jobs`` processes (default: all cores), ``spawn``-started so each worker holds its
own PyBullet client. ``dask``: Dask distributed (optional extra ``gaitlab[dask]``);
with ``--scheduler ADDRESS`` it connects to a running scheduler (its workers need gaitlab
installed and the sweep directory on a shared file system), without it starts a
``LocalCluster`` of ``--jobs`` single-threaded worker processes bound to 127.0.0.1. Dask
rather than Ray: a pure-pip install with no daemon, a futures API that mirrors
``concurrent.futures`` (so both executors share one code path), and a local cluster that
binds to the loopback interface for tests; Ray would add a large binary runtime for
features (actors, object store) a sweep of independent runs does not use.

``gaitlab study`` runs on the same machinery: :func:`split_finished` (resume),
:func:`execute_runs` (either executor, any worker function; :func:`run_one` by default),
:func:`sigterm_forwarded` and :func:`check_executor`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

from gaitlab.errors import InputError
from gaitlab.output.rundir import METRICS_FILE, RunDir, directory_state, make_folder, new_run_id, write_json_atomic
from gaitlab.output.runlock import LockHeld, RunLock
from gaitlab.tools.sweep_config import expand, load_config, run_options
from gaitlab.tools.sweep_table import table_row, write_summary_figure, write_table

# numpy, pandas and matplotlib are imported where used, so that `gaitlab --help` stays quick.
if TYPE_CHECKING:  # pandas is imported where the table is built
    import pandas as pd

SWEEP_ROOT = Path("runs") / "sweep"
MANIFEST = "sweep.json"
#: Statuses a resumed sweep keeps (``interrupted`` runs are redone).
FINAL_STATUSES = ("ok", "fell", "diverged", "tracking_lost", "error")


# ------------------------------------------------------------------------ worker
def run_one(run: dict, run_dir: str) -> dict:
    """Execute one run into ``run_dir`` (in a worker process); returns its metrics.json content.

    Any error still leaves ``run_dir/metrics.json`` with status ``error`` and the message.
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ.setdefault("GAITLAB_SERIAL_OUTPUTS", "1")  # the sweep's workers fill the cores already: no extra fork
    from gaitlab.experiments.interrupts import install_signal_handlers
    from gaitlab.experiments.registry import run as run_kind
    install_signal_handlers()  # a SIGTERM to the worker ends its run as interrupted (main thread only)
    root = Path(run_dir)
    try:
        run_kind(run["kind"], run_options(run), out=root)
    except KeyboardInterrupt:  # the run is marked interrupted (its stage recorded); the sweep decides
        pass
    except Exception as exc:  # recorded in the run, reported in the table
        if not (root / METRICS_FILE).is_file():
            root.mkdir(parents=True, exist_ok=True)
            RunDir(root).finish("error", {"error": f"{type(exc).__name__}: {exc}"})
    if not (root / METRICS_FILE).is_file():  # interrupted before its directory existed
        root.mkdir(parents=True, exist_ok=True)
        RunDir(root).finish("interrupted", {"stopped": {"reason": "interrupted before the run started"}})
    return json.loads((root / METRICS_FILE).read_text())


# --------------------------------------------------------------------- executors
def _forward_sigterm(signum, frame):  # noqa: ARG001
    """SIGTERM to the sweep: pass it to the local workers (their runs end as interrupted), then stop."""
    import multiprocessing
    for child in multiprocessing.active_children():
        try:
            os.kill(child.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    raise KeyboardInterrupt("SIGTERM")


def _local_results(tasks: list[tuple[dict, str]], jobs: int, worker: Callable = run_one):
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures import as_completed as local_as_completed
    from multiprocessing import get_context
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(worker, run, d): run["name"] for run, d in tasks}
        try:
            for f in local_as_completed(futures):
                yield futures[f], f
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _dask_results(tasks: list[tuple[dict, str]], jobs: int, scheduler: str | None, worker: Callable = run_one):
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_as_completed
    except ImportError:
        raise InputError("--executor dask needs Dask distributed: pip install 'gaitlab[dask]'") from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
    try:
        client = Client(cluster if cluster is not None else scheduler)
    except OSError as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc}); check the address") from None
    try:
        futures = {client.submit(worker, run, d, key=f"gaitlab-sweep-{run['name']}-{new_run_id()}", pure=False):
                   run["name"] for run, d in tasks}
        for f in dask_as_completed(list(futures)):
            yield futures[f], f
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ------------------------------------------------------------------------ resume
def _final(run_dir: Path) -> bool:
    """Whether ``run_dir``'s metrics.json holds a final status."""
    try:
        return json.loads((Path(run_dir) / METRICS_FILE).read_text()).get("status") in FINAL_STATUSES
    except (OSError, ValueError, AttributeError):
        return False


def is_complete(run_dir: Path) -> bool:
    """Whether ``run_dir`` holds a finished run: metrics.json with a final status, no live or dead holder."""
    return directory_state(Path(run_dir)).state == "finished" and _final(run_dir)


def _resume_state(run_dir: Path) -> str:
    """``done`` (a final status: kept), ``died`` or ``redo`` (redone); InputError when a live process holds it."""
    state = directory_state(run_dir)
    if state.state == "live":
        raise InputError(f"{run_dir}: {state.describe()}; wait for it to end (or stop that process), then resume")
    if state.state == "died":
        return "died"
    return "done" if state.state == "finished" and _final(run_dir) else "redo"


# ------------------------------------------- shared with gaitlab study (gaitlab/tools/study_command.py)
def split_finished(runs: list[dict], run_root: Path) -> tuple[dict[str, dict], list[tuple[dict, str]]]:
    """The runs under ``run_root/<name>/`` already finished (name -> their metrics.json) and the ones to run
    ((run, absolute run directory)); an unfinished run's directory is removed, to be redone from scratch."""
    finished, todo, died = {}, [], []
    for run in runs:
        d = Path(run_root) / run["name"]
        state = _resume_state(d)
        if state == "done":
            finished[run["name"]] = json.loads((d / METRICS_FILE).read_text())
            continue
        if state == "died":
            died.append(run["name"])
        if d.exists():
            shutil.rmtree(d)  # incomplete: redo from scratch
        todo.append((run, str(d.resolve())))
    if died:
        sys.stderr.write(f"{len(died)} run(s) died (their process ended without finishing): {', '.join(died)}; "
                         "redone\n")
    return finished, todo


def check_executor(executor: str, scheduler: str | None, jobs: int | None) -> int:
    """The number of workers for ``executor`` (``jobs``, default all cores); InputError for a bad combination."""
    if executor not in ("local", "dask"):
        raise InputError(f"--executor {executor}: choose local or dask")
    if scheduler is not None and executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise InputError(f"--jobs {jobs}: give at least 1")
    return jobs or os.cpu_count() or 1


@contextlib.contextmanager
def sigterm_forwarded():
    """While inside: SIGTERM to this process is passed to the local workers and raised as KeyboardInterrupt."""
    previous = signal.signal(signal.SIGTERM, _forward_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def execute_runs(todo: list[tuple[dict, str]], *, jobs: int, executor: str = "local", scheduler: str | None = None,
                 worker: Callable = run_one) -> Iterator[tuple[str, dict | None, str | None]]:
    """Run ``todo`` ((run, run directory) pairs) on the executor, ``worker(run, run_dir)`` each; yields
    ``(name, metrics, None)`` as each run ends, or ``(name, None, why)`` when its worker died."""
    if not todo:  # no pool, no cluster
        return
    source = _local_results(todo, jobs, worker) if executor == "local" else _dask_results(todo, jobs, scheduler,
                                                                                          worker)
    with contextlib.closing(source):
        for name, future in source:
            try:
                yield name, future.result(), None
            except Exception as exc:  # the worker died (crash, lost process): report it as a row
                yield name, None, f"worker failed: {type(exc).__name__}: {exc}"


# -------------------------------------------------------------------------- entry
def _sweep_dir(out: Path | None, config: dict, runs: list[dict]) -> Path:
    """A new sweep directory, or ``out`` when it is new, empty or holds this same sweep (resume)."""
    if out is None:
        root = SWEEP_ROOT / new_run_id()
        root.mkdir(parents=True, exist_ok=False)
    else:
        root = Path(out)
        if root.exists() and not root.is_dir():
            raise InputError(f"--out {root}: exists and is not a directory; give a new directory path")
        if root.is_dir() and any(p.name != "RUNNING" for p in root.iterdir()):
            manifest = root / MANIFEST
            if not manifest.is_file():
                raise InputError(f"--out {root}: not empty and not a sweep directory; choose a new or empty one")
            try:
                previous = json.loads(manifest.read_text())
                names = [r["name"] for r in previous.get("runs", [])]
            except (OSError, ValueError, AttributeError, KeyError, TypeError) as exc:
                raise InputError(f"{manifest}: damaged ({' '.join(str(exc).split())}): not a sweep this command can "
                                 "resume; give a new --out directory") from None
            if names != [r["name"] for r in runs]:
                raise InputError(f"--out {root}: holds a different sweep (other config); give a new directory")
        make_folder(root)
    return root


def _hold(root: Path) -> RunLock:
    """The sweep directory's lock (a died sweep's is taken over: resuming is what re-running does)."""
    try:
        return RunLock.acquire(root, "sweep", take_over_dead=True)
    except LockHeld as exc:
        raise InputError(f"--out {root}: another sweep is running there ({exc.holder.describe()}); wait for it, "
                         "or choose another directory") from None


def sweep(config_path: Path, *, out: Path | None = None, jobs: int | None = None, executor: str = "local",
          scheduler: str | None = None) -> tuple[Path, pd.DataFrame]:
    """Run (or resume) a sweep; returns the sweep directory and its table."""
    config_path = Path(config_path)
    config = load_config(config_path)
    runs = expand(config, config_path.parent, str(config_path))
    jobs = check_executor(executor, scheduler, jobs)
    root = _sweep_dir(out, config, runs)
    lock = _hold(root)
    try:
        return _sweep_held(root, config, runs, jobs, executor, scheduler)
    finally:
        lock.release()


def _sweep_held(root: Path, config: dict, runs: list[dict], jobs: int, executor: str,
                scheduler: str | None) -> tuple[Path, pd.DataFrame]:
    write_json_atomic(root / MANIFEST, {"config": config, "runs": runs})
    run_root = root / "runs"
    names = {r["name"]: r for r in runs}
    results, todo = split_finished(runs, run_root)
    sys.stderr.write(f"sweep: {len(runs)} runs, {len(runs) - len(todo)} already done, {len(todo)} to run "
                     f"({executor}, {jobs if scheduler is None else 'remote'} workers) -> {root}\n")
    lost: dict[str, str] = {}
    finished: list[str] = []
    t0 = time.perf_counter()
    try:
        with sigterm_forwarded():
            outcomes = execute_runs(todo, jobs=jobs, executor=executor, scheduler=scheduler)
            for done, (name, metrics, why) in enumerate(outcomes, start=1):
                if metrics is not None:
                    results[name] = metrics
                else:
                    lost[name] = why
                status = metrics.get("status") if metrics is not None else "error"
                finished.append(name)
                sys.stderr.write(f"sweep: [{done}/{len(todo)}] {name} {status} ({time.perf_counter() - t0:.1f} s)\n")
    except KeyboardInterrupt as exc:
        exc.sweep_dir = root  # for the command's last line
        left = [n for n, _ in ((r["name"], d) for r, d in todo) if n not in finished]
        sys.stderr.write(f"sweep: interrupted: stopped dispatching; {len(finished)} of {len(todo)} run(s) finished "
                         f"this time ({', '.join(finished) or 'none'}), {len(left)} not finished "
                         f"({', '.join(left) or 'none'}); run the same command again to resume\n")
        raise
    finally:
        rows = [table_row(names[n], run_root / n, results.get(n), lost.get(n, "not run (sweep interrupted)"))
                for n in names]
        table = write_table(root, rows)
        write_summary_figure(root / "summary.png", table)
    return root, table


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to ``gaitlab``'s subparsers."""
    p = subparsers.add_parser("sweep", help="run a grid of runs in parallel (TOML config) into one table",
                              description="Run every combination of a TOML sweep config (trials x [grid]) in "
                              "parallel; re-run with the same --out to resume. Example: datasets/sweeps/example.toml")
    p.add_argument("config", type=Path, metavar="CONFIG", help="sweep config (.toml)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="sweep directory (default runs/sweep/<id>/); an existing sweep directory is resumed")
    add_executor_arguments(p)
    return p


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """``--jobs``, ``--executor`` and ``--scheduler``: where the runs of a sweep or a study run."""
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="parallel runs (default: all cores)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local: process pool on this machine (default); dask: Dask distributed (gaitlab[dask])")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="with --executor dask: a running scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(default: a local cluster on 127.0.0.1)")


def main_sweep(args) -> int:
    """The ``sweep`` command: prints the sweep directory last; 0 if no run errored, else 1."""
    check_executor(args.executor, args.scheduler, args.jobs)
    try:
        root, table = sweep(args.config, out=args.out, jobs=args.jobs, executor=args.executor,
                            scheduler=args.scheduler)
    except KeyboardInterrupt as exc:
        if getattr(exc, "sweep_dir", None) is not None:
            print(exc.sweep_dir)
        raise
    counts = table["status"].value_counts().to_dict()
    sys.stderr.write("sweep: " + ", ".join(f"{v} {k}" for k, v in counts.items()) + "\n")
    print(root)
    return 0 if "error" not in counts else 1


__all__ = ["add_executor_arguments", "add_sweep_parser", "check_executor", "execute_runs", "expand", "is_complete",
           "load_config", "main_sweep",
           "run_one", "sigterm_forwarded", "split_finished", "sweep", "write_summary_figure", "write_table"]
