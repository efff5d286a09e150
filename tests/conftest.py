"""Shared test set-up: rerun analytics off (in a private config dir), no GUI backend."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# rerun 0.41 reads no environment switch for its analytics; `rerun analytics disable`
# writes the opt-out into $XDG_CONFIG_HOME/rerun/analytics.json. Do it in a private dir.
if "GAITLAB_TEST_XDG" not in os.environ:
    os.environ["GAITLAB_TEST_XDG"] = tempfile.mkdtemp(prefix="gaitlab-xdg-")
    os.environ["XDG_CONFIG_HOME"] = os.environ["GAITLAB_TEST_XDG"]
    subprocess.run([sys.executable, "-m", "rerun", "analytics", "disable"], check=False,
                   capture_output=True, timeout=60)

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def urdf_dir() -> Path:
    return REPO / "urdf"


@pytest.fixture
def no_figures():
    """The test's runs draw no figure (tests/no_figures.py: for tests that never read one)."""
    from no_figures import figures_off
    with figures_off():
        yield
