"""Runs without figures, for tests whose assertions never read one.

``figures_off()`` (a context manager, for module-scoped fixtures) and the ``no_figures`` fixture
(tests/conftest.py) make the runs made inside draw no PNG: ``gaitlab.experiments.runner._figures``
(the standard figures and a kind's own, in the background worker and in the run's process) returns
none. Drawing them costs more CPU than a short run's simulation (matplotlib's Agg rendering: about
6 s of a 4-step walk's 15 s), and the suite is bounded by its CPU time. Everything else a run does
(simulation, analysis, signals.parquet, recording.rrd, metrics.json but its ``outputs.figures``) is
unchanged. The figures are still drawn and checked where a test asserts them: test_figures,
test_walk_figures, test_stand, test_faults, test_determinism, test_interrupt, test_study_command,
test_study and experiment 1's default walk (test_experiment_1).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import pytest


@contextmanager
def figures_off() -> Iterator[None]:
    """Runs made inside this context draw no figure (module docstring)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("gaitlab.experiments.runner._figures", lambda *args, **kwargs: [])
        yield
