"""How a replay is planned: the person's path on the subject's own body, and the plan itself.

:class:`PersonSettings` (with :func:`person_params`, :func:`person_feedback`, :func:`person_of`) is how a
replay on the subject's own body follows the person; ``RUN_*`` how a run's trunk height follows the
person's vertical acceleration; :func:`plan_replay` retargets the replay (or not), computes its
feed-forward and applies the locks. The trial itself (loaded, resampled, clipped):
:mod:`gaitlab.experiments.replay_trial`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from gaitlab.experiments.options import ReplayOptions
from gaitlab.model import ACTUATED_JOINTS, LEG_JOINTS, SAGITTAL_LOCK
from gaitlab.sim.params import Servo, SimParams


@dataclass(frozen=True)
class FrameUnloadSettings:
    """How the stance legs take over the rig's moment (:class:`gaitlab.sim.frame_unload.FrameUnloadFeedback`,
    whose docstring has the law; docs/design.md, "The frame's share of the balance").

    Attributes
    ----------
    time_constant_s : ``T`` per world axis (roll, pitch, yaw), s (``math.inf``: off). On the development walk
        (docs/design.md, "The frame's share of the balance") the yaw is the clean gain (0.18 → 0.14 N·m/kg at 10 ms,
        every moment within 0.01); the roll at 20 ms takes it 0.29 → 0.18 but the right knee's r to 0.796 (at 80 ms:
        0.23, knee 0.806); the pitch (any share) makes the frame's pitch and the knee worse (r 0.69, peak force
        2.4 BW), so it is off.
    leak_s, lowpass_s : ``T_leak`` and ``T_f`` of the law, s.
    proportional : ``K_p`` (one, or per axis; on the pitch, 0.25–0.5, it lowers the pitch 0.46 → 0.43 and the hip
        flexion peaks to 1.6 / 1.8× but lifts the peak force to 2.0 BW).
    reach_share : the share of each foot's reach (its loaded contacts' box, its friction couple) used.
    single_stance_only : act only while one foot is loaded.
    sole_only : roll and pitch reach from the foot link's contacts only (not the passive toe's).
    """

    time_constant_s: tuple = (0.08, math.inf, 0.01)
    leak_s: float = 3.0
    lowpass_s: float = 0.0
    proportional: float | tuple = 0.0
    reach_share: float = 1.0
    single_stance_only: bool = False
    sole_only: bool = True


@dataclass(frozen=True)
class PersonSettings:
    """How a replay on the subject's own body follows the person (docs/design.md, "The subject's own walk").

    Attributes
    ----------
    retarget : :class:`~gaitlab.motion.retarget.plan.RetargetParams` fields: the trunk held on the person's CoM
        path within millimetres horizontally (its height free: the legs' reach sets it), no balance rows (the
        person's CoM is balanced by the person), a stance leg's angles weighted by its load (a foot landing or
        leaving bends the leg as the ground needs).
    correction_lowpass_hz : the joints move as the source's plus the retarget's change of them at this low-pass
        (:func:`gaitlab.motion.retarget.person.smoothed_correction`; None: the retarget's own angles).
    replant_hz : the trunk's height then follows the loaded soles' depth change at this low-pass (None: not).
    replant_highest_sole_share : ... that share of it taken from the sole raised most (the trailing foot near
        toe-off), the rest weighted by load.
    pivot_height_m, cop_from_dynamics, cop_shift_in_double_support : the ground reaction
        (:class:`gaitlab.motion.ground_reaction.ReactionModel`; the dynamics' CoP shift faded out in double support).
    forces_from_person : the ground's total force from the person's CoM (else from the plan's own: consistent
        with the motion the joints are given).
    ankle_pitch_kp_nm_rad : the servo's ankle-pitch stiffness on this path (:func:`person_params`; None: the run's).
    height_share, height_lowpass_hz : the trunk's height moved by that share of the person's CoM height less the
        plan's (low-passed at that), the legs re-solved, before the smoothing
        (:func:`gaitlab.motion.retarget.person.person_height`; 0: not). Opt-in: on the development walk 0.5 with
        ``replant_hz`` 4 gives hip flexion peak 1.60 / 1.85× (main 1.80 / 2.21) and fore-aft r 0.85 / 0.91, but the
        left CoP progression 42 mm (main 33; docs/design.md, "The subject's own walk").
    load_share_time_constant_s, load_share_leak_s, load_share_min_planned : the feet's measured load split tracks
        the plan's at this time constant, its correction leaking back at the other, while both planned shares are
        at least the third (:class:`gaitlab.sim.feedback.LoadShareFeedback`, added to the trunk feedback by
        :func:`person_feedback`; None: not).
    frame_unload : the stance legs take over the rig's measured moment (:class:`FrameUnloadSettings`, added by
        :func:`person_feedback`; None: not).
    """

    retarget: tuple = (("reference_weight_deg_per_mm", 5.0), ("reference_weight_z_deg_per_mm", 0.05),
                       ("balance_weight_deg_per_m_s2", 0.0), ("reach_weight_rad_per_m", 300.0),
                       ("leg_weight_by_load", 1.0))
    correction_lowpass_hz: float | None = 2.5
    replant_hz: float | None = 6.0
    replant_highest_sole_share: float = 0.4
    pivot_height_m: float = 0.2
    cop_from_dynamics: bool = True
    cop_shift_in_double_support: bool = False
    forces_from_person: bool = False
    ankle_pitch_kp_nm_rad: float | None = 300.0
    load_share_time_constant_s: float | None = 0.05
    load_share_leak_s: float = 0.1
    load_share_min_planned: float = 0.1
    height_share: float = 0.0
    height_lowpass_hz: float = 12.0
    frame_unload: FrameUnloadSettings | None = FrameUnloadSettings()


#: A replay on the subject's own body (``--subject``, a trial with the pelvis's path) follows the person's trunk
#: path (docs/design.md, "The subject's own walk", measured); False: the default retarget for every body.
PERSON_TRUNK = True
#: ... and how.
PERSON = PersonSettings()
#: The frame's unloading on every other replay (Wilson's body, the embedded clip, runs, locks), or None: not.
OTHER_FRAME_UNLOAD: FrameUnloadSettings | None = None


def person_params(params: SimParams, person) -> SimParams:
    """The simulation's parameters for a replay on the person's path (``person`` from :func:`person_of`, or None).

    The ankle-pitch servo's stiffness is :attr:`PersonSettings.ankle_pitch_kp_nm_rad`: a heel that lands on the
    person's path carries the load ~55 mm behind the ankle, where the default 600 N·m/rad is as stiff as
    ``Kp / ℓ² ≈ 2·10⁵ N/m`` (a contact sphere's). On the development walk with the trunk held at 5°/mm, 300
    gives vGRF r 0.947 / 0.940 → 0.955 / 0.956 and fore-aft r 0.85 / 0.83 → 0.88 / 0.83 (150: 0.959 / 0.963,
    but left knee r 0.79 and right hip adduction peak 1.86×); the 0.5–0.7 BW step within 10 ms of each simulated
    heel strike stays (docs/design.md, "The subject's own walk"). The feed-forward carries the planned ankle
    moment either way; other runs keep their gains.
    """
    if person is None or PERSON.ankle_pitch_kp_nm_rad is None or params.servo is not Servo.IMPEDANCE:
        return params
    kp = list(params.kp_nm_rad)
    kp[LEG_JOINTS.index("ankle_pitch")] = PERSON.ankle_pitch_kp_nm_rad
    return replace(params, kp_nm_rad=tuple(kp))


def person_feedback(feedback, person, plan, ff, params: SimParams, model=None):
    """The servo's feedback on the person's path: ``feedback`` (the trunk's) plus the feet's load-split control
    (:class:`gaitlab.sim.feedback.LoadShareFeedback`, :attr:`PersonSettings.load_share_time_constant_s`) and the
    frame's unloading (:func:`frame_unload_feedback`, :attr:`PersonSettings.frame_unload`; ``model`` the rig
    model); other replays get the frame's unloading only if :data:`OTHER_FRAME_UNLOAD` says so. Docs/design.md,
    "What makes the landing hard"."""
    if feedback is None:
        return feedback
    if person is None or plan.person_com_m is None:
        if OTHER_FRAME_UNLOAD is None or model is None:
            return feedback
        from gaitlab.sim.feedback import FeedbackSum
        return FeedbackSum((feedback, frame_unload_feedback(OTHER_FRAME_UNLOAD, plan, model, params)))
    laws = [feedback]
    if PERSON.load_share_time_constant_s is not None and ff.leg_force_jacobian_t is not None:
        from gaitlab.sim.feedback import LoadShareFeedback
        laws.append(LoadShareFeedback(
            plan.load_share, ff.leg_force_jacobian_t, params.dt_s, time_constant_s=PERSON.load_share_time_constant_s,
            leak_time_constant_s=PERSON.load_share_leak_s, min_planned_share=PERSON.load_share_min_planned))
    if PERSON.frame_unload is not None and model is not None:
        laws.append(frame_unload_feedback(PERSON.frame_unload, plan, model, params))
    if len(laws) == 1:
        return feedback
    from gaitlab.sim.feedback import FeedbackSum
    return FeedbackSum(tuple(laws))


def frame_unload_feedback(settings: FrameUnloadSettings, plan, model, params: SimParams):
    """The :class:`gaitlab.sim.frame_unload.FrameUnloadFeedback` of a replay ``plan`` on the rig ``model``
    (its legs' couple maps at the planned angles, :func:`gaitlab.motion.feedforward.leg_moment_jacobian_t`)."""
    from gaitlab.motion.feedforward import leg_moment_jacobian_t
    from gaitlab.sim.frame_unload import FrameUnloadFeedback
    return FrameUnloadFeedback(
        leg_moment_jacobian_t(model, plan.q_rad, plan.trunk_position_in_world_m), params.dt_s,
        time_constant_s=tuple(settings.time_constant_s), leak_time_constant_s=settings.leak_s,
        lowpass_s=settings.lowpass_s, proportional=settings.proportional, reach_share=settings.reach_share,
        friction=params.contact.friction, single_stance_only=settings.single_stance_only,
        sole_only=settings.sole_only)


def person_of(options: ReplayOptions, spec, replay):
    """The subject's body and the person's trunk path, for a replay on the subject's own body: ``(spec, person)``.

    With ``--subject`` and a walk that carries the pelvis's pose (OpenSim ``pelvis_tx/ty/tz`` and its angles;
    not a looped clip) the body's trunk is lumped in the posture walked in and the person's trunk path is
    returned (:func:`gaitlab.motion.retarget.person.person_trunk`); otherwise ``(spec, None)``. Runs keep the
    default retarget: on the development run (treadmill, 2 m/s) the person's path gave 7.4 BW impacts.
    """
    if (not PERSON_TRUNK or options.subject_path is None or replay.meta.pelvis_path is None
            or options.retarget != "stance"):
        return spec, None
    from gaitlab.motion.retarget.stance import WALKING, source_timing
    dt_s = float(replay.time_s[1] - replay.time_s[0])
    if source_timing(replay, spec, dt_s).activity != WALKING:  # a run: its flights need the trunk's own path
        return spec, None
    from gaitlab.model.osim import read_subject
    from gaitlab.motion.retarget.person import person_trunk, with_trunk_com
    subject = read_subject(options.subject_path)
    person = person_trunk(replay.meta.pelvis_path, subject.upper_body)
    return with_trunk_com(spec, person.trunk_com_m), person


#: A run that carries the pelvis's path plans its trunk's height on the person's vertical CoM acceleration
#: (:func:`gaitlab.motion.retarget.person.run_vertical_of`, docs/design.md "Running"); False: the smooth default
#: path (acceleration 0 in stance, −g in flight). ... with these :class:`RetargetParams` fields.
RUN_VERTICAL_FROM_PERSON = True
RUN_RETARGET: tuple = (("flat_below_deg", 5.0), ("max_roll_rate_deg_s", math.inf))


def plan_replay(replay, spec, lock, retarget: str, params: SimParams, urdf: Path, margin: tuple[int, int] = (0, 0),
                person=None):
    """The plan of a replay (retargeted or not), its feed-forward and the joint targets with the locks.

    Returns ``(plan, feedforward, model, locked joint names)``. ``margin`` (samples before,
    after): the replay holds that much more than is simulated (a looped trial padded with a
    cycle at each end), so the plan has no ends where it is used. ``person``: the person's trunk path
    (:func:`person_of`), or None: with it the plan carries the person's CoM and the feed-forward the person's
    ground reaction (docs/design.md).
    """
    from gaitlab.experiments.runner import urdf_for
    from gaitlab.model.dynamics import BodyModel
    from gaitlab.motion.feedforward import feedforward, planned_com, planned_spin
    from gaitlab.motion.ground_reaction import ReactionModel
    from gaitlab.motion.retarget.pipeline import RetargetParams, source_plan
    from gaitlab.motion.retarget.pipeline import retarget as retarget_trial
    model = BodyModel(urdf, rig=True)
    free = BodyModel(urdf_for(spec, rig=False), rig=False)  # the frame's share: what a free trunk would lack
    sagittal = bool(lock) and set(lock) == set(SAGITTAL_LOCK)
    person = None if lock else person
    from gaitlab.motion.retarget.person import run_vertical_of
    run_vertical = (run_vertical_of(replay, spec, params.dt_s, params.gravity_m_s2)
                    if RUN_VERTICAL_FROM_PERSON and retarget == "stance" and person is None else None)
    rparams = RetargetParams(contact=params.contact, **(dict(PERSON.retarget) if person is not None else
                                                        dict(RUN_RETARGET) if run_vertical is not None else {}))
    if retarget == "stance":
        plan = retarget_trial(replay, spec, model.body_mass_kg,
                              lambda q, toe, trunk: planned_com(model, q, toe, trunk), params=rparams,
                              sagittal=sagittal,
                              spin_fn=(lambda q, toe, trunk: planned_spin(free, q, toe, trunk, params.dt_s))
                              if rparams.balance_spin else None,
                              com_target_m=None if person is None else person.com_m(spec, replay.angles_rad),
                              com_vertical_acceleration_m_s2=run_vertical)
    else:
        plan = source_plan(replay, spec, params=rparams)
    locked = [f"{s}_{j}" for s in ("l", "r") for j in lock]
    if locked and not sagittal:  # the plan's feet were not made for these locks: zero them afterwards
        q = plan.q_rad.copy()
        q[:, [ACTUATED_JOINTS.index(j) for j in locked]] = 0.0
        plan = replace(plan, q_rad=q, report={**plan.report, "locks_applied_after_planning": locked})
    person_ff = {}
    if plan.person_com_m is not None:
        from gaitlab.motion.retarget.person import smoothed_correction
        if PERSON.height_share:  # the trunk's height toward the person's CoM, the legs re-solved (then smoothed)
            from gaitlab.motion.retarget.person import person_height
            from gaitlab.motion.retarget.reach import ReachLimitedLegs
            plan = person_height(plan, spec, ReachLimitedLegs(spec, rparams), PERSON.height_share,
                                 PERSON.height_lowpass_hz)
        if PERSON.correction_lowpass_hz is not None:  # the joints move as the feed-forward says
            plan = smoothed_correction(plan, spec, PERSON.correction_lowpass_hz, PERSON.replant_hz,
                                       PERSON.replant_highest_sole_share)
        reaction = ReactionModel(PERSON.pivot_height_m, cop_from_dynamics=PERSON.cop_from_dynamics,
                                 shift_in_double_support=PERSON.cop_shift_in_double_support)
        person_ff = dict(person_com_m=plan.person_com_m if PERSON.forces_from_person else None,
                         reaction_model=reaction)
    ff = feedforward(plan, spec, model, contact=plan.contact, free_model=free if rparams.balance_spin else None,
                     **person_ff)
    if margin != (0, 0):  # cut after the feed-forward: its smoothing and derivatives end in the margin
        stop = len(plan.time_s) - margin[1]
        plan, ff = plan.window(margin[0], stop), ff.window(margin[0], stop)
    return plan, ff, model, locked
