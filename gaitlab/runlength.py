"""Run-length encoding: the one implementation of "runs of equal values" the lab uses.

Pure NumPy, vectorised. A *run* is a maximal stretch of consecutive equal rows of an
array (along its first axis); ``(start, stop)`` ranges are half-open (``stop`` exclusive).
"""

from __future__ import annotations

import numpy as np


def run_starts(x: np.ndarray) -> np.ndarray:
    """Indices (K,) where a run begins: 0 and every row that differs from the one before.

    ``x`` is (N,) or (N, ...); rows are compared whole (a run of (N, 2) ends when either
    column changes). Empty for N = 0.
    """
    x = np.asarray(x)
    if len(x) == 0:
        return np.zeros(0, np.int64)
    differs = x[1:] != x[:-1]
    if differs.ndim > 1:
        differs = differs.reshape(len(differs), -1).any(axis=1)
    return np.flatnonzero(np.r_[True, differs])


def run_lengths(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run-length encoding of ``x`` along its first axis: (starts, lengths, values).

    ``np.repeat(values, lengths, axis=0)`` gives ``x`` back.
    """
    x = np.asarray(x)
    starts = run_starts(x)
    return starts, np.diff(np.r_[starts, len(x)]).astype(np.int64), x[starts]


def runs(x: np.ndarray) -> list[tuple[int, int, int]]:
    """(start, stop, value) of each run of a 1-D integer or boolean array (stop exclusive)."""
    starts, lengths, values = run_lengths(x)
    return list(zip(starts.tolist(), (starts + lengths).tolist(), np.asarray(values).astype(int).tolist()))


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index ranges of the runs of True in a 1-D mask (stop exclusive)."""
    starts, lengths, values = run_lengths(np.asarray(mask, bool))
    on = values.astype(bool)
    return list(zip(starts[on].tolist(), (starts + lengths)[on].tolist()))


def run_ids(x: np.ndarray) -> np.ndarray:
    """(N,) run number of each row (0 for the first run, +1 at every change)."""
    x = np.asarray(x)
    ids = np.zeros(len(x), np.int64)
    ids[run_starts(x)[1:]] = 1
    return np.cumsum(ids)


__all__ = ["run_ids", "run_lengths", "run_starts", "runs", "true_runs"]
