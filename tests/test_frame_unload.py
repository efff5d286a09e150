"""The frame-unloading feedback (:class:`gaitlab.sim.frame_unload.FrameUnloadFeedback`) on a rig-held crouch.

A feed-forward that the posture does not balance leaves the rig a moment: here hip-pitch torques on both legs
(pitch), ankle-roll torques of opposite sign (roll) and hip-yaw torques of opposite sign (yaw) on a crouch whose
feed-forward otherwise holds it still. Without the law the rig holds all three; with it the stance feet carry
them as a ground couple (the CoPs shift, the soles twist) and the rig's moment falls. The plant is nearly
algebraic (``M = M₀ − g C``), so with the integrator ``u̇ = M / T − u / T_leak`` a constant ``M₀`` settles at
``M₀ / (1 + g T_leak / T)``, and the couple that holds it gives ``g``.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS, preset
from gaitlab.motion.feedforward import leg_moment_jacobian_t
from gaitlab.sim.feedback import FeedbackSum
from gaitlab.sim.frame_unload import FrameUnloadFeedback
from gaitlab.sim.params import SimParams
from gaitlab.sim.simulator import Simulator
from replays import held_crouch, rig_model
from test_feedforward import _standing_posture

STEPS = 800
T_S = 0.02


def _bias() -> np.ndarray:
    """(12,) the feed-forward's error: what the crouch leaves the rig (module docstring), N·m."""
    bias = np.zeros(12)
    for side, sign in (("l", 1.0), ("r", -1.0)):
        bias[ACTUATED_JOINTS.index(f"{side}_hip_pitch")] = 10.0
        bias[ACTUATED_JOINTS.index(f"{side}_ankle_roll")] = 10.0 * sign
        bias[ACTUATED_JOINTS.index(f"{side}_hip_yaw")] = 5.0 * sign
    return bias


def _crouch(urdf_dir, leak_s: float | None):
    """(the rig's mean moment over the last 0.2 s of a 0.8 s crouch (3,) N·m, the law or None) with the law at
    ``T`` = 20 ms and leak ``leak_s`` (None: no law); the trunk feedback holds the trunk's place."""
    spec, params = preset("wilson"), SimParams()
    model = rig_model()
    q0 = _standing_posture(0.3)
    with Simulator(spec, urdf_dir / "wilson_rig.urdf", rig=True, params=params) as sim:
        n = STEPS
        trunk0, tau0, jacobian_t, law = held_crouch(sim, spec, params, q0, n)
        unload = None
        if leak_s is not None:
            maps = leg_moment_jacobian_t(model, np.tile(q0, (n, 1)), np.tile(trunk0, (n, 1)))
            unload = FrameUnloadFeedback(maps, params.dt_s, time_constant_s=T_S, leak_time_constant_s=leak_s)
            law = FeedbackSum((law, unload))
        log, outcome = sim.run(np.tile(q0, (n, 1)), np.zeros((n, 12)), np.tile(tau0 + _bias(), (n, 1)),
                               feedback=law, limits=None)
    assert outcome["status"] == "ok"
    return log.rig_moment_nm[-200:].mean(axis=0), unload


def test_the_legs_take_over_the_frames_moment_about_each_axis(urdf_dir):
    """Without the law the rig holds more than 5 N·m about each axis (measured 16.9 / 6.0 / 10.0 roll / pitch /
    yaw); with it and a 10 s leak less than 3 % of that is left (measured < 0.5 %), the legs' couple gives the
    plant's gain ``g = (M₀ − M) / C`` within 0.7–1.05 per axis (measured 0.79 / 0.90 / 0.99: the legs' and the
    contacts' compliance share a roll or pitch couple, a yaw couple is the soles' friction alone), and with a
    0.3 s leak the moment settles at ``M₀ / (1 + g T_leak / T)`` within 5 % (measured 1 %)."""
    m0, _ = _crouch(urdf_dir, None)
    assert np.all(np.abs(m0) > 5.0), m0
    m, law = _crouch(urdf_dir, 10.0)
    assert np.all(np.abs(m) < 0.03 * np.abs(m0)), (m, m0)
    couple = law.correction_nm[-200:].mean(axis=0)
    gain = (m0 - m) / couple
    print(f"frame without the law {m0.round(2)}, with it {m.round(3)}; plant gain {gain.round(3)}")
    assert np.all((gain > 0.7) & (gain < 1.05)), gain
    m_leaky, _ = _crouch(urdf_dir, 0.3)
    expected = m0 / (1.0 + gain * 0.3 / T_S)
    print(f"0.3 s leak: {m_leaky.round(3)}, expected {expected.round(3)}")
    assert np.all(np.abs(m_leaky - expected) <= 0.05 * np.abs(expected)), (m_leaky, expected)


class _Row:
    """One SimLog row: the rig's moment, each foot's spheres' forces and contact points (left 0–3, right 4–7;
    4 and 7 on the toe link)."""

    def __init__(self, moment, forces, positions):
        self.rig_moment_nm = np.asarray([moment], float)
        self.sphere_side = np.array(["l"] * 4 + ["r"] * 4)
        self.sphere_on_toe = np.array([False] * 3 + [True] + [False] * 3 + [True])
        self.sphere_normal_force_n = np.asarray([forces], float)
        self.sphere_contact_position_in_world_m = np.asarray([positions], float)


def _law(**kwargs) -> FrameUnloadFeedback:
    n = 4
    maps = np.zeros((n, 12, 3))
    maps[:, [1, 2, 3], 0] = 1.0  # a stand-in: the torques are the couples themselves
    maps[:, [7, 8, 9], 1] = 1.0
    law = FrameUnloadFeedback(maps, 0.001, time_constant_s=0.001, reach_share=1.0, **kwargs)  # one step: u = M
    law.check(n)
    return law


FLAT = [(-0.04, 0.0, 0), (0.1, 0.03, 0), (0.1, -0.03, 0), (0.15, 0.0, 0)]  # heel, two metatarsals, a toe


def test_a_foot_carries_only_what_its_loaded_sole_can():
    """A foot on its heel sphere alone carries no roll or pitch couple (a foot in the air none); a flat foot the
    pitch until its CoP reaches the edge of its loaded contacts; the yaw at most ``μ Σ f |p − CoP|``."""
    positions = FLAT + [(x + 0.5, y, z) for x, y, z in FLAT]
    # the left foot on its heel, the right in the air: nothing carried about roll or pitch
    law = _law()
    law.torque_nm(0, _Row((5.0, 5.0, 0.0), [400, 0, 0, 0, 0, 0, 0, 0], positions), 0)
    assert np.allclose(law.correction_nm[0, :2], 0.0)
    # both feet flat, 400 N each on heel and metatarsals (CoP 3 cm ahead of the ankle, 7 cm behind the front)
    forces = [200, 100, 100, 0, 200, 100, 100, 0]
    law = _law()
    law.torque_nm(0, _Row((0.0, -100.0, 0.0), forces, positions), 0)
    # the CoP may move 7 cm forward (C_y = −Δx F) on each foot, to its loaded metatarsals
    assert np.allclose(law.correction_nm[0], [0.0, -2 * 400 * 0.07, 0.0]), law.correction_nm[0]
    law = _law()
    law.torque_nm(0, _Row((0.0, 10.0, 0.0), forces, positions), 0)
    assert np.allclose(law.correction_nm[0], [0.0, 10.0, 0.0])  # within reach: all of it, 5 N·m a foot
    law = _law(friction=0.5)
    law.torque_nm(0, _Row((0.0, 0.0, 100.0), forces, positions), 0)
    cop = np.array([0.03, 0.0])
    twist = 0.5 * sum(f * np.hypot(x - cop[0], y - cop[1]) for f, (x, y, _) in zip(forces[:4], FLAT))
    assert np.isclose(law.correction_nm[0, 2], 2 * twist), (law.correction_nm[0], twist)


def test_single_stance_only_and_bad_input():
    positions = FLAT + [(x + 0.5, y, z) for x, y, z in FLAT]
    law = _law(single_stance_only=True)
    tau = law.torque_nm(0, _Row((0.0, 10.0, 0.0), [200, 100, 100, 0, 200, 100, 100, 0], positions), 0)
    assert np.all(tau == 0.0)
    with pytest.raises(InputError, match="frame-unload feedback must cover the 7 steps"):
        _law().check(7)
    with pytest.raises(InputError, match="time constants must be > 0"):
        FrameUnloadFeedback(np.zeros((3, 12, 3)), 0.001, time_constant_s=0.0).check(3)
