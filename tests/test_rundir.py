"""Tests of gaitlab.output.rundir: fresh run directories, --out, atomic JSON, the RUNNING marker."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gaitlab.errors import InputError
from gaitlab.jsonable import to_jsonable
from gaitlab.output import rundir
from gaitlab.output.rundir import RUNNING_MARKER, RunDir, atomic_path, new_run_id


def _leftovers(folder):
    return [p.name for p in folder.rglob("*.tmp")]


def test_two_runs_in_the_same_second_get_distinct_directories(tmp_path):
    runs = [RunDir.create(tmp_path, "exp1") for _ in range(20)]
    roots = {r.root for r in runs}
    assert len(roots) == 20
    assert all(r.root.parent == tmp_path / "exp1" and r.running for r in runs)


def test_an_existing_run_id_is_never_reused(tmp_path, monkeypatch):
    first = RunDir.create(tmp_path, "exp1")
    (first.root / "recording.rrd").write_bytes(b"keep me")
    ids = iter([first.run_id, first.run_id, "20250101T000000Z-abcdef"])
    monkeypatch.setattr(rundir, "new_run_id", lambda: next(ids))
    second = RunDir.create(tmp_path, "exp1")
    assert second.run_id == "20250101T000000Z-abcdef"
    assert (first.root / "recording.rrd").read_bytes() == b"keep me"


def test_run_id_is_a_utc_timestamp_with_a_suffix():
    run_id = new_run_id()
    stamp, suffix = run_id.split("-")
    assert len(stamp) == 16 and stamp.endswith("Z") and stamp[8] == "T"
    assert len(suffix) == 6 and int(suffix, 16) >= 0


def test_out_dir_is_used_as_is_when_new_or_empty(tmp_path):
    run = RunDir.create(tmp_path / "runs", "exp2", out=tmp_path / "mine")
    assert run.root == tmp_path / "mine" and run.running
    empty = tmp_path / "empty"
    empty.mkdir()
    assert RunDir.create(tmp_path / "runs", "exp2", out=empty).root == empty


def test_out_dir_that_is_not_empty_is_refused_and_left_alone(tmp_path):
    out = tmp_path / "used"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    with pytest.raises(InputError, match="--out .*not empty"):
        RunDir.create(tmp_path, "exp2", out=out)
    assert [p.name for p in out.iterdir()] == ["metrics.json"]


def test_json_is_atomic_with_nan_as_null_and_numpy_converted(tmp_path):
    run = RunDir.create(tmp_path, "exp1")
    obj = {"a": np.float64("nan"), "b": np.arange(3), "c": (np.int32(4), np.inf, -np.inf),
           "d": {"e": np.bool_(True), "f": 1.5}, 7: tmp_path}
    path = run.write_json("config.json", obj)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    back = json.loads(text)
    assert back == {"a": None, "b": [0, 1, 2], "c": [4, None, None], "d": {"e": True, "f": 1.5}, "7": str(tmp_path)}
    assert _leftovers(tmp_path) == []


def test_failed_json_write_leaves_the_old_file_and_no_temporary(tmp_path):
    run = RunDir.create(tmp_path, "exp1")
    run.write_json("config.json", {"x": 1})
    with pytest.raises(TypeError):
        run.write_json("config.json", {"x": object()})
    assert json.loads(run.path("config.json").read_text()) == {"x": 1}
    with pytest.raises(ZeroDivisionError):
        with atomic_path(run.path("signals.parquet")) as tmp:
            tmp.write_bytes(b"half")
            1 / 0
    assert not run.path("signals.parquet").exists()
    assert _leftovers(tmp_path) == []


def test_finish_writes_metrics_last_with_status_and_removes_marker(tmp_path):
    run = RunDir.create(tmp_path, "exp1")
    with pytest.raises(ValueError, match="finish"):
        run.write_json("metrics.json", {"status": "ok"})
    assert not run.path("metrics.json").exists()
    with pytest.raises(ValueError, match="status"):
        run.finish("crashed")
    run.finish("fell", {"zmp": {"lateral_rms_m": math.nan}, "status": "ok"})
    metrics = json.loads(run.path("metrics.json").read_text())
    assert metrics == {"zmp": {"lateral_rms_m": None}, "status": "fell"}
    assert not run.path(RUNNING_MARKER).exists()
    with pytest.raises(RuntimeError, match="already finished"):
        run.finish("ok")


@pytest.mark.parametrize("exc, status", [(KeyboardInterrupt, "interrupted"), (RuntimeError, "error")])
def test_an_exception_in_the_run_block_finishes_with_its_status(tmp_path, exc, status):
    with pytest.raises(exc):
        with RunDir.create(tmp_path, "exp1") as run:
            raise exc("boom")
    assert json.loads(run.path("metrics.json").read_text())["status"] == status
    assert not run.running


def test_names_cannot_leave_the_run_directory(tmp_path):
    run = RunDir.create(tmp_path, "exp1")
    with pytest.raises(ValueError):
        run.path("../escape.json")
    assert run.path("figures/zmp.png").parent.is_dir()
    with pytest.raises(InputError):
        RunDir.create(tmp_path, "../up")


def test_to_json_safe_refuses_unknown_types():
    with pytest.raises(TypeError, match="JSON"):
        to_jsonable({"x": object()})
