"""The retarget's swing feet (its step 5): from each lift-off pose to the next touch-down, lifted clear of the ground.

The swing foot follows the source's foot relative to the trunk plus a correction linear in
time with velocity-matching blends at each end (:func:`swing_corrections`); where it would
come nearer the ground than a clearance profile it is lifted by a smooth envelope of what
is missing (:func:`swing_lift`, the foot's lowest sphere from :func:`lowest_point_m`).
(The planned walk's swing is :mod:`gaitlab.motion.pattern.swing`.) Units: m, s, rad.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.spatial.transform import Rotation

from gaitlab.model.body import SIDES, BodySpec
from gaitlab.model.geometry import sphere_sites
from gaitlab.model.ik import leg_link_frames
from gaitlab.rotations import rotate
from gaitlab.runlength import true_runs


def swing_corrections(t, stance, ankle_src, rotation_src, ankle_plan, rotation_plan, dt_s, blend_s):
    """Swing poses: source + a linear-in-time correction with velocity-matching end blends (step 5)."""
    n = len(t)
    ankle, rotation = {}, {}
    for k, s in enumerate(SIDES):
        corr = np.hstack([ankle_plan[s] - ankle_src[s],
                          Rotation.from_matrix(np.einsum("nij,nkj->nik", rotation_plan[s],
                                                         rotation_src[s])).as_rotvec()])
        for a, b in true_runs(~stance[:, k]):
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


def lowest_point_m(spec: BodySpec, side: str, q_leg: np.ndarray, trunk: np.ndarray, include_toe: np.ndarray):
    """(N,) lowest sphere bottom of a foot (toe in line with it) with the trunk upright at ``trunk``, m."""
    positions, rotations = leg_link_frames(spec, side, q_leg, trunk, np.eye(3))
    z_foot, z_toe = [], []
    for site in sphere_sites(spec, side):
        link = 6 if site.on_toe else 5
        z = positions[:, link, 2] + rotate(rotations[:, link], np.array(site.offset_m))[:, 2] - site.radius_m
        (z_toe if site.on_toe else z_foot).append(z)
    low = np.min(z_foot, axis=0)
    if z_toe:
        low = np.where(include_toe, np.minimum(low, np.min(z_toe, axis=0)), low)
    return low


def swing_lift(spec, legs, t, stance, ankle_rel, rotation_rel, trunk, dt_s, params):
    """Vertical lift of each swing foot where it is nearer the ground than the clearance profile (step 5)."""
    n = len(t)
    lift = {}
    for k, s in enumerate(SIDES):
        lift[s] = np.zeros(n)
        swing = ~stance[:, k]
        if not swing.any():
            continue
        q = np.zeros((n, 6))  # the swing samples' angles (the IK is per sample: the stance ones are not needed)
        q[swing] = legs.ik(s, ankle_rel[s][swing], rotation_rel[s][swing])[0]
        for a, b in true_runs(swing):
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
            low = lowest_point_m(spec, s, q[a:b], trunk[a:b], include_toe)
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


__all__ = ["lowest_point_m", "swing_corrections", "swing_lift"]
