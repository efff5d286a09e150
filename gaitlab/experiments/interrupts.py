"""SIGINT and SIGTERM at any stage of a run: raised where they can be handled, deferred while the data are written.

- :func:`install_signal_handlers` (``gaitlab``'s ``main``, a sweep's workers, and around a claimed run for
  the Python API): SIGINT and SIGTERM both raise ``KeyboardInterrupt("SIGINT" | "SIGTERM")`` wherever the
  process is — loading, planning, simulating, writing. Installed as the command's module is imported
  (:func:`hold_signals_until_main`), a signal before ``main`` runs is held and raised by it
  (:func:`raise_held_signal`); a process started with them blocked gets a pending one then.
- :func:`deferred_interrupts` (the runner's writing of the simulated data, ``signals.parquet`` and
  ``recording.rrd``): a signal is noted and raised when the block ends, so an interrupted run keeps its
  data (:func:`interrupted_stage` says in which stage it came); a second signal there is raised at once.
- A signal whose ``KeyboardInterrupt`` is raised where Python cannot propagate it (a ``__del__``, a weakref or
  garbage-collector callback: "Exception ignored in ...") would be lost; :func:`install_signal_handlers` also
  installs a ``sys.unraisablehook`` that sends that signal again once the hook has returned, from a thread, so it
  is raised where the main thread can handle it (:func:`_redeliver_unraisable`).
- Once a run is complete (:func:`mark_complete`) a signal is ignored: its summary is being written and the
  process ends with the run's status; :func:`ignore_signals` keeps it so while the interpreter ends.

Standard library only (``gaitlab --help`` stays quick).
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

_STATE = {"stage": None, "shield": 0, "pending": None, "pending_stage": None, "early": False, "early_pending": None,
          "complete": False}


def note_stage(stage) -> None:
    """The stage the process is in (what a deferred signal records)."""
    _STATE["stage"] = stage


def mark_complete(complete: bool) -> None:
    """The run is complete (True: signals are ignored from now on) or a new one starts (False)."""
    _STATE["complete"] = complete
    if not complete:
        _STATE["pending_stage"] = None


def _handler(signum, frame):  # noqa: ARG001
    name = signal.Signals(signum).name
    if _STATE.get("complete"):  # the run is complete (its summary, the exit): nothing is left to interrupt
        return
    if _STATE.get("early"):  # before the command's main: held for it (raised where it can be handled)
        _STATE["early_pending"] = _STATE.get("early_pending") or name
        return
    if _STATE["shield"] and _STATE["pending"] is None:
        _STATE["pending"], _STATE["pending_stage"] = name, _STATE["stage"]
        sys.stderr.write(f"gaitlab: {name}: writing the simulated data first (signals.parquet, recording.rrd); "
                         "send it again to abandon them\n")
        return
    raise KeyboardInterrupt(name)


def install_signal_handlers() -> dict | None:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt(<signal name>)`` from now on (main thread only; None
    elsewhere). Returns the handlers replaced (for :func:`restore_signal_handlers`)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for signum in previous:
        signal.signal(signum, _handler)
    if sys.unraisablehook is not _redeliver_unraisable:
        _STATE["unraisablehook"], sys.unraisablehook = sys.unraisablehook, _redeliver_unraisable
    if hasattr(signal, "pthread_sigmask"):  # started with them blocked (a scheduler, a test): a pending one arrives now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, list(previous))
    return previous


def _redeliver_unraisable(unraisable) -> None:
    """``sys.unraisablehook``: our handler's KeyboardInterrupt swallowed where it cannot propagate (a finalizer or
    a GC callback) is not lost: its signal is sent again 5 ms after this hook has returned, from a new thread (the
    main thread then raises it at an ordinary point; sent while the hook still ran, it would be lost in the hook).
    Any other unraisable exception goes to the previous hook."""
    exc = unraisable.exc_value
    name = str(exc.args[0]) if isinstance(exc, KeyboardInterrupt) and exc.args else ""
    if name not in ("SIGINT", "SIGTERM"):
        (_STATE.get("unraisablehook") or sys.__unraisablehook__)(unraisable)
        return
    if _STATE.get("complete"):
        return
    returned = threading.Event()

    def resend() -> None:
        returned.wait(1.0)
        time.sleep(0.005)
        os.kill(os.getpid(), getattr(signal, name))

    _thread.start_new_thread(resend, ())  # does not wait for the thread to start (threading.Thread.start does)
    returned.set()


def hold_signals_until_main() -> None:
    """For the command's module import: handlers installed now, a signal held until :func:`raise_held_signal`."""
    _STATE["early"] = True
    install_signal_handlers()


def raise_held_signal() -> None:
    """The command's main started: signals raise from now on, and one held since the import is raised here."""
    _STATE["early"] = False
    name, _STATE["early_pending"] = _STATE.get("early_pending"), None
    if name:
        raise KeyboardInterrupt(name)


def ignore_signals() -> None:
    """The command is done: SIGINT/SIGTERM ignored while the interpreter ends (its own teardown would otherwise
    restore the default action, and a late SIGTERM would end a finished command with 143)."""
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, signal.SIG_IGN)


def forget_unhandled_interrupt() -> None:
    """Clear CPython's "an uncaught KeyboardInterrupt ended the program" flag before a handled interruption exits.

    CPython sets that flag when a KeyboardInterrupt leaves code run through ``PyRun_String`` (which some
    extension modules use while they are imported) and, at exit, ends the process by SIGINT (status −2)
    instead of the status returned, even when the interrupt was caught later. Running any string through
    ``PyRun_SimpleString`` resets it (CPython's ``run_eval_code_obj``). Measured: a SIGTERM 0.15–0.35 s after
    ``gaitlab stand`` started (its imports) ended 4–6 of 30 runs with −2 instead of 130.
    """
    import ctypes
    ctypes.pythonapi.PyRun_SimpleString(b"pass")


def restore_signal_handlers(previous: dict | None) -> None:
    """Put back the handlers :func:`install_signal_handlers` replaced."""
    for signum, handler in (previous or {}).items():
        if handler is not None:
            signal.signal(signum, handler)


@contextlib.contextmanager
def handlers_for_the_run() -> Iterator[None]:
    """The handlers for the block (restored after), when not installed already and in the main thread."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGTERM) is _handler:
        yield
        return
    previous = install_signal_handlers()
    try:
        yield
    finally:
        restore_signal_handlers(previous)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Within the block a SIGINT/SIGTERM is noted, not raised (a second one is); it is raised when the block
    ends (as ``KeyboardInterrupt(<name>)``, its stage in :func:`interrupted_stage`)."""
    _STATE["shield"] += 1
    try:
        yield
    finally:
        _STATE["shield"] -= 1
    if not _STATE["shield"] and _STATE["pending"] is not None:
        name, _STATE["pending"] = _STATE["pending"], None
        raise KeyboardInterrupt(name)


def pending_interrupt() -> str | None:
    """The signal noted inside :func:`deferred_interrupts` and not raised yet (None: none)."""
    return _STATE["pending"]


def interrupted_stage(default=None):
    """The stage a deferred signal arrived in (else ``default``); read once."""
    found, _STATE["pending_stage"] = _STATE["pending_stage"], None
    return found or default


def signal_name(exc: BaseException) -> str:
    """``SIGINT``/``SIGTERM`` from a KeyboardInterrupt raised by the handler (a bare one is a Ctrl-C)."""
    return str(exc.args[0]) if exc.args and str(exc.args[0]).startswith("SIG") else "SIGINT"


__all__ = ["deferred_interrupts", "forget_unhandled_interrupt", "handlers_for_the_run", "hold_signals_until_main",
           "ignore_signals",
           "install_signal_handlers", "interrupted_stage", "mark_complete", "note_stage", "pending_interrupt",
           "raise_held_signal", "restore_signal_handlers", "signal_name"]
