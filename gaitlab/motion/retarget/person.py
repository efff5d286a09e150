"""The person's own trunk path, for a replay on the subject's own body: their hips, their trunk's CoM.

A trial from OpenSim carries the pelvis's pose in the lab (``pelvis_tx/ty/tz``, tilt, list,
rotation; :class:`gaitlab.motion.trials.trial.PelvisPath`) and often the lumbar angles. With
the subject's scaled model (:class:`gaitlab.model.osim.UpperBody`: the hip centres, the pelvis
and the torso with their masses and CoMs in the trunk frame) that says where the person's
trunk was, so the replay need not invent a trunk path:

- **the hips**: ``h = p − R_pelvis o`` (``o`` the pelvis origin relative to the hip centres'
  midpoint, Wilson's trunk origin), in a *walking frame*: the lab turned about the vertical by
  the mean pelvis heading (the loader's pelvis compensation takes each sample's heading out of
  the hip angles, so the legs are expressed in that heading) and moved so the walk starts at
  x = y = 0;
- **the upper body's CoM**: ``u = h + (m_p R c_p + m_t R (b + B R_L Bᵀ (c_t − b))) / (m_p + m_t)``
  (``R`` the pelvis orientation with its mean heading removed, ``c_p``, ``c_t`` the pelvis's
  and the torso's CoMs, ``b`` the back joint, ``B`` its frame, ``R_L`` the lumbar Z-X-Y rotation;
  the lumbar angles at 0 without lumbar columns). The person leans: on the development walk
  the upper body's CoM sits on average 13 mm ahead of where the model's upright pose puts it
  (:attr:`PersonTrunk.trunk_com_m`, the mean of ``u − h``, is the trunk's CoM of a body lumped
  in the posture walked in);
- **the trunk reference**: Wilson's trunk is rigid and upright, so it can have the person's
  hips or the person's upper-body CoM, not both: ``x_ref = u − c̄`` (``c̄`` that mean offset)
  is the hips plus the upper body's motion relative to them (≈ 2 mm RMS on the development
  walk, but it carries ≈ 35 N of the fore-aft ground force: the upright trunk on the hips
  alone put the CoM's acceleration 47 N RMS off the plates', on this path 10 N);
- a **treadmill** (the stance feet move backward in the lab at the belt's speed) is recognised
  from the source's feet and the belt added back (:func:`belt_speed_m_s`).

Units: m, s, rad, kg.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from gaitlab.model.body import LEG_LINKS, SIDES, BodySpec, LinkInertial
from gaitlab.model.geometry import link_coms_m, sphere_sites
from gaitlab.model.ik import leg_link_frames
from gaitlab.motion.trials.trial import PelvisPath
from gaitlab.rotations import rotate, yaw_matrices

if TYPE_CHECKING:
    from gaitlab.model.osim import UpperBody

#: A walk is on a treadmill when its stance feet move backward in the lab faster than this share of the
#: walking speed (an overground walk's planted feet: a few per cent, from the model's fit).
TREADMILL_SHARE = 0.25
#: The low-passed change of a leg's angles is pinned to the retarget's at each touch-down and lift-off by a
#: Gaussian of this σ, s (:func:`smoothed_correction`).
PIN_SIGMA_S = 0.05
#: OpenSim's y-up axes in ours (x forward, y left, z up): the same turn as the loaders'.
_Y_UP_TO_Z_UP = Rotation.from_euler("x", 90, degrees=True)


@dataclass(frozen=True)
class PersonTrunk:
    """The person's trunk along a trial, in the walking frame (module docstring).

    Attributes
    ----------
    hips_m : (N, 3) the hip centres' midpoint, m.
    upper_com_m : (N, 3) the upper body's (pelvis, torso and above) CoM, m.
    trunk_com_m : (3,) the upper body's mean CoM relative to the hips, in the upright trunk's axes, m.
    reference_m : (N, 3) where Wilson's upright trunk puts its origin to carry its CoM as the person's
        upper body did: ``upper_com_m − trunk_com_m``, m.
    heading_rad : the lab heading turned out (the pelvis's mean heading), rad.
    lumbar : the lumbar angles were read (else taken as 0).
    pelvis_rotation : (N, 3, 3) the pelvis's orientation in the walking frame.
    """

    hips_m: np.ndarray
    upper_com_m: np.ndarray
    trunk_com_m: np.ndarray
    reference_m: np.ndarray
    heading_rad: float
    lumbar: bool
    pelvis_rotation: np.ndarray

    def with_belt(self, speed_m_s: float, time_s: np.ndarray) -> "PersonTrunk":
        """The same walk on the ground: every path moved forward at ``speed_m_s`` (a treadmill's belt)."""
        shift = np.column_stack([speed_m_s * np.asarray(time_s, float), 0 * time_s, 0 * time_s])
        return PersonTrunk(self.hips_m + shift, self.upper_com_m + shift, self.trunk_com_m,
                           self.reference_m + shift, self.heading_rad, self.lumbar, self.pelvis_rotation)

    def com_m(self, spec: BodySpec, q_rad: np.ndarray) -> np.ndarray:
        """(N, 3) the person's whole-body CoM: the upper body's, and the legs of ``q_rad`` (N, 12) (the source's
        pelvis-compensated angles) hung from the person's hips, turned back by the pelvis's heading about each
        hip (the loader took it out of the hip angles), m."""
        yaw = np.arctan2(self.pelvis_rotation[:, 1, 0], self.pelvis_rotation[:, 0, 0])
        turn = yaw_matrices(yaw)
        total = spec.trunk_mass_kg * self.upper_com_m
        for k, side in enumerate(SIDES):
            hip = np.array([0.0, spec.hip_y_m(side), 0.0])
            positions, rotations = leg_link_frames(spec, side, np.asarray(q_rad, float)[:, 6 * k:6 * k + 6],
                                                   np.zeros(3), np.eye(3))
            coms, masses = link_coms_m(spec, side), spec.legs()[side]
            for i, link in enumerate(LEG_LINKS):
                mass = getattr(masses, "toe" if link == "toe_link" else link)
                point = positions[:, i] + rotate(rotations[:, i], np.asarray(coms[link], float)) - hip
                total = total + mass * (self.hips_m + rotate(self.pelvis_rotation, hip) + rotate(turn, point))
        return total / spec.total_mass_kg()


def person_trunk(pelvis: PelvisPath, upper: UpperBody) -> PersonTrunk:
    """The person's hips, upper-body CoM and Wilson's trunk reference from a pelvis path (module docstring)."""
    from gaitlab.model.osim import WILSON_FROM_OPENSIM
    rotation = _Y_UP_TO_Z_UP * Rotation.from_euler("ZXY", np.asarray(pelvis.angles_rad, float)) * _Y_UP_TO_Z_UP.inv()
    forward = rotation.apply([1.0, 0.0, 0.0])
    heading = float(np.arctan2(np.mean(np.sin(np.arctan2(forward[:, 1], forward[:, 0]))),
                               np.mean(np.cos(np.arctan2(forward[:, 1], forward[:, 0])))))
    walking = Rotation.from_euler("z", -heading)
    r = (walking * rotation).as_matrix()  # the pelvis in the walking frame
    origin = np.asarray(pelvis.position_m, float)
    hips = walking.apply(origin - rotation.apply(np.asarray(upper.pelvis_origin_m, float)))
    hips = hips - hips[0] * np.array([1.0, 1.0, 0.0])
    if pelvis.lumbar_rad is not None:
        lumbar = Rotation.from_euler("ZXY", np.asarray(pelvis.lumbar_rad, float)).as_matrix()
        lumbar = WILSON_FROM_OPENSIM @ lumbar @ WILSON_FROM_OPENSIM.T
    else:
        lumbar = np.broadcast_to(np.eye(3), (len(hips), 3, 3))
    back, frame = np.asarray(upper.back_joint_m), np.asarray(upper.back_frame)
    torso = back + np.einsum("ij,njk,lk,l->ni", frame, lumbar, frame, np.asarray(upper.torso_com_m) - back)
    mass = upper.pelvis_mass_kg + upper.torso_mass_kg
    in_trunk = (upper.pelvis_mass_kg * np.asarray(upper.pelvis_com_m) + upper.torso_mass_kg * torso) / mass
    offset = np.einsum("nij,nj->ni", r, in_trunk)
    mean = offset.mean(axis=0)
    return PersonTrunk(hips_m=hips, upper_com_m=hips + offset, trunk_com_m=mean, reference_m=hips + offset - mean,
                       heading_rad=heading, lumbar=pelvis.lumbar_rad is not None, pelvis_rotation=r)


def with_trunk_com(spec: BodySpec, trunk_com_m) -> BodySpec:
    """``spec`` with its trunk's CoM moved to ``trunk_com_m`` (3,) m (trunk frame; the inertia about the CoM kept):
    a subject's trunk lumped in the posture they walked in (the mean lean of a trial's pelvis and lumbar angles,
    :mod:`gaitlab.motion.retarget.person`). The name gains the CoM's digest (its URDF is its own)."""
    com = tuple(float(f"{v:.9g}") for v in np.asarray(trunk_com_m, float))
    trunk = spec.link_inertial("trunk")
    inertials = tuple((k, LinkInertial(com, v.inertia_kg_m2) if k == "trunk" else v) for k, v in spec.inertials)
    if not any(k == "trunk" for k, _ in spec.inertials):
        inertials = inertials + (("trunk", LinkInertial(com, trunk.inertia_kg_m2)),)
    digest = hashlib.sha256(json.dumps(com).encode()).hexdigest()[:6]
    return replace(spec, name=f"{spec.name}-lean{digest}", trunk_com_height_m=com[2], inertials=inertials)


def sole_depth_m(spec: BodySpec, plan) -> np.ndarray:
    """(N, 2) the lowest contact sphere's bottom of each foot [left, right] of ``plan`` above the ground, m."""
    out = np.zeros((len(plan.time_s), 2))
    for k, side in enumerate(SIDES):
        positions, rotations = leg_link_frames(spec, side, plan.q_rad[:, 6 * k:6 * k + 6],
                                               plan.trunk_position_in_world_m, np.eye(3), plan.toe_rad[:, k])
        heights = []
        for site in sphere_sites(spec, side):
            link = LEG_LINKS.index("toe_link" if site.on_toe else "foot")
            centre = positions[:, link] + rotate(rotations[:, link], np.asarray(site.offset_m, float))
            heights.append(centre[:, 2] - site.radius_m)
        out[:, k] = np.min(heights, axis=0)
    return out


def smoothed_correction(plan, spec: BodySpec, lowpass_hz: float, replant_hz: float | None,
                        highest_sole_share: float = 0.0):
    """``plan`` with its joints the source's plus the retarget's change of them low-passed at ``lowpass_hz``, and
    (``replant_hz``) the trunk's height moved by the loaded soles' change of depth low-passed at that.

    The soles' change is weighted by load, and ``highest_sole_share`` (0–1) of it taken from the stance sole
    the smoothing raised most instead: in double support that is the trailing foot near toe-off (up to 7 mm
    above its planned depth on the development walk, where both soles sit 2–6 mm deeper on average), which
    the trunk then keeps on the ground as planned (simulated, 0.3: double support 27.5 → 27.9 %, plates
    31.7 %; hip flexion peak 2.3 / 2.3 → 2.2 / 2.1× the person's; 0.5 and 1: vGRF r below 0.95).

    The retarget's change of the angles on the person's trunk path is the planted feet's geometry (a heel
    strike's roll to flat, the rockers' hand-overs: 10–17° of knee in 50 ms on the development walk); replayed
    as it is, its accelerations and the contact forces they imply are the joints' moments (hip flexion r 0.26,
    peak 7× the person's in the simulation). Low-passed, the joints keep the person's motion and the slow part
    of the fit, pinned to the retarget's exact change at each touch-down and lift-off (a Gaussian bump of
    σ :data:`PIN_SIGMA_S`: the foot lands and leaves where and when planned); the stance soles then sit a few
    millimetres off the planned depth, which the trunk's height takes back where a foot carries the load
    (docs/design.md, "The subject's own walk").
    """
    from scipy.signal import butter, sosfiltfilt

    def low(x, cutoff_hz):
        sos = butter(2, cutoff_hz, fs=1.0 / plan.dt_s, output="sos")
        return sosfiltfilt(sos, x, axis=0, padlen=min(len(x) - 1, int(3.0 / (cutoff_hz * plan.dt_s))))

    change = plan.q_rad - plan.source_q_rad
    smooth_change = low(change, lowpass_hz)
    for k in range(len(SIDES)):  # each touch-down and lift-off as planned: the slow change pinned there
        cols, steps = slice(6 * k, 6 * k + 6), np.diff(plan.stance[:, k].astype(int))
        for edge in np.concatenate([np.flatnonzero(steps == 1) + 1, np.flatnonzero(steps == -1)]):
            bump = np.exp(-0.5 * ((plan.time_s - plan.time_s[edge]) / PIN_SIGMA_S) ** 2)
            smooth_change[:, cols] += bump[:, None] * (change[edge, cols] - smooth_change[edge, cols])
    smooth = replace(plan, q_rad=plan.source_q_rad + smooth_change)
    if replant_hz is None:
        return smooth
    depth_change = sole_depth_m(spec, smooth) - sole_depth_m(spec, plan)
    trunk = plan.trunk_position_in_world_m.copy()
    loaded = np.sum(plan.load_share * plan.stance * depth_change, axis=1)
    highest = np.where(plan.stance, depth_change, -np.inf).max(axis=1)
    highest[~plan.stance.any(axis=1)] = 0.0
    trunk[:, 2] -= low((1.0 - highest_sole_share) * loaded + highest_sole_share * highest, replant_hz)
    return replace(smooth, trunk_position_in_world_m=trunk)


def person_height(plan, spec: BodySpec, reach, share: float, lowpass_hz: float, max_pivot_rad: float = 0.35):
    """``plan`` with its trunk's height moved by ``share`` of the person's CoM height less the plan's (mean removed,
    low-passed at ``lowpass_hz``) and every leg re-solved to keep its foot where ``plan`` has it; a stance leg that
    would then reach beyond ``reach.limit − reach.soft`` pitches its foot about the sole's end (its front sphere when
    the hip is ahead of the ankle: an earlier heel rise; else its heel) by the least angle that reaches (at most
    ``max_pivot_rad``), low-passed alike. Hz, m, rad.

    Why: the planned vertical force ``M (g + z̈)`` follows the plates only as well as the plan's CoM height follows
    the person's. The person's CoM height is out of Wilson's reach where the person's ankle stands higher than
    Wilson's foot puts it (the shoe: on the development walk 7 mm flat, 24–27 mm after a heel strike, 6–10 mm at
    push-off): the plan's CoM dips 20 mm deeper than the person's in double support, where the trailing leg is
    straight. The foot's pitch gives the legs that reach. Applied before :func:`smoothed_correction`, which then
    low-passes this change of the joints with the retarget's (applied after it, the IK's fast change reaches the
    joints: hip flexion peaks 3–5× in the simulation). ``reach``: the trunk solve's
    :class:`gaitlab.motion.retarget.reach.ReachLimitedLegs` (its soft saturation takes what the pivot leaves).
    docs/design.md, "The subject's own walk".
    """
    from scipy.signal import butter, sosfiltfilt

    from gaitlab.model.ik import whole_body_com_in_world

    n = len(plan.time_s)
    sos = butter(2, lowpass_hz, fs=1.0 / plan.dt_s, output="sos")
    padlen = min(n - 1, int(3.0 / (lowpass_hz * plan.dt_s)))
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    trunk = plan.trunk_position_in_world_m
    com = whole_body_com_in_world(spec, plan.q_rad, trunk, eye, plan.toe_rad)
    diff = np.asarray(plan.person_com_m)[:, 2] - com[:, 2]
    dz = share * sosfiltfilt(sos, diff - diff.mean(), padlen=padlen)
    new_trunk = trunk + np.column_stack([0 * dz, 0 * dz, dz])
    q, target = plan.q_rad.copy(), reach.limit - reach.soft
    pivots = np.zeros((n, 2))
    for k, side in enumerate(SIDES):
        positions, rotations = leg_link_frames(spec, side, plan.q_rad[:, 6 * k:6 * k + 6], trunk, eye,
                                               plan.toe_rad[:, k])
        ankle, rotation = positions[:, 5], rotations[:, 5]
        hip = new_trunk + np.array([0.0, spec.hip_y_m(side), 0.0])
        heading = plan.heading_rad[:, k]
        forward = np.column_stack([np.cos(heading), np.sin(heading), 0 * heading])
        lateral = np.column_stack([-np.sin(heading), np.cos(heading), 0 * heading])
        links = [LEG_LINKS.index("toe_link" if site.on_toe else "foot") for site in sphere_sites(spec, side)]
        soles = np.stack([positions[:, i] + rotate(rotations[:, i], np.asarray(site.offset_m, float))
                          - np.array([0.0, 0.0, site.radius_m]) for i, site in zip(links, sphere_sites(spec, side))],
                         axis=1)  # (N, spheres, 3) each sphere's bottom
        along = np.einsum("nsj,nj->ns", soles, forward)
        ahead = np.einsum("nj,nj->n", hip - ankle, forward) > 0
        pivot = soles[np.arange(n), np.where(ahead, along.argmax(axis=1), along.argmin(axis=1))]
        sign = np.where(ahead, 1.0, -1.0)  # + about the lateral axis lowers what is ahead: the heel rises

        def turned(angle):
            r = Rotation.from_rotvec(lateral * (sign * angle)[:, None]).as_matrix()
            return pivot + np.einsum("nij,nj->ni", r, ankle - pivot), r

        lo, hi = np.zeros(n), np.full(n, max_pivot_rad)
        for _ in range(30):  # the least pitch that brings the ankle within reach (bisection, vectorised)
            mid = 0.5 * (lo + hi)
            far = np.linalg.norm(turned(mid)[0] - hip, axis=1) > target
            lo, hi = np.where(far, mid, lo), np.where(far, hi, mid)
        need = np.where((np.linalg.norm(ankle - hip, axis=1) > target) & plan.stance[:, k], hi, 0.0)
        pivots[:, k] = np.maximum(sosfiltfilt(sos, need, padlen=padlen), 0.0)
        moved, r = turned(pivots[:, k])
        q[:, 6 * k:6 * k + 6] = reach.ik(side, moved - new_trunk, np.einsum("nij,njk->nik", r, rotation))[0]
    report = {**plan.report, "person_height": {
        "share": share, "trunk_moved_rms_m": float(np.std(dz)),
        "foot_pivot_max_deg": np.degrees(pivots.max(axis=0)).tolist(),
        "foot_pivot_rms_in_stance_deg": [float(np.degrees(np.sqrt(np.mean(pivots[plan.stance[:, k], k] ** 2))))
                                         for k in range(2)]}}
    return replace(plan, q_rad=q, trunk_position_in_world_m=new_trunk, report=report)


#: A run's vertical plan follows the person's pelvis height low-passed at this, Hz
#: (:func:`run_vertical_acceleration_m_s2`).
RUN_HEIGHT_LOWPASS_HZ = 8.0


def run_vertical_acceleration_m_s2(pelvis: PelvisPath, dt_s: float,
                                   cutoff_hz: float = RUN_HEIGHT_LOWPASS_HZ, gravity_m_s2: float = 9.81) -> np.ndarray:
    """(N,) a runner's vertical CoM acceleration from the pelvis's height (its origin, uniformly sampled at ``dt_s``),
    low-passed at ``cutoff_hz``, m/s², never below ``−gravity_m_s2``.

    Running's vertical ground force is ``M (g + z̈_CoM)``; the pelvis carries most of the body's mass and its
    height moves with the CoM's within millimetres (the legs swing fore and aft, not up): on the development run
    (treadmill, 2 m/s) ``M (g + z̈_pelvis)`` at 8 Hz follows the plates' total vertical force at r 0.974, peak
    2.39 BW against the plates' 2.25, 0.20 BW RMS. The trunk's smooth default path (acceleration 0 in stance)
    plans 1.23 BW and leaves the rig holding the flights (docs/design.md, "Running").
    """
    from scipy.signal import butter, sosfiltfilt
    height = np.asarray(pelvis.position_m, float)[:, 2]
    sos = butter(2, cutoff_hz, fs=1.0 / dt_s, output="sos")
    smooth = sosfiltfilt(sos, height, padlen=min(len(height) - 1, int(3.0 / (cutoff_hz * dt_s))))
    # the ground pushes, never pulls: the CoM falls no faster than g (the pelvis's own tilt and bounce dip below)
    return np.maximum(np.gradient(np.gradient(smooth, dt_s), dt_s), -gravity_m_s2)


def run_vertical_of(replay, spec: BodySpec, dt_s: float, gravity_m_s2: float = 9.81) -> np.ndarray | None:
    """(N,) the person's vertical CoM acceleration for a run's trunk solve (:func:`run_vertical_acceleration_m_s2`),
    or None: a walk (the stance rule finds no flight at half the hand-overs), or no pelvis path in the trial."""
    pelvis = replay.meta.pelvis_path
    if pelvis is None or len(pelvis.position_m) != len(replay.time_s):
        return None
    from gaitlab.motion.retarget.stance import RUNNING, source_timing
    if source_timing(replay, spec, dt_s).activity != RUNNING:
        return None
    return run_vertical_acceleration_m_s2(pelvis, dt_s, gravity_m_s2=gravity_m_s2)


def belt_speed_m_s(stance: np.ndarray, ankle_in_world_m: dict, dt_s: float, walking_speed_m_s: float) -> float:
    """A treadmill's belt speed from the source's stance feet in the lab (0 overground), m/s.

    ``stance`` (N, 2) the stance masks [left, right]; ``ankle_in_world_m`` per side (N, 3) the source's
    ankle on the person's trunk path. The median fore-aft speed of the middle half of every stance:
    planted feet stand still overground and move backward at the belt's speed on a treadmill.
    """
    speeds = []
    for k, side in enumerate(("l", "r")):
        velocity = np.gradient(ankle_in_world_m[side][:, 0], dt_s)
        mask = stance[:, k].copy()
        edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            quarter = (b - a) // 4
            speeds.append(velocity[a + quarter:b - quarter])
    if not speeds or not np.concatenate(speeds).size:
        return 0.0
    feet = float(np.median(np.concatenate(speeds)))
    return -feet if -feet > TREADMILL_SHARE * abs(walking_speed_m_s) else 0.0


__all__ = ["PIN_SIGMA_S", "PersonTrunk", "RUN_HEIGHT_LOWPASS_HZ", "TREADMILL_SHARE", "belt_speed_m_s", "person_height",
           "person_trunk", "run_vertical_acceleration_m_s2", "run_vertical_of", "smoothed_correction", "sole_depth_m",
           "with_trunk_com"]
