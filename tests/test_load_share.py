"""The feet's load-split control (:class:`gaitlab.sim.feedback.LoadShareFeedback`) on a rig-held stand.

Two position-held legs on the ground split the body's weight as millimetres of geometry say, not as a plan
asks; the law moves the measured split towards the planned one. Its steady state under a leak: with a unit
plant gain (a torque ``−Jᵀ f`` on a leg is ``f`` more at its foot while the trunk stays put), ``u̇ = e / T −
u / T_leak`` and ``e = e₀ − u`` settle at ``e = e₀ / (1 + T_leak / T)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.errors import InputError

from gaitlab.model import preset
from gaitlab.model.body import SIDES
from gaitlab.sim.feedback import FeedbackSum, LoadShareFeedback
from gaitlab.sim.params import SimParams
from gaitlab.sim.simulator import Simulator
from replays import held_crouch
from test_feedforward import _standing_posture

PLANNED_LEFT = 0.7
STEPS = 800


def _stand(urdf_dir, leak_s: float | None):
    """(the left foot's measured share of the vertical load, the law, the measured total N) over the last 0.2 s of
    a 0.8 s stand (50/50 feed-forward, trunk feedback on its start), with the load-share law asking 70/30
    (``leak_s`` its leak) or without it (None: no law)."""
    spec, params = preset("wilson"), SimParams()
    q0 = _standing_posture(0.3)  # a crouch, feet flat, the CoM over the feet
    with Simulator(spec, urdf_dir / "wilson_rig.urdf", rig=True, params=params) as sim:
        n = STEPS
        trunk0, tau0, jacobian_t, law = held_crouch(sim, spec, params, q0, n)
        if leak_s is not None:
            split = LoadShareFeedback(np.tile([PLANNED_LEFT, 1 - PLANNED_LEFT], (n, 1)),
                                      np.tile(2.0 * jacobian_t, (n, 1, 1)), params.dt_s, leak_time_constant_s=leak_s)
            law = FeedbackSum((law, split))
        log, outcome = sim.run(np.tile(q0, (n, 1)), np.zeros((n, 12)), np.tile(tau0, (n, 1)), feedback=law,
                               limits=None)
    assert outcome["status"] == "ok"
    forces = [log.sphere_normal_force_n[-200:, log.sphere_mask(s)].sum(axis=1) for s in SIDES]
    return (float(np.mean(forces[0] / (forces[0] + forces[1]))), split if leak_s is not None else None,
            float(np.mean(forces[0] + forces[1])))


def test_without_the_law_the_split_is_the_geometrys(urdf_dir):
    """No load-share law: the legs keep their 50/50 feed-forward split (within 0.03), not the planned 70/30."""
    left, _, _ = _stand(urdf_dir, None)
    assert abs(left - 0.5) < 0.03, left


def test_the_measured_split_follows_the_plan_and_the_laws_steady_state(urdf_dir):
    """With the law (T = 50 ms) and a 10 s leak the left foot's share reaches the planned 0.7 within 0.02 (a
    50/50 feed-forward: the law does all of it); the correction ``u`` that holds it gives the plant's gain
    ``g = ΔF / u``: the contact's share of the legs' compliance in series, ``k_c / (k_c + k_leg)``, near 1
    (measured 0.88), and with the walk's 0.1 s leak the share settles where
    ``e₀ / (1 + g T_leak / T)`` of the 0.2 error is left, within 0.02."""
    left, law, total_n = _stand(urdf_dir, 10.0)
    assert abs(left - PLANNED_LEFT) < 0.02, left
    u = float(np.mean(law.correction_n[-200:]))
    assert u > 0  # the left foot pushed down, the right lifted
    gain = (2 * left - 1) * total_n / u
    left_leaky, leaky, _ = _stand(urdf_dir, 0.1)
    expected = PLANNED_LEFT - (PLANNED_LEFT - 0.5) / (1 + gain * 0.1 / leaky.time_constant_s)
    print(f"plant gain {gain:.2f}; leak 0.1 s: left share {left_leaky:.3f}, expected {expected:.3f}")
    assert 0.7 < gain <= 1.05
    assert abs(left_leaky - expected) < 0.02, (left_leaky, expected)


class _Row:
    """A SimLog's contact columns for one row: the left foot's spheres carry ``f_l``, the right's ``f_r``."""

    def __init__(self, f_l: float, f_r: float):
        self.sphere_side = np.array(["l"] * 4 + ["r"] * 4)
        self.sphere_normal_force_n = np.array([[f_l / 4] * 4 + [f_r / 4] * 4])


def _law(**kwargs) -> LoadShareFeedback:
    n = 10
    jac = np.zeros((n, 12, 3))
    jac[:, :, 2] = 1.0
    law = LoadShareFeedback(np.tile([0.7, 0.3], (n, 1)), jac, 0.001, **kwargs)
    law.check(n)
    return law


def test_the_law_pushes_no_foot_in_the_air_and_its_pair_has_no_resultant():
    """One foot unloaded (measured 0 N): no torque. Both loaded at 50/50 against a planned 70/30: the first
    step's ``u`` is ``(0.4 − 0) · total · dt / T`` (Euler), the left leg's torques ``+u/2`` per unit Jacobian,
    the right's ``−u/2``; a planned share under ``min_planned_share`` stops it."""
    law = _law()
    assert np.all(law.torque_nm(0, _Row(800.0, 0.0), 0) == 0.0)
    total = 800.0
    tau = _law().torque_nm(0, _Row(400.0, 400.0), 0)
    u = 0.4 * total * 0.001 / 0.05
    assert np.allclose(tau[:6], u / 2) and np.allclose(tau[6:], -u / 2)
    assert np.all(_law(min_planned_share=0.4).torque_nm(0, _Row(400.0, 400.0), 0) == 0.0)


def test_the_laws_state_starts_at_zero_each_run_and_bad_shapes_are_refused():
    law = _law()
    for k in range(5):
        law.torque_nm(k, _Row(400.0, 400.0), 0)
    assert law.correction_n[4] > 0
    law.check(10)
    assert np.all(law.correction_n == 0) and np.all(law.torque_nm(0, _Row(800.0, 0.0), 0) == 0)
    with pytest.raises(InputError, match="load-share feedback must cover the 7 steps"):
        law.check(7)
    both = FeedbackSum((_law(), _law()))
    both.check(10)
    assert np.allclose(both.torque_nm(0, _Row(400.0, 400.0), 0), 2 * _law().torque_nm(0, _Row(400.0, 400.0), 0))
