"""The retarget's stance feet (its step 3): heading, pitch from heel strike to push-off, where the loaded foot sits.

Each stance keeps one heading (the source's median yaw), no roll and the source's pitch
from its mid-stance median, faded to flat between foot-flat and heel-off
(:func:`stance_pitch`); :func:`stance_feet` then places the loaded foot on its rockers
(:func:`gaitlab.model.foot_contact.stance_foot_offset`). :func:`source_feet` is step 1,
the source's feet relative to the trunk. Units: m, s, rad, N.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.spatial.transform import Rotation

from gaitlab.model.body import SIDES, BodySpec
from gaitlab.model.foot_contact import loaded_spheres, stance_foot_offset
from gaitlab.model.ik import foot_pose
from gaitlab.motion.retarget.plan import FLAT_FADE_S, SINK_SMOOTHING_S
from gaitlab.rotations import pitch_matrices, rotate, yaw_matrices


def stance_pitch(pitch_rad: np.ndarray, flat_below_rad: float, blend_samples: int,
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


def source_feet(spec: BodySpec, q_src: np.ndarray, sagittal: bool):
    ankle, rotation = {}, {}
    for k, side in enumerate(SIDES):
        ankle[side], rotation[side] = foot_pose(spec, side, q_src[:, 6 * k:6 * k + 6], np.zeros(3), np.eye(3))
        if sagittal:  # the locked leg moves in its hip's sagittal plane, foot flat in roll, straight ahead
            pitch = Rotation.from_matrix(rotation[side]).as_euler("ZYX")[:, 1]
            ankle[side] = ankle[side].copy()
            ankle[side][:, 1] = spec.hip_y_m(side)
            rotation[side] = pitch_matrices(pitch)
    return ankle, rotation


def stance_feet(spec, params, stances, yaw, pitch, force, flat_below, n, sagittal, dt_s):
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
            pitch_out[side][a:b] = stance_pitch(pitch[side][a:b] - sole_pitch, flat_below,
                                                 int(round(FLAT_FADE_S / dt_s)),
                                                 1.0 / (math.radians(params.max_roll_rate_deg_s) * dt_s))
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
        foot = stance_foot_offset(spec, pitch_out[side], force[side], contact=params.contact,
                                  flat_progress=progress[side], spheres=spheres)
        feet[side] = foot
        offset_world[side] = rotate(yaw_matrices(heading[side]), foot.ankle_offset_m)
        toe[side] = foot.toe_rad
    return heading, pitch_out, offset_world, toe, progress, feet


__all__ = ["pitch_matrices", "rotate", "source_feet", "stance_feet", "stance_pitch", "yaw_matrices"]
