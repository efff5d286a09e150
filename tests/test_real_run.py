"""The development run replayed on Wilson: its vertical physics checked against its own force plates.

``../shared/data/run_subject01_2ms`` beside the checkout: a real treadmill run at 2 m/s (Hamner & Delp,
100 Hz IK with the pelvis's path) with its two plates (plate 1 the right foot, 2 the left).
Running's vertical ground force is ``M (g + z̈_CoM)``: the plan's trunk must carry the person's vertical
CoM acceleration (ballistic in flight) so that the legs, not the rig, hold the body up
(docs/design.md, "Running"). ``gaitlab experiment 2`` (the defaults) then ``gaitlab validate``. About 15 s.
Skipped where the data is absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

DEV = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "run_subject01_2ms"
#: The plan's vertical force the rig would have to add, RMS over the trial, at most this share of body weight
#: (the smooth default trunk path: 0.155; the person's vertical CoM acceleration: 0.07, most of it where the
#: trial ends in a flight its stance rule cannot close).
PLAN_RIG_VERTICAL_MAX_BW = 0.10
#: Peak vertical ground force, planned and simulated, within this fraction of the plates' (issue 18).
PEAK_TOLERANCE = 0.15

pytestmark = pytest.mark.skipif(not (DEV / "run200_ik.mot").is_file(), reason="development run not found")


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    from gaitlab.cli import main
    out = tmp_path_factory.mktemp("run") / "run"
    from no_figures import figures_off
    with figures_off():  # no test here reads the run's figures (validate draws its own)
        assert main(["experiment", "2", "--trial", str(DEV / "run200_ik.mot"), "--out", str(out)]) == 0
    assert main(["validate", str(out), "--grf", str(DEV / "run200_grf.mot"), "--map", "1=r,2=l",
                 "--body-mass", "72.84"]) == 0
    return json.loads((out / "metrics.json").read_text()), json.loads((out / "validation.json").read_text())


def test_the_legs_not_the_rig_carry_the_body(validated):
    m, v = validated
    weight_n = m["analysis"]["body_weight_n"]
    assert m["plan_tracking"]["plan_rig_force_rms_n"][2] <= PLAN_RIG_VERTICAL_MAX_BW * weight_n
    plates = v["vgrf_peak_bw"]["plates"]
    assert abs(m["plan_tracking"]["plan_peak_vertical_force_bw"] - plates) <= PEAK_TOLERANCE * plates


def test_the_simulated_force_is_the_plates(validated):
    m, v = validated
    for side in ("left", "right"):
        assert v["vgrf_correlation"][side] >= 0.9, side
        assert abs(v["stance_pct"]["sim"][side] - v["stance_pct"]["plates"][side]) <= 3.0, side  # points
    assert abs(v["vgrf_peak_bw"]["sim"] - v["vgrf_peak_bw"]["plates"]) <= PEAK_TOLERANCE * v["vgrf_peak_bw"]["plates"]
    assert not any("vertical force" in w for w in m["quality"]["warnings"])


def test_it_runs_on_the_plates_timing(validated):
    m, v = validated
    assert v["events_missed"] == 0 and v["events_extra"] == 0
    assert v["event_abs_error_ms_median"] <= 20.0 and v["event_abs_error_ms_max"] <= 40.0  # ms
    activity = m["quality"]["activity"]
    assert activity["planned"] == activity["in_run"] == "running"
    assert activity["flight_handovers"] == activity["handovers"]  # a flight at every hand-over, as the plates
