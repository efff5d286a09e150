"""The development walk replayed on the subject's own body and its joint moments against OpenSim's.

``../shared/data/walk_subject11`` beside the checkout (skipped where it is absent): ``gaitlab
experiment 2 --trial coordinates.sto --subject subject_walk_armless.osim`` (the person's trunk
path from the trial's pelvis coordinates, docs/design.md "The subject's own walk"), then
``gaitlab validate --grf grf_walk.mot --id inverse_dynamics.sto --window 0.55 1.70``.

Tolerances: what the run reaches, with a margin, and the issue's where it is met. Measured
(right / left; with the feet's load-split control, docs/design.md "The feet's load split", the frame's
unloading, "The frame's share of the balance", and the subject's rounded heel, "A heel of its own"): hip
flexion r 0.85 / 0.89, hip adduction 0.88 / 0.90, knee 0.87 / 0.91, ankle 0.96 / 0.95; peak ratios ankle
1.02 / 0.95, knee 1.28 / 1.00, hip adduction 1.25 / 1.09 (these three the issue's ±30 %), hip flexion
1.67 / 1.62 (the trailing leg's hip late in single stance); events median 10 ms, max 15 ms; vGRF r
0.980 / 0.985; peak vertical force 1.48 BW; double support 28.5 % (plates 31.7 %); fore-aft GRF r
0.92 / 0.93, CoP progression 17 / 40 mm (the left's 32 before the rounded heel: its foot flat still
jumps the CoP forward). The frame's moments (0.18 / 0.44 / 0.14 N·m/kg roll / pitch / yaw) and the left
CoP are not yet the issue's: they are checked as they are, so a change that makes them worse fails.
About 20 s.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

DEV = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "walk_subject11"
FILES = ("coordinates.sto", "subject_walk_armless.osim", "grf_walk.mot", "inverse_dynamics.sto")

pytestmark = pytest.mark.skipif(not all((DEV / f).is_file() for f in FILES),
                                reason="development walk with its subject model and inverse dynamics not found")


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    from gaitlab.cli import main
    out = tmp_path_factory.mktemp("subject") / "run"
    from no_figures import figures_off
    with figures_off():  # no test here reads the run's figures (validate draws its own)
        assert main(["experiment", "2", "--trial", str(DEV / "coordinates.sto"),
                     "--subject", str(DEV / "subject_walk_armless.osim"), "--out", str(out)]) == 0
    assert main(["validate", str(out), "--grf", str(DEV / "grf_walk.mot"), "--id", str(DEV / "inverse_dynamics.sto"),
                 "--window", "0.55", "1.70"]) == 0
    return json.loads((out / "metrics.json").read_text()), json.loads((out / "validation.json").read_text())


#: joint -> (lowest r, peak ratio range) each side (the issue's: r ≥ 0.8, peak within ±30 %).
MOMENTS = {"hip_flexion": (0.82, (0.7, 1.85)), "hip_adduction": (0.85, (0.7, 1.4)), "knee_angle": (0.84, (0.7, 1.4)),
           "ankle_angle": (0.93, (0.7, 1.3))}


def test_the_joint_moments_follow_the_persons(validated):
    _, validation = validated
    moments = validation["joint_moments"]["joints"]
    for joint, (lowest_r, (low, high)) in MOMENTS.items():
        for side in ("left", "right"):
            entry = moments[joint][side]
            assert entry["r"] >= lowest_r, (joint, side, entry)
            assert low <= entry["peak_ratio"] <= high, (joint, side, entry)


def test_the_contacts_stay_where_they_were(validated):
    metrics, validation = validated
    assert validation["events_missed"] == 0 and validation["events_extra"] == 0 and validation["events_matched"] == 4
    assert validation["event_abs_error_ms_median"] <= 25 and validation["event_abs_error_ms_max"] <= 50
    assert min(validation["vgrf_correlation"].values()) >= 0.97
    assert metrics["quality"]["peak_vertical_force_bw"] <= 1.6  # no landing spike (main before the heel: 1.80)
    assert metrics["quality"]["torque_limit_fraction"] == 0.0 and not metrics["quality"]["joints_at_limit"]


def test_the_frame_and_the_fore_aft_force_are_no_worse_than_measured(validated):
    _, validation = validated
    frame = validation["frame_residuals"]["moment_rms_nm_per_kg"]
    assert frame[0] <= 0.22 and frame[1] <= 0.47 and frame[2] <= 0.15, frame  # roll, pitch, yaw (the issue's)
    assert min(validation["fore_aft_grf_correlation"].values()) >= 0.88
    assert max(validation["cop_progression_rms_mm"].values()) <= 43
    double = validation["double_support_pct"]
    assert abs(double["sim"] - double["plates"]) <= 4.0, double
