"""Run directories: the on-disk contract of one run (see docs/design.md, "Outputs of a run").

``runs/<experiment>/<run-id>/`` is created fresh for every run and never overwritten:
the run id is a UTC timestamp plus a short random suffix, and the directory is made
with ``exist_ok=False`` so two runs started in the same second cannot share it.
``--out DIR`` makes DIR itself the run directory; it is refused when DIR exists and is
not empty.

While a run is in progress a ``RUNNING`` marker file exists. :meth:`RunDir.finish`
writes ``metrics.json`` last (always with a ``"status"``) and then removes the marker,
so a directory without ``RUNNING`` and with ``metrics.json`` is complete. Every file is
written through a temporary file in the same directory and ``os.replace``; on failure
the temporary file is removed.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import secrets
from collections.abc import Iterator, Mapping
from pathlib import Path

from gaitlab.errors import InputError
from gaitlab.jsonable import to_jsonable

#: The values ``metrics.json["status"]`` may take.
STATUSES = ("ok", "fell", "diverged", "tracking_lost", "interrupted", "error")

RUNNING_MARKER = "RUNNING"
METRICS_FILE = "metrics.json"


def new_run_id(now: _dt.datetime | None = None) -> str:
    """A run id: UTC timestamp to the second plus 6 random hex digits, e.g. ``20250102T030405Z-1a2b3c``."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    return f"{now.strftime('%Y%m%dT%H%M%SZ')}-{secrets.token_hex(3)}"


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``, else delete it.

    The caller writes the whole file to the yielded path (any writer: JSON, Parquet,
    PNG, ...). The rename is atomic on one filesystem, so readers see the old file or
    the complete new one, never a partial file.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_json_atomic(path: Path | str, obj) -> Path:
    """Write ``obj`` as indented JSON (NaN → null, NumPy types converted) atomically."""
    path = Path(path)
    text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


class RunDir:
    """One run's output directory.

    Create it with :meth:`create`; write files with :meth:`write_json` or through
    :meth:`atomic` (for writers that take a path); end with :meth:`finish`. Used as a
    context manager, an exception that escapes the block finishes the run with status
    ``"interrupted"`` (KeyboardInterrupt) or ``"error"`` unless it was already finished.
    """

    def __init__(self, root: Path | str):
        self.root = Path(root)
        self.finished_status: str | None = None

    # -- creation ---------------------------------------------------------------------
    @classmethod
    def create(cls, runs_root: Path | str, experiment: str, out: Path | str | None = None) -> "RunDir":
        """Make a fresh run directory and its ``RUNNING`` marker.

        Parameters
        ----------
        runs_root
            The folder holding all runs (``runs/``); used when ``out`` is None.
        experiment
            Experiment name, the first level below ``runs_root``.
        out
            ``--out DIR``: use DIR itself as the run directory. It may exist only if empty.
        """
        if out is not None:
            root = Path(out)
            if root.exists():
                if not root.is_dir():
                    raise InputError(f"--out {root}: exists and is not a directory; give a new directory path")
                if any(root.iterdir()):
                    raise InputError(f"--out {root}: directory is not empty; choose a new or empty directory")
            else:
                root.mkdir(parents=True, exist_ok=False)
        else:
            if not experiment or "/" in experiment or experiment in (".", ".."):
                raise InputError(f"experiment name {experiment!r} must be a plain folder name (no '/')")
            parent = Path(runs_root) / experiment
            parent.mkdir(parents=True, exist_ok=True)
            for _ in range(100):
                root = parent / new_run_id()
                try:
                    root.mkdir(exist_ok=False)
                    break
                except FileExistsError:
                    continue
            else:  # pragma: no cover - 100 collisions of 24 random bits
                raise RuntimeError(f"could not create a fresh run directory under {parent}")
        run = cls(root)
        started = _dt.datetime.now(_dt.timezone.utc).isoformat()
        with atomic_path(run.path(RUNNING_MARKER)) as tmp:
            tmp.write_text(f"pid {os.getpid()}\nstarted {started}\n")
        return run

    # -- files ------------------------------------------------------------------------
    @property
    def run_id(self) -> str:
        return self.root.name

    @property
    def running(self) -> bool:
        """True while the ``RUNNING`` marker exists."""
        return self.path(RUNNING_MARKER).exists()

    def path(self, name: str) -> Path:
        """Path of ``name`` inside the run directory (subfolders are created; ``..`` is refused)."""
        p = self.root / name
        if not p.resolve().is_relative_to(self.root.resolve()) or p.resolve() == self.root.resolve():
            raise ValueError(f"{name!r} is not a file inside the run directory {self.root}")
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def atomic(self, name: str):
        """Context manager yielding a temporary path that becomes ``name`` on success."""
        return atomic_path(self.path(name))

    def write_json(self, name: str, obj) -> Path:
        """Write ``obj`` to ``name`` as JSON atomically (NaN → null, NumPy types converted)."""
        if name == METRICS_FILE and self.finished_status is None:
            raise ValueError("metrics.json is written by RunDir.finish(status, metrics), last")
        return write_json_atomic(self.path(name), obj)

    # -- end of run -------------------------------------------------------------------
    def finish(self, status: str, metrics: Mapping | None = None) -> Path:
        """Write ``metrics.json`` (with ``status``) and remove the ``RUNNING`` marker.

        Call it once, after every other file is written. ``status`` must be one of
        :data:`STATUSES`; it overrides any ``"status"`` key in ``metrics``.
        """
        if status not in STATUSES:
            raise ValueError(f"status {status!r} is not one of {', '.join(STATUSES)}")
        if self.finished_status is not None:
            raise RuntimeError(f"run {self.root} already finished with status {self.finished_status!r}")
        body = dict(metrics or {})
        body["status"] = status
        self.finished_status = status
        path = write_json_atomic(self.path(METRICS_FILE), body)
        self.path(RUNNING_MARKER).unlink(missing_ok=True)
        return path

    def __enter__(self) -> "RunDir":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and self.finished_status is None:
            status = "interrupted" if issubclass(exc_type, KeyboardInterrupt) else "error"
            self.finish(status, {"error": f"{exc_type.__name__}: {exc}"})
