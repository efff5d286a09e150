"""The sweep: grid expansion, failed runs kept as rows, resume, and Dask equal to the local pool."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitlab.tools import sweep
from gaitlab.errors import InputError

REPO = Path(__file__).resolve().parents[1]
CLIP_CSV = REPO / "datasets" / "humanoid3d_walk.csv"
#: Columns that measure the computer, not the physics: excluded from equality checks.
WALL_CLOCK = ("wall", "realtime_factor", "run_dir")


def _physics(table: pd.DataFrame) -> pd.DataFrame:
    keep = [c for c in table.columns if not any(w in c for w in WALL_CLOCK)]
    table = table[keep].set_index("run").sort_index().astype(object)
    return table.where(table.notna(), None)  # one spelling of "missing", whatever the column's dtype


def _write_config(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# --------------------------------------------------------------------- expansion
def test_grid_expands_to_the_product_with_stable_names(tmp_path):
    folder = tmp_path / "trials"
    folder.mkdir()
    for name in ("a.csv", "b.csv"):
        shutil.copy(CLIP_CSV, folder / name)
    (folder / "notes.txt").write_text("not a trial")
    config = {"experiment": 3, "trials": ["default", "trials"], "duration_s": 1.0,
              "grid": {"lock": [["ankle_roll"], ["hip_roll", "hip_yaw"]], "toe_stiffness_nm_rad": [10.0, 20.0, 30.0]}}
    runs = sweep.expand(config, tmp_path)
    assert len(runs) == 3 * 2 * 3  # trials (default + 2 files; the .txt ignored) x locks x stiffnesses
    assert len({r["name"] for r in runs}) == len(runs)
    assert [r["name"] for r in sweep.expand(config, tmp_path)] == [r["name"] for r in runs]
    files = {str((folder / name).resolve()) for name in ("a.csv", "b.csv")}
    assert {r["trial"] for r in runs} == {"default"} | files
    assert {tuple(r["options"]["lock"]) for r in runs} == {("ankle_roll",), ("hip_roll", "hip_yaw")}
    assert sorted({r["contact"]["toe_stiffness_nm_rad"] for r in runs}) == [10.0, 20.0, 30.0]
    options = [sweep.run_options(r) for r in runs]
    assert {o.params.contact.toe_stiffness_nm_rad for o in options} == {10.0, 20.0, 30.0}
    assert {o.lock for o in options} == {("ankle_roll",), ("hip_roll", "hip_yaw")}
    # Without a lock list, experiment 3 uses the exoskeleton's default set.
    default = sweep.expand({"kind": "experiment-3", "trials": ["default"]})
    assert sweep.run_options(default[0]).lock == ("hip_roll", "hip_yaw", "ankle_roll")


@pytest.mark.parametrize("text, field", [
    ("experiment = 4", "experiment-4"),
    ("kind = \"stand\"", "stand"),
    ("experiment = 2\nspeed = 3", "speed"),
    ("experiment = 2\nsteps = 3", "steps is an option of experiment-1; experiment-2 does not take it"),
    ("experiment = 2\n[grid]\nlock = [['ankle_roll']]", "lock is an option of experiment-3; experiment-2"),
    ("experiment = 2\ntrials = []", "trials"),
    ("experiment = 2\ntrials = [1]", "trials"),
    ("experiment = 2\n[grid]\nfoot_size = [1.0]", "foot_size"),
    ("experiment = 2\n[grid]\nfriction = []", "non-empty"),
    ("experiment = 2 = 3", "TOML"),
])
def test_bad_configs_are_refused_naming_the_field(tmp_path, text, field):
    with pytest.raises(InputError, match=field):
        sweep.load_config(_write_config(tmp_path / "bad.toml", text))


def test_bad_values_fail_before_anything_runs(tmp_path):
    with pytest.raises(InputError, match="friction"):
        sweep.expand({"experiment": 2, "grid": {"friction": [0.5, -1.0]}})
    with pytest.raises(InputError, match="knee_flex"):
        sweep.expand({"experiment": 3, "grid": {"lock": [["knee_flex"]]}})
    with pytest.raises(InputError, match="not both"):
        sweep.expand({"experiment": 2, "strides": 2, "duration_s": 1.0})
    with pytest.raises(InputError, match="strides = 0: give a whole number"):
        sweep.expand({"experiment": 2, "strides": 0})
    with pytest.raises(InputError, match="allow_missing .false.: give true or false"):
        sweep.expand({"experiment": 2, "allow_missing": "false"})
    with pytest.raises(InputError, match="toe_stiffness_nm_rad"):
        sweep.expand({"experiment": 2, "grid": {"toe_stiffness_nm_rad": [[True]]}})
    with pytest.raises(InputError, match="lock"):
        sweep.expand({"experiment": 3, "grid": {"lock": ["hip_roll"]}})
    with pytest.raises(InputError, match="neither a file nor a folder"):
        sweep.expand({"experiment": 2, "trials": ["missing.mot"]}, tmp_path)


def test_the_shipped_example_config_is_valid():
    path = REPO / "datasets" / "sweeps" / "example.toml"
    runs = sweep.expand(sweep.load_config(path), path.parent)
    assert len(runs) == 4 and {r["kind"] for r in runs} == {"experiment-3"}


# ------------------------------------------------------------------ real sweeps
CONFIG = """
experiment = 2
trials = ["default", "bad.csv"]
duration_s = 1.5
[grid]
toe_stiffness_nm_rad = [17.2, 34.4]
"""


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    base = tmp_path_factory.mktemp("sweep")
    (base / "bad.csv").write_text("time,l_knee_deg\n0,nan\n")  # a broken trial: its runs must fail, not vanish
    config = _write_config(base / "sweep.toml", CONFIG)
    root, table = sweep.sweep(config, out=base / "out", jobs=2)
    assert len(pd.read_parquet(root / "sweep.parquet")) == len(table)
    return config, root, pd.read_parquet(root / "sweep.parquet")  # as a reader of the sweep sees it


def test_every_run_has_a_row_and_failed_runs_keep_their_error(local_sweep):
    config, root, table = local_sweep
    assert len(table) == 4
    assert (root / "sweep.csv").is_file() and (root / "summary.png").stat().st_size > 0
    assert list(pd.read_csv(root / "sweep.csv")["run"]) == list(table["run"])
    bad = table[table["config.trial"].str.endswith("bad.csv")]
    good = table[table["config.trial"] == "default"]
    assert list(bad["status"]) == ["error", "error"]
    assert all("bad.csv" in e for e in bad["error"])
    assert list(good["status"]) == ["ok", "ok"]
    for _, row in table.iterrows():  # every run, failed or not, has its own finished run directory
        metrics = json.loads((Path(row["run_dir"]) / "metrics.json").read_text())
        assert metrics["status"] == row["status"]
    # The replay's length is the config's: 1.5 s at 1 ms, and the grid value reached the simulator.
    assert set(good["sim.steps"]) == {1501}
    for _, row in good.iterrows():
        cfg = json.loads((Path(row["run_dir"]) / "config.json").read_text())
        assert cfg["sim"]["contact"]["toe_stiffness_nm_rad"] == row["config.toe_stiffness_nm_rad"]
    # A toe twice as stiff changes the physics (toe torque peaks differ by more than 1 %).
    toe = good.set_index("config.toe_stiffness_nm_rad")["torque.l_toe"]
    assert abs(toe[34.4] - toe[17.2]) > 0.01 * toe[17.2]


def test_resume_redoes_only_unfinished_runs_and_gives_identical_physics(local_sweep, capsys):
    config, root, table = local_sweep
    good = table[table["status"] == "ok"]["run_dir"].map(Path).tolist()
    redo, keep = good
    (redo / "metrics.json").unlink()
    (redo / "RUNNING").write_text("pid 0\n")  # as if the worker was killed
    kept_mtime = (keep / "metrics.json").stat().st_mtime_ns
    parser = argparse.ArgumentParser()
    sweep.add_sweep_parser(parser.add_subparsers(dest="command"))
    code = sweep.main_sweep(parser.parse_args(["sweep", str(config), "--out", str(root), "--jobs", "1"]))
    assert code == 1  # two runs errored
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines()[-1] == str(root)
    assert f"1 run(s) died (their process ended without finishing): {redo.name}; redone" in captured.err
    assert (keep / "metrics.json").stat().st_mtime_ns == kept_mtime
    assert not (redo / "RUNNING").exists()
    resumed = pd.read_parquet(root / "sweep.parquet")
    # The simulation is deterministic: the redone run (a fresh process) equals the first one.
    pd.testing.assert_frame_equal(_physics(resumed), _physics(table), check_dtype=False)


def test_a_different_sweep_cannot_reuse_the_directory(local_sweep, tmp_path):
    config, root, table = local_sweep
    other = _write_config(tmp_path / "other.toml", "experiment = 2\nduration_s = 1.0\n")
    with pytest.raises(InputError, match="different sweep"):
        sweep.sweep(other, out=root)


def test_dask_local_cluster_gives_the_local_executors_results(local_sweep, tmp_path):
    pytest.importorskip("distributed")
    config, root, table = local_sweep
    cfg = _write_config(tmp_path / "good.toml", CONFIG.replace('"default", "bad.csv"', '"default"'))
    # One dask worker: the claim is the same physics through dask, not parallelism (one interpreter fewer).
    dask_root, dask_table = sweep.sweep(cfg, out=tmp_path / "dask", jobs=1, executor="dask")
    local = _physics(table[table["status"] == "ok"]).drop(columns=["error"])
    remote = _physics(dask_table).drop(columns=["error"])
    assert list(remote["status"]) == ["ok", "ok"]
    assert len(local.columns) > 50
    np.testing.assert_array_equal(sorted(remote.columns), sorted(local.columns))
    pd.testing.assert_frame_equal(remote[local.columns], local, check_dtype=False)
