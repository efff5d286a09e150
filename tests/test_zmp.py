"""Contact ZMP / CoP (eqs. 6–7) and multibody ZMP (eqs. 4–5) against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitlab.analysis import com, zmp
from gaitlab.model.contact import ContactModel
from synthetic import translating_body_log, wilson_log

G = 9.81


def _standing():
    """Four loaded spheres with round numbers; ZMP (0.0625, 0), CoP left (0.05, 0.1), right (0.075, −0.1)."""
    force = np.zeros((1, 4))
    force[0] = [200.0, 200.0, 100.0, 300.0]
    pos = np.zeros((1, 4, 3))
    pos[0, :, :2] = [[0.0, 0.1], [0.1, 0.1], [0.0, -0.1], [0.1, -0.1]]
    return force, pos


def test_standing_two_feet_known_zmp_and_cop():
    force, pos = _standing()
    np.testing.assert_allclose(zmp.center_of_pressure(force, pos), [[0.0625, 0.0]], atol=1e-12)
    left = np.array([True, True, False, False])
    np.testing.assert_allclose(zmp.center_of_pressure(force, pos, left), [[0.05, 0.1]], atol=1e-12)
    np.testing.assert_allclose(zmp.center_of_pressure(force, pos, ~left), [[0.075, -0.1]], atol=1e-12)


def test_contact_zmp_undefined_below_min_load():
    force, pos = _standing()
    force = np.vstack([force, [[5.0, 5.0, 5.0, 4.0]]])  # 19 N < 20 N
    pos = np.concatenate([pos, pos])
    out = zmp.center_of_pressure(force, pos, min_load_n=20.0)
    assert np.all(np.isfinite(out[0])) and np.all(np.isnan(out[1]))


def _multibody(log):
    c = com.com_position(log.link_mass_kg, log.link_com_position_in_world_m)
    p = com.linear_momentum(log.link_mass_kg, log.link_com_velocity_in_world_m_s)
    ang = com.angular_momentum_about_origin(log.link_mass_kg, log.link_inertia_diag_kg_m2,
                                            log.link_com_position_in_world_m, log.link_com_velocity_in_world_m_s,
                                            log.link_orientation_xyzw, log.link_angular_velocity_in_world_rad_s)
    # analytic trajectories sampled at the step times: central differences are the O(dt²) choice
    return zmp.multibody_zmp(log.total_mass_kg, c, com.time_derivative(p, log.dt_s, "central"),
                             com.time_derivative(ang, log.dt_s, "central"), G), c


def _oscillating_com(t):
    w = 2 * np.pi * 1.5
    a = np.array([0.10, 0.05, 0.03])
    base = np.array([0.0, 0.0, 0.8])
    s, co = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
    return base + a * s, a * w * co, -a * w**2 * s


def test_multibody_zmp_of_an_accelerating_com_is_the_point_mass_answer():
    """p = c_xy − c_z · c̈_xy / (g + c̈_z) for a non-rotating body."""
    log, c, acc = translating_body_log(_oscillating_com)
    zmp_model, c_est = _multibody(log)
    np.testing.assert_allclose(c_est, c, atol=1e-12)
    expected = c[:, :2] - c[:, 2:3] * acc[:, :2] / (G + acc[:, 2:3])
    assert np.max(np.abs(zmp_model - expected)) < 5e-5  # m; np.gradient is O(dt²), ~2e-5 here
    assert np.max(np.abs(zmp_model - c[:, :2])) > 0.05  # the dynamic term matters here


def test_multibody_zmp_at_rest_is_the_com_projection():
    log, c, _ = translating_body_log(lambda t: (np.tile([0.03, -0.02, 0.8], (len(t), 1)),
                                                np.zeros((len(t), 3)), np.zeros((len(t), 3))), n_steps=20)
    zmp_model, _ = _multibody(log)
    np.testing.assert_allclose(zmp_model, c[:, :2], atol=1e-12)


def test_spin_up_about_y_shifts_the_zmp_backward():
    """Static CoM, one link spun up about world y at α: L̇_y = I_yy α, so p_x = x_c − I_yy α / (M g)."""
    alpha, n, dt = 20.0, 500, 1e-3
    log = wilson_log(n, dt)
    log.link_inertia_diag_kg_m2[0] = [2.0, 5.0, 2.0]  # symmetric about y: R I Rᵀ is constant
    t = log.time_s
    log.link_orientation_xyzw[:, 0] = Rotation.from_rotvec(np.outer(0.5 * alpha * t**2, [0, 1, 0])).as_quat()
    log.link_angular_velocity_in_world_rad_s[:, 0, 1] = alpha * t
    zmp_model, c = _multibody(log)
    expected_x = c[:, 0] - 5.0 * alpha / (log.total_mass_kg * G)
    np.testing.assert_allclose(zmp_model[:, 0], expected_x, atol=1e-9)
    np.testing.assert_allclose(zmp_model[:, 1], c[:, 1], atol=1e-9)
    # and L̇_x enters with a + sign (spin up about x moves the ZMP toward +y)
    log.link_inertia_diag_kg_m2[0] = [5.0, 2.0, 2.0]
    log.link_orientation_xyzw[:, 0] = Rotation.from_rotvec(np.outer(0.5 * alpha * t**2, [1, 0, 0])).as_quat()
    log.link_angular_velocity_in_world_rad_s[:, 0] = np.outer(alpha * t, [1, 0, 0])
    zmp_model, c = _multibody(log)
    np.testing.assert_allclose(zmp_model[:, 1], c[:, 1] + 5.0 * alpha / (log.total_mass_kg * G), atol=1e-9)


def test_multibody_zmp_nan_in_free_fall():
    c = np.zeros((2, 3))
    p_dot = np.array([[0.0, 0.0, -100.0 * G], [0.0, 0.0, 0.0]])
    out = zmp.multibody_zmp(100.0, c, p_dot, np.zeros((2, 3)), G)
    assert np.all(np.isnan(out[0])) and np.all(np.isfinite(out[1]))


def test_pybullet_free_floating_multibody_zmp_agrees_with_contact_zmp(urdf_dir):
    """Independent reference: Wilson bobbing on its knees in PyBullet (0.8 s, free-floating base)."""
    pytest.importorskip("pybullet")
    from gaitlab.analysis.metrics import compute_signals
    from gaitlab.model.body import ACTUATED_JOINTS, preset
    from gaitlab.sim.params import SimParams
    from gaitlab.sim.simulator import Simulator

    with Simulator(preset("wilson"), urdf_dir / "wilson.urdf", rig=False, params=SimParams(servo="motor")) as sim:
        q0 = sim.quiet_stance_posture()
        sim.set_posture(q0, clearance_m=0.0005)
        sim.hold(q0, 0.2)
        t = np.arange(800) * 1e-3
        w, amp = 2 * np.pi * 2.0, 0.04
        q, qd = np.tile(q0, (len(t), 1)), np.zeros((len(t), 12))
        for s in "lr":
            for joint, gain in (("knee", 1.0), ("hip_pitch", -0.5), ("ankle_pitch", -0.5)):
                i = ACTUATED_JOINTS.index(f"{s}_{joint}")
                q[:, i] += gain * amp * (1 - np.cos(w * t))
                qd[:, i] += gain * amp * w * np.sin(w * t)
        log, outcome = sim.run(q, qd)
    assert outcome["status"] == "ok"
    rms = {}
    for method in ("backward", "central"):
        sig = compute_signals(log, derivative=method)
        d = np.linalg.norm(sig.zmp_model_in_world_m - sig.zmp_contact_in_world_m, axis=1)
        rms[method] = np.sqrt(np.nanmean(d**2))
    assert np.ptp(sig.zmp_contact_in_world_m[:, 0]) > 0.05  # the ZMP really moves (measured 0.17 m)
    assert rms["backward"] < 1e-3  # m; measured 0.30 mm
    assert rms["backward"] < rms["central"] / 2  # measured 0.30 vs 0.73 mm: the integrator's convention matters


# A walk simulated at g = 9.0 m/s² (issue 12): the analysis must take g from the log.
# Measured (experiment 1, 6 steps, preview pattern, over single support, ~2500 samples): the
# multibody ZMP is 0.72 mm RMS (max 1.4 mm) from the contact ZMP at g = 9.0 and 0.74 mm RMS
# (max 1.5 mm) at g = 9.81; the same g = 9.0 log analysed with 9.81 is 7.7 mm RMS off (and a
# 9.81 log analysed with 9.0, 7.5 mm). Bounds: agreement under 2 mm RMS, the wrong g over 5 mm.
G9_AGREEMENT_RMS_MM = 2.0
WRONG_G_RMS_MM = 5.0


@pytest.fixture(scope="module")
def walk_at_g9(tmp_path_factory):
    from gaitlab.experiments import experiment_1
    from gaitlab.sim.params import SimParams
    from no_figures import figures_off
    with figures_off():  # no test here reads a figure
        return experiment_1(steps=6, params=SimParams(contact=ContactModel(gravity_m_s2=9.0)),
                            out=tmp_path_factory.mktemp("g9") / "run")


def _single_support_rms_mm(signals) -> tuple[float, int]:
    """RMS distance (mm) of the multibody from the contact ZMP over single support, and its sample count."""
    from gaitlab.analysis.signals import PHASE_S
    single = np.count_nonzero(signals.phase != PHASE_S, axis=1) == 1
    d = np.linalg.norm(signals.zmp_model_in_world_m - signals.zmp_contact_in_world_m, axis=1)
    ok = single & np.isfinite(d)
    return 1000.0 * float(np.sqrt(np.mean(d[ok] ** 2))), int(ok.sum())


def test_walk_at_g_9_multibody_zmp_agrees_with_contact_zmp(walk_at_g9):
    """The g = 9.0 walk's multibody ZMP (eqs. 4-5 with the log's g) is the contact ZMP within 2 mm RMS
    over single support; analysed with 9.81 instead, it is more than 5 mm off (so the test can fail)."""
    from dataclasses import replace

    from gaitlab.analysis.metrics import compute_signals

    result = walk_at_g9
    assert result.status == "ok"
    assert result.log.gravity_m_s2 == 9.0
    assert result.metrics["analysis"]["gravity_m_s2"] == 9.0
    assert result.signals.params["body_weight_n"] == pytest.approx(result.log.total_mass_kg * 9.0, rel=1e-12)
    rms, n = _single_support_rms_mm(result.signals)
    assert n > 2000  # 6 steps of ~0.4 s single support at 1 kHz
    assert rms < G9_AGREEMENT_RMS_MM
    wrong, _ = _single_support_rms_mm(compute_signals(replace(result.log, gravity_m_s2=9.81)))
    assert wrong > WRONG_G_RMS_MM > rms


def test_walk_at_g_9_is_planned_for_g_9(walk_at_g9):
    """The pattern (its LIPM / cart-table dynamics and point-mass ZMP) uses the simulation's g."""
    assert walk_at_g9.extra["plan"].parameters["gravity_m_s2"] == 9.0
