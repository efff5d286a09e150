"""The development walk replayed on Wilson and checked against its own force plates.

``../shared/data/walk_subject11`` beside the checkout: a real overground walk (OpenSim 4 /
Moco states file, 0.45–1.80 s) with the same walk's force plates. ``gaitlab experiment 2``
(retargeted replay, impedance servo; the defaults) then ``gaitlab validate`` against the
plates, with the issue's tolerances. About 10 s. Skipped where the data is absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

DEV = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "walk_subject11"
#: Winter's normative walking moment peaks, N·m/kg (hip, knee, ankle); the run must be within 0.5–2×.
NORMATIVE_NM_PER_KG = {"hip_pitch": 1.0, "knee": 0.8, "ankle_pitch": 1.5}

pytestmark = pytest.mark.skipif(not (DEV / "coordinates.sto").is_file(), reason="development walk not found")


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    from gaitlab.cli import main
    out = tmp_path_factory.mktemp("real") / "run"
    from no_figures import figures_off
    with figures_off():  # no test here reads the run's figures (validate draws its own)
        assert main(["experiment", "2", "--trial", str(DEV / "coordinates.sto"), "--out", str(out)]) == 0
    assert main(["validate", str(out), "--grf", str(DEV / "grf_walk.mot")]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    validation = json.loads((out / "validation.json").read_text())
    return metrics, validation


def test_events_match_the_plates(validated):
    _, v = validated
    assert v["events_missed"] == 0 and v["events_extra"] == 0
    assert v["events_matched"] >= 4  # the four events of the window: two heel strikes, two toe offs
    assert v["event_abs_error_ms_median"] <= 25.0  # ms
    assert v["event_abs_error_ms_max"] <= 50.0  # ms


def test_vertical_force_follows_the_plates(validated):
    _, v = validated
    for side in ("left", "right"):
        assert v["vgrf_correlation"][side] >= 0.85
    assert v["vgrf_peak_bw"]["sim"] <= 1.5  # body weights, per foot
    assert abs(v["double_support_pct"]["sim"] - v["double_support_pct"]["plates"]) <= 6.0  # points


def test_joints_stay_off_their_limits_and_torques_are_a_persons(validated):
    m, _ = validated
    assert m["quality"]["torque_limit_fraction"] <= 0.005
    mass = m["model"]["mass_kg"]
    for joint, normative in NORMATIVE_NM_PER_KG.items():
        for side in ("l", "r"):
            per_kg = m["torque"][f"{side}_{joint}"] / mass
            assert 0.5 * normative <= per_kg <= 2.0 * normative, (side, joint, per_kg)


def test_retargeted_angles_stay_near_the_source(validated):
    m, _ = validated
    change = m["retarget"]["change_from_source_deg"]
    for side in ("l", "r"):
        for joint in ("hip_pitch", "knee", "ankle_pitch"):
            assert change[f"{side}_{joint}"]["rms"] <= 5.0, (side, joint)  # deg RMS


def test_the_run_follows_its_plan(validated):
    m, _ = validated
    tracking = m["plan_tracking"]
    assert min(tracking["vgrf_correlation_with_plan"]) >= 0.9
    assert max(tracking["trunk_rms_m"]) <= 0.01  # m
    assert m["trial"]["time_offset_s"] == pytest.approx(0.45)


def test_phases_agree_with_the_loaded_masks(validated):
    """No whole stride fits the 1.35 s walk: over the analysed window, stance per side and double
    support from the phases equal those of the raw loaded masks within 1 point, and no quality
    warning is raised but the frame's residual moments (above RRA's 0.15 N·m/kg until the legs
    balance the body: issue 17)."""
    m, _ = validated
    window = m["gait"]["window"]
    for side in ("left", "right"):
        assert abs(window["stance_pct"][side] - window["loaded_stance_pct"][side]) < 1.0, side
    assert abs(window["double_support_pct"] - window["loaded_double_support_pct"]) < 1.0
    assert [w for w in m["quality"]["warnings"] if "RRA" not in w] == []
