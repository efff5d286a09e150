"""Retargeting a person's joint angles onto Wilson on the rig: planted feet, a smooth trunk, a soft landing.

Wilson is not the person: its shank is shorter than its thigh, its feet are not theirs, and
its trunk is held upright. Replayed literally, a person's angles make Wilson's two stance
feet disagree by centimetres in double support (on a real walk: 28 mm in height at heel
strike), so they skate, land early or late, and whichever leg is longer takes the load.
:func:`retarget` rewrites a uniformly sampled trial into a :class:`ReplayPlan` whose
stance feet hold still on the ground, whose trunk path is smooth enough to be a body's,
and whose angles stay as close to the source's as those two demands allow. Method:

1. **Source feet.** Forward kinematics of the source angles with the trunk upright at the
   origin: each foot's ankle position and orientation relative to the trunk.
2. **Stance** from the foot-velocity rule (:func:`gaitlab.motion.retarget.stance.detect_stance`)
   and the load share between the feet (:func:`gaitlab.motion.retarget.stance.load_share`).
3. **Stance feet.** Each stance keeps one heading (the source's median yaw), no roll and
   the source's pitch measured from its mid-stance median (a source's foot frame need not be
   parallel to its sole), faded to flat in time between foot-flat and heel-off (the first and
   last samples within ``flat_below_deg`` of flat), so it lands on its heel, stands flat and
   pushes off over its toe. Where a foot with that pitch and its planned load
   sits is :func:`gaitlab.model.foot_contact.stance_foot_offset` (heel, flat and toe
   rockers, the contact spheres' give, the passive toe's bend); its load comes from the
   body's dynamics (step 6), so steps 3–6 run :data:`OUTER_PASSES` times (3).
4. **Trunk path and footholds** by least squares (Gauss–Newton): unknowns the trunk
   position at every sample and each stance's foothold (x, y; the first one anchors the
   walk); residuals the stance legs' joint angles minus the source's (the closed-form IK
   of the planted foot from the trunk) and the trunk's acceleration (target 0, or −g on
   z in a flight phase) weighted by ``acceleration_weight_deg_per_m_s2`` — how many degrees
   of joint deviation 1 m/s² of trunk acceleration is worth; a leg may not reach beyond
   full extension less ``reach_margin_m``. The trunk then moves the way the person's legs
   say where they can agree, and smoothly where they cannot.
5. **Swing feet** follow the source's foot relative to the trunk plus a correction that
   takes them from each lift-off pose to the next touch-down pose: linear in time, with
   blends of ``swing_blend_s`` at each end that match the stance foot's velocity (no jump
   at lift-off or touch-down). Where a swing foot would come nearer the ground than a
   clearance profile (``swing_clearance_m`` in mid-swing, falling to zero at touch-down
   with a vertical speed of ``touchdown_speed_m_s``) it is lifted by a smooth envelope of
   what is missing. Both legs then through the closed-form IK (:func:`gaitlab.model.ik.leg_ik`),
   the hip–ankle distance saturating smoothly ``soft_reach_m`` below its limit.
6. **Loads.** The whole-body CoM of the result (pinocchio, :mod:`gaitlab.model.dynamics`)
   gives the ground's force ``M (c̈ + g)``; the load share splits it between the feet.

``sagittal=True`` (an exoskeleton that locks hip roll, hip yaw and ankle roll) retargets
in each hip's sagittal plane: feet at hip width, heading straight ahead, flat in roll, the
trunk without lateral motion; those joints come out exactly 0.

Units: m, s, rad (degrees only in names ending ``_deg``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError
from gaitlab.model.body import ACTUATED_JOINTS, SAGITTAL_LOCK, SIDES, BodySpec, joint_limits_rad
from gaitlab.motion.retarget.footholds import initial_footholds, reference_footholds
from gaitlab.motion.retarget.person import belt_speed_m_s
from gaitlab.motion.retarget.plan import (
    FLAT_FADE_S,
    LOAD_LOWPASS_HZ,
    MAX_ROLL_RATE_DEG_S,
    OUTER_PASSES,
    SINK_SMOOTHING_S,
    ReplayPlan,
    RetargetParams,
)
from gaitlab.motion.retarget.planted_feet import source_feet, stance_feet
from gaitlab.motion.retarget.reach import ReachLimitedLegs
from gaitlab.motion.retarget.stance import load_share, source_stance
from gaitlab.motion.retarget.swing import swing_corrections, swing_lift
from gaitlab.motion.retarget.trunk_solve import BalanceTerms, StanceTiming, TrunkSolver, TrunkTargets
from gaitlab.motion.trials.trial import JointTrial
from gaitlab.rotations import pitch_matrices, rotate, yaw_matrices
from gaitlab.runlength import true_runs


def _lowpass(x: np.ndarray, cutoff_hz: float, dt_s: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt
    sos = butter(2, cutoff_hz, fs=1.0 / dt_s, output="sos")
    return sosfiltfilt(sos, x, axis=0, padlen=min(len(x) - 1, int(3.0 / (cutoff_hz * dt_s))))


def _check_trial(trial: JointTrial) -> float:
    steps = np.diff(trial.time_s)
    if len(steps) < 3:
        raise InputError(f"{trial.source}: retargeting needs at least 4 samples, got {len(trial.time_s)}")
    dt_s = float(np.median(steps))
    if np.ptp(steps) > 1e-6 * dt_s + 1e-9:
        raise InputError(f"{trial.source}: retargeting needs uniform sampling (steps {steps.min():.4g}–"
                         f"{steps.max():.4g} s): resample the trial first (gaitlab.motion.trials.resample.resample)")
    return dt_s


def retarget(trial: JointTrial, spec: BodySpec, body_mass_kg: float, com_fn, *,
             params: RetargetParams = RetargetParams(), sagittal: bool = False, spin_fn=None,
             com_target_m: np.ndarray | None = None,
             com_vertical_acceleration_m_s2: np.ndarray | None = None) -> ReplayPlan:
    """Retarget a uniformly sampled trial onto Wilson on the rig (module docstring).

    Parameters
    ----------
    trial : the source, uniformly sampled (:func:`gaitlab.motion.trials.resample.resample`).
    spec : Wilson's body.
    body_mass_kg : total mass, kg.
    com_fn : ``com_fn(q_rad (N, 12), toe_rad (N, 2), trunk_position_in_world_m (N, 3)) -> (N, 3)``,
        the whole-body CoM (:meth:`gaitlab.model.dynamics.BodyModel.com_in_world_m`), m.
    params : :class:`RetargetParams`.
    sagittal : retarget for the exoskeleton locks :data:`gaitlab.model.body.SAGITTAL_LOCK` (those joints 0).
    spin_fn : ``spin_fn(q_rad (N, 12), toe_rad (N, 2), trunk_position_in_world_m (N, 3)) -> (N, 3)``, the rate
        of the body's angular momentum about its CoM (world axes, N·m) of a planned motion
        (:func:`gaitlab.motion.feedforward.planned_spin`), or None: the balance rows then take the body as a
        point mass (the frame holds what its limbs' angular momentum needs).
    com_target_m : (N, 3) the person's own CoM path (:meth:`gaitlab.motion.retarget.person.PersonTrunk.com_m`, the
        walking frame), or None: with it the trunk solve starts where it puts the body's CoM and keeps it
        there (``params.reference_weight_deg_per_mm``), so the planted feet take the smallest correction; a
        treadmill's belt (:func:`gaitlab.motion.retarget.person.belt_speed_m_s`) is added to it.
    com_vertical_acceleration_m_s2 : (N,) the person's CoM's vertical acceleration (a run's,
        :func:`gaitlab.motion.retarget.person.run_vertical_acceleration_m_s2`), or None: with it the trunk's vertical
        acceleration rows aim the body's CoM at it (−g in a flight phase), the limbs' share taken out.

    Returns
    -------
    :class:`ReplayPlan`.
    """
    dt_s = _check_trial(trial)
    q_src = np.asarray(trial.angles_rad, float)
    n = len(q_src)
    t = np.arange(n) * dt_s
    g = params.gravity_m_s2
    legs = ReachLimitedLegs(spec, params)
    stance, walking_speed, stance_rule = source_stance(trial, spec, dt_s)
    if not stance.any():
        raise InputError(f"{trial.source}: no foot is ever in stance ({stance_rule}): is this a walk? "
                         "Replay it with --retarget none")
    share = load_share(stance)
    flight = ~stance.any(axis=1)
    q_ref = q_src.copy()
    lock = [ACTUATED_JOINTS.index(f"{s}_{j}") for s in SIDES for j in SAGITTAL_LOCK] if sagittal else []
    q_ref[:, lock] = 0.0
    ankle_src, rotation_src = source_feet(spec, q_src, sagittal)
    euler = {s: Rotation.from_matrix(rotation_src[s]).as_euler("ZYX") for s in SIDES}
    yaw = {s: euler[s][:, 0] for s in SIDES}
    pitch = {s: euler[s][:, 1] for s in SIDES}
    stances = {s: true_runs(stance[:, k]) for k, s in enumerate(SIDES)}
    stance_id = {s: np.full(n, -1) for s in SIDES}
    for s in SIDES:
        for j, (a, b) in enumerate(stances[s]):
            stance_id[s][a:b] = j
    anchor = min((stances[s][0][0], s) for s in SIDES if stances[s])[1], 0
    belt, reference = 0.0, None
    if com_target_m is not None:  # the trunk that carries the source's pose with the person's CoM
        reference = np.asarray(com_target_m, float) - com_fn(q_ref, np.zeros((n, 2)), np.zeros((n, 3)))
        belt = belt_speed_m_s(stance, {s: reference + ankle_src[s] for s in SIDES}, dt_s, walking_speed)
        reference = reference + belt * np.column_stack([t, 0 * t, 0 * t])
        com_target_m = np.asarray(com_target_m, float) + belt * np.column_stack([t, 0 * t, 0 * t])
    trunk_solver = TrunkSolver(legs, StanceTiming(stances, stance_id, anchor, flight), dt_s=dt_s, params=params,
                               sagittal=sagittal)
    flat_below = math.radians(params.flat_below_deg)
    h = spec.ankle_height_m
    force = {s: share[:, k] * body_mass_kg * g for k, s in enumerate(SIDES)}  # first guess: standing loads
    path = None
    report_iterations = []
    for outer in range(OUTER_PASSES):
        heading, pitch_out, offset_world, toe, progress, feet = stance_feet(
            spec, params, stances, yaw, pitch, force, flat_below, n, sagittal, dt_s)
        rotation_stance = {s: np.einsum("nij,njk->nik", yaw_matrices(heading[s]), pitch_matrices(pitch_out[s]))
                           for s in SIDES}
        # the source's flat ankle relative to the trunk (ankle minus where the rocker and the load put it)
        flat_ankle = {s: ankle_src[s] - offset_world[s] - np.array([0.0, 0.0, h]) for s in SIDES}
        if path is None:
            com_offset = com_fn(q_ref, np.zeros((n, 2)), np.zeros((n, 3)))
            path = (initial_footholds(stances, stance_id, share, flat_ankle, dt_s, g) if reference is None
                    else reference_footholds(stances, share, flat_ankle, reference))
            spin_nm = spin_fn(q_ref, np.zeros((n, 2)), path.trunk_in_world_m) if spin_fn is not None else None
        trunk = path.trunk_in_world_m
        cop_offset = {}
        for k, s in enumerate(SIDES):
            f = feet[s]
            point = f.foot_force_fraction[:,
                                          None] * f.foot_point_m + (1 - f.foot_force_fraction[:, None]) * f.toe_point_m
            cop_offset[s] = rotate(yaw_matrices(heading[s]), point)
        com_z = trunk[:, 2] + com_offset[:, 2]
        com_z_dd = np.gradient(np.gradient(com_z, dt_s), dt_s)
        spin = None if spin_nm is None else (np.column_stack([spin_nm[:, 1], -spin_nm[:, 0]])
                                             / (body_mass_kg * com_z[:, None]))
        balance = BalanceTerms(com_offset_m=com_offset,
                               com_offset_dd_m_s2=np.gradient(np.gradient(com_offset, dt_s, axis=0), dt_s, axis=0),
                               omega2_1_s2=(g + com_z_dd) / com_z, cop_offset_m=cop_offset, share=share, spin_m_s2=spin)
        vertical = None
        if com_vertical_acceleration_m_s2 is not None:  # the CoM's, less what the limbs' motion gives it
            aim = np.where(flight, -g, np.asarray(com_vertical_acceleration_m_s2, float))
            vertical = aim - _lowpass(balance.com_offset_dd_m_s2[:, 2], LOAD_LOWPASS_HZ, dt_s)
        targets = TrunkTargets(q_ref, {s: offset_world[s] + np.array([0.0, 0.0, h]) for s in SIDES}, rotation_stance,
                               balance, reference,
                               None if params.leg_weight_by_load == 0 else
                               (1.0 - params.leg_weight_by_load) + params.leg_weight_by_load * share,
                               vertical)
        path = trunk_solver.solve(targets, path)  # warm: from the last pass's path
        trunk, footholds = path.trunk_in_world_m, path.footholds
        # planned feet relative to the trunk
        ankle_plan, rotation_plan = {}, {}
        for k, s in enumerate(SIDES):
            ids = stance_id[s]
            f = footholds[s][np.maximum(ids, 0)] if len(footholds[s]) else np.zeros((n, 3))
            ankle_plan[s] = np.where((ids >= 0)[:, None], f + offset_world[s] + [0.0, 0.0, h] - trunk, ankle_src[s])
            rotation_plan[s] = np.where((ids >= 0)[:, None, None], rotation_stance[s], rotation_src[s])
        ankle_rel, rotation_rel = swing_corrections(t, stance, ankle_src, rotation_src, ankle_plan, rotation_plan,
                                                     dt_s, params.swing_blend_s)
        for _ in range(2):
            lift = swing_lift(spec, legs, t, stance, ankle_rel, rotation_rel, trunk, dt_s, params)
            for s in SIDES:
                ankle_rel[s] = ankle_rel[s] + np.column_stack([0 * lift[s], 0 * lift[s], lift[s]])
        q = np.zeros_like(q_src)
        excess = 0.0
        for k, s in enumerate(SIDES):
            q[:, 6 * k:6 * k + 6], ex = legs.ik(s, ankle_rel[s], rotation_rel[s])
            excess = max(excess, float(ex.max()))
        q[:, lock] = 0.0
        toe_rad = np.column_stack([toe[s] for s in SIDES])
        com = com_fn(q, toe_rad, trunk)
        com_offset = com - trunk
        if spin_fn is not None:
            spin_nm = spin_fn(q, toe_rad, trunk)
        acc = np.gradient(np.gradient(com, dt_s, axis=0), dt_s, axis=0)
        vertical = body_mass_kg * (acc[:, 2] + g)
        # the loads that shape the feet, smoothed: a contact's give follows its load, not the load's ripple
        smooth = _lowpass(np.clip(vertical, 0.0, None), LOAD_LOWPASS_HZ, dt_s)
        force = {s: share[:, k] * np.clip(smooth, 0.0, None) for k, s in enumerate(SIDES)}
        report_iterations.append({"max_vertical_force_bw": float(vertical.max() / (body_mass_kg * g))})

    foothold = np.zeros((n, 2, 3))
    for k, s in enumerate(SIDES):
        ids = stance_id[s]
        for j, (a, b) in enumerate(stances[s]):
            foothold[a:b, k] = footholds[s][j]
    report = _report(trial, q_src, q, t, stance, stances, footholds, trunk, walking_speed, excess, params, sagittal,
                     dt_s, spec)
    report["stance_from"] = stance_rule
    if com_target_m is not None:
        report["person"] = {"belt_speed_m_s": belt, "com_from_person_rms_m": np.sqrt(np.mean(
            (com_fn(q, toe_rad, trunk) - com_target_m) ** 2, axis=0)).tolist()}
    return ReplayPlan(dt_s=dt_s, time_s=t, q_rad=q, toe_rad=toe_rad, trunk_position_in_world_m=trunk, stance=stance,
                      load_share=share, heading_rad=np.column_stack([heading[s] for s in SIDES]),
                      pitch_rad=np.column_stack([pitch_out[s] for s in SIDES]), foothold_in_world_m=foothold,
                      flat_progress=np.column_stack([progress[s] for s in SIDES]), source_q_rad=q_src, report=report,
                      contact=params.contact, person_com_m=com_target_m)


def source_plan(trial: JointTrial, spec: BodySpec, *, params: RetargetParams = RetargetParams(),
                trunk_lowpass_hz: float = 6.0) -> ReplayPlan:
    """The thesis's replay, not retargeted: the source angles as they are, with the contacts they imply.

    Stance timing and load share as in :func:`retarget`; the trunk path is where the stance
    feet's source angles put it (chained from foothold to foothold at each touch-down,
    weighted by the load share in double support, low-passed at ``trunk_lowpass_hz``). The
    feet are not held: where the source angles and the ground disagree, they skate.
    """
    dt_s = _check_trial(trial)
    q_src = np.asarray(trial.angles_rad, float)
    n = len(q_src)
    stance, walking_speed, stance_rule = source_stance(trial, spec, dt_s)
    share = load_share(stance)
    ankle_src, rotation_src = source_feet(spec, q_src, False)
    stances = {s: true_runs(stance[:, k]) for k, s in enumerate(SIDES)}
    stance_id = {s: np.full(n, -1) for s in SIDES}
    for s in SIDES:
        for j, (a, b) in enumerate(stances[s]):
            stance_id[s][a:b] = j
    flat = {s: ankle_src[s] - np.array([0.0, 0.0, spec.ankle_height_m]) for s in SIDES}
    start = initial_footholds(stances, stance_id, share, flat, dt_s, params.gravity_m_s2)
    footholds, trunk = start.footholds, start.trunk_in_world_m
    trunk = _lowpass(trunk, trunk_lowpass_hz, dt_s)
    euler = {s: Rotation.from_matrix(rotation_src[s]).as_euler("ZYX") for s in SIDES}
    foothold = np.zeros((n, 2, 3))
    for k, s in enumerate(SIDES):
        for j, (a, b) in enumerate(stances[s]):
            foothold[a:b, k] = footholds[s][j]
    t = np.arange(n) * dt_s
    report = {"method": "none: the source angles as they are (the thesis's replay); feet not held",
              "stance_from": stance_rule, "walking_speed_m_s": float(walking_speed),
              "stance_pct": {name: 100.0 * float(stance[:, k].mean()) for k, name in enumerate(("left", "right"))},
              "double_support_pct": 100.0 * float(stance.all(axis=1).mean())}
    return ReplayPlan(dt_s=dt_s, time_s=t, q_rad=q_src.copy(), toe_rad=np.zeros((n, 2)),
                      trunk_position_in_world_m=trunk, stance=stance, load_share=share,
                      heading_rad=np.column_stack([euler[s][:, 0] for s in SIDES]),
                      pitch_rad=np.zeros((n, 2)), foothold_in_world_m=foothold,
                      flat_progress=np.full((n, 2), 0.5), source_q_rad=q_src, report=report, contact=params.contact)


def _report(trial, q_src, q, t, stance, stances, footholds, trunk, walking_speed, excess, params, sagittal, dt_s, spec):
    diff_deg = np.degrees(q - q_src)
    lo = np.array([joint_limits_rad(j)[0] for j in ACTUATED_JOINTS])
    hi = np.array([joint_limits_rad(j)[1] for j in ACTUATED_JOINTS])
    outside = (q < lo - 1e-9) | (q > hi + 1e-9)
    names = {"l": "left", "r": "right"}
    acc = np.gradient(np.gradient(trunk, dt_s, axis=0), dt_s, axis=0)
    return {
        "method": "stance feet planted (timing: stance_from), trunk path and footholds by least squares, "
                  "loaded heel/flat/toe rockers, swing clearance",
        "sagittal": bool(sagittal),
        "walking_speed_m_s": float(walking_speed),
        "stance_s": {names[s]: [[float(t[a]), float(t[b - 1])] for a, b in stances[s]] for s in SIDES},
        "stance_pct": {names[s]: 100.0 * float(stance[:, k].mean()) for k, s in enumerate(SIDES)},
        "double_support_pct": 100.0 * float(stance.all(axis=1).mean()),
        "footholds_in_world_m": {names[s]: [f[:2].tolist() for f in footholds[s]] for s in SIDES},
        "change_from_source_deg": {j: {"rms": float(np.sqrt(np.mean(diff_deg[:, c] ** 2))),
                                       "max": float(np.abs(diff_deg[:, c]).max())}
                                   for c, j in enumerate(ACTUATED_JOINTS)},
        "trunk_acceleration_rms_m_s2": np.sqrt(np.mean(acc**2, axis=0)).tolist(),
        "leg_reach_excess_max_m": float(excess),
        "fraction_outside_joint_limits": {j: float(outside[:, c].mean())
                                          for c, j in enumerate(ACTUATED_JOINTS) if outside[:, c].any()},
        "params": {k: getattr(params, k) for k in params.__dataclass_fields__},
    }


__all__ = ["FLAT_FADE_S", "LOAD_LOWPASS_HZ", "MAX_ROLL_RATE_DEG_S", "OUTER_PASSES", "ReplayPlan", "RetargetParams",
           "SINK_SMOOTHING_S", "retarget", "source_plan"]
