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
    load_share_time_constant_s, load_share_leak_s, load_share_min_planned : the feet's measured load split tracks
        the plan's at this time constant, its correction leaking back at the other, while both planned shares are
        at least the third (:class:`gaitlab.sim.feedback.LoadShareFeedback`, added to the trunk feedback by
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


#: A replay on the subject's own body (``--subject``, a trial with the pelvis's path) follows the person's trunk
#: path (docs/design.md, "The subject's own walk", measured); False: the default retarget for every body.
PERSON_TRUNK = True
#: ... and how.
PERSON = PersonSettings()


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


def person_feedback(feedback, person, plan, ff, params: SimParams):
    """The servo's feedback on the person's path: ``feedback`` (the trunk's) plus the feet's load-split control
    (:class:`gaitlab.sim.feedback.LoadShareFeedback`, :attr:`PersonSettings.load_share_time_constant_s`); other
    runs keep ``feedback``. Docs/design.md, "What makes the landing hard"."""
    if (person is None or plan.person_com_m is None or feedback is None or PERSON.load_share_time_constant_s is None
            or ff.leg_force_jacobian_t is None):
        return feedback
    from gaitlab.sim.feedback import FeedbackSum, LoadShareFeedback
    return FeedbackSum((feedback, LoadShareFeedback(
        plan.load_share, ff.leg_force_jacobian_t, params.dt_s, time_constant_s=PERSON.load_share_time_constant_s,
        leak_time_constant_s=PERSON.load_share_leak_s, min_planned_share=PERSON.load_share_min_planned)))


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
