"""``gaitlab sweep CONFIG``: many replay runs in parallel, one table of their metrics.

The config is a TOML file (read with :mod:`tomllib`). Every combination of the
``[grid]`` lists, for every trial, is one run::

    # datasets/sweeps/example.toml
    experiment = 3            # 2: replay on the rig; 3: replay with locked joints, compared with 2
    trials = ["default"]      # "default" (the embedded clip), trial files, or folders (their .mot/.sto/.csv)
    duration_s = 2.0          # or: strides = 3 (not both; neither: 10 strides)
    allow_missing = false     # fill missing joint columns with zeros

    [grid]
    lock = [["hip_roll", "hip_yaw", "ankle_roll"], ["ankle_roll"]]  # experiment 3 only: joint sets held at zero
    toe_stiffness_nm_rad = [17.2, 34.4]                               # any gaitlab.sim.SimParams field

Relative trial paths are relative to the config file's folder. The sweep directory
(``--out DIR``, default ``runs/sweep/<run id>/``) holds ``sweep.json`` (the config and
the expanded runs), one complete run directory per run (``runs/<index>-<hash>/``, the
hash of the run's settings), ``sweep.csv`` and ``sweep.parquet`` (one row per run: ``run``,
``status``, ``error``, the settings as ``config.*`` columns, then every metric of its
``metrics.json`` flattened with ``.``) and ``summary.png``.

A failed run is a row with its status and error, never lost. Re-running the same command
with the same ``--out`` resumes: runs whose ``metrics.json`` has a final status (anything
but ``interrupted``) are kept; missing, ``interrupted`` or still-``RUNNING`` runs are
redone from scratch. Progress goes to standard error; the last line of standard output
is the sweep directory. Exit status: 0 when every run finished without ``error``
(a fall is a result), 1 otherwise, 130 when interrupted.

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
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as local_as_completed
from dataclasses import fields
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING

from gaitlab.errors import InputError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as the tomli package
    import tomli as tomllib
# numpy, pandas and matplotlib are imported where used, so that `gaitlab --help` stays quick.
if TYPE_CHECKING:  # pandas is imported where the table is built
    import pandas as pd
from gaitlab.output.rundir import METRICS_FILE, RUNNING_MARKER, RunDir, atomic_path, new_run_id, write_json_atomic

SWEEP_ROOT = Path("runs") / "sweep"
MANIFEST = "sweep.json"
TRIAL_EXTENSIONS = (".mot", ".sto", ".csv")
TOP_KEYS = ("experiment", "trials", "strides", "duration_s", "allow_missing", "grid")
#: Statuses a resumed sweep keeps (``interrupted`` runs are redone).
FINAL_STATUSES = ("ok", "fell", "diverged", "tracking_lost", "error")
#: Metrics drawn in ``summary.png`` when the runs have them.
SUMMARY_METRICS = ("zmp.lateral_rms_m", "cog.lateral_rms_m", "zmp.support_fraction", "gait.double_support_pct",
                   "slip.left_mm_per_stance", "slip.right_mm_per_stance")


# ------------------------------------------------------------------------ config
def _sim_param_names() -> tuple[str, ...]:
    from gaitlab.sim import SimParams
    return tuple(f.name for f in fields(SimParams))


def load_config(path: Path) -> dict:
    """Read and check a sweep config (TOML); returns the parsed dict."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such sweep config; see datasets/sweeps/example.toml")
    try:
        config = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML ({exc}); see datasets/sweeps/example.toml") from None
    unknown = [k for k in config if k not in TOP_KEYS]
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r}; use {', '.join(TOP_KEYS)}")
    if config.get("experiment") not in (2, 3):
        raise InputError(f"{path}: experiment = {config.get('experiment')!r}; give experiment = 2 or 3")
    if "strides" in config and "duration_s" in config:
        raise InputError(f"{path}: give strides or duration_s, not both")
    grid = config.get("grid", {})
    if not isinstance(grid, dict):
        raise InputError(f"{path}: [grid] must be a table of lists")
    allowed = ("lock",) + _sim_param_names()
    for key, values in grid.items():
        if key not in allowed:
            raise InputError(f"{path}: [grid] {key!r} is not 'lock' or a SimParams field ({', '.join(allowed[1:])})")
        if not isinstance(values, list) or not values:
            raise InputError(f"{path}: [grid] {key} must be a non-empty list, e.g. {key} = [1.0, 2.0]")
    if "lock" in grid and config["experiment"] != 3:
        raise InputError(f"{path}: [grid] lock needs experiment = 3")
    return config


def _trial_list(config: dict, base: Path) -> list[str]:
    """The trials as "default" or absolute file paths (folders expanded, sorted)."""
    trials = config.get("trials", ["default"])
    if isinstance(trials, str):
        trials = [trials]
    out = []
    for item in trials:
        if item == "default":
            out.append("default")
            continue
        p = Path(item).expanduser()
        p = p if p.is_absolute() else base / p
        if p.is_dir():
            found = sorted(str(f.resolve()) for f in p.iterdir() if f.suffix.lower() in TRIAL_EXTENSIONS)
            if not found:
                raise InputError(f"trials: folder {p} has no {'/'.join(TRIAL_EXTENSIONS)} files")
            out.extend(found)
        elif p.is_file():
            out.append(str(p.resolve()))
        else:
            raise InputError(f"trials: {p} is neither a file nor a folder; fix the path in the config")
    return out


def expand(config: dict, base: Path = Path(".")) -> list[dict]:
    """Every run of the sweep: the trials × the ``[grid]`` product, in a stable order.

    Each run is ``{"name", "experiment", "trial", "strides", "duration_s", "allow_missing",
    "lock", "params"}``; ``name`` is ``<index>-<hash of the rest>``. SimParams values are
    validated here (a bad value fails the whole sweep before anything runs).
    """
    from itertools import product

    from gaitlab.experiments import DEFAULT_LOCK, parse_lock
    from gaitlab.sim import SimParams
    grid = config.get("grid", {})
    keys = sorted(grid)
    runs = []
    for trial in _trial_list(config, Path(base)):
        for values in product(*(grid[k] for k in keys)):
            point = dict(zip(keys, values))
            lock = None
            if config["experiment"] == 3:
                lock = list(parse_lock(",".join(point.pop("lock", list(DEFAULT_LOCK)))))
            SimParams(**point)  # raises InputError naming the field
            run = {"experiment": config["experiment"], "trial": trial, "strides": config.get("strides"),
                   "duration_s": config.get("duration_s"), "allow_missing": bool(config.get("allow_missing", False)),
                   "lock": lock, "params": point}
            digest = hashlib.sha1(json.dumps(run, sort_keys=True).encode()).hexdigest()[:8]
            runs.append({"name": f"{len(runs):03d}-{digest}", **run})
    return runs


# ------------------------------------------------------------------------ worker
def run_one(run: dict, run_dir: str) -> dict:
    """Execute one run into ``run_dir`` (in a worker process); returns its metrics.json content.

    Any error still leaves ``run_dir/metrics.json`` with status ``error`` and the message.
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    from gaitlab import experiments
    from gaitlab.sim import SimParams
    root = Path(run_dir)
    try:
        options = experiments.ReplayOptions(
            trial_path=None if run["trial"] == "default" else Path(run["trial"]), strides=run["strides"],
            duration_s=run["duration_s"], allow_missing=run["allow_missing"], params=SimParams(**run["params"]))
        if run["experiment"] == 2:
            experiments.experiment_2(options=options, out=root)
        else:
            experiments.experiment_3(lock=tuple(run["lock"]), options=options, out=root)
    except Exception as exc:  # recorded in the run, reported in the table
        if not (root / METRICS_FILE).is_file():
            root.mkdir(parents=True, exist_ok=True)
            RunDir(root).finish("error", {"error": f"{type(exc).__name__}: {exc}"})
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


def _local_results(tasks: list[tuple[dict, str]], jobs: int):
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_one, run, d): run["name"] for run, d in tasks}
        try:
            for f in local_as_completed(futures):
                yield futures[f], f
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _dask_results(tasks: list[tuple[dict, str]], jobs: int, scheduler: str | None):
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
        futures = {client.submit(run_one, run, d, key=f"gaitlab-sweep-{run['name']}-{new_run_id()}", pure=False):
                   run["name"] for run, d in tasks}
        for f in dask_as_completed(list(futures)):
            yield futures[f], f
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ------------------------------------------------------------------------ table
def _is_complete(run_dir: Path) -> bool:
    if (run_dir / RUNNING_MARKER).exists() or not (run_dir / METRICS_FILE).is_file():
        return False
    try:
        return json.loads((run_dir / METRICS_FILE).read_text()).get("status") in FINAL_STATUSES
    except (OSError, ValueError):
        return False


def _row(run: dict, run_dir: Path, metrics: dict | None, lost: str | None = None) -> dict:
    import pandas as pd
    row = {"run": run["name"], "status": "error", "error": lost or "", "run_dir": str(run_dir),
           "config.experiment": run["experiment"], "config.trial": run["trial"],
           "config.lock": ",".join(run["lock"]) if run["lock"] else "",
           "config.strides": run["strides"], "config.duration_s": run["duration_s"]}
    row.update({f"config.{k}": v for k, v in run["params"].items()})
    if metrics is not None:
        metrics = {k: v for k, v in metrics.items() if k != "traceback"}
        row["status"] = metrics.pop("status", "error")
        row["error"] = metrics.get("error") or metrics.get("stopped", {}).get("reason", "")
        flat = pd.json_normalize(metrics, sep=".").iloc[0].to_dict() if metrics else {}
        row.update({k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in flat.items()
                    if k not in ("error",)})
    return row


def _uniform_columns(table: pd.DataFrame) -> pd.DataFrame:
    """Object columns holding more than one Python type become strings (Parquet needs one type)."""
    for col in table.columns[table.dtypes == object]:
        kinds = {type(v) for v in table[col] if v is not None and not (isinstance(v, float) and math.isnan(v))}
        if len(kinds) > 1:
            table[col] = table[col].map(lambda v: None if v is None or (isinstance(v, float) and math.isnan(v))
                                        else str(v))
    return table


def write_table(sweep_dir: Path, rows: list[dict]) -> pd.DataFrame:
    """``sweep.csv`` and ``sweep.parquet`` (one row per run), written atomically."""
    import pandas as pd
    table = _uniform_columns(pd.DataFrame(rows))
    with atomic_path(sweep_dir / "sweep.csv") as tmp:
        table.to_csv(tmp, index=False)
    with atomic_path(sweep_dir / "sweep.parquet") as tmp:
        table.to_parquet(tmp, index=False)
    return table


def write_summary_figure(path: Path, table: pd.DataFrame) -> Path:
    """Key metrics of every run (x: the settings that vary), failed runs marked in red."""
    from matplotlib.figure import Figure
    import numpy as np
    import pandas as pd
    config_cols = [c for c in table.columns if c.startswith("config.")]
    varying = [c for c in config_cols if table[c].astype(str).nunique() > 1]

    def label(row) -> str:
        parts = []
        for c in varying:
            value = row[c]
            value = Path(value).name if c == "config.trial" else value
            parts.append(f"{c.removeprefix('config.')}={value:.4g}" if isinstance(value, float) else
                         f"{c.removeprefix('config.')}={value}")
        return "\n".join(parts) or row["run"]

    present = [m for m in SUMMARY_METRICS if m in table.columns and table[m].notna().any()]
    labels = [label(r) for _, r in table.iterrows()]
    ok = (table["status"] == "ok").to_numpy()
    ncols = min(max(len(present), 1), 3)
    nrows = math.ceil(max(len(present), 1) / ncols)
    fig = Figure(figsize=(max(9.0, 1.2 * ncols * len(table)), 2.8 * nrows + 1.2), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
    for ax in axes[max(len(present), 1):]:
        ax.set_visible(False)
    x = np.arange(len(table))
    for ax, metric in zip(axes, present):
        values = pd.to_numeric(table[metric], errors="coerce").to_numpy()
        ax.plot(x[ok], values[ok], "o", color="tab:blue", label="ok")
        if (~ok).any():
            ax.plot(x[~ok], values[~ok], "x", color="tab:red", ms=8, label="not ok")
        ax.set_ylabel(metric, fontsize=8)
        ax.grid(alpha=0.3)
    if not present:
        axes[0].text(0.5, 0.5, "no run produced gait metrics", ha="center", va="center", transform=axes[0].transAxes)
    for ax in axes[:max(len(present), 1)]:
        for i in np.flatnonzero(~ok):
            ax.annotate(table["status"].iloc[i], (x[i], 0), xycoords=("data", "axes fraction"), color="tab:red",
                        fontsize=7, ha="center", va="bottom")
        ax.set_xticks(x, labels, fontsize=6, rotation=45, ha="right")
        ax.tick_params(labelbottom=True)
    fig.suptitle(f"Sweep: {len(table)} runs, {int(ok.sum())} ok", fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    return Path(path)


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
        if root.is_dir() and any(root.iterdir()):
            manifest = root / MANIFEST
            if not manifest.is_file():
                raise InputError(f"--out {root}: not empty and not a sweep directory; choose a new or empty one")
            previous = json.loads(manifest.read_text())
            if [r["name"] for r in previous.get("runs", [])] != [r["name"] for r in runs]:
                raise InputError(f"--out {root}: holds a different sweep (other config); give a new directory")
        root.mkdir(parents=True, exist_ok=True)
    write_json_atomic(root / MANIFEST, {"config": config, "runs": runs})
    return root


def sweep(config_path: Path, *, out: Path | None = None, jobs: int | None = None, executor: str = "local",
          scheduler: str | None = None) -> tuple[Path, pd.DataFrame]:
    """Run (or resume) a sweep; returns the sweep directory and its table."""
    config_path = Path(config_path)
    config = load_config(config_path)
    runs = expand(config, config_path.parent)
    if executor not in ("local", "dask"):
        raise InputError(f"--executor {executor}: choose local or dask")
    if scheduler is not None and executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    jobs = jobs or os.cpu_count() or 1
    root = _sweep_dir(out, config, runs)
    run_root = root / "runs"
    todo, results, names = [], {}, {r["name"]: r for r in runs}
    for run in runs:
        d = run_root / run["name"]
        if _is_complete(d):
            results[run["name"]] = json.loads((d / METRICS_FILE).read_text())
        else:
            if d.exists():
                shutil.rmtree(d)  # incomplete: redo from scratch
            todo.append((run, str(d.resolve())))
    sys.stderr.write(f"sweep: {len(runs)} runs, {len(runs) - len(todo)} already done, {len(todo)} to run "
                     f"({executor}, {jobs if scheduler is None else 'remote'} workers) -> {root}\n")
    lost: dict[str, str] = {}
    t0 = time.perf_counter()
    previous_term = signal.signal(signal.SIGTERM, _forward_sigterm)
    try:
        if todo:
            source = _local_results(todo, jobs) if executor == "local" else _dask_results(todo, jobs, scheduler)
            for done, (name, future) in enumerate(source, start=1):
                try:
                    results[name] = future.result()
                    status = results[name].get("status")
                except Exception as exc:  # the worker died (crash, lost process): report it as a row
                    lost[name] = f"worker failed: {type(exc).__name__}: {exc}"
                    status = "error"
                sys.stderr.write(f"sweep: [{done}/{len(todo)}] {name} {status} ({time.perf_counter() - t0:.1f} s)\n")
    except KeyboardInterrupt as exc:
        exc.sweep_dir = root  # for the command's last line
        raise
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        rows = [_row(names[n], run_root / n, results.get(n), lost.get(n, "not run (sweep interrupted)"))
                for n in names]
        table = write_table(root, rows)
        write_summary_figure(root / "summary.png", table)
    return root, table


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to ``gaitlab``'s subparsers."""
    p = subparsers.add_parser("sweep", help="run a grid of replay runs in parallel (TOML config) into one table",
                              description="Run every combination of a TOML sweep config (trials x [grid]) in "
                              "parallel; re-run with the same --out to resume. Example: datasets/sweeps/example.toml")
    p.add_argument("config", type=Path, metavar="CONFIG", help="sweep config (.toml)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="sweep directory (default runs/sweep/<id>/); an existing sweep directory is resumed")
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="parallel runs (default: all cores)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local: process pool on this machine (default); dask: Dask distributed (gaitlab[dask])")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="with --executor dask: a running scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(default: a local cluster on 127.0.0.1)")
    return p


def main_sweep(args) -> int:
    """The ``sweep`` command: prints the sweep directory last; 0 if no run errored, else 1."""
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs {args.jobs}: give at least 1")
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


__all__ = ["add_sweep_parser", "expand", "load_config", "main_sweep", "run_one", "sweep", "write_summary_figure",
           "write_table"]
