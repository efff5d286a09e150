"""Freed memory handed back to the operating system between a run's big writes (peak RSS, not speed).

A run's write stage follows the analysis, and each of its writers leaves freed memory behind in
an allocator that keeps it: the C heap (glibc's ``malloc`` raises its mmap threshold after a large
``free``, so the analysis' temporaries of a few MB each stay in the heap, resident) and pyarrow's
memory pool (mimalloc or jemalloc: the Parquet table's and rerun's Arrow buffers). The next writer
then adds its own peak on top. :func:`release_freed_memory` returns both to the OS:
``pyarrow.default_memory_pool().release_unused()`` and glibc's ``malloc_trim(0)`` (skipped where
the C library has none: macOS, musl, Windows). It frees nothing in use, so no result can change.

Measured on a 60 s replay's write stage (signals.parquet then recording.rrd, 60,000 steps, resident
set sampled every 5 ms): 100-120 MB above the stage's start without it, 73-78 MB with it called before
and after the table and after each of the recording's entities (0.1 ms a call).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys


def _malloc_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc.malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


_TRIM = _malloc_trim()


def release_freed_memory() -> None:
    """Return freed C-heap and pyarrow-pool memory to the OS (module doc); a no-op where neither applies."""
    pyarrow = sys.modules.get("pyarrow")
    if pyarrow is not None:
        pyarrow.default_memory_pool().release_unused()
    if _TRIM is not None:
        _TRIM(0)


__all__ = ["release_freed_memory"]
