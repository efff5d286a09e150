"""Contact ZMP / CoP (eqs. 6–7) and multibody ZMP (eqs. 4–5) against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitlab.analysis import com, zmp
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
    from gaitlab.sim import SimParams, Simulator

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
