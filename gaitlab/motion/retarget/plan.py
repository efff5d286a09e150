"""What a retarget produces and how it is tuned: :class:`ReplayPlan`, :class:`RetargetParams` and the
retarget's fixed constants (see :mod:`gaitlab.motion.retarget.pipeline` for the method). Units: m, s, rad."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model.contact import ContactModel

#: Zero-phase low-pass of the planned vertical load that shapes the loaded feet, Hz.
LOAD_LOWPASS_HZ = 8.0

#: Time over which a stance foot leaves flat at heel-off, s.
FLAT_FADE_S = 0.05
#: Fastest a landed foot rolls from its heel to flat, deg/s (a person: ≈ 300°/s; the forefoot meets the
#: ground at rest; the clip's own foot flattens faster, in one or two of its 1/30 s frames).
MAX_ROLL_RATE_DEG_S = 300.0

#: Time over which a stance foot's sink follows its load spreading over the sole, s.
SINK_SMOOTHING_S = 0.03

#: Passes of steps 3–6 (loads, feet, trunk path, legs, CoM).
OUTER_PASSES = 3

@dataclass(frozen=True)
class RetargetParams:
    """Parameters of :func:`retarget` (see its module docstring for what each does).

    Attributes
    ----------
    flat_below_deg : a stance foot is flat from the first to the last sample within this of flat, deg.
    acceleration_weight_deg_per_m_s2 : joint deviation (deg) that 1 m/s² of trunk acceleration
        costs as much as (larger: smoother trunk, angles farther from the source).
    balance_weight_deg_per_m_s2 : joint deviation (deg) that 1 m/s² of unbalanced horizontal CoM
        acceleration (``c̈ − ω² (c − p)``, what the rig would have to supply) costs as much as.
    reach_margin_m : how far short of full extension a leg stays, m.
    soft_reach_m : the hip–ankle distance saturates smoothly over this band below its limit, m.
    swing_blend_s : length of the velocity-matching blends at each end of a swing, s.
    swing_clearance_m : swing-foot clearance in mid-swing, m.
    touchdown_speed_m_s : the clearance profile's vertical speed at touch-down, m/s.
    approach_s : duration of the clearance profile's final descent (and first rise), s.
    balance_spin : the balance rows count the limbs' angular momentum (the multibody balance; the
        retarget then needs a ``spin_fn``).
    jerk_weight_deg_per_m_s3 : joint deviation (deg) that 1 m/s³ of trunk jerk costs as much as (0: none).
    reference_weight_deg_per_mm : joint deviation (deg) that 1 mm of trunk off the person's own trunk path
        costs as much as, horizontally (used when the retarget is given that path);
        ``reference_weight_z_deg_per_mm`` vertically (a straight leg's reach sets the height within millimetres).
    leg_weight_by_load : 0–1, how much a stance leg's joint-angle rows are weighted by its load share
        (weight ``1 − a + a · share``: 0 all alike; 1 a foot that carries nothing does not count).
    max_roll_rate_deg_s : a heel strike's roll to flat peaks at no more than this, deg/s (math.inf: as fast as the
        source's own foot; a run's, ``replay_setup.RUN_RETARGET``).
    leg_joint_weights : (6,) weights of a stance leg's joint-angle rows (hip yaw, roll, pitch, knee, ankle
        pitch, roll).
    reach_weight_rad_per_m : the trunk solve's weight on how far a saturated stance leg falls short
        of its ankle (rad of joint deviation per m beyond the soft band: the legs stay within reach).
    trunk_window_s, trunk_lookahead_s : the trunk solve's windows: kept length, and how far beyond
        it (and beyond each stance begun in it) each is solved, s (``math.inf``: one window).
    convergence_m : the trunk solve stops once no unknown moves more than this in a step, m.
    iterations : Gauss–Newton iterations of the trunk path (at most, per pass and window).
    contact : the simulator's ground contact (sphere and toe springs, g), ``SimParams.contact``.
    """

    flat_below_deg: float = 2.5
    acceleration_weight_deg_per_m_s2: float = 3.6
    balance_weight_deg_per_m_s2: float = 3.6
    reach_margin_m: float = 0.0005
    soft_reach_m: float = 0.004
    swing_blend_s: float = 0.1
    swing_clearance_m: float = 0.01
    touchdown_speed_m_s: float = 0.05
    approach_s: float = 0.06
    reach_weight_rad_per_m: float = 300.0
    leg_joint_weights: tuple = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    jerk_weight_deg_per_m_s3: float = 0.0
    reference_weight_deg_per_mm: float = 0.5
    reference_weight_z_deg_per_mm: float = 0.5
    leg_weight_by_load: float = 0.0
    max_roll_rate_deg_s: float = MAX_ROLL_RATE_DEG_S
    balance_spin: bool = False
    trunk_window_s: float = 10.0
    trunk_lookahead_s: float = 2.0
    convergence_m: float = 1.0e-6
    iterations: int = 5
    contact: ContactModel = ContactModel()

    def __post_init__(self) -> None:
        for name in ("acceleration_weight_deg_per_m_s2", "soft_reach_m", "swing_blend_s", "approach_s",
                     "convergence_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise InputError(f"retarget: {name} must be a positive number, got {getattr(self, name)!r}")
        for name in ("flat_below_deg", "reach_margin_m", "swing_clearance_m", "touchdown_speed_m_s",
                     "balance_weight_deg_per_m_s2", "reach_weight_rad_per_m", "trunk_lookahead_s",
                     "jerk_weight_deg_per_m_s3", "reference_weight_deg_per_mm", "reference_weight_z_deg_per_mm",
                     "leg_weight_by_load"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InputError(f"retarget: {name} must be a non-negative number, got {getattr(self, name)!r}")
        if not (self.max_roll_rate_deg_s > 0):  # math.inf allowed: the source's own roll
            raise InputError(f"retarget: max_roll_rate_deg_s must be a positive number of deg/s (or math.inf), "
                             f"got {self.max_roll_rate_deg_s!r}")
        if not (self.trunk_window_s > 0):  # math.inf allowed: the whole trial at once
            raise InputError(f"retarget: trunk_window_s must be a positive number of seconds (or math.inf), "
                             f"got {self.trunk_window_s!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise InputError(f"retarget: iterations must be a positive integer, got {self.iterations!r}")
        if not isinstance(self.contact, ContactModel):
            raise InputError(f"retarget: contact must be a gaitlab.model.contact.ContactModel, got {self.contact!r}")

    @property
    def gravity_m_s2(self) -> float:
        """g of the contact model, m/s²."""
        return self.contact.gravity_m_s2


@dataclass(frozen=True)
class ReplayPlan:
    """A replay Wilson can do on the rig: joint targets, the trunk path and the contacts they imply.

    Attributes
    ----------
    time_s : (N,) s from 0, uniform step ``dt_s``.
    q_rad : (N, 12) joint angles, rad (ACTUATED_JOINTS order).
    toe_rad : (N, 2) planned passive toe angles [left, right], rad.
    trunk_position_in_world_m : (N, 3) trunk frame origin (pelvis centre), trunk upright, m.
    stance : (N, 2) bool stance masks; load_share : (N, 2) share of the body's load per foot.
    heading_rad, pitch_rad : (N, 2) planned foot heading and pitch (stance), rad.
    foothold_in_world_m : (N, 2, 3) the stance foot's foothold (its flat ankle's ground point), m.
    flat_progress : (N, 2) 0–1 progress of each stance's flat phase (CoP heel → metatarsals).
    source_q_rad : (N, 12) the source angles the plan was made from.
    report : what was done and how far it moved the angles (JSON-ready).
    contact : the ground contact the plan was made for (the simulator's: ``SimParams.contact``).
    person_com_m : (N, 3) the person's CoM path the plan was made to carry (a replay on the subject's own body,
        :mod:`gaitlab.motion.retarget.person`; a treadmill's belt added), or None.
    """

    dt_s: float
    time_s: np.ndarray
    q_rad: np.ndarray
    toe_rad: np.ndarray
    trunk_position_in_world_m: np.ndarray
    stance: np.ndarray
    load_share: np.ndarray
    heading_rad: np.ndarray
    pitch_rad: np.ndarray
    foothold_in_world_m: np.ndarray
    flat_progress: np.ndarray
    source_q_rad: np.ndarray
    report: dict = field(default_factory=dict)
    contact: ContactModel = ContactModel()
    person_com_m: np.ndarray | None = None

    @property
    def qd_rad_s(self) -> np.ndarray:
        return np.gradient(self.q_rad, self.dt_s, axis=0)

    def window(self, start: int, stop: int) -> "ReplayPlan":
        """The plan's samples ``[start, stop)``, times from 0 (e.g. a looped trial planned with a
        cycle of margin at each end, then cut to the cycles simulated)."""
        cut = {name: getattr(self, name)[start:stop] for name in (
            "q_rad", "toe_rad", "trunk_position_in_world_m", "stance", "load_share", "heading_rad",
            "pitch_rad", "foothold_in_world_m", "flat_progress", "source_q_rad")}
        return ReplayPlan(dt_s=self.dt_s, time_s=np.arange(stop - start) * self.dt_s, report=self.report,
                          contact=self.contact, person_com_m=None if self.person_com_m is None
                          else self.person_com_m[start:stop], **cut)


__all__ = ["FLAT_FADE_S", "LOAD_LOWPASS_HZ", "MAX_ROLL_RATE_DEG_S", "OUTER_PASSES", "ReplayPlan", "RetargetParams",
           "SINK_SMOOTHING_S"]
