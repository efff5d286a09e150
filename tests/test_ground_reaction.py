"""The planned ground reaction (gaitlab.motion.ground_reaction) and the feed-forward's options that use it.

Physical invariants, on the retargeted plans of the embedded clip and Wilson's synthetic walk:

- whatever the pivot, the feet sum to ``M (c̈ + g)`` of the CoM path given (to 1e-9 N);
- with a pivot ``h`` above the CoM, a foot's force that carries the whole load in single support
  passes through ``c + (0, 0, h)`` when its centre of pressure is the CoM's ZMP about that pivot
  (``cop_from_dynamics``), and every centre of pressure stays on its sole;
- the default model is the feed-forward's step 2 as it was (struts to the CoM, the loaded foot's
  point): the feed-forward's tests in tests/test_feedforward.py keep it;
- the feed-forward's motion with ``correction_lowpass_hz`` is the source's plus the retarget's change
  low-passed: a change that is a step in one sample leaves accelerations below the plan's own;
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from replays import DT, PARAMS, SPEC, com_fn, plan_of, rig_model

from gaitlab.errors import InputError
from gaitlab.model.body import SIDES
from gaitlab.model.foot_contact import sole_geometry
from gaitlab.motion.feedforward import feedforward, lowpass
from gaitlab.motion.ground_reaction import ReactionModel, planned_reaction

G = 9.81


@pytest.fixture(scope="module", params=["clip", "synthetic"])
def plan_and_com(request):
    plan = plan_of(request.param)
    com = lowpass(com_fn(plan.q_rad, plan.toe_rad, plan.trunk_position_in_world_m), DT, 12.0)
    return request.param, plan, com


@pytest.mark.parametrize("model", [ReactionModel(), ReactionModel(0.2), ReactionModel(0.2, True)])
def test_the_feet_sum_to_the_coms_dynamics(plan_and_com, model):
    name, plan, com = plan_and_com
    mass = rig_model().body_mass_kg
    reaction = planned_reaction(plan, SPEC, com, mass, contact=PARAMS.contact, model=model)
    np.testing.assert_allclose(reaction.force_n.sum(axis=1), reaction.total_n, atol=1e-9)
    acc = np.gradient(np.gradient(com, DT, axis=0), DT, axis=0)
    loaded = plan.stance.any(axis=1) & (mass * (acc[:, 2] + G) > 0)
    np.testing.assert_allclose(reaction.total_n[loaded], mass * (acc[loaded] + [0, 0, G]), atol=1e-9)


def test_a_single_support_force_passes_the_pivot_from_the_dynamics_cop(plan_and_com):
    name, plan, com = plan_and_com
    h = 0.2
    reaction = planned_reaction(plan, SPEC, com, rig_model().body_mass_kg, contact=PARAMS.contact,
                                model=ReactionModel(h, cop_from_dynamics=True))
    pivot = com + [0.0, 0.0, h]
    sole = sole_geometry(SPEC)
    checked = 0
    for k in range(len(SIDES)):
        single = (plan.load_share[:, k] > 1 - 1e-9) & (reaction.total_n[:, 2] > 200.0)
        rel = reaction.cop_m[single, k] - plan.foothold_in_world_m[single, k]
        c, s = np.cos(plan.heading_rad[single, k]), np.sin(plan.heading_rad[single, k])
        forward = c * rel[:, 0] + s * rel[:, 1]
        inside = (forward > sole["heel_x"] + 1e-9) & (forward < SPEC.toe_joint_x_m + SPEC.toe_length_m - 1e-9)
        assert forward.min() >= sole["heel_x"] - 1e-9 and forward.max() <= SPEC.toe_joint_x_m + SPEC.toe_length_m + 1e-9
        f, p, v = reaction.force_n[single][inside, k], reaction.cop_m[single][inside, k], pivot[single][inside]
        # the line from the centre of pressure along the force reaches the pivot's height at the pivot
        at = p[:, :2] + f[:, :2] * ((v[:, 2] - p[:, 2]) / f[:, 2])[:, None]
        np.testing.assert_allclose(at, v[:, :2], atol=1e-9)
        checked += len(f)
    print(f"{name}: {checked} single-support samples through the pivot")
    assert checked > 100


def test_a_bad_pivot_is_refused():
    with pytest.raises(InputError, match="pivot_height_m"):
        ReactionModel(-0.1)


def test_the_feed_forwards_motion_keeps_the_source_and_smooths_the_change():
    plan = plan_of("clip")
    n = len(plan.time_s)
    source = replace(plan, q_rad=plan.source_q_rad.copy())  # no change: the option changes nothing
    base = feedforward(source, SPEC, rig_model(), contact=PARAMS.contact)
    np.testing.assert_allclose(feedforward(source, SPEC, rig_model(), contact=PARAMS.contact,
                                           correction_lowpass_hz=2.5).tau_nm, base.tau_nm, atol=1e-9)
    step = plan.source_q_rad.copy()
    step[n // 2:, 3] += 0.02  # a change of the left knee that jumps in one sample
    jumped = replace(plan, q_rad=step)
    plain = feedforward(jumped, SPEC, rig_model(), contact=PARAMS.contact).tau_nm - base.tau_nm
    smooth = feedforward(jumped, SPEC, rig_model(), contact=PARAMS.contact,
                         correction_lowpass_hz=2.5).tau_nm - base.tau_nm
    # the jump's acceleration impulse is the plain feed-forward's; the smoothed one keeps a slow change only
    print(f"knee torque change from a 0.02 rad step: plain {np.abs(plain[:, 3]).max():.1f}, "
          f"smoothed {np.abs(smooth[:, 3]).max():.1f} N m")
    assert np.abs(smooth[:, 3]).max() < 0.25 * np.abs(plain[:, 3]).max()


def test_the_dynamics_shift_fades_out_as_the_load_is_shared(plan_and_com):
    """Without ``shift_in_double_support`` the centres of pressure are the foot model's where the load is shared
    (nearly) equally and the full shift's in single support (the forces still sum to the CoM's dynamics)."""
    name, plan, com = plan_and_com
    mass = rig_model().body_mass_kg
    args = dict(contact=PARAMS.contact)
    plain = planned_reaction(plan, SPEC, com, mass, model=ReactionModel(0.2), **args)
    full = planned_reaction(plan, SPEC, com, mass, model=ReactionModel(0.2, True), **args)
    faded = planned_reaction(plan, SPEC, com, mass, model=ReactionModel(0.2, True, shift_in_double_support=False),
                             **args)
    np.testing.assert_allclose(faded.force_n.sum(axis=1), faded.total_n, atol=1e-9)
    top = plan.load_share.max(axis=1)
    weight = np.clip(2.0 * top - 1.0, 0.0, 1.0)
    single, shared = top > 1 - 1e-9, weight < 0.05
    assert single.sum() > 100 and shared.sum() > 0, (name, single.sum(), shared.sum())
    np.testing.assert_allclose(faded.cop_m[single], full.cop_m[single], atol=1e-12)
    # nearly equal shares: the shift is at most that weight times a foot's length (0.3 m)
    moved = np.linalg.norm(faded.cop_m[shared] - plain.cop_m[shared], axis=-1)
    assert np.all(moved <= 0.3 * weight[shared][:, None] + 1e-12), moved.max()
    assert np.abs(full.cop_m[shared] - plain.cop_m[shared]).max() > 1e-3  # the option changes something there
