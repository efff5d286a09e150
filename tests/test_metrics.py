"""compute_signals and common_metrics end to end on synthetic logs."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from gaitlab.analysis.metrics import common_metrics, compute_signals
from gaitlab.analysis.signals import PHASE_P, PHASE_S
from gaitlab.errors import InputError
from synthetic import scripted_gait_log, sphere_index, translating_body_log

G = 9.81
SIDE_KEYS = {"stance_pct", "swing_pct", "strides", "stride_time_s", "phases_seen", "hfps_fraction",
             "loaded_stance_pct"}


@pytest.fixture(scope="module")
def walk():
    log, phase = scripted_gait_log(step_length_m=0.3)
    log.torque_nm[:, log.joint_index("r_knee")] = 40.0 * np.sin(2 * np.pi * log.time_s)
    log.torque_nm[100, log.joint_index("l_toe")] = -7.5
    return log, phase, compute_signals(log)


def test_signals_shapes_and_phase(walk):
    log, phase, sig = walk
    n = len(log.time_s)
    assert sig.com_in_world_m.shape == (n, 3) and sig.cop_in_world_m.shape == (n, 2, 2)
    assert sig.switch_closed.shape == (n, 2, 3) and sig.basograph.shape == (n, 2)
    np.testing.assert_array_equal(sig.phase, phase)  # phases last ≥ 100 ms: the debounce keeps them
    np.testing.assert_allclose(sig.total_normal_force_n, log.sphere_normal_force_n.sum(axis=1))
    assert sig.heel_strike_idx[0].tolist() == [200, 1200, 2200, 3200, 4200]
    assert sig.params["debounce_ms"] == 20.0 and sig.params["contact_debounce_ms"] == 30.0
    # thresholds are fractions of body weight; for Wilson (96.78 kg here) the former 10 / 20 / 1 N
    weight_n = log.total_mass_kg * 9.81
    assert sig.params["body_weight_n"] == pytest.approx(weight_n) and sig.params["gravity_m_s2"] == 9.81
    assert sig.params["force_threshold_n"] == pytest.approx(0.0105 * weight_n) == pytest.approx(10.0, rel=0.005)
    assert sig.params["min_load_n"] == pytest.approx(20.0, rel=0.005)
    assert sig.params["contact_threshold_n"] == pytest.approx(1.0, rel=0.005)
    np.testing.assert_array_equal(sig.foot_loaded, phase != PHASE_S)  # scripted: loaded exactly in stance


def test_common_metrics_keys_values_and_json(walk):
    log, _, sig = walk
    m = common_metrics(log, sig)
    json.dumps(m, allow_nan=False)
    assert set(m) == {"gait", "zmp", "cog", "torque", "slip"}  # no rig on a free-floating log
    assert set(m["gait"]) == {"left", "right", "double_support_pct", "loaded_double_support_pct", "window",
                              "cadence_steps_per_min", "step_length_m", "step_width_m"}
    assert set(m["gait"]["left"]) == SIDE_KEYS == set(m["gait"]["right"])
    assert set(m["zmp"]) == {"support_fraction", "lateral_rms_m", "model_vs_contact_rms_m"}
    assert set(m["cog"]) == {"lateral_drift_m_per_stride", "lateral_rms_m", "forward_speed_m_s"}
    assert set(m["slip"]) == {"left_mm_per_stance", "right_mm_per_stance"}
    assert set(m["torque"]) == set(log.joint_names)
    g = m["gait"]
    assert g["left"]["stance_pct"] == pytest.approx(60.0) and g["right"]["strides"] == 4
    assert g["double_support_pct"] == pytest.approx(20.0)
    # the scripted loads have no chatter: the phases and the raw loaded masks agree exactly
    assert g["loaded_double_support_pct"] == pytest.approx(20.0)
    assert g["left"]["loaded_stance_pct"] == pytest.approx(60.0) == g["right"]["loaded_stance_pct"]
    assert g["cadence_steps_per_min"] == pytest.approx(120.0)
    assert g["step_length_m"] == pytest.approx(0.3, abs=1e-9)
    assert m["torque"]["r_knee"] == pytest.approx(40.0, abs=1e-3)
    assert m["torque"]["l_toe"] == pytest.approx(7.5)
    assert m["slip"]["left_mm_per_stance"] == pytest.approx(0.0, abs=1e-9)
    assert m["zmp"]["support_fraction"] == pytest.approx(1.0)  # a CoP never leaves its hull
    assert m["cog"]["forward_speed_m_s"] == pytest.approx(0.6, abs=1e-9)
    assert m["cog"]["lateral_rms_m"] == pytest.approx(0.0, abs=1e-9)


def test_skip_s_drops_the_settling_strides(walk):
    log, _, sig = walk
    m = common_metrics(log, sig, skip_s=1.5)
    assert m["gait"]["left"]["strides"] == 2 and m["gait"]["right"]["strides"] == 3
    with pytest.raises(InputError, match="skip_s"):
        common_metrics(log, sig, skip_s=10.0)


def test_stride_window_keeps_only_the_strides_inside_it(walk):
    """Window 1.5–4.0 s: left strides 2.2→3.2 s (3.2→4.2 ends outside), right 1.7→2.7→3.7 s."""
    log, _, sig = walk
    m = common_metrics(log, sig, stride_window_s=(1.5, 4.0))
    assert m["gait"]["left"]["strides"] == 1 and m["gait"]["right"]["strides"] == 2
    assert m["gait"]["left"]["stance_pct"] == pytest.approx(60.0)
    assert m["gait"]["double_support_pct"] == pytest.approx(20.0)
    assert m["zmp"] == common_metrics(log, sig)["zmp"]  # the window is for the gait parameters only
    with pytest.raises(InputError, match="stride_window_s"):
        common_metrics(log, sig, stride_window_s=(3.0, 2.0))


def test_the_stride_window_also_bounds_the_cog_block(walk):
    """A CoM that stands for the first second, then walks at 0.6 m/s: over the window 1.5–4.0 s
    the forward speed is 0.6 m/s (to 1e-9); over the whole run the standing second pulls it down."""
    import dataclasses
    log, _, sig = walk
    com = sig.com_in_world_m.copy()
    com[:, 0] = 0.6 * np.maximum(log.time_s - log.time_s[0] - 1.0, 0.0)
    standing_then_walking = dataclasses.replace(sig, com_in_world_m=com)
    windowed = common_metrics(log, standing_then_walking, stride_window_s=(1.5, 4.0))
    assert windowed["cog"]["forward_speed_m_s"] == pytest.approx(0.6, abs=1e-9)
    assert common_metrics(log, standing_then_walking)["cog"]["forward_speed_m_s"] < 0.58


def test_nan_becomes_none_without_strides(walk):
    log, _, _ = walk
    short = log.truncated(900)  # one left heel strike, no complete stride
    m = common_metrics(short, compute_signals(short))
    json.dumps(m, allow_nan=False)
    assert m["gait"]["left"]["stance_pct"] is None and m["gait"]["left"]["strides"] == 0
    assert m["gait"]["cadence_steps_per_min"] is None


def test_cog_drift_and_sway():
    """CoM y = 0.01 m/s · t + 0.02 cos(2π (t − 0.2)): drift 0.01 m per 1 s stride, RMS about the trend 0.02/√2.

    (The cosine is even about the window's middle, so the linear fit cannot absorb any of it.)"""
    log, _ = scripted_gait_log(duration_s=4.2)
    t = log.time_s
    log.link_com_position_in_world_m[:, :, 1] = (0.01 * t + 0.02 * np.cos(2 * np.pi * (t - 0.2)))[:, None]
    m = common_metrics(log, compute_signals(log), skip_s=0.2)  # 4 whole sway periods
    assert m["cog"]["lateral_drift_m_per_stride"] == pytest.approx(0.01, rel=2e-3)
    assert m["cog"]["lateral_rms_m"] == pytest.approx(0.02 / np.sqrt(2), rel=1e-4)


@pytest.mark.parametrize("g", [G, 3.71])
def test_model_zmp_agrees_with_contact_zmp_when_forces_balance_the_dynamics(g):
    """Free-floating body: contact forces built from Newton–Euler (total M(g + z̈) at the analytic ZMP),
    on Earth and with Mars's gravity: the analysis takes g from the log."""
    def traj(t):
        w, a = 2 * np.pi, np.array([0.05, 0.04, 0.01])
        s, c = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
        return np.array([0.0, 0.0, 0.85]) + a * s, a * w * c, -a * w**2 * s

    log, com_m, acc = translating_body_log(traj, n_steps=1500)
    log.gravity_m_s2 = g
    p = com_m[:, :2] - com_m[:, 2:3] * acc[:, :2] / (g + acc[:, 2:3])
    vertical = log.total_mass_kg * (g + acc[:, 2])
    corners = {("l", "heel"): (-2.0, -2.0), ("l", "met1"): (2.0, -2.0), ("r", "heel"): (0.0, 2.0)}
    idx = [sphere_index(log, s, w) for s, w in corners]
    tri = np.array(list(corners.values()))
    # barycentric weights of the ZMP in the triangle
    lam = np.linalg.solve(np.vstack([tri.T, np.ones(3)]), np.vstack([p.T, np.ones(len(p))])).T
    assert lam.min() > 0
    log.sphere_normal_force_n[:, idx] = lam * vertical[:, None]
    log.sphere_contact_position_in_world_m[:, idx, :2] = tri[None]
    sig = compute_signals(log, derivative="central")  # analytic samples, not a semi-implicit integration
    m = common_metrics(log, sig)
    assert sig.params["gravity_m_s2"] == g and sig.params["body_weight_n"] == pytest.approx(log.total_mass_kg * g)
    np.testing.assert_allclose(sig.zmp_contact_in_world_m, p, atol=1e-12)
    assert m["zmp"]["model_vs_contact_rms_m"] < 2e-5
    assert m["zmp"]["support_fraction"] == 1.0
    assert np.all(sig.zmp_margin_m > 0)


def _scaled_walk_with_toe_push_off(mass_kg):
    """The scripted walk for a body of ``mass_kg``: link masses and forces scaled from Wilson's,
    plus 50 ms after each push-off loaded only on the hallux sphere, at 1.5 % of body weight."""
    log, phase = scripted_gait_log(duration_s=3.2)
    k = mass_kg / log.total_mass_kg
    log.link_mass_kg = log.link_mass_kg * k
    log.sphere_normal_force_n *= k
    hallux = log.sphere_names.index("l_sphere_hallux")
    for end in (800, 1800, 2800):  # the left foot's toe offs in the scripted walk
        log.sphere_normal_force_n[end:end + 50, hallux] = 0.015 * log.body_weight_n
    return log, phase


def test_thresholds_follow_body_weight():
    """The same walk at 40 kg and at 120 kg gives the same phases: the light toe push-off (5.9 N and
    17.7 N, across the former absolute 10 N) is stance for both, P, and toe off comes 50 ms later."""
    results = []
    for mass in (40.0, 120.0):
        log, phase = _scaled_walk_with_toe_push_off(mass)
        sig = compute_signals(log)
        assert sig.params["force_threshold_n"] == pytest.approx(0.0105 * mass * G)
        results.append(sig)
        m = common_metrics(log, sig)["gait"]["left"]
        assert m["stance_pct"] == pytest.approx(65.0) == m["loaded_stance_pct"]  # 600 + 50 of 1000 ms
    np.testing.assert_array_equal(results[0].phase, results[1].phase)
    assert results[0].toe_off_idx[0].tolist() == [850, 1850, 2850]
    assert np.all(results[0].phase[800:850, 0] == PHASE_P)


def test_rig_metrics():
    log, _ = scripted_gait_log(duration_s=2.0)
    log.rig = True
    t = log.time_s
    log.rig_moment_nm[:] = np.stack([100 * np.sin(2 * np.pi * t), -50 * np.ones_like(t), 0 * t], axis=1)
    log.rig_force_n[:, 2] = 300.0
    m = common_metrics(log, compute_signals(log))
    assert m["rig"]["moment_rms_nm"] == pytest.approx([100 / np.sqrt(2), 50.0, 0.0], abs=1e-6)
    assert m["rig"]["moment_peak_nm"] == pytest.approx([100.0, 50.0, 0.0], abs=1e-3)
    assert m["rig"]["force_rms_n"] == pytest.approx([0.0, 0.0, 300.0])


def test_a_diverged_last_row_does_not_poison_the_metrics(walk):
    log = copy.deepcopy(walk[0].truncated(3000))
    for name in log.column_names():
        column = getattr(log, name)
        if column.dtype.kind == "f" and name != "time_s":
            column[-1] = np.nan  # a run stopped as "diverged" keeps its non-finite last row
    sig = compute_signals(log)
    m = common_metrics(log, sig)
    json.dumps(m, allow_nan=False)
    assert np.isnan(sig.zmp_model_in_world_m[-1]).all() and np.isfinite(sig.zmp_model_in_world_m[-3]).all()
    assert m["cog"]["forward_speed_m_s"] == pytest.approx(0.6, abs=1e-9)
    assert m["torque"]["r_knee"] == pytest.approx(40.0, abs=1e-3)
    assert m["gait"]["left"]["strides"] == 2


def test_analysis_params_are_taken_and_recorded(walk):
    """compute_signals takes one AnalysisParams (or field overrides) and records every field in params."""
    from dataclasses import asdict

    from gaitlab.analysis.footswitch import basograph
    from gaitlab.analysis.params import AnalysisParams

    log, _, sig = walk
    defaults = asdict(AnalysisParams())
    assert defaults == {"force_threshold_bw": 0.0105, "min_load_bw": 0.021, "contact_threshold_bw": 0.00105,
                        "debounce_ms": 20.0, "contact_debounce_ms": 30.0, "cutoff_hz": 20.0, "basograph_order": 2,
                        "derivative": "backward", "support_tolerance_m": 0.001}
    recorded = dict(sig.params, derivative=sig.params["momentum_derivative"])
    assert {k: recorded[k] for k in defaults} == defaults
    # the basograph order is the filter's, not a label: order 4 changes the signal and is recorded
    sig4 = compute_signals(log, AnalysisParams(basograph_order=4))
    assert sig4.params["basograph_order"] == 4
    np.testing.assert_allclose(sig4.basograph, basograph(sig.switch_closed, log.dt_s, 20.0, order=4))
    assert np.abs(sig4.basograph - sig.basograph).max() > 1e-3
    # overrides are fields of AnalysisParams; the thresholds are fractions of body weight
    assert compute_signals(log, force_threshold_bw=0.02).params["force_threshold_n"] == pytest.approx(
        0.02 * log.total_mass_kg * 9.81)
    with pytest.raises(InputError, match="unknown"):
        compute_signals(log, force_threshold_n=10.0)
    with pytest.raises(InputError, match="fraction of body weight"):
        AnalysisParams(min_load_bw=20.0)
    with pytest.raises(InputError, match="derivative"):
        AnalysisParams(derivative="forward")
