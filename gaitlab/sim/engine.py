"""PyBullet as gaitlab uses it: the one module that imports it, and the one place its answer tuples are read.

:mod:`gaitlab.sim.simulator` drives the engine through ``pb``; what PyBullet returns (joint and link
state tuples, contact points, dynamics info, the mass matrix) is read here, in commented functions
that say which tuple index is what. Units as PyBullet's: SI, world frame, quaternions x, y, z, w.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _import_pybullet_quietly():
    """Import pybullet without its C banner ("pybullet build time: ...") on file descriptor 2.

    The CLI's contract is one line on stderr for an error; the banner would be a second one.
    """
    import os
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


pb = _import_pybullet_quietly()
import pybullet_data  # noqa: E402


@dataclass(frozen=True)
class StateLayout:
    """Where a body's state is in PyBullet: the indices the functions below read and set.

    ``client``, ``robot``, ``plane`` the world's ids; ``actuated`` the 12 actuated joints and
    ``all_joints`` those then the toes; ``state_links`` the body links read with ``getLinkStates``
    (the trunk too unless it is the base); ``trunk_link`` the trunk's link index (−1: it is the base,
    the free model); ``rig_joints`` the rig's x, y, z joints (empty when free); ``mount`` the rig's
    fixed mount joint (its reaction wrench) or None; ``sphere_column`` link index → sphere column of
    the log; ``motor`` the position-motor servo (its torque is read back; under ``TORQUE_CONTROL``
    PyBullet reports 0); ``trunk_com_offset_m`` (3,) the trunk's CoM in the trunk frame.
    """

    client: int
    robot: int
    plane: int
    actuated: tuple[int, ...]
    all_joints: tuple[int, ...]
    state_links: tuple[int, ...]
    trunk_link: int
    rig_joints: tuple[int, ...]
    mount: int | None
    sphere_column: dict
    motor: bool
    trunk_com_offset_m: tuple[float, float, float]

    @property
    def trunk_is_base(self) -> bool:
        return self.trunk_link == -1


def connect(gravity_m_s2: float, dt_s: float, solver_iterations: int, friction: float) -> tuple[int, int]:
    """A DIRECT world with gravity, step and solver set and the ground plane loaded: ``(client, plane)``."""
    c = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -gravity_m_s2, physicsClientId=c)
    pb.setTimeStep(dt_s, physicsClientId=c)
    pb.setPhysicsEngineParameter(numSolverIterations=solver_iterations, physicsClientId=c)
    pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
    plane = pb.loadURDF("plane.urdf", physicsClientId=c)
    pb.changeDynamics(plane, -1, lateralFriction=friction, physicsClientId=c)
    return c, plane


def configure_body(client: int, robot: int, sphere_links, contact, passive_joints, joints, links,
                   heel_links=()) -> None:
    """The contact spheres' friction, stiffness and damping (``contact``, a ContactModel; the links in
    ``heel_links`` get the heel's); PyBullet's default velocity motors off on the ``passive_joints`` (toes, rig);
    no artificial damping on any joint or link.

    Each sphere is its own link (a fixed joint to the foot or toe; ``loadURDF`` without
    ``URDF_MERGE_FIXED_LINKS`` keeps it), so each has its own contact stiffness and damping."""
    heel = set(heel_links)
    for li in sphere_links:
        pb.changeDynamics(robot, li, lateralFriction=contact.friction,
                          contactStiffness=contact.stiffness_n_m(li in heel),
                          contactDamping=contact.damping_n_s_m(li in heel), physicsClientId=client)
    pb.setJointMotorControlArray(robot, list(passive_joints), pb.VELOCITY_CONTROL, forces=[0.0] * len(passive_joints),
                                 physicsClientId=client)
    for j in list(joints) + list(passive_joints):
        pb.changeDynamics(robot, j, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=client)
    for li in [-1, *links]:
        pb.changeDynamics(robot, li, linearDamping=0, angularDamping=0, physicsClientId=client)


def name_indices(client: int, robot: int) -> tuple[dict, dict]:
    """``(joint name → joint index, link name → link index)``; the base link is −1 (indices are depth-first)."""
    joint_index, link_index = {}, {}
    link_index[pb.getBodyInfo(robot, physicsClientId=client)[0].decode()] = -1  # [0] base name
    for i in range(pb.getNumJoints(robot, physicsClientId=client)):
        info = pb.getJointInfo(robot, i, physicsClientId=client)
        joint_index[info[1].decode()] = i  # [1] joint name
        link_index[info[12].decode()] = i  # [12] child link name
    return joint_index, link_index


def contact_stiffness_and_damping(client: int, robot: int, links) -> np.ndarray:
    """(L, 2) each link's contact stiffness, N/m, and damping, N·s/m, as PyBullet has them (−1: not set)."""
    infos = [pb.getDynamicsInfo(robot, li, physicsClientId=client) for li in links]  # [8] damping, [9] stiffness
    return np.array([(i[9], i[8]) for i in infos], float)


def masses_and_inertias(client: int, robot: int, links) -> tuple[np.ndarray, np.ndarray]:
    """(L,) masses, kg, and (L, 3) local inertia diagonals, kg·m², of ``links`` as PyBullet has them."""
    infos = [pb.getDynamicsInfo(robot, li, physicsClientId=client) for li in links]  # [0] mass, [2] inertia diagonal
    return np.array([i[0] for i in infos]), np.array([i[2] for i in infos])


def inertia_about_axis_y(client: int, robot: int, links) -> np.ndarray:
    """(L,) each link's inertia about its joint's y axis (a toe's pitch axis), kg·m² (parallel-axis theorem)."""
    out = []
    for li in links:
        info = pb.getDynamicsInfo(robot, li, physicsClientId=client)  # [0] mass, [2] inertia, [3] CoM offset
        arm = np.asarray(info[3])
        out.append(info[2][1] + info[0] * float(arm @ arm))
    return np.array(out)


def joint_space_inertia(client: int, robot: int, joints, floating_base: bool) -> np.ndarray:
    """(J, J) joint-space inertia of ``joints`` in the current posture (the others held), kg·m²."""
    movable = [i for i in range(pb.getNumJoints(robot, physicsClientId=client))
               if pb.getJointInfo(robot, i, physicsClientId=client)[2] != pb.JOINT_FIXED]  # [2] joint type
    positions = [s[0] for s in pb.getJointStates(robot, movable, physicsClientId=client)]  # [0] position
    mass = np.array(pb.calculateMassMatrix(robot, positions, physicsClientId=client))
    offset = 6 if floating_base else 0  # a floating base adds its 6 DoF first
    rows = [offset + movable.index(j) for j in joints]
    return mass[np.ix_(rows, rows)]


def read_state(layout: StateLayout, log, k: int, tau: np.ndarray) -> float:
    """Fill row ``k`` of ``log`` (a SimLog) from PyBullet now; returns the deepest contact distance (m, < 0 inside).

    ``tau`` (14,) is the torque applied; under the motor servo its first 12 are NaN and the motor's
    torque is read back.
    """
    c, robot = layout.client, layout.robot
    joints = pb.getJointStates(robot, layout.all_joints, physicsClientId=c)
    # getJointStates item: [0] position, [1] velocity, [2] reaction wrench, [3] applied motor torque
    position, velocity, _, torque = zip(*joints)
    log.q_rad[k] = position
    log.qd_rad_s[k] = velocity
    log.torque_nm[k] = tau
    if layout.motor:
        log.torque_nm[k, :12] = torque[:12]
    links = pb.getLinkStates(robot, layout.state_links, computeLinkVelocity=1, computeForwardKinematics=1,
                             physicsClientId=c)
    # getLinkStates item: [0] CoM position, [1] CoM-frame orientation (x,y,z,w), [4] link frame position,
    # [5] link frame orientation, [6] CoM linear velocity, [7] angular velocity; all in world.
    com, orientation, _, _, frame, _, linear, angular = zip(*links)
    first = 0
    if layout.trunk_is_base:
        pos, orn = pb.getBasePositionAndOrientation(robot, physicsClientId=c)  # CoM frame of the base
        lin, ang = pb.getBaseVelocity(robot, physicsClientId=c)
        log.link_com_position_in_world_m[k, 0] = pos
        log.link_orientation_xyzw[k, 0] = orn
        log.link_com_velocity_in_world_m_s[k, 0] = lin
        log.link_angular_velocity_in_world_rad_s[k, 0] = ang
        first = 1
    log.link_com_position_in_world_m[k, first:] = com
    log.link_orientation_xyzw[k, first:] = orientation
    log.link_frame_position_in_world_m[k, first:] = frame
    log.link_com_velocity_in_world_m_s[k, first:] = linear
    log.link_angular_velocity_in_world_rad_s[k, first:] = angular
    if layout.mount is not None:
        # Reaction wrench of the fixed rig_mount joint: [2] of getJointState = (Fx, Fy, Fz, Mx, My, Mz)
        # in the joint frame, which stays parallel to the world because the rig holds the trunk upright.
        wrench = pb.getJointState(robot, layout.mount, physicsClientId=c)[2]
        log.rig_force_n[k] = wrench[:3]
        log.rig_moment_nm[k] = wrench[3:]
    return read_contacts(pb.getContactPoints(bodyA=robot, bodyB=layout.plane, physicsClientId=c),
                         layout.sphere_column, log, k)


def set_joint_positions(layout: StateLayout, q_actuated_rad, toe_rad: float) -> None:
    """The 12 actuated joints at ``q_actuated_rad`` and both toes at ``toe_rad``, at rest."""
    for j, v in zip(layout.actuated, q_actuated_rad):
        pb.resetJointState(layout.robot, j, float(v), 0.0, physicsClientId=layout.client)
    for j in layout.all_joints[len(layout.actuated):]:
        pb.resetJointState(layout.robot, j, float(toe_rad), 0.0, physicsClientId=layout.client)


def place_trunk(layout: StateLayout, origin_in_world_m) -> None:
    """The trunk frame's origin at ``origin_in_world_m`` (3,), upright and at rest (the rig's joints, or the base)."""
    c = layout.client
    if layout.rig_joints:
        for j, v in zip(layout.rig_joints, origin_in_world_m):
            pb.resetJointState(layout.robot, j, float(v), 0.0, physicsClientId=c)
    else:  # the base's position is its CoM's (the URDF origin is not the base frame in PyBullet)
        com = np.asarray(origin_in_world_m, float) + layout.trunk_com_offset_m
        pb.resetBasePositionAndOrientation(layout.robot, com.tolist(), [0, 0, 0, 1], physicsClientId=c)
        pb.resetBaseVelocity(layout.robot, [0, 0, 0], [0, 0, 0], physicsClientId=c)


def set_velocities(layout: StateLayout, qd_actuated_rad_s, trunk_velocity_in_world_m_s) -> None:
    """The actuated joints' and the trunk's velocities set, positions kept."""
    c, robot = layout.client, layout.robot
    for j, v in zip(layout.actuated, qd_actuated_rad_s):
        pb.resetJointState(robot, j, pb.getJointState(robot, j, physicsClientId=c)[0], float(v), physicsClientId=c)
    v = [float(x) for x in trunk_velocity_in_world_m_s]
    if layout.rig_joints:
        for j, value in zip(layout.rig_joints, v):
            pb.resetJointState(robot, j, pb.getJointState(robot, j, physicsClientId=c)[0], value, physicsClientId=c)
    else:
        pb.resetBaseVelocity(robot, v, [0.0, 0.0, 0.0], physicsClientId=c)


def trunk_com_position(layout: StateLayout) -> np.ndarray:
    """(3,) the trunk's CoM now, m."""
    c = layout.client
    if layout.trunk_is_base:
        return np.array(pb.getBasePositionAndOrientation(layout.robot, physicsClientId=c)[0])
    return np.array(pb.getLinkState(layout.robot, layout.trunk_link, computeForwardKinematics=1,
                                    physicsClientId=c)[0])  # [0] CoM position


def trunk_origin(layout: StateLayout) -> np.ndarray:
    """(3,) the trunk frame's origin (the pelvis centre) now, m."""
    from scipy.spatial.transform import Rotation
    c = layout.client
    if layout.trunk_is_base:
        pos, orn = pb.getBasePositionAndOrientation(layout.robot, physicsClientId=c)
        return np.array(pos) - Rotation.from_quat(np.array(orn)).apply(layout.trunk_com_offset_m)
    return np.array(pb.getLinkState(layout.robot, layout.trunk_link, computeForwardKinematics=1,
                                    physicsClientId=c)[4])  # [4] link frame position


def link_positions(layout: StateLayout, links, *, frames: bool) -> np.ndarray:
    """(L, 3) the links' frame origins (``frames``) or CoMs now, m (the base's CoM for index −1)."""
    c = layout.client
    rows = [li for li in links if li != -1]
    states = pb.getLinkStates(layout.robot, rows, computeForwardKinematics=1, physicsClientId=c) if rows else []
    found = iter([s[4] if frames else s[0] for s in states])  # [0] CoM position, [4] link frame position
    base = pb.getBasePositionAndOrientation(layout.robot, physicsClientId=c)[0] if -1 in links else None
    return np.array([base if li == -1 else next(found) for li in links], float)


def read_contacts(points, sphere_column: dict, log, k: int) -> float:
    """Sum PyBullet contact points per sphere into row ``k``; return the deepest distance (m, < 0 inside).

    getContactPoints item: [3] linkIndexA, [6] positionOnB (on the ground), [8] distance, [9] normalForce,
    [10] lateralFriction1, [11] lateralFrictionDir1, [12] lateralFriction2, [13] lateralFrictionDir2.
    Points inside the contact margin carry zero force and are skipped. The normal force acts on
    the robot along +z; the friction stored is the ground's force on the robot (checked in
    tests/test_sim.py against a known push).
    """
    n = len(log.sphere_names)
    force, mx, my, mz, fx, fy = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    deepest = 0.0
    for pt in points:  # plain Python floats: numpy element access would cost more than the sums
        f = pt[9]
        if pt[8] < deepest:
            deepest = pt[8]
        col = sphere_column.get(pt[3])
        if col is None or f <= 0.0:
            continue
        force[col] += f
        pos = pt[6]
        mx[col] += f * pos[0]
        my[col] += f * pos[1]
        mz[col] += f * pos[2]
        d1, d2 = pt[11], pt[13]
        # PyBullet's lateral friction is the force on B (the ground): the robot gets its opposite.
        fx[col] -= pt[10] * d1[0] + pt[12] * d2[0]
        fy[col] -= pt[10] * d1[1] + pt[12] * d2[1]
    log.sphere_normal_force_n[k] = force
    log.sphere_friction_force_n[k, :, 0] = fx
    log.sphere_friction_force_n[k, :, 1] = fy
    loaded = [i for i in range(n) if force[i] > 0.0]
    if loaded:
        inv = [1.0 / force[i] for i in loaded]
        log.sphere_contact_position_in_world_m[k, loaded] = [
            (mx[i] * w, my[i] * w, mz[i] * w) for i, w in zip(loaded, inv)]
    return deepest


__all__ = ["StateLayout", "configure_body", "connect", "contact_stiffness_and_damping", "inertia_about_axis_y",
           "joint_space_inertia", "link_positions",
           "masses_and_inertias", "name_indices", "pb", "place_trunk", "read_contacts", "read_state",
           "set_joint_positions",
           "set_velocities", "trunk_com_position", "trunk_origin"]
