"""`gaitlab stand`: the run directory contract and the standing figures of the issue."""

import json

import numpy as np
import pytest

from gaitlab import cli
from gaitlab.output.table import read_signals_table

CONTRACT = {
    "experiment", "status", "trial", "model", "sim", "gait", "zmp", "cog", "torque", "slip",
}


@pytest.fixture(scope="module")
def stand_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("stand") / "run"
    code = cli.main(["stand", "--duration", "1.5", "--out", str(out)])
    return code, out


def test_stand_meets_the_standing_figures(stand_run, capsys):
    code, out = stand_run
    assert code == 0
    m = json.loads((out / "metrics.json").read_text())
    s = m["stand"]
    assert abs(s["total_normal_force_n"] - s["weight_n"]) < 0.01 * s["weight_n"]  # within 1 % of m g
    assert s["zmp_to_com_projection_m"] < 0.005
    assert s["model_zmp_to_contact_zmp_m"] < 0.01
    assert s["feet"]["left"]["phase"] == s["feet"]["right"]["phase"] == "F"
    assert s["all_switches_closed"]
    assert m["model"]["mass_kg"] * 9.81 == pytest.approx(s["weight_n"], rel=1e-3)


def test_run_directory_holds_the_contract(stand_run):
    _, out = stand_run
    m = json.loads((out / "metrics.json").read_text())
    assert CONTRACT <= set(m)
    assert m["status"] == "ok" and m["model"]["dof"] == 14
    assert {"dt_s", "steps", "wall_s", "realtime_factor"} <= set(m["sim"])
    assert {"stance_pct", "swing_pct", "strides", "stride_time_s", "phases_seen"} <= set(m["gait"]["left"])
    config = json.loads((out / "config.json").read_text())
    assert config["sim"]["dt_s"] == 0.001 and config["body"]["name"] == "wilson"
    table = read_signals_table(out / "signals.parquet")
    assert len(table) == m["sim"]["steps"]
    for name in ("recording.rrd", "zmp_vs_time.png", "foot_switches.png"):
        assert (out / name).stat().st_size > 0
    assert not (out / "RUNNING").exists()


def test_out_dir_that_is_not_empty_is_refused(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("data")
    assert cli.main(["stand", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not empty" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


@pytest.fixture(scope="module")
def light_and_heavy(tmp_path_factory):
    from gaitlab import experiments
    root = tmp_path_factory.mktemp("stand_mass")
    from no_figures import figures_off
    with figures_off():  # the standing figures are checked on stand_run
        return {mass: experiments.stand(preset_name="anthropometric", mass_kg=mass, duration_s=1.0,
                                        out=root / f"m{mass:.0f}")
                for mass in (40.0, 120.0)}


def test_light_and_heavy_subjects_stand_in_the_same_phases(light_and_heavy):
    """40 kg and 120 kg (same height): thresholds are 1.05 % of each body weight (4.1 N and 12.4 N),
    so both stand flat-footed on heel and mid/met spheres, every switch closed, in the same phases."""
    readings = {}
    for mass, run in light_and_heavy.items():
        assert run.status == "ok"
        log, sig = run.log, run.signals
        weight_n = mass * 9.81
        assert sig.params["body_weight_n"] == pytest.approx(weight_n, rel=0.01)  # N (+1 g per sphere)
        assert sig.params["force_threshold_n"] == pytest.approx(0.0105 * sig.params["body_weight_n"])
        last = slice(log.n_filled - 500, log.n_filled)  # the last 0.5 s
        readings[mass] = (sig.phase[last], sig.region_loaded[last, :, :2], sig.switch_closed[last])
        assert run.metrics["stand"]["both_feet_flat"] and run.metrics["stand"]["all_switches_closed"]
        assert sig.foot_loaded[last].all()
    (phase_40, regions_40, switches_40), (phase_120, regions_120, switches_120) = readings.values()
    np.testing.assert_array_equal(phase_40, phase_120)
    np.testing.assert_array_equal(regions_40, regions_120)  # heel and mid_met regions loaded on both feet
    np.testing.assert_array_equal(switches_40, switches_120)
