"""The servo's feed-forward: the ground forces a planned motion implies, and the joint torques it needs.

For a :class:`gaitlab.motion.retarget.pipeline.ReplayPlan` (joint angles, toe angles and trunk path
on the rig), :func:`feedforward`

1. takes the whole-body CoM of the planned configurations (pinocchio) and the ground
   force that moves it, ``F = M (c̈ + g)`` (zero in a flight phase);
2. shares its vertical part between the feet by the plan's load share, places each foot's
   part where the loaded foot carries it (:func:`gaitlab.model.foot_contact.stance_foot_offset`:
   the heel sphere on the heel rocker, heel → metatarsals on a flat foot, the toe link's
   spheres and the metatarsals on the toe rocker, split by what the passive toe's spring
   holds) and points it from there towards the CoM (each leg a strut; for a balanced plan
   the feet then sum to ``F`` exactly), sharing by load whatever horizontal force the CoM
   needs beyond that;
3. solves inverse dynamics (recursive Newton–Euler, :meth:`gaitlab.model.dynamics.BodyModel.inverse_dynamics`)
   of the rig-held body moving as planned under those forces: the 12 joint torques are the
   feed-forward; the rig joints' forces are what the rig would have to add (≈ 0, since
   ``F`` comes from the same CoM) and the toes' the difference between the planned toe
   and its spring.

All of it runs once, before the simulation; the servo adds the feed-forward of each step.
Units: N, N·m, m, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.model.body import SIDES, BodySpec
from gaitlab.model.contact import ContactModel
from gaitlab.model.dynamics import CHUNK_SAMPLES, BodyModel, ContactForce
from gaitlab.model.geometry import link_coms_m
from gaitlab.motion.ground_reaction import LOADED_N, ReactionModel, cop_step_on_sole, planned_reaction
from gaitlab.motion.retarget.pipeline import ReplayPlan


@dataclass(frozen=True)
class FeedForward:
    """Planned dynamics of a replay.

    Attributes
    ----------
    tau_nm : (N, 12) feed-forward joint torques, N·m (ACTUATED_JOINTS order).
    qd_rad_s : (N, 12) planned joint velocities, rad/s.
    trunk_velocity_in_world_m_s : (N, 3) planned trunk velocity, m/s.
    com_in_world_m : (N, 3) planned whole-body CoM, m.
    foot_force_in_world_n : (N, 2, 3) planned ground force on each foot [left, right], N.
    cop_in_world_m : (N, 2, 3) where it acts (force-weighted over the foot and toe links), m.
    rig_force_n : (N, 3) force the rig would have to supply, N (≈ 0 when consistent).
    toe_spring_mismatch_nm : (N, 2) planned toe torque minus the toe spring's, N·m.
    trunk_com_in_world_m, trunk_com_velocity_in_world_m_s : (N, 3) the trunk's own CoM path, m, m/s.
    trunk_force_jacobian_t : (N, 12, 3) joint torques of the stance legs per newton pushed on the
        trunk against the ground (each leg weighted by its load share), m.
    leg_force_jacobian_t : (N, 12, 3) per leg (its 6 rows), the joint torques that add a ground reaction of one
        newton (world axes) at its foot's planned centre of pressure, the trunk held: ``−Jᵀ`` of that point,
        not weighted by load (the load-share feedback, :class:`gaitlab.sim.feedback.LoadShareFeedback`), m.
    free_moment_in_world_nm : (N, 2, 3) the friction couple each foot adds about the vertical, N·m.
    frame_moment_nm : (N, 3) the moment the frame would still hold under the planned forces (world axes,
        about the trunk origin), N·m, or None when no free-flying model was given.
    """

    tau_nm: np.ndarray
    qd_rad_s: np.ndarray
    trunk_velocity_in_world_m_s: np.ndarray
    com_in_world_m: np.ndarray
    foot_force_in_world_n: np.ndarray
    cop_in_world_m: np.ndarray
    rig_force_n: np.ndarray
    toe_spring_mismatch_nm: np.ndarray
    trunk_com_in_world_m: np.ndarray
    trunk_com_velocity_in_world_m_s: np.ndarray
    trunk_force_jacobian_t: np.ndarray
    leg_force_jacobian_t: np.ndarray | None = None
    free_moment_in_world_nm: np.ndarray | None = None
    frame_moment_nm: np.ndarray | None = None

    def window(self, start: int, stop: int) -> "FeedForward":
        """The samples ``[start, stop)`` (with :meth:`ReplayPlan.window`: a feed-forward computed on
        the padded plan, so that its smoothing and derivatives have no ends where it is used)."""
        return FeedForward(**{name: None if getattr(self, name) is None else getattr(self, name)[start:stop]
                              for name in self.__dataclass_fields__})


#: Zero-phase low-pass of the planned motion before it is differentiated for the feed-forward, Hz.
SMOOTHING_HZ = 12.0
#: The frame's roll and pitch residual moves the centres of pressure by at most this, m.
MAX_COP_SHIFT_M = 0.02


def _smooth(x: np.ndarray, dt_s: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt
    if len(x) < 16:
        return np.asarray(x, float)
    sos = butter(2, SMOOTHING_HZ, fs=1.0 / dt_s, output="sos")
    return sosfiltfilt(sos, x, axis=0, padlen=min(len(x) - 1, int(3.0 / (SMOOTHING_HZ * dt_s))))


def planned_com(model: BodyModel, q_rad: np.ndarray, toe_rad: np.ndarray, trunk_in_world_m: np.ndarray) -> np.ndarray:
    """(N, 3) whole-body CoM of planned configurations (trunk upright), m."""
    return model.com_in_world_m(model.configuration(np.hstack([q_rad, toe_rad]), trunk_in_world_m))


def planned_spin(model: BodyModel, q_rad: np.ndarray, toe_rad: np.ndarray, trunk_in_world_m: np.ndarray,
                 dt_s: float) -> np.ndarray:
    """(N, 3) rate of the body's angular momentum about its CoM, ``L̇`` (world axes, N·m), of a planned motion
    with the trunk upright, smoothed as the feed-forward smooths it (:data:`SMOOTHING_HZ`).

    ``model`` is the free-flyer model (``rig=False``): RNEA without contacts gives the wrench at the trunk's
    origin ``o`` that would move the body so, ``(f, n)`` with ``f = M (c̈ + g)``; about the CoM
    ``L̇ = n − (c − o) × f``. It depends on the limbs' motion only (a common acceleration of every
    link has no moment about the CoM).
    """
    joints = _smooth(np.hstack([q_rad, toe_rad]), dt_s)
    trunk = _smooth(np.asarray(trunk_in_world_m, float), dt_s)
    joints_d = np.gradient(joints, dt_s, axis=0)
    trunk_d = np.gradient(trunk, dt_s, axis=0)
    configurations = model.configuration(joints, trunk)
    wrench = model.base_forces(model.inverse_dynamics(configurations, model.velocity(joints_d, trunk_d),
                                                      model.velocity(np.gradient(joints_d, dt_s, axis=0),
                                                                     np.gradient(trunk_d, dt_s, axis=0))))
    com = model.com_in_world_m(configurations)
    return wrench[:, 3:] - np.cross(com - trunk, wrench[:, :3])


def lowpass(x: np.ndarray, dt_s: float, cutoff_hz: float) -> np.ndarray:
    """``x`` (N, ...) through a zero-phase 2nd-order Butterworth low-pass at ``cutoff_hz`` (along axis 0)."""
    from scipy.signal import butter, sosfiltfilt
    if len(x) < 16:
        return np.asarray(x, float)
    sos = butter(2, cutoff_hz, fs=1.0 / dt_s, output="sos")
    return sosfiltfilt(sos, x, axis=0, padlen=min(len(x) - 1, int(3.0 / (cutoff_hz * dt_s))))


def feedforward(plan: ReplayPlan, spec: BodySpec, model: BodyModel, *, contact: ContactModel,
                free_model: BodyModel | None = None, correction_lowpass_hz: float | None = None,
                person_com_m: np.ndarray | None = None, reaction_model: ReactionModel = ReactionModel()) -> FeedForward:
    """Ground forces and feed-forward torques of a replay plan (module docstring).

    Parameters
    ----------
    plan : the retargeted replay.
    spec : Wilson's body.
    model : the rig model (:class:`BodyModel` with ``rig=True``).
    contact : the simulator's ground contact (sphere and toe springs, g).
    free_model : the same body free-flying (``rig=False``), or None: with it, the moment the frame would
        still have to hold is computed and handed to the stance feet (step 3 of the module docstring).
    correction_lowpass_hz : None, or the motion is the source's (``plan.source_q_rad``, at :data:`SMOOTHING_HZ`)
        plus the retarget's change of it low-passed at this (module docstring).
    person_com_m : (N, 3) the CoM path the ground moves (the person's, on the subject's own body), or None: the
        plan's own.
    reaction_model : how the ground reaction is made (:class:`gaitlab.motion.ground_reaction.ReactionModel`).
    """
    toe_stiffness_nm_rad = contact.toe_stiffness_nm_rad
    dt = plan.dt_s
    n = len(plan.time_s)
    # the motion the feed-forward is made for: the plan low-passed at SMOOTHING_HZ (zero phase), so a
    # few-millisecond transient of the plan (a toe springing straight as it unloads) is left to the
    # servo's feedback instead of asking the feed-forward for its accelerations
    joints = _smooth(np.hstack([plan.q_rad, plan.toe_rad]), dt)
    if correction_lowpass_hz is not None:  # the source's own motion, and the retarget's change of it slowly
        change = np.hstack([plan.q_rad - plan.source_q_rad, np.zeros((n, 2))])
        joints = joints - _smooth(change, dt) + lowpass(change, dt, correction_lowpass_hz)
    joints_d = np.gradient(joints, dt, axis=0)
    joints_dd = np.gradient(joints_d, dt, axis=0)
    trunk = _smooth(plan.trunk_position_in_world_m, dt)
    trunk_d = np.gradient(trunk, dt, axis=0)
    trunk_dd = np.gradient(trunk_d, dt, axis=0)
    configurations = model.configuration(joints, trunk)
    com = model.com_in_world_m(configurations)
    moved = com if person_com_m is None else _smooth(np.asarray(person_com_m, float), dt)
    reaction = planned_reaction(plan, spec, moved,
                                model.body_mass_kg, contact=contact, model=reaction_model)
    total, forces = reaction.total_n, reaction.force_n
    feet = [(reaction.foot_point_m[:, k], reaction.toe_point_m[:, k]) for k in range(len(SIDES))]
    foot_share = [reaction.foot_share[:, k, None] for k in range(len(SIDES))]
    cops = reaction.cop_m
    velocity, acceleration = model.velocity(joints_d, trunk_d), model.velocity(joints_dd, trunk_dd)
    shift, couple = np.zeros((n, 2, 3)), np.zeros((n, 2, 3))

    def contacts_of(shift, couple):
        out = []
        for k, side in enumerate(SIDES):
            out.append(ContactForce(f"{side}_foot", feet[k][0] + shift[:, k], foot_share[k] * forces[:, k],
                                    foot_share[k] * couple[:, k]))
            out.append(ContactForce(f"{side}_toe_link", feet[k][1] + shift[:, k], (1.0 - foot_share[k]) * forces[:, k],
                                    (1.0 - foot_share[k]) * couple[:, k]))
        return tuple(out)

    frame = None
    if free_model is not None:
        free_configurations = free_model.configuration(joints, trunk)
        free_velocity = free_model.velocity(joints_d, trunk_d)
        free_acceleration = free_model.velocity(joints_dd, trunk_dd)

        def frame_moment(shift, couple):
            wrench = free_model.base_forces(free_model.inverse_dynamics(free_configurations, free_velocity,
                                                                        free_acceleration, contacts_of(shift, couple)))
            return wrench[:, 3:]  # trunk upright: its axes are the world's

        # what the frame would still hold: its yaw becomes the stance feet's friction couple (by load), its
        # roll and pitch a shift of both centres of pressure (m / F_z), bounded to stay on the foot
        residual = frame_moment(shift, couple)
        loaded = total[:, 2] > LOADED_N
        fz = np.maximum(total[:, 2], LOADED_N)
        step = np.column_stack([-residual[:, 1] / fz, residual[:, 0] / fz]) * loaded[:, None]
        shift = cop_step_on_sole(plan, spec, cops, np.clip(step, -MAX_COP_SHIFT_M, MAX_COP_SHIFT_M))
        residual = frame_moment(shift, couple)  # the shift moves the horizontal forces' yaw moment too
        couple[:, :, 2] = np.where(loaded[:, None], plan.load_share * residual[:, 2:3], 0.0)
        frame = frame_moment(shift, couple)
    contacts = contacts_of(shift, couple)
    cops = cops + shift
    generalized = model.inverse_dynamics(configurations, velocity, acceleration, contacts)
    toe_torque = model.toe_torques(generalized)
    spring = -toe_stiffness_nm_rad * plan.toe_rad
    # a force F on the trunk, pushed by a planted leg against the ground at its centre of pressure:
    # τ = −(∂p_cop/∂q)ᵀ F (the ankle then holds the moment the force has about it)
    del velocity, acceleration  # (the memory of a long trial: the Jacobians next are the largest arrays)
    leg_jacobian_t = np.zeros((n, 12, 3))
    for start in range(0, n, CHUNK_SAMPLES):  # in chunks: the (N, 2, 3, 14) Jacobians never whole
        rows = slice(start, start + CHUNK_SAMPLES)
        jac = model.point_jacobians(configurations[rows], tuple(f"{s}_foot" for s in SIDES), cops[rows])
        for k in range(len(SIDES)):
            leg = slice(6 * k, 6 * k + 6)
            leg_jacobian_t[rows, leg, :] = -np.swapaxes(jac[:, k, :, leg], 1, 2)
    jacobian_t = np.repeat(plan.load_share, 6, axis=1)[:, :, None] * leg_jacobian_t
    trunk_com = trunk + np.array(link_coms_m(spec)["trunk"])
    return FeedForward(tau_nm=model.joint_torques(generalized), qd_rad_s=np.gradient(plan.q_rad, dt, axis=0),
                       trunk_velocity_in_world_m_s=trunk_d, com_in_world_m=com, foot_force_in_world_n=forces,
                       cop_in_world_m=cops, rig_force_n=model.base_forces(generalized),
                       toe_spring_mismatch_nm=toe_torque - spring, trunk_com_in_world_m=trunk_com,
                       trunk_com_velocity_in_world_m_s=trunk_d, trunk_force_jacobian_t=jacobian_t,
                       leg_force_jacobian_t=leg_jacobian_t, free_moment_in_world_nm=couple, frame_moment_nm=frame)


def leg_moment_jacobian_t(model: BodyModel, q_rad: np.ndarray, trunk_in_world_m: np.ndarray) -> np.ndarray:
    """(N, 12, 3) per leg (its 6 rows) the joint torques that add a ground reaction *couple* of 1 N·m (world axes)
    on its foot, the trunk held: ``−J_ωᵀ`` of the foot's angular velocity (the moment's sibling of
    :attr:`FeedForward.leg_force_jacobian_t`, for :mod:`gaitlab.sim.frame_unload`). A couple works only through
    the foot's rotation, so no point of the sole enters, and the leg passes it on to the trunk unchanged.
    ``q_rad`` (N, 12) planned angles (toes 0), ``trunk_in_world_m`` (N, 3), ``model`` the rig model."""
    jac = model.spatial_jacobians(model.configuration(q_rad, trunk_in_world_m), tuple(f"{s}_foot" for s in SIDES))
    return np.concatenate([-np.swapaxes(jac[:, k, 3:, 6 * k:6 * k + 6], 1, 2) for k in range(len(SIDES))], axis=1)


def standing_feedforward(model: BodyModel, spec: BodySpec, q_rad: np.ndarray, trunk_in_world_m: np.ndarray,
                         contact: ContactModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint torques (12,) N·m that hold a posture standing still on both feet, the base's residual (6,)
    and the (12, 3) map of a force on the trunk to the legs' torques (half on each foot).

    Each foot carries half the weight, vertically, at the point of its sole under the CoM
    (inverse dynamics with zero velocity and acceleration); the residual is the wrench the
    trunk would still need (≈ 0 when the CoM is over the feet).
    """
    configuration = model.configuration(np.append(q_rad, [0.0, 0.0])[None], np.asarray(trunk_in_world_m)[None])
    com = model.com_in_world_m(configuration)[0]
    ankles = model.link_positions_in_world_m(configuration, tuple(f"{s}_foot" for s in SIDES))[0]
    weight = model.body_mass_kg * contact.gravity_m_s2
    contacts = tuple(ContactForce(f"{s}_foot", np.array([[com[0], ankles[k, 1], 0.0]]),
                                  np.array([[0.0, 0.0, weight / 2]])) for k, s in enumerate(SIDES))
    zero = np.zeros((1, model.model.nv))
    generalized = model.inverse_dynamics(configuration, zero, zero, contacts)
    points = np.stack([c.point_in_world_m for c in contacts], axis=1)  # (1, 2, 3)
    jac = model.point_jacobians(configuration, tuple(f"{s}_foot" for s in SIDES), points)[0]
    jacobian_t = np.zeros((12, 3))
    for k in range(len(SIDES)):
        leg = slice(6 * k, 6 * k + 6)
        jacobian_t[leg] = -0.5 * jac[k, :, leg].T
    return model.joint_torques(generalized)[0], model.base_forces(generalized)[0], jacobian_t


@dataclass(frozen=True)
class WalkFeedForward:
    """Planned dynamics of a walk (experiment 1).

    Attributes
    ----------
    tau_nm : (N, 12) feed-forward joint torques, N·m (ACTUATED_JOINTS order).
    com_in_world_m, com_velocity_in_world_m_s : (N, 3) the plan's whole-body CoM (model), m, m/s.
    foot_force_in_world_n : (N, 2, 3) the plan's ground force on each foot [left, right], N.
    cop_in_world_m : (N, 2, 3) where each foot's force acts, m.
    zmp_in_world_m : (N, 2) where the total acts: the plan's multibody ZMP, m.
    multibody_zmp_shift_m : (N, 2) the multibody ZMP minus the plan's point-mass ZMP, m.
    base_residual : (N, 6) the trunk's residual wrench (force N, moment N·m, trunk axes) that the
        forces leave unexplained (≈ 0).
    wrench_jacobian_t : (N, 12, 6) joint torques of the stance legs per unit of a wrench (force N,
        moment N·m, world axes, about the CoM) pushed on the body against the ground, each leg
        weighted by its load share, m and 1.
    """

    tau_nm: np.ndarray
    com_in_world_m: np.ndarray
    com_velocity_in_world_m_s: np.ndarray
    foot_force_in_world_n: np.ndarray
    cop_in_world_m: np.ndarray
    zmp_in_world_m: np.ndarray
    multibody_zmp_shift_m: np.ndarray
    base_residual: np.ndarray
    wrench_jacobian_t: np.ndarray


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def walk_feedforward(plan, model: BodyModel, *, contact: ContactModel) -> WalkFeedForward:
    """Feed-forward torques of a planned walk from the plan's own contact forces.

    1. The ground force that moves the plan's whole-body CoM (pinocchio, free-flyer model):
       ``F = M (c̈ + g)`` (vertical part ≥ 0).
    2. It acts at the planned ZMP (the point-mass ZMP of the CoM plan): in single support on
       the support foot; in double support split between the feet by the plan's load share
       (the ZMP reference split by where it lies between the feet's reference points,
       :func:`gaitlab.motion.pattern.rollover.plan_feet`), each part at its foot's reference point
       shifted by the plan's ZMP minus its reference, so the parts sum to ``F`` at the ZMP.
       The limbs' angular momentum needs a moment the point mass does not: a first inverse
       dynamics gives it (the trunk's residual moment); its roll and pitch parts move the
       centres of pressure (to the plan's multibody ZMP), its yaw part is a friction couple
       at the stance feet (by load share).
    3. Inverse dynamics (RNEA) of the free body moving as planned under those forces: the
       12 joint torques are the feed-forward; the trunk's residual wrench is what the
       point-mass force leaves unexplained.

    The wrench map ``W`` (N, 12, 6) is the balance feedback's: a wrench (f, m) about the
    CoM is split between the stance feet by load share, each part a force ``s f`` at its
    CoP and a couple ``s (m − (p − c) × f)``, held by ``τ = −Jᵀ (force, couple)`` with the
    foot's spatial Jacobian at the CoP (:meth:`BodyModel.spatial_jacobians`).

    Parameters
    ----------
    plan : a :class:`gaitlab.motion.pattern.walk.WalkPlan` with rolling feet (``plan.feet``).
    model : the free-flyer model (:class:`BodyModel` with ``rig=False``).
    contact : the simulator's ground contact (its g).
    """
    from gaitlab.errors import InputError
    if plan.feet is None:
        raise InputError("walk feed-forward: the plan needs its feet planned (plan_walk(feet='rolling'))")
    feet = plan.feet
    dt = float(plan.time_s[1] - plan.time_s[0])
    n = len(plan.time_s)
    joints = np.hstack([plan.q_rad, feet.toe_rad])
    joints_d = np.gradient(joints, dt, axis=0)
    joints_dd = np.gradient(joints_d, dt, axis=0)
    trunk = plan.trunk_position_in_world_m
    trunk_d = np.gradient(trunk, dt, axis=0)
    trunk_dd = np.gradient(trunk_d, dt, axis=0)
    configurations = model.configuration(joints, trunk)
    com = model.com_in_world_m(configurations)
    com_d = np.gradient(com, dt, axis=0)
    com_dd = np.gradient(com_d, dt, axis=0)
    total = model.body_mass_kg * (com_dd + np.array([0.0, 0.0, contact.gravity_m_s2]))
    total[:, 2] = np.clip(total[:, 2], 0.0, None)
    cops = feet.cop_in_world_m.copy()
    cops[:, :, :2] += (plan.zmp_plan_in_world_m - plan.zmp_reference_in_world_m)[:, None, :]
    share = feet.load_share
    forces = share[:, :, None] * total[:, None, :]
    velocity, acceleration = model.velocity(joints_d, trunk_d), model.velocity(joints_dd, trunk_dd)
    contacts = tuple(ContactForce(f"{side}_foot", cops[:, k], forces[:, k]) for k, side in enumerate(SIDES))
    residual = model.base_forces(model.inverse_dynamics(configurations, velocity, acceleration, contacts))
    # the limbs' angular momentum: roll and pitch moments move the CoP (the multibody ZMP), the
    # yaw moment is the friction's free moment at the stance feet, both by load share
    fz = np.maximum(total[:, 2], 1e-9)
    mb_shift = np.column_stack([-residual[:, 4] / fz, residual[:, 3] / fz]) * (total[:, 2] > 1.0)[:, None]
    cops[:, :, :2] += mb_shift[:, None, :]
    yaw = np.zeros((n, 2, 3))
    yaw[:, :, 2] = share * residual[:, 5:6]
    contacts = tuple(ContactForce(f"{side}_foot", cops[:, k], forces[:, k], yaw[:, k]) for k, side in enumerate(SIDES))
    generalized = model.inverse_dynamics(configurations, velocity, acceleration, contacts)
    jac = model.spatial_jacobians(configurations, tuple(f"{s}_foot" for s in SIDES), cops)
    wrench_t = np.zeros((n, 12, 6))
    for k in range(len(SIDES)):
        leg = slice(6 * k, 6 * k + 6)
        split = np.zeros((n, 6, 6))
        split[:, :3, :3] = np.eye(3)
        split[:, 3:, 3:] = np.eye(3)
        split[:, 3:, :3] = -_skew(cops[:, k] - com)
        wrench_t[:, leg, :] = -share[:, k, None, None] * np.einsum("nji,njk->nik", jac[:, k, :, leg], split)
    zmp = np.einsum("nk,nki->ni", share, cops[:, :, :2])
    return WalkFeedForward(tau_nm=model.joint_torques(generalized), com_in_world_m=com, com_velocity_in_world_m_s=com_d,
                           foot_force_in_world_n=forces, cop_in_world_m=cops, zmp_in_world_m=zmp,
                           multibody_zmp_shift_m=mb_shift, base_residual=model.base_forces(generalized),
                           wrench_jacobian_t=wrench_t)


__all__ = ["FeedForward", "WalkFeedForward", "feedforward", "leg_moment_jacobian_t", "lowpass", "planned_com",
           "planned_spin", "standing_feedforward",
           "walk_feedforward"]
