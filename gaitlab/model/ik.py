"""Leg kinematics of Wilson: forward kinematics, closed-form inverse kinematics, whole-body CoM.

The chain of one leg (``side`` "l" or "r") in the trunk frame, as in the URDF::

    trunk --(0, ±hip_width/2, 0)--> hip_yaw --> hip_roll --> hip_pitch   (all at the hip centre)
          --(0, 0, -thigh)--> knee --(0, 0, -shank)--> ankle_pitch --> ankle_roll = foot frame

Joint axes come from :func:`gaitlab.model.body.joint_axis` (clinical signs, mirrored
left/right). Writing each joint as a rotation about a *positive* base axis by the
"geometric" angle ``sign * q`` the chain is ``Rz(psi) Rx(phi) Ry(beta) Ry(kappa) Ry(alpha)
Rx(gamma)`` (yaw, roll, pitch, knee, ankle pitch, ankle roll).

Inverse kinematics follows Ali et al. (2010/2015), thesis eqs. 30–43, written for this
chain: the foot pose is inverted, ``r = -R_foot^T p`` is the hip centre in the foot frame
(Ali's ``p'``), and it gives the three distal joints in closed form (Ali's θ4–θ6: knee from
the squared distance, eq. 35; ankle roll and ankle pitch from the direction of ``r``,
eqs. 40–41); the three hip joints (Ali's θ1–θ3) then follow from the remaining rotation
``Rz Rx Ry = R_foot Ry(-(kappa+alpha)) Rx(-gamma)`` (inverse-transform method, eqs. 41–43).
The left leg differs only by the hip offset sign (Ali's ``l_L1 -> -l_L1``) and the mirrored
axes. The branch returned is the one with the knee bent forward (knee flexion ≥ 0) and hip
roll, ankle roll in (-90°, 90°); every pose within the joint limits has exactly this branch.

Foot pose convention: the pose of the ``<side>_foot`` link frame, whose origin is the
ANKLE CENTRE (where the ankle axes cross). The sole point is ``ankle_height_m`` below it
along the foot's -z (:func:`sole_from_ankle`). Units: metres, radians. All functions are
vectorised over leading axes.

The forward kinematics and whole-body CoM here are the walk planner's vectorised fast path;
their geometry (joint origins, link CoMs, sphere masses) comes from
:mod:`gaitlab.model.geometry`, and ``tests/test_ik.py`` checks both against the body model
(:class:`gaitlab.model.dynamics.BodyModel`, pinocchio on the URDF) to 1e-9 m on random
postures. Checks of a plan's IK use the body model, not these.
"""

from __future__ import annotations

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model.body import LEG_JOINTS, SIDES, BodySpec, joint_axis, joint_limits_rad
from gaitlab.model.geometry import joint_origins_m, link_coms_m, lumped_link_inertials
from gaitlab.rotations import compose, rotate

# Link frames returned by :func:`leg_link_frames`: :data:`gaitlab.model.geometry.LEG_LINKS` (chain order).

_BASE_AXIS = ("z", "x", "y", "y", "y", "x")  # base axis of each LEG_JOINTS entry
_TOL = 1e-12


def _axis_signs(side: str) -> np.ndarray:
    """Sign s_j with ``joint_axis(side, j) = s_j * e_base`` for the six leg joints."""
    signs = []
    for joint, base in zip(LEG_JOINTS, _BASE_AXIS):
        axis = np.asarray(joint_axis(side, joint), dtype=float)
        k = "xyz".index(base)
        if abs(abs(axis[k]) - 1.0) > 1e-12 or np.count_nonzero(axis) != 1:
            raise InputError(f"ik: joint {side}_{joint} axis {tuple(axis)} is not ±{base}; the closed form needs it")
        signs.append(axis[k])
    return np.array(signs)


def _turn(rotation: np.ndarray, axis, angle_rad) -> np.ndarray:
    """``rotation @ R(axis, angle)`` for ``axis`` ± a base axis (…, 3, 3): two columns mixed by cos and sin
    (the same product as :func:`gaitlab.rotations.compose` with :func:`gaitlab.rotations.axis_matrices`, to
    rounding, without forming the rotations)."""
    axis = np.asarray(axis, float)
    i = int(np.argmax(np.abs(axis)))
    angle = np.asarray(angle_rad, float) * axis[i]
    j, k = (i + 1) % 3, (i + 2) % 3
    out = np.array(np.broadcast_to(rotation, np.broadcast_shapes(np.shape(rotation), angle.shape + (3, 3))))
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    col_j, col_k = out[..., :, j].copy(), out[..., :, k].copy()
    out[..., :, j] = c * col_j + s * col_k
    out[..., :, k] = c * col_k - s * col_j
    return out


def _side_index(side: str) -> str:
    if side not in SIDES:
        raise InputError(f"ik: side must be 'l' or 'r', got {side!r}")
    return side


def sole_from_ankle(spec: BodySpec, position_ankle_in_world_m, rotation_foot_in_world) -> np.ndarray:
    """Sole point (m): ``ankle_height_m`` below the ankle centre along the foot's -z."""
    offset = np.array([0.0, 0.0, -spec.ankle_height_m])
    return np.asarray(position_ankle_in_world_m, float) + rotate(np.asarray(rotation_foot_in_world, float), offset)


def ankle_from_sole(spec: BodySpec, position_sole_in_world_m, rotation_foot_in_world) -> np.ndarray:
    """Ankle centre (m) from the sole point: the inverse of :func:`sole_from_ankle`."""
    offset = np.array([0.0, 0.0, spec.ankle_height_m])
    return np.asarray(position_sole_in_world_m, float) + rotate(np.asarray(rotation_foot_in_world, float), offset)


def leg_link_frames(spec: BodySpec, side: str, q_leg_rad, position_trunk_in_world_m,
                    rotation_trunk_in_world, toe_rad=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of one leg: the URDF link frames of :data:`LEG_LINKS`.

    Parameters
    ----------
    spec : body specification (lengths in m).
    side : "l" or "r".
    q_leg_rad : (..., 6) angles in LEG_JOINTS order, rad, clinical signs.
    position_trunk_in_world_m : (..., 3) trunk frame origin (pelvis centre), m.
    rotation_trunk_in_world : (..., 3, 3) trunk orientation.
    toe_rad : (...) passive toe angle, rad (0 = flat).

    Returns
    -------
    positions : (..., 7, 3) link frame origins in the world, m.
    rotations : (..., 7, 3, 3) link orientations in the world.
    """
    positions, rotations = zip(*_chain_frames(spec, side, q_leg_rad, position_trunk_in_world_m,
                                              rotation_trunk_in_world, toe_rad))
    return np.stack(positions, axis=-2), np.stack(rotations, axis=-3)


def _chain_frames(spec: BodySpec, side: str, q_leg_rad, position_trunk_in_world_m, rotation_trunk_in_world,
                  toe_rad=0.0, links: int = 7):
    """The first ``links`` link frames of :func:`leg_link_frames`, one ``(position, rotation)`` at a time."""
    side = _side_index(side)
    q = np.asarray(q_leg_rad, dtype=float)
    p = np.broadcast_to(np.asarray(position_trunk_in_world_m, float), q.shape[:-1] + (3,))
    rot = np.broadcast_to(np.asarray(rotation_trunk_in_world, float), q.shape[:-1] + (3, 3))
    offsets = joint_origins_m(spec, side)  # joint origin in the parent frame
    for k, joint in enumerate(LEG_JOINTS[:links]):
        p = p + rotate(rot, np.array(offsets[joint]))
        rot = _turn(rot, joint_axis(side, joint), q[..., k])
        yield p, rot
    if links > len(LEG_JOINTS):
        toe = np.broadcast_to(np.asarray(toe_rad, float), q.shape[:-1])
        yield p + rotate(rot, np.array(offsets["toe"])), _turn(rot, joint_axis(side, "toe"), toe)


def foot_pose(spec: BodySpec, side: str, q_leg_rad, position_trunk_in_world_m,
              rotation_trunk_in_world) -> tuple[np.ndarray, np.ndarray]:
    """Ankle-centre position (..., 3) m and foot rotation (..., 3, 3) in the world (the chain to the foot
    only: no stack of every link)."""
    for position, rotation in _chain_frames(spec, side, q_leg_rad, position_trunk_in_world_m,
                                            rotation_trunk_in_world, links=len(LEG_JOINTS)):
        pass
    return position, rotation


def leg_ik(spec: BodySpec, side: str, position_trunk_in_world_m, rotation_trunk_in_world,
           position_ankle_in_world_m, rotation_foot_in_world, check_limits: bool = True) -> np.ndarray:
    """Closed-form inverse kinematics of one leg (Ali et al., thesis eqs. 30–43).

    Parameters
    ----------
    spec : body specification (lengths in m).
    side : "l" or "r".
    position_trunk_in_world_m, rotation_trunk_in_world : (..., 3), (..., 3, 3) trunk pose.
    position_ankle_in_world_m, rotation_foot_in_world : (..., 3), (..., 3, 3) pose of the
        ``<side>_foot`` frame (origin at the ankle centre, not the sole).
    check_limits : also reject solutions outside :func:`joint_limits_rad` (all six joints).

    Returns
    -------
    (..., 6) joint angles in LEG_JOINTS order, rad, clinical signs, knee flexion ≥ 0.

    Raises
    ------
    InputError : the ankle is beyond full extension (hip–ankle distance > thigh + shank) or
        closer than |thigh - shank|, or (``check_limits``) a joint leaves its limits.
    """
    side = _side_index(side)
    signs = _axis_signs(side)
    p_t = np.asarray(position_trunk_in_world_m, float)
    r_t = np.asarray(rotation_trunk_in_world, float)
    p_f = np.asarray(position_ankle_in_world_m, float)
    r_f = np.asarray(rotation_foot_in_world, float)
    r_t_inv = np.swapaxes(r_t, -1, -2)
    hip = p_t + rotate(r_t, np.array([0.0, spec.hip_y_m(side), 0.0]))
    if r_t.shape == (3, 3) and np.array_equal(r_t, np.eye(3)):  # trunk upright: the products are the identity's
        rot, p = r_f, p_f - hip
    else:
        rot = compose(r_t_inv, r_f)  # foot in the trunk frame
        p = rotate(r_t_inv, p_f - hip)  # ankle relative to the hip centre, trunk frame
    r = -rotate(np.swapaxes(rot, -1, -2), p)  # hip centre in the foot frame (Ali's p')
    l1, l2 = spec.thigh_length_m, spec.shank_length_m

    dist = np.linalg.norm(r, axis=-1)
    cos_knee = (dist**2 - l1**2 - l2**2) / (2 * l1 * l2)
    if np.any(cos_knee > 1 + _TOL) or np.any(cos_knee < -1 - _TOL) or not np.all(np.isfinite(cos_knee)):
        invalid = ~((cos_knee <= 1 + _TOL) & (cos_knee >= -1 - _TOL))
        bad = float(np.max(np.where(invalid, dist, -np.inf)))
        raise InputError(f"ik ({side} leg): hip–ankle distance {bad:.4f} m is beyond full extension "
                         f"{l1 + l2:.4f} m (or below {abs(l1 - l2):.4f} m); lower the trunk or shorten the step")
    kappa = np.arccos(np.clip(cos_knee, -1.0, 1.0))  # knee, forward-bending branch

    gamma = np.arctan2(r[..., 1], r[..., 2])  # ankle roll, branch (-pi/2, pi/2]
    gamma = np.where(gamma > np.pi / 2, gamma - np.pi, np.where(gamma <= -np.pi / 2, gamma + np.pi, gamma))
    u_x = r[..., 0]
    u_z = r[..., 1] * np.sin(gamma) + r[..., 2] * np.cos(gamma)
    v_x = -l1 * np.sin(kappa)
    v_z = l1 * np.cos(kappa) + l2
    alpha = np.angle(np.exp(1j * (np.arctan2(v_x, v_z) - np.arctan2(u_x, u_z))))  # ankle pitch

    # Hip: Rz(psi) Rx(phi) Ry(beta) = R_foot Rx(-gamma) Ry(-(kappa + alpha)).
    m = _turn(_turn(rot, (1.0, 0.0, 0.0), -gamma), (0.0, 1.0, 0.0), -(kappa + alpha))
    phi = np.arctan2(m[..., 2, 1], np.hypot(m[..., 2, 0], m[..., 2, 2]))
    beta = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    psi = np.arctan2(-m[..., 0, 1], m[..., 1, 1])

    q = np.stack([psi, phi, beta, kappa, alpha, gamma], axis=-1) / signs
    if check_limits:
        check_joint_limits(side, q)
    return q


def check_joint_limits(side: str, q_leg_rad) -> None:
    """Raise InputError if any of the six angles (..., 6) leaves its joint limit (rad)."""
    q = np.asarray(q_leg_rad, float)
    for k, joint in enumerate(LEG_JOINTS):
        lo, hi = joint_limits_rad(joint)
        values = q[..., k]
        if np.any(values < lo - 1e-9) or np.any(values > hi + 1e-9):
            worst = values.min() if np.any(values < lo - 1e-9) else values.max()
            raise InputError(f"ik ({side} leg): {side}_{joint} needs {np.degrees(worst):.1f} deg, outside its "
                             f"limits [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg; change the step parameters")


def whole_body_com_in_world(spec: BodySpec, q_rad, position_trunk_in_world_m, rotation_trunk_in_world,
                            toe_rad=0.0) -> np.ndarray:
    """Whole-body CoM (..., 3) m from the 12 angles (..., 12) in ACTUATED_JOINTS order (rad).

    ``toe_rad``: one toe angle for both feet (...), or (..., 2) per foot [left, right], rad.
    """
    q = np.asarray(q_rad, float)
    p_t = np.broadcast_to(np.asarray(position_trunk_in_world_m, float), q.shape[:-1] + (3,))
    r_t = np.broadcast_to(np.asarray(rotation_trunk_in_world, float), q.shape[:-1] + (3, 3))
    total = spec.trunk_mass_kg * (p_t + rotate(r_t, np.array(link_coms_m(spec)["trunk"])))
    mass = spec.trunk_mass_kg
    toe = np.asarray(toe_rad, float)
    per_foot = toe.ndim == q.ndim and toe.shape[-1:] == (2,)
    for k, side in enumerate(SIDES):
        positions, rotations = leg_link_frames(spec, side, q[..., 6 * k:6 * k + 6], p_t, r_t,
                                               toe[..., k] if per_foot else toe)
        masses, coms = lumped_link_inertials(spec, side)
        world = positions + np.einsum("...lij,lj->...li", rotations, coms)
        total = total + np.einsum("l,...li->...i", masses, world)
        mass += masses.sum()
    return total / mass
