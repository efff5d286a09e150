"""A heel of its own (issue 17): the heel sphere's contact is ``ContactModel.heel_stiffness_n_m`` /
``heel_damping_n_s_m``, in the simulator and in the planners' loaded-foot model alike.

- the simulator gives the heel links the heel's stiffness and damping, every other sphere the spheres';
- a mass dropped on one sphere link at 0.36 m/s (the development walk's heel arrival) meets the force a
  linear spring-damper of that link's k and c predicts (peak and 10 ms after touching within 5 % for the heel,
  20 % for a stiff sphere, the 1 ms step's own error), and settles ``m g / k`` deep (within 5 %): the heel
  and a stiff sphere each by their own law;
- the loaded-foot model sinks a foot on its heel by ``F / k_heel`` and a flat foot by ``F / (k_heel + 7 k)``;
- a rounded heel (``BodySpec.heel_radius_m``) keeps its bottom on the sole when flat, is written to the URDF, and
  the loaded-foot model rolls it without slip (its centre R above the ground, moved R per radian of roll).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gaitlab.errors import InputError
from gaitlab.experiments import urdf_for
from gaitlab.model import preset
from gaitlab.model.contact import ContactModel
from gaitlab.model.foot_contact import loaded_stiffness, stance_foot_offset
from gaitlab.model.geometry import sphere_sites
from gaitlab.model.urdf import urdf_text
from gaitlab.rotations import pitch_matrices
from gaitlab.sim.engine import configure_body, connect, contact_stiffness_and_damping, pb
from gaitlab.sim.params import SimParams
from gaitlab.sim.simulator import Simulator

HEEL = ContactModel(heel_stiffness_n_m=5.0e4, heel_damping_n_s_m=300.0)
MASS_KG = 5.0  # about a foot and shank
SPEED_M_S = 0.36  # the development walk's heel at touch-down
RADIUS_M = 0.01


def test_the_simulator_gives_the_heel_links_the_heels_contact():
    spec = preset("wilson")
    with Simulator(spec, urdf_for(spec, rig=True), rig=True, params=SimParams(contact=HEEL)) as sim:
        got = contact_stiffness_and_damping(sim.client, sim.robot, sim.sphere_links)
    heel = np.array([site.heel for site in sim.sphere_sites])
    assert heel.sum() == 2  # one per foot
    np.testing.assert_allclose(got[heel], [[5.0e4, 300.0]] * 2)
    np.testing.assert_allclose(got[~heel], [[HEEL.sphere_stiffness_n_m, HEEL.sphere_damping_n_s_m]] * 14)


def _drop_body(tmp_path):
    """A 5 kg block (no collision) on a fixed joint to one 1 g sphere link 50 mm below it: a URDF path."""
    inertia = 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"'
    text = f"""<?xml version="1.0"?>
<robot name="drop">
  <link name="block"><inertial><origin xyz="0 0 0"/><mass value="{MASS_KG}"/><inertia {inertia}/></inertial></link>
  <joint name="heel_fixed" type="fixed"><parent link="block"/><child link="heel"/><origin xyz="0 0 -0.05"/></joint>
  <link name="heel"><inertial><origin xyz="0 0 0"/><mass value="0.001"/>
      <inertia ixx="4e-8" iyy="4e-8" izz="4e-8" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="{RADIUS_M}"/></geometry></collision></link>
</robot>
"""
    path = tmp_path / "drop.urdf"
    path.write_text(text)
    return path


def _predicted(k: float, c: float, g: float) -> tuple[float, float]:
    """(peak force, N; force 10 ms after touching, N) of a mass landing at SPEED_M_S on a one-sided spring-damper."""
    def rhs(_, y):
        x, v = y  # depth into the ground, its rate
        return [v, g - max(k * x + c * v, 0.0) / MASS_KG]

    leaves = lambda _, y: y[0] + 1e-9  # noqa: E731
    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 0.5), [0.0, SPEED_M_S], max_step=1e-5, events=leaves, dense_output=True)
    x, v = sol.sol(0.010)
    return float(np.max(k * sol.y[0] + c * sol.y[1])), float(k * x + c * v)


@pytest.mark.parametrize("heel", [True, False], ids=["heel", "sphere"])
def test_a_mass_dropped_on_a_sphere_link_meets_its_own_spring_damper(tmp_path, heel):
    contact = HEEL
    k, c = contact.stiffness_n_m(heel), contact.damping_n_s_m(heel)
    client, plane = connect(contact.gravity_m_s2, 1e-3, 50, contact.friction)
    try:
        robot = pb.loadURDF(str(_drop_body(tmp_path)), [0, 0, 0.05 + RADIUS_M + 1e-5],
                            flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        configure_body(client, robot, [0], contact, [], [], [0], heel_links=[0] if heel else [])
        pb.resetBaseVelocity(robot, [0, 0, -SPEED_M_S], [0, 0, 0], physicsClientId=client)
        force, depth = [], []
        for _ in range(600):
            pb.stepSimulation(physicsClientId=client)
            points = pb.getContactPoints(bodyA=robot, bodyB=plane, physicsClientId=client)
            force.append(sum(p[9] for p in points))  # [9] normal force
            depth.append(-min((p[8] for p in points), default=0.0))  # [8] distance (< 0 inside)
    finally:
        pb.disconnect(client)
    force = np.array(force)
    peak, at_10_ms = _predicted(k, c, contact.gravity_m_s2)
    touch = int(np.argmax(force > 0))  # the first step with contact (touching within it)
    # the 1 ms step's own error: the heel's (omega dt = 0.1) a few %, the stiff sphere's (omega dt = 0.2,
    # c dt / m = 0.2) meets its damper's c v 17 % harder in the first step than the continuous law
    tolerance = 0.05 if heel else 0.20
    assert abs(force.max() - peak) < tolerance * peak, (force.max(), peak)
    assert abs(force[touch + 9] - at_10_ms) < tolerance * at_10_ms, (force[touch + 9], at_10_ms)
    resting = MASS_KG * contact.gravity_m_s2 / k
    assert abs(np.mean(depth[-50:]) - resting) < 0.05 * resting, (np.mean(depth[-50:]), resting)


def test_the_loaded_foot_model_sinks_by_the_heels_own_spring():
    spec = preset("wilson")
    load_n = 800.0
    k, k_heel = HEEL.sphere_stiffness_n_m, HEEL.heel_stiffness_n_m
    for pitch, stiffness in ((np.radians(-10.0), k_heel), (0.0, k_heel + 7 * k)):
        np.testing.assert_allclose(loaded_stiffness(spec, [pitch], HEEL), [stiffness])
        loaded = stance_foot_offset(spec, [pitch], [load_n], contact=HEEL).ankle_offset_m[0, 2]
        unloaded = stance_foot_offset(spec, [pitch], [0.0], contact=HEEL).ankle_offset_m[0, 2]
        assert unloaded - loaded == pytest.approx(load_n / stiffness, rel=1e-9)
    # without a heel of its own the model is the spheres' alike
    np.testing.assert_allclose(loaded_stiffness(spec, [-0.2, 0.0, 0.2], ContactModel()),
                               [k, 8 * k, 3 * k], rtol=1e-6)


ROUND = replace(preset("wilson"), heel_radius_m=0.15)


def test_a_rounded_heel_keeps_its_bottom_on_the_sole_and_is_written_to_the_urdf():
    sites = sphere_sites(ROUND, "l")
    foot = [s for s in sites if not s.on_toe]
    # flat: every foot sphere's bottom on the sole plane (ankle_height_m below the ankle)
    bottoms = [s.offset_m[2] - s.radius_m for s in foot]
    np.testing.assert_allclose(bottoms, -ROUND.ankle_height_m, atol=1e-12)
    heel = next(s for s in sites if s.heel)
    assert heel.radius_m == 0.15
    assert f'<sphere radius="{heel.radius_m:.9g}"/>' in urdf_text(ROUND).split(f'<link name="{heel.link}">')[1]


@pytest.mark.parametrize("pitch_deg", [-25.0, -10.0, -3.0])
def test_the_loaded_foot_model_rolls_the_rounded_heel_without_slip(pitch_deg):
    pitch = np.radians(pitch_deg)
    foot = stance_foot_offset(ROUND, [pitch], [0.0], contact=HEEL)
    ankle = np.array([0.0, 0.0, ROUND.ankle_height_m]) + foot.ankle_offset_m[0]
    rot = pitch_matrices(np.array([pitch]))[0]
    sites = [s for s in sphere_sites(ROUND, "l") if not s.on_toe]
    heel = next(s for s in sites if s.heel)
    centre = ankle + rot @ np.array(heel.offset_m)
    # the heel touches the ground, its centre moved R per radian of roll (rolling without slip), the rest above
    assert centre[2] == pytest.approx(heel.radius_m, abs=1e-9)
    assert centre[0] == pytest.approx(heel.offset_m[0] + heel.radius_m * pitch, abs=1e-9)
    others = [ankle[2] + (rot @ np.array(s.offset_m))[2] - s.radius_m for s in sites if not s.heel]
    assert min(others) > 0.0
    # the load acts under the heel's centre: (R − r) sin θ further back than a small heel's at θ toes up
    assert foot.foot_point_m[0, 0] == pytest.approx(centre[0], abs=1e-9)


@pytest.mark.parametrize("field, value", [("heel_stiffness_n_m", -5e4), ("heel_damping_n_s_m", 0.0),
                                          ("heel_stiffness_n_m", float("nan"))])
def test_a_bad_heel_contact_is_a_clear_error(field, value):
    with pytest.raises(InputError, match=f"{field} must be a positive number or None"):
        ContactModel(**{field: value})


@pytest.mark.parametrize("radius", [0.001, 2.0, float("inf")])
def test_a_bad_heel_radius_is_a_clear_error(radius):
    with pytest.raises(InputError, match="heel_radius_m must be None or a number from sphere_radius_m"):
        replace(preset("wilson"), heel_radius_m=radius)
