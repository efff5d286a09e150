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
2. **Stance** from the foot-velocity rule (:func:`gaitlab.motion.stance.detect_stance`)
   and the load share between the feet (:func:`gaitlab.motion.stance.load_share`).
3. **Stance feet.** Each stance keeps one heading (the source's median yaw), no roll and
   the source's pitch measured from its mid-stance median (a source's foot frame need not be
   parallel to its sole), faded to flat in time between foot-flat and heel-off (the first and
   last samples within ``flat_below_deg`` of flat), so it lands on its heel, stands flat and
   pushes off over its toe. Where a foot with that pitch and its planned load
   sits is :func:`gaitlab.motion.foot_contact.stance_foot_offset` (heel, flat and toe
   rockers, the contact spheres' give, the passive toe's bend); its load comes from the
   body's dynamics (step 6), so steps 3–5 run twice.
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
   what is missing. Both legs then through the closed-form IK (:func:`gaitlab.motion.ik.leg_ik`),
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
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.sparse.linalg import spsolve
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError
from gaitlab.model.body import ACTUATED_JOINTS, LEG_JOINTS, SIDES, BodySpec, joint_limits_rad
from gaitlab.model.geometry import sphere_sites
from gaitlab.motion.foot_contact import loaded_spheres, stance_foot_offset
from gaitlab.motion.ik import foot_pose, leg_ik, leg_link_frames
from gaitlab.motion.stance import load_share, runs, source_stance
from gaitlab.motion.trial import JointTrial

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

#: Joints an exoskeleton frame locks in the sagittal retarget.
SAGITTAL_LOCKS = ("hip_roll", "hip_yaw", "ankle_roll")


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
    iterations : Gauss–Newton iterations of the trunk path.
    contact_stiffness_n_m, toe_stiffness_nm_rad : the simulator's sphere and toe springs.
    gravity_m_s2 : g, m/s².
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
    iterations: int = 5
    contact_stiffness_n_m: float = 2.0e5
    toe_stiffness_nm_rad: float = 0.6 * 180.0 / math.pi
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        for name in ("acceleration_weight_deg_per_m_s2", "soft_reach_m", "swing_blend_s", "approach_s",
                     "contact_stiffness_n_m", "gravity_m_s2"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise InputError(f"retarget: {name} must be a positive number, got {getattr(self, name)!r}")
        for name in ("flat_below_deg", "reach_margin_m", "swing_clearance_m", "touchdown_speed_m_s",
                     "toe_stiffness_nm_rad", "balance_weight_deg_per_m_s2"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InputError(f"retarget: {name} must be a non-negative number, got {getattr(self, name)!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise InputError(f"retarget: iterations must be a positive integer, got {self.iterations!r}")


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

    @property
    def qd_rad_s(self) -> np.ndarray:
        return np.gradient(self.q_rad, self.dt_s, axis=0)

    def window(self, start: int, stop: int) -> "ReplayPlan":
        """The plan's samples ``[start, stop)``, times from 0 (e.g. a looped trial planned with a
        cycle of margin at each end, then cut to the cycles simulated)."""
        cut = {name: getattr(self, name)[start:stop] for name in (
            "q_rad", "toe_rad", "trunk_position_in_world_m", "stance", "load_share", "heading_rad",
            "pitch_rad", "foothold_in_world_m", "flat_progress", "source_q_rad")}
        return ReplayPlan(dt_s=self.dt_s, time_s=np.arange(stop - start) * self.dt_s, report=self.report, **cut)


# ------------------------------------------------------------------ small helpers
def _rz(angle_rad) -> np.ndarray:
    return Rotation.from_euler("z", np.atleast_1d(angle_rad)[:, None]).as_matrix()


def _ry(angle_rad) -> np.ndarray:
    return Rotation.from_euler("y", np.atleast_1d(angle_rad)[:, None]).as_matrix()


def _mv(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", matrix, vector)


def _stance_pitch(pitch_rad: np.ndarray, flat_below_rad: float, blend_samples: int,
                  max_rate_samples: float) -> np.ndarray:
    """A stance foot's pitch: the source's, flat from foot-flat to heel-off, faded in time.

    Foot-flat is the first sample within ``flat_below_rad`` of flat, heel-off the last; the
    pitch is faded to zero over ``blend_samples`` around each (a C2 fade in time: the foot
    settles flat no faster than the source's own foot, where a fade in pitch would slap it
    down). After a heel strike (toes up at touch-down) the foot rolls down from its
    touch-down pitch on a quintic in time that takes at least as long as the source and at
    least ``1.875 |pitch| × max_rate_samples`` samples (its peak rate then is 1 rad per
    ``max_rate_samples``): it arrives flat with no angular velocity, the forefoot does not
    slap. A stance that never comes within ``flat_below_rad`` keeps the source's pitch.
    """
    p = np.asarray(pitch_rad, float)
    near = np.flatnonzero(np.abs(p) <= flat_below_rad)
    if len(near) == 0 or flat_below_rad <= 0:
        return p.copy()
    i_flat, i_off = near[0], near[-1]
    idx = np.arange(len(p))
    half = max(blend_samples // 2, 1)

    def fade(u):
        u = np.clip(u, 0.0, 1.0)
        return u**3 * (10 - 15 * u + 6 * u**2)

    heel_off = 1.0 - fade(((i_off + half) - idx) / (2 * half))  # heel-off: the source's pitch faded in
    p0 = p[0]
    if p0 < -flat_below_rad and i_flat > 0:
        # heel strike: from the touch-down pitch down to flat on a quintic in time, no faster than the
        # source and than max_rate_samples per radian allow: the forefoot lands without slapping
        span = max(i_flat + half, int(np.ceil(1.875 * abs(p0) * max_rate_samples)))
        span = max(1, min(span, i_off - half))
        out = p * heel_off
        out[:span] = p0 * (1.0 - fade(idx[:span] / span))
        return out
    foot_flat = fade((idx - (i_flat - half)) / (2 * half))
    return p * (1.0 - foot_flat * (1.0 - heel_off))


def _lowpass(x: np.ndarray, cutoff_hz: float, dt_s: float) -> np.ndarray:
    sos = butter(2, cutoff_hz, fs=1.0 / dt_s, output="sos")
    return sosfiltfilt(sos, x, axis=0, padlen=min(len(x) - 1, int(3.0 / (cutoff_hz * dt_s))))


def _check_trial(trial: JointTrial) -> float:
    steps = np.diff(trial.time_s)
    if len(steps) < 3:
        raise InputError(f"{trial.source}: retargeting needs at least 4 samples, got {len(trial.time_s)}")
    dt_s = float(np.median(steps))
    if np.ptp(steps) > 1e-6 * dt_s + 1e-9:
        raise InputError(f"{trial.source}: retargeting needs uniform sampling (steps {steps.min():.4g}–"
                         f"{steps.max():.4g} s): resample the trial first (gaitlab.motion.resample.resample)")
    return dt_s


class _Legs:
    """Leg IK with a smooth reach limit, for one body."""

    def __init__(self, spec: BodySpec, params: RetargetParams):
        self.spec = spec
        self.limit = spec.thigh_length_m + spec.shank_length_m - params.reach_margin_m
        self.soft = params.soft_reach_m

    def ik(self, side: str, ankle_rel: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 6) angles and (N,) how far short of the asked ankle the saturated leg falls (m), trunk at the origin."""
        hip = np.array([0.0, self.spec.hip_y_m(side), 0.0])
        v = ankle_rel - hip
        d = np.linalg.norm(v, axis=1)
        knee = self.limit - self.soft
        d_eff = np.where(d > knee, self.limit - self.soft * np.exp(-np.maximum(d - knee, 0.0) / self.soft), d)
        q = leg_ik(self.spec, side, np.zeros(3), np.eye(3), hip + v * (d_eff / d)[:, None], rotation,
                   check_limits=False)
        return q, d - d_eff  # how far the saturated leg falls short of the asked ankle


# ------------------------------------------------------------------ the steps
def _source_feet(spec: BodySpec, q_src: np.ndarray, sagittal: bool):
    ankle, rotation = {}, {}
    for k, side in enumerate(SIDES):
        ankle[side], rotation[side] = foot_pose(spec, side, q_src[:, 6 * k:6 * k + 6], np.zeros(3), np.eye(3))
        if sagittal:  # the locked leg moves in its hip's sagittal plane, foot flat in roll, straight ahead
            pitch = Rotation.from_matrix(rotation[side]).as_euler("ZYX")[:, 1]
            ankle[side] = ankle[side].copy()
            ankle[side][:, 1] = spec.hip_y_m(side)
            rotation[side] = _ry(pitch)
    return ankle, rotation


def _stance_feet(spec, params, stances, yaw, pitch, force, flat_below, n, sagittal, dt_s):
    """Per side: heading, pitch, StanceFoot arrays over the whole trial (zeros outside stance)."""
    heading, pitch_out, offset_world, toe, progress, feet = {}, {}, {}, {}, {}, {}
    for side in SIDES:
        heading[side] = np.zeros(n)
        pitch_out[side] = np.zeros(n)
        progress[side] = np.zeros(n)
        for a, b in stances[side]:
            heading[side][a:b] = 0.0 if sagittal else np.median(yaw[side][a:b])
            # the sole is flat in mid-stance: the source's foot frame may sit a few degrees off its sole
            # (a segment frame is not a sole), so pitch is measured from the mid-stance median
            middle = slice(a + int(0.3 * (b - a)), max(a + int(0.6 * (b - a)), a + int(0.3 * (b - a)) + 1))
            sole_pitch = float(np.median(pitch[side][middle])) if b - a >= 10 else 0.0
            pitch_out[side][a:b] = _stance_pitch(pitch[side][a:b] - sole_pitch, flat_below,
                                                 int(round(FLAT_FADE_S / dt_s)),
                                                 1.0 / (math.radians(MAX_ROLL_RATE_DEG_S) * dt_s))
            flat = np.abs(pitch_out[side][a:b]) < 1e-9
            idx = np.flatnonzero(flat)
            if len(idx) > 1:
                progress[side][a:b] = np.clip((np.arange(b - a) - idx[0]) / (idx[-1] - idx[0]), 0.0, 1.0)
            else:
                progress[side][a:b] = np.linspace(0.0, 1.0, b - a)
        # the load spreads over the sole (and gathers on the toe) in tens of ms, not in a sample:
        # the loaded sphere count is smoothed over SINK_SMOOTHING_S within each stance
        spheres = loaded_spheres(spec, pitch_out[side])
        w = max(1, int(round(SINK_SMOOTHING_S / dt_s)))
        for a, b in stances[side]:
            for _ in range(2):
                spheres[a:b] = ndimage.uniform_filter1d(spheres[a:b], w, mode="nearest")
        foot = stance_foot_offset(spec, pitch_out[side], force[side],
                                  contact_stiffness_n_m=params.contact_stiffness_n_m,
                                  toe_stiffness_nm_rad=params.toe_stiffness_nm_rad, flat_progress=progress[side],
                                  spheres=spheres)
        feet[side] = foot
        offset_world[side] = _mv(_rz(heading[side]), foot.ankle_offset_m)
        toe[side] = foot.toe_rad
    return heading, pitch_out, offset_world, toe, progress, feet


def _initial_footholds(stances, stance_id, share, flat_ankle, n, dt_s, g):
    """Footholds (flat ankle positions) chained from stance to stance at each touch-down, and the trunk path."""
    events = sorted((a, s, j) for s in SIDES for j, (a, _) in enumerate(stances[s]))
    footholds = {s: {} for s in SIDES}
    trunk = np.zeros((n, 3))
    have = np.zeros(n, bool)

    def estimate(i0, i1):
        est, wsum = np.zeros((i1 - i0, 3)), np.zeros(i1 - i0)
        for k, s in enumerate(SIDES):
            ids = stance_id[s][i0:i1]
            ok = np.array([j in footholds[s] for j in ids]) & (ids >= 0)
            if ok.any():
                f = np.array([footholds[s][j] for j in ids[ok]])
                w = share[i0:i1, k][ok] + 1e-9
                est[ok] += w[:, None] * (f - flat_ankle[s][i0:i1][ok])
                wsum[ok] += w
        return est, wsum

    for a, side, j in events:
        if not footholds["l"] and not footholds["r"]:
            footholds[side][j] = flat_ankle[side][a] + np.array([0.0, 0.0, 0.0])
        else:
            other = SIDES[1 - SIDES.index(side)]
            jo = stance_id[other][a]
            if jo >= 0 and jo in footholds[other]:
                footholds[side][j] = footholds[other][jo] - flat_ankle[other][a] + flat_ankle[side][a]
            else:  # a flight phase before this touch-down: continue the trunk's last motion, ballistic in z
                last = int(np.flatnonzero(have[:a])[-1]) if have[:a].any() else 0
                velocity = (trunk[last] - trunk[max(last - 20, 0)]) / max((last - max(last - 20, 0)) * dt_s, dt_s)
                gap = (a - last) * dt_s
                position = trunk[last] + velocity * gap + np.array([0.0, 0.0, -0.5 * g * gap * gap])
                footholds[side][j] = position + flat_ankle[side][a]
        footholds[side][j][2] = 0.0  # a foothold is the flat foot's ground point
        b = stances[side][j][1]
        est, wsum = estimate(a, b)
        ok = wsum > 0
        trunk[a:b][ok] = est[ok] / wsum[ok, None]
        have[a:b] |= ok
    if not have.all():  # flight phases: straight-line bridges (the least squares makes them ballistic)
        idx = np.flatnonzero(have)
        for a in range(3):
            trunk[:, a] = np.interp(np.arange(n), idx, trunk[idx, a])
    return footholds, trunk


def _balance_rows(n, n_var, dt_s, index, stance_id, balance, weight, flight, sagittal):
    """Linear rows of the balance residual ``c̈ − ω² (c − p)`` (x, y) in the trunk path and the footholds.

    ``c = trunk + com_offset`` (the CoM's offset from the trunk frame, from the last pass),
    ``p = Σ share (foothold + cop_offset)`` the planned centre of pressure, ``ω² = (g + c̈_z) / c_z``.
    Returns the (sparse) rows, the constant part and the row order (per axis, interior samples).
    """
    interior = np.arange(1, n - 1)
    keep = interior[~flight[interior]]
    w2 = balance["omega2"]
    blocks, consts = [], []
    for a in ((0,) if sagittal else (0, 1)):
        r = np.arange(len(keep))
        rows = [np.repeat(r, 3), r]
        cols = [np.column_stack([3 * (keep - 1) + a, 3 * keep + a, 3 * (keep + 1) + a]).ravel(), 3 * keep + a]
        vals = [np.tile([1.0, -2.0, 1.0], len(keep)) / dt_s**2, -w2[keep]]
        const = balance["com_offset_dd"][keep, a] - w2[keep] * balance["com_offset"][keep, a]
        for k, side in enumerate(SIDES):
            ids = stance_id[side][keep]
            share = balance["share"][keep, k]
            const = const + w2[keep] * share * balance["cop_offset"][side][keep, a]
            fcol = np.array([index.get((side, j), -1) if j >= 0 else -1 for j in ids])
            fixed = (ids >= 0) & (fcol < 0)  # the anchor foothold: a constant
            if fixed.any():
                anchor = balance["footholds"][side][0][a]
                const[fixed] += w2[keep][fixed] * share[fixed] * anchor
            free = fcol >= 0
            rows.append(r[free])
            cols.append(fcol[free] + a)
            vals.append(w2[keep][free] * share[free])
        m = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(keep), n_var))
        blocks.append(weight * m)
        consts.append(weight * const)
    return blocks, consts


def _solve_trunk(legs: _Legs, q_ref, stance_id, stances, footholds, offset_world, rotation_stance, trunk,
                 dt_s, params, flight, anchor, sagittal, balance=None):
    """Gauss–Newton on the trunk path and the footholds (module docstring, step 4)."""
    n = len(q_ref)
    lam = math.radians(params.acceleration_weight_deg_per_m_s2)
    index = {}
    col = 3 * n
    for s in SIDES:
        for j in range(len(stances[s])):
            if (s, j) != anchor:
                index[(s, j)] = col
                col += 2
    n_var = col
    d2 = sp.diags([np.ones(n - 2), -2.0 * np.ones(n - 2), np.ones(n - 2)], [0, 1, 2], shape=(n - 2, n)) / dt_s**2
    target = np.zeros((n - 2, 3))
    target[flight[1:-1], 2] = -params.gravity_m_s2
    reach_weight = 300.0  # rad per m beyond the soft band: the legs stay within reach
    lock = np.array([j in SAGITTAL_LOCKS for j in LEG_JOINTS]) if sagittal else np.zeros(6, bool)
    smooth_rows = [lam * (d2 @ sp.csr_matrix((np.ones(n), (np.arange(n), 3 * np.arange(n) + a)), shape=(n, n_var)))
                   for a in range(3)]
    footholds = {s: {j: f.copy() for j, f in footholds[s].items()} for s in SIDES}
    trunk = trunk.copy()
    balance_rows, balance_const = [], []
    if balance is not None and params.balance_weight_deg_per_m_s2 > 0:
        anchor_side, anchor_j = anchor
        balance = {**balance, "footholds": {s: {0: footholds[s][0]} if s == anchor_side else {} for s in SIDES}}
        balance_rows, balance_const = _balance_rows(n, n_var, dt_s, index, stance_id, balance,
                                                    math.radians(params.balance_weight_deg_per_m_s2), flight, sagittal)
    for _ in range(params.iterations):
        rows, cols, vals, rhs = [], [], [], []
        r0 = 0
        for k, s in enumerate(SIDES):
            ii = np.flatnonzero(stance_id[s] >= 0)
            if len(ii) == 0:
                continue
            ids = stance_id[s][ii]
            f = np.array([footholds[s][j] for j in ids])
            ankle_rel = f + offset_world[s][ii] - trunk[ii]
            q0, ex0 = legs.ik(s, ankle_rel, rotation_stance[s][ii])
            res = q0 - q_ref[ii, 6 * k:6 * k + 6]
            res[:, lock] = 0.0
            jac = np.empty((len(ii), 6, 3))
            jex = np.empty((len(ii), 3))
            for a in range(3):
                e = np.zeros(3)
                e[a] = 1e-6
                q1, ex1 = legs.ik(s, ankle_rel + e, rotation_stance[s][ii])
                jac[:, :, a] = (q1 - q0) / 1e-6
                jex[:, a] = (ex1 - ex0) / 1e-6
            jac[:, lock, :] = 0.0
            fcol = np.array([index.get((s, j), -1) for j in ids])
            has = fcol >= 0
            for r_block, jb, rb in [(jac[:, m, :], m, -res[:, m]) for m in range(6)] + [(reach_weight * jex, 6, -reach_weight * ex0)]:
                rr = r0 + np.arange(len(ii))
                for a in range(3):
                    rows.append(rr)
                    cols.append(3 * ii + a)
                    vals.append(-r_block[:, a])  # d(ankle_rel) = d(foothold) - d(trunk)
                    if a < 2 and not (sagittal and a == 1):
                        rows.append(rr[has])
                        cols.append(fcol[has] + a)
                        vals.append(r_block[has, a])
                rhs.append(rb)
                r0 += len(ii)
        jm = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, n_var))
        smooth_rhs = [lam * (target[:, a] - d2 @ trunk[:, a]) for a in range(3)]
        x = np.concatenate([trunk.ravel(), np.zeros(n_var - 3 * n)])
        for (side, j), c in index.items():
            x[c:c + 2] = footholds[side][j][:2]
        balance_rhs = [-(m @ x + c) for m, c in zip(balance_rows, balance_const)]
        jall = sp.vstack([jm, *smooth_rows, *balance_rows]).tocsr()
        b = np.concatenate([np.concatenate(rhs), *smooth_rhs, *balance_rhs])
        if sagittal:  # no lateral trunk motion: pin y
            pin = sp.csr_matrix((np.full(n, 1e3), (np.arange(n), 3 * np.arange(n) + 1)), shape=(n, n_var))
            jall = sp.vstack([jall, pin]).tocsr()
            b = np.concatenate([b, -1e3 * trunk[:, 1]])
        step = spsolve((jall.T @ jall + 1e-10 * sp.identity(n_var)).tocsc(), jall.T @ b)
        trunk = trunk + step[:3 * n].reshape(n, 3)
        for (s, j), c in index.items():
            footholds[s][j][:2] += step[c:c + 2]
        if np.abs(step).max() < 1e-6:
            break
    return trunk, footholds


def _swing_corrections(t, stance, ankle_src, rotation_src, ankle_plan, rotation_plan, dt_s, blend_s):
    """Swing poses: source + a linear-in-time correction with velocity-matching end blends (step 5)."""
    n = len(t)
    ankle, rotation = {}, {}
    for k, s in enumerate(SIDES):
        corr = np.hstack([ankle_plan[s] - ankle_src[s],
                          Rotation.from_matrix(np.einsum("nij,nkj->nik", rotation_plan[s], rotation_src[s])).as_rotvec()])
        for a, b in runs(~stance[:, k]):
            i0, i1 = a - 1, b
            y0 = corr[i0] if i0 >= 0 else np.zeros(6)
            y1 = corr[i1] if i1 < n else np.zeros(6)
            d0 = (corr[i0] - corr[i0 - 1]) / dt_s if i0 >= 1 else None
            d1 = (corr[i1 + 1] - corr[i1]) / dt_s if i1 + 1 < n else None
            ta = t[i0] if i0 >= 0 else t[0] - dt_s
            tb = t[i1] if i1 < n else t[-1] + dt_s
            span = tb - ta
            tt = t[a:b]
            slope = (y1 - y0) / span
            c = y0 + np.outer((tt - ta) / span, y1 - y0)
            tau = min(blend_s, span / 2)
            if d0 is not None:
                x = np.clip((tt - ta) / tau, 0.0, 1.0)
                c += np.outer((tt - ta) * (1 - x) ** 2, d0 - slope)
            if d1 is not None:
                x = np.clip((tb - tt) / tau, 0.0, 1.0)
                c += np.outer((tt - tb) * (1 - x) ** 2, d1 - slope)
            corr[a:b] = c
        ankle[s] = ankle_src[s] + corr[:, :3]
        rotation[s] = np.einsum("nij,njk->nik", Rotation.from_rotvec(corr[:, 3:]).as_matrix(), rotation_src[s])
    return ankle, rotation


def _lowest_point_m(spec: BodySpec, side: str, q_leg: np.ndarray, trunk: np.ndarray, include_toe: np.ndarray):
    """(N,) lowest sphere bottom of a foot (toe in line with it) with the trunk upright at ``trunk``, m."""
    positions, rotations = leg_link_frames(spec, side, q_leg, trunk, np.eye(3))
    z_foot, z_toe = [], []
    for site in sphere_sites(spec, side):
        link = 6 if site.on_toe else 5
        z = positions[:, link, 2] + _mv(rotations[:, link], np.array(site.offset_m))[:, 2]
        (z_toe if site.on_toe else z_foot).append(z)
    low = np.min(z_foot, axis=0)
    if z_toe:
        low = np.where(include_toe, np.minimum(low, np.min(z_toe, axis=0)), low)
    return low - spec.sphere_radius_m


def _swing_lift(spec, legs, t, stance, ankle_rel, rotation_rel, trunk, dt_s, params):
    """Vertical lift of each swing foot where it is nearer the ground than the clearance profile (step 5)."""
    n = len(t)
    lift = {}
    for k, s in enumerate(SIDES):
        lift[s] = np.zeros(n)
        swing = ~stance[:, k]
        if not swing.any():
            continue
        q, _ = legs.ik(s, ankle_rel[s], rotation_rel[s])
        for a, b in runs(swing):
            t0 = t[a - 1] if a > 0 else -math.inf
            t1 = t[b] if b < n else math.inf
            tt = t[a:b]
            since, until = tt - t0, t1 - tt
            # clearance profile: 0 at the ends; near touch-down it falls at touchdown_speed_m_s at the end
            c = params.swing_clearance_m
            slope = min(params.touchdown_speed_m_s * params.approach_s / max(c, 1e-9), 1.0) if c > 0 else 1.0

            def rise(u):
                u = np.clip(u, 0.0, 1.0)
                return slope * u + (1 - slope) * u * u * (3 - 2 * u)

            profile = c * np.minimum(rise(since / params.approach_s), rise(until / params.approach_s))
            # the passive toe bends while the foot leaves the ground: count it after the lift-off blend
            include_toe = since > params.swing_blend_s
            low = _lowest_point_m(spec, s, q[a:b], trunk[a:b], include_toe)
            need = np.maximum(profile - low, 0.0)
            if not need.any():
                continue
            w = max(1, int(round(0.02 / dt_s)))
            envelope = ndimage.maximum_filter1d(need, 2 * w + 1, mode="nearest")
            for _ in range(3):
                envelope = ndimage.uniform_filter1d(envelope, w, mode="nearest")
            u = np.clip(np.minimum(since, until) / params.approach_s, 0.0, 1.0)
            taper = u**3 * (10 - 15 * u + 6 * u**2)  # C2 to zero at lift-off and touch-down
            lift[s][a:b] = envelope * taper
    return lift


# ------------------------------------------------------------------ the retarget
def retarget(trial: JointTrial, spec: BodySpec, body_mass_kg: float, com_fn, *,
             params: RetargetParams = RetargetParams(), sagittal: bool = False) -> ReplayPlan:
    """Retarget a uniformly sampled trial onto Wilson on the rig (module docstring).

    Parameters
    ----------
    trial : the source, uniformly sampled (:func:`gaitlab.motion.resample.resample`).
    spec : Wilson's body.
    body_mass_kg : total mass, kg.
    com_fn : ``com_fn(q_rad (N, 12), toe_rad (N, 2), trunk_position_in_world_m (N, 3)) -> (N, 3)``,
        the whole-body CoM (:meth:`gaitlab.model.dynamics.BodyModel.com_in_world_m`), m.
    params : :class:`RetargetParams`.
    sagittal : retarget for the exoskeleton locks :data:`SAGITTAL_LOCKS` (those joints 0).

    Returns
    -------
    :class:`ReplayPlan`.
    """
    dt_s = _check_trial(trial)
    q_src = np.asarray(trial.angles_rad, float)
    n = len(q_src)
    t = np.arange(n) * dt_s
    g = params.gravity_m_s2
    legs = _Legs(spec, params)
    stance, walking_speed, stance_rule = source_stance(trial, spec, dt_s)
    if not stance.any():
        raise InputError(f"{trial.source}: no foot is ever in stance ({stance_rule}): is this a walk? "
                         "Replay it with --retarget none")
    share = load_share(stance)
    flight = ~stance.any(axis=1)
    q_ref = q_src.copy()
    lock = [ACTUATED_JOINTS.index(f"{s}_{j}") for s in SIDES for j in SAGITTAL_LOCKS] if sagittal else []
    q_ref[:, lock] = 0.0
    ankle_src, rotation_src = _source_feet(spec, q_src, sagittal)
    euler = {s: Rotation.from_matrix(rotation_src[s]).as_euler("ZYX") for s in SIDES}
    yaw = {s: euler[s][:, 0] for s in SIDES}
    pitch = {s: euler[s][:, 1] for s in SIDES}
    stances = {s: runs(stance[:, k]) for k, s in enumerate(SIDES)}
    stance_id = {s: np.full(n, -1) for s in SIDES}
    for s in SIDES:
        for j, (a, b) in enumerate(stances[s]):
            stance_id[s][a:b] = j
    anchor = min((stances[s][0][0], s) for s in SIDES if stances[s])[1], 0
    flat_below = math.radians(params.flat_below_deg)
    h = spec.ankle_height_m
    force = {s: share[:, k] * body_mass_kg * g for k, s in enumerate(SIDES)}  # first guess: standing loads
    footholds = trunk = None
    report_iterations = []
    for outer in range(OUTER_PASSES):
        heading, pitch_out, offset_world, toe, progress, feet = _stance_feet(
            spec, params, stances, yaw, pitch, force, flat_below, n, sagittal, dt_s)
        rotation_stance = {s: np.einsum("nij,njk->nik", _rz(heading[s]), _ry(pitch_out[s])) for s in SIDES}
        # the source's flat ankle relative to the trunk (ankle minus where the rocker and the load put it)
        flat_ankle = {s: ankle_src[s] - offset_world[s] - np.array([0.0, 0.0, h]) for s in SIDES}
        if footholds is None:
            footholds, trunk = _initial_footholds(stances, stance_id, share, flat_ankle, n, dt_s, g)
            com_offset = com_fn(q_ref, np.zeros((n, 2)), np.zeros((n, 3)))
        cop_offset = {}
        for k, s in enumerate(SIDES):
            f = feet[s]
            point = f.foot_force_fraction[:, None] * f.foot_point_m + (1 - f.foot_force_fraction[:, None]) * f.toe_point_m
            cop_offset[s] = _mv(_rz(heading[s]), point)
        com_z = trunk[:, 2] + com_offset[:, 2]
        com_z_dd = np.gradient(np.gradient(com_z, dt_s), dt_s)
        balance = {"com_offset": com_offset, "com_offset_dd": np.gradient(np.gradient(com_offset, dt_s, axis=0),
                                                                           dt_s, axis=0),
                   "omega2": (g + com_z_dd) / com_z, "cop_offset": cop_offset, "share": share}
        trunk, footholds = _solve_trunk(legs, q_ref, stance_id, stances,
                                        {s: {j: f for j, f in footholds[s].items()} for s in SIDES},
                                        {s: offset_world[s] + np.array([0.0, 0.0, h]) for s in SIDES},
                                        rotation_stance, trunk, dt_s, params, flight, anchor, sagittal, balance)
        # planned feet relative to the trunk
        ankle_plan, rotation_plan = {}, {}
        for k, s in enumerate(SIDES):
            ids = stance_id[s]
            f = np.array([footholds[s].get(j, np.zeros(3)) for j in np.maximum(ids, 0)])
            ankle_plan[s] = np.where((ids >= 0)[:, None], f + offset_world[s] + [0.0, 0.0, h] - trunk, ankle_src[s])
            rotation_plan[s] = np.where((ids >= 0)[:, None, None], rotation_stance[s], rotation_src[s])
        ankle_rel, rotation_rel = _swing_corrections(t, stance, ankle_src, rotation_src, ankle_plan, rotation_plan,
                                                     dt_s, params.swing_blend_s)
        for _ in range(2):
            lift = _swing_lift(spec, legs, t, stance, ankle_rel, rotation_rel, trunk, dt_s, params)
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
            foothold[a:b, k] = footholds[s][j] - [0.0, 0.0, 0.0]
    report = _report(trial, q_src, q, t, stance, stances, footholds, trunk, walking_speed, excess, params, sagittal,
                     dt_s, spec)
    report["stance_from"] = stance_rule
    return ReplayPlan(dt_s=dt_s, time_s=t, q_rad=q, toe_rad=toe_rad, trunk_position_in_world_m=trunk, stance=stance,
                      load_share=share, heading_rad=np.column_stack([heading[s] for s in SIDES]),
                      pitch_rad=np.column_stack([pitch_out[s] for s in SIDES]), foothold_in_world_m=foothold,
                      flat_progress=np.column_stack([progress[s] for s in SIDES]), source_q_rad=q_src, report=report)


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
    ankle_src, rotation_src = _source_feet(spec, q_src, False)
    stances = {s: runs(stance[:, k]) for k, s in enumerate(SIDES)}
    stance_id = {s: np.full(n, -1) for s in SIDES}
    for s in SIDES:
        for j, (a, b) in enumerate(stances[s]):
            stance_id[s][a:b] = j
    flat = {s: ankle_src[s] - np.array([0.0, 0.0, spec.ankle_height_m]) for s in SIDES}
    footholds, trunk = _initial_footholds(stances, stance_id, share, flat, n, dt_s, params.gravity_m_s2)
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
                      flat_progress=np.full((n, 2), 0.5), source_q_rad=q_src, report=report)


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
        "footholds_in_world_m": {names[s]: [footholds[s][j][:2].tolist() for j in sorted(footholds[s])] for s in SIDES},
        "change_from_source_deg": {j: {"rms": float(np.sqrt(np.mean(diff_deg[:, c] ** 2))),
                                       "max": float(np.abs(diff_deg[:, c]).max())}
                                   for c, j in enumerate(ACTUATED_JOINTS)},
        "trunk_acceleration_rms_m_s2": np.sqrt(np.mean(acc**2, axis=0)).tolist(),
        "leg_reach_excess_max_m": float(excess),
        "fraction_outside_joint_limits": {j: float(outside[:, c].mean())
                                          for c, j in enumerate(ACTUATED_JOINTS) if outside[:, c].any()},
        "params": {k: getattr(params, k) for k in params.__dataclass_fields__},
    }


__all__ = ["ReplayPlan", "RetargetParams", "SAGITTAL_LOCKS", "retarget", "source_plan"]
