"""Where a loaded stance foot sits: heel, flat and toe rockers with the contact's give and the passive toe.

A planned stance foot must be where the simulated one will be under its load, to a
millimetre: a stance leg is stiff along its length, so every millimetre the plan puts a
loaded foot too high or too low costs tens to hundreds of newtons. Three things move a
loaded foot against a rigid one (all in the foot's heading frame, x forward, z up):

- **rockers**: with the foot pitched toes-up (``pitch < 0``, heel strike) it rolls on its
  heel sphere (radius ``BodySpec.heel_radius_m``: a rounded heel's centre moves ``R`` per radian);
  flat it stands on all its spheres; pitched heel-up (``pitch > 0``, push-off)
  it turns over the toe;
- **the contact's give**: each contact sphere is a spring of ``contact.sphere_stiffness_n_m``, the
  heel sphere one of its own (``contact.heel_k_n_m``), so a load ``F`` sinks the foot by ``F / K``
  with ``K`` the stiffness of the spheres that carry it (:func:`loaded_stiffness`: the heel sphere's
  ``k_heel`` on the heel rocker, ``k_heel + (n − 1) k`` flat, the toe link's ``n_toe k`` on the toe
  rocker; blended smoothly in pitch);
- **the passive toe**: on the toe rocker the toe link carries the load at its spheres,
  ``ℓ`` ahead of the toe joint, so the toe spring of stiffness ``k_toe`` bends to
  ``φ = min(pitch, F ℓ / k_toe)``. Heavily loaded, the toe lies flat (``φ = pitch``) holding
  ``k_toe φ / ℓ`` and the rest stands on the metatarsal spheres: the foot turns about a point
  between them and the toe joint; lightly loaded (towards toe-off) the toe straightens and
  the foot and toe turn together over the toe spheres.

:func:`stance_foot_offset` gives the ankle's displacement from where it is when the
foot is flat and unloaded (the foothold), the toe angle, and where the ground's force
acts — on the foot link and on the toe link — for given pitch and load. :func:`sole_tilt`
gives the pitch a nominally flat loaded foot needs to carry its load at a given point (a
flat foot on springy spheres carries it at their centroid only).

Units: m, rad, N, N/m, N·m/rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gaitlab.model.body import BodySpec
from gaitlab.model.contact import ContactModel
from gaitlab.model.geometry import sole_landmarks, sphere_sites
from gaitlab.rotations import pitch_matrices, rotate

#: Pitch (rad) over which the load passes from the heel sphere, or the toe spheres, to the whole sole.
BLEND_PITCH_RAD = np.radians(2.5)
#: The toe's bend passes smoothly (over this angle, rad) from lying flat to straightening as the load falls.
SMOOTH_MIN_RAD = np.radians(3.0)


@dataclass(frozen=True)
class StanceFoot:
    """A loaded stance foot along a trajectory (heading frame: x forward, z up; origin at the foothold).

    Attributes
    ----------
    ankle_offset_m : (N, 3) the ankle minus its flat, unloaded position, m.
    toe_rad : (N,) toe dorsiflexion, rad (0 = in line with the foot).
    foot_force_fraction : (N,) share of the foot's load on the foot link (the rest on the toe link).
    foot_point_m, toe_point_m : (N, 3) ground points where each link's share acts, relative
        to the foothold's ground point (the ankle's flat position minus the ankle height), m.
    """

    ankle_offset_m: np.ndarray
    toe_rad: np.ndarray
    foot_force_fraction: np.ndarray
    foot_point_m: np.ndarray
    toe_point_m: np.ndarray


def _smooth_min(a: np.ndarray, b: np.ndarray, width: float) -> np.ndarray:
    """A C1 minimum of a and b, rounded over ``width`` (polynomial smooth-min)."""
    h = np.clip(0.5 + 0.5 * (b - a) / width, 0.0, 1.0)
    return b * (1 - h) + a * h - width * h * (1 - h)


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)


def sole_geometry(spec: BodySpec) -> dict:
    """Heel sphere, toe joint, toe spheres and metatarsal line of the foot (ankle frame, m), as a dict.

    The values of :func:`gaitlab.model.geometry.sole_landmarks` under the keys ``heel_x``,
    ``met_x``, ``toe_lever_m``, ``n_foot``, ``n_toe``, ``center_z``.
    """
    g = sole_landmarks(spec)
    return {"heel_x": g.heel_x_m, "met_x": g.met_x_m, "toe_lever_m": g.toe_lever_m,
            "n_foot": g.n_foot, "n_toe": g.n_toe, "center_z": g.center_z_m}


def loaded_spheres(spec: BodySpec, pitch_rad) -> np.ndarray:
    """(N,) how many contact spheres carry a foot's load at a pitch: 1 heel sphere, all, or the toe's (blended)."""
    pitch = np.atleast_1d(np.asarray(pitch_rad, float))
    g = sole_landmarks(spec)
    heel_weight = _smoothstep(-pitch / BLEND_PITCH_RAD)
    toe_weight = _smoothstep(pitch / BLEND_PITCH_RAD)
    return heel_weight + (1.0 - heel_weight - toe_weight) * (g.n_foot + g.n_toe) + toe_weight * max(g.n_toe, 1)


def loaded_stiffness(spec: BodySpec, pitch_rad, contact: ContactModel, spheres=None) -> np.ndarray:
    """(N,) the stiffness (N/m) of the spheres that carry a foot's load at a pitch, in parallel.

    ``spheres`` (N,) the loaded sphere count (default :func:`loaded_spheres`, possibly smoothed by
    the caller): ``n`` spheres of stiffness ``k``, the heel's ``k_heel`` in place of one of them while
    the heel is among them — always on the heel side (pitch <= 0: the load starts on the heel and
    spreads forward), and on the toe side in the share ``(n − n_toe) / (n_all − n_toe)`` (the load
    leaves the heel first). 1 sphere on the heel rocker: ``k_heel``; flat: ``k_heel + (n_all − 1) k``.
    """
    pitch = np.atleast_1d(np.asarray(pitch_rad, float))
    n = loaded_spheres(spec, pitch) if spheres is None else np.asarray(spheres, float)
    g = sole_landmarks(spec)
    k, k_heel = contact.sphere_stiffness_n_m, contact.heel_k_n_m
    if not any(s.switch == "heel" for s in spec.spheres) or k_heel == k:
        return k * n
    n_all = g.n_foot + g.n_toe
    toe_side = np.clip((n - g.n_toe) / max(n_all - g.n_toe, 1), 0.0, 1.0)
    return k * n + (k_heel - k) * np.where(pitch <= 0, 1.0, toe_side)


def stance_foot_offset(spec: BodySpec, pitch_rad, normal_force_n, *, contact: ContactModel, flat_progress=None,
                       spheres=None) -> StanceFoot:
    """The loaded stance foot of the module docstring for given pitch and load.

    Parameters
    ----------
    spec : body (foot geometry and contact spheres), m.
    pitch_rad : (N,) foot pitch in its heading frame, rad; < 0 toes up, > 0 heel up.
    normal_force_n : (N,) the ground's normal force on this foot, N (>= 0).
    contact : the ground contact (the spheres' and the heel's stiffness, N/m; the passive toe's spring, N·m/rad).
    flat_progress : (N,) 0–1, how far the centre of pressure has moved from the heel to
        the metatarsal heads on a flat foot (default: midfoot, 0.5).
    spheres : (N,) the loaded sphere count to sink the foot by (default :func:`loaded_spheres`;
        a caller may smooth it in time: a load spreads over the sole in tens of ms).

    Returns
    -------
    :class:`StanceFoot`.
    """
    toe_stiffness_nm_rad = contact.toe_stiffness_nm_rad
    pitch = np.atleast_1d(np.asarray(pitch_rad, float))
    force = np.clip(np.broadcast_to(np.asarray(normal_force_n, float), pitch.shape), 0.0, None)
    g = sole_landmarks(spec)
    r, zc = spec.sphere_radius_m, g.center_z_m
    heel_weight = _smoothstep(-pitch / BLEND_PITCH_RAD)  # 1 on the heel rocker
    toe_weight = _smoothstep(pitch / BLEND_PITCH_RAD)  # 1 on the toe rocker
    sink = force / loaded_stiffness(spec, pitch, contact, spheres)

    offset = np.zeros(pitch.shape + (3,))
    offset[:, 2] = -sink
    toe_rad = np.zeros_like(pitch)
    # heel rocker: the heel sphere (radius R, its centre R − r above the others') rolls without slip
    big_r = g.heel_radius_m
    heel = np.array([g.heel_x_m, 0.0, zc + big_r - r])
    on_heel = pitch < 0
    if on_heel.any():
        p = pitch[on_heel]
        offset[on_heel] += heel + np.column_stack([big_r * p, 0 * p, 0 * p]) - rotate(pitch_matrices(p), heel)
    # toe rocker: the toe bends to phi = min(pitch, F l / k_toe), the toe spheres roll
    on_toe = pitch > 0
    lever = g.toe_lever_m
    joint = np.array([g.toe_joint_x_m, 0.0, zc])
    sphere = np.array([lever, 0.0, 0.0])
    if on_toe.any():
        p = pitch[on_toe]
        f = force[on_toe]
        phi = (_smooth_min(p, f * lever / toe_stiffness_nm_rad, SMOOTH_MIN_RAD)
               if toe_stiffness_nm_rad > 0 else p)
        phi = np.clip(phi, 0.0, p)
        alpha = p - phi  # the toe link's own pitch (tip down)
        over_toe = (joint + sphere + np.column_stack([r * alpha, 0 * p, 0 * p])
                    - rotate(pitch_matrices(p), joint) - rotate(pitch_matrices(alpha), sphere))
        # heavily loaded, the bent toe holds only k φ / ℓ: the rest stands on the metatarsal spheres,
        # so the foot turns about a point between them and the toe joint (at the joint once the toe
        # holds it all)
        held = toe_stiffness_nm_rad * p / lever
        toe_part = np.clip(np.divide(held, f, out=np.ones_like(f), where=f > 0), 0.0, 1.0)
        pivot = np.column_stack([g.met_x_m + (g.toe_joint_x_m - g.met_x_m) * toe_part, 0 * p, zc + 0 * p])
        over_met = pivot - rotate(pitch_matrices(p), pivot)
        loaded = _smoothstep(0.5 + (f - held) / np.maximum(held, 50.0))  # 1 while the toe cannot hold it all
        offset[on_toe] += loaded[:, None] * over_met + (1.0 - loaded[:, None]) * over_toe
        toe_rad[on_toe] = loaded * p + (1.0 - loaded) * phi
    # where the load acts (ground points relative to the foothold's ground point)
    progress = 0.5 if flat_progress is None else np.clip(np.asarray(flat_progress, float), 0.0, 1.0)
    x_flat = g.heel_x_m + (g.met_x_m - g.heel_x_m) * progress
    x_heel = g.heel_x_m + big_r * np.minimum(pitch, 0.0)
    x_foot = np.where(on_heel, heel_weight * x_heel + (1 - heel_weight) * x_flat, x_flat)
    x_foot = np.where(on_toe, (1 - toe_weight) * x_flat + toe_weight * g.met_x_m, x_foot)
    # the toe link's share: what its spring holds at its spheres, all of it once the toe straightens
    toe_share = np.zeros_like(pitch)
    if on_toe.any():
        p = pitch[on_toe]
        f = force[on_toe]
        held = toe_stiffness_nm_rad * toe_rad[on_toe] / lever
        toe_share[on_toe] = np.where(f > 0, np.clip(held / np.where(f > 0, f, 1.0), 0.0, 1.0), 1.0)
    x_toe = g.toe_joint_x_m + lever + r * (pitch - toe_rad).clip(min=0.0)
    zero = np.zeros_like(pitch)
    return StanceFoot(
        ankle_offset_m=offset, toe_rad=toe_rad, foot_force_fraction=1.0 - toe_share,
        foot_point_m=np.column_stack([x_foot, zero, zero]), toe_point_m=np.column_stack([x_toe, zero, zero]))


def _tilted_sole(spec: BodySpec, pitch_rad: np.ndarray, normal_force_n: np.ndarray, contact_stiffness_n_m: float,
                 toe_stiffness_nm_rad: float, heel_stiffness_n_m: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A rigid foot pitched ``pitch_rad`` (no rocker geometry) pressed on its spheres with ``normal_force_n``.

    Each sphere is a one-sided spring ``contact_stiffness_n_m`` (N/m; the heel sphere
    ``heel_stiffness_n_m``, None: the same); the toe link hangs on its
    spring ``toe_stiffness_nm_rad`` (N·m/rad) and bends up by ``φ`` until it holds its spheres'
    moment about the toe joint. Solved by bisection on the ankle height, then on the toe angle.
    Returns (centre of pressure x forward of the ankle, m; ankle height above the ground, m;
    toe angle φ, rad), each shaped like the broadcast inputs.
    """
    g = sole_landmarks(spec)
    r, zc = spec.sphere_radius_m, g.center_z_m
    sites = sphere_sites(spec, "l")  # x forward of the ankle (foot) or of the toe joint (toe link)
    foot_x = np.array([site.offset_m[0] for site in sites if not site.on_toe])
    foot = [site for site in sites if not site.on_toe]
    foot_k = np.array([heel_stiffness_n_m if site.heel and heel_stiffness_n_m is not None else contact_stiffness_n_m
                       for site in foot])
    foot_r = np.array([site.radius_m for site in foot])  # the heel's may be larger, its centre higher
    foot_z = np.array([site.offset_m[2] for site in foot])
    toe_x = np.array([site.offset_m[0] for site in sites if site.on_toe])
    p, f = np.broadcast_arrays(np.asarray(pitch_rad, float), np.asarray(normal_force_n, float))
    s_, c_ = np.sin(p)[..., None], np.cos(p)[..., None]
    joint_x = g.toe_joint_x_m

    def toe_forces(h, phi):
        alpha = p[..., None] - phi[..., None]  # the toe link's pitch (tip down)
        joint_z = h[..., None] - joint_x * s_ + zc * c_
        depth = r - (joint_z - toe_x * np.sin(alpha))
        return contact_stiffness_n_m * np.clip(depth, 0.0, None), alpha

    def solve_toe(h):
        lo, hi = np.full(p.shape, -0.6), np.full(p.shape, 0.6)
        for _ in range(40):
            phi = 0.5 * (lo + hi)
            ft, alpha = toe_forces(h, phi)
            excess = (ft * toe_x * np.cos(alpha)).sum(-1) - toe_stiffness_nm_rad * phi  # > 0: bends further up
            lo, hi = np.where(excess > 0, phi, lo), np.where(excess > 0, hi, phi)
        return 0.5 * (lo + hi)

    def forces(h):
        depth = foot_r - (h[..., None] - foot_x * s_ + foot_z * c_)
        ff = foot_k * np.clip(depth, 0.0, None)
        phi = solve_toe(h) if len(toe_x) and toe_stiffness_nm_rad > 0 else np.zeros(p.shape)
        ft, alpha = toe_forces(h, phi) if len(toe_x) else (np.zeros(p.shape + (0,)), p[..., None])
        return ff, ft, alpha, phi

    lo, hi = np.full(p.shape, -0.05), np.full(p.shape, 0.2)
    for _ in range(40):
        h = 0.5 * (lo + hi)
        ff, ft, _, _ = forces(h)
        heavy = ff.sum(-1) + ft.sum(-1) > f  # too deep: raise the ankle
        lo, hi = np.where(heavy, h, lo), np.where(heavy, hi, h)
    h = 0.5 * (lo + hi)
    ff, ft, alpha, phi = forces(h)
    x_foot = foot_x * c_ + foot_z * s_
    x_toe = joint_x * c_[..., 0] + zc * s_[..., 0]
    x_toe = x_toe[..., None] + toe_x * np.cos(alpha)
    total = np.maximum(ff.sum(-1) + ft.sum(-1), 1e-9)
    return ((ff * x_foot).sum(-1) + (ft * x_toe).sum(-1)) / total, h, phi


@lru_cache(maxsize=16)
def _tilt_table(spec: BodySpec, contact_stiffness_n_m: float, toe_stiffness_nm_rad: float,
                max_tilt_rad: float, heel_stiffness_n_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`sole_tilt`'s table, computed once per body and contact (a walk's plan asks for it four times):
    (pitches (121,) rad, loads (40,) N, the centre of pressure x forward of the ankle (40, 121) m), read-only."""
    grid_p = np.linspace(-max_tilt_rad, max_tilt_rad, 121)
    grid_f = np.geomspace(20.0, 3000.0, 40)
    table, _, _ = _tilted_sole(spec, grid_p[None, :], grid_f[:, None], contact_stiffness_n_m, toe_stiffness_nm_rad,
                               heel_stiffness_n_m)
    for array in (grid_p, grid_f, table):
        array.setflags(write=False)
    return grid_p, grid_f, table


def sole_tilt(spec: BodySpec, cop_from_ankle_m, normal_force_n, *, contact: ContactModel,
              max_tilt_rad: float = np.radians(6.0)) -> np.ndarray:
    """(N,) the pitch (rad, > 0 heel up) a loaded, nominally flat foot takes to carry its load at a point.

    A flat foot on its springy spheres carries its load at their centroid; to carry it at
    ``cop_from_ankle_m`` (m forward of the ankle centre) with ``normal_force_n`` (N) it must
    tilt: toes up to put it on the heel (all of it on the heel sphere: ``F / k_heel`` deep there,
    the forefoot just off the ground, ≈ 4° at body weight), heel up to put it on the
    metatarsals and the toe. Between, the pitch is the one whose sphere loads
    (:func:`_tilted_sole`) have their centre at the point; a point beyond what a pitch within
    ``±max_tilt_rad`` can reach gives the pitch nearest to flat that reaches the end (the
    heel-only or forefoot-only pitch), since there the foot is a rocker whose pitch the ankle
    sets. Measured on experiment 1 without it: the plan's flat foot with its centre of
    pressure on the heel stood 2.5° toes up, and the ankle servo's position error shifted the
    centre of pressure by 20–30 mm.
    """
    cop = np.atleast_1d(np.asarray(cop_from_ankle_m, float))
    force = np.broadcast_to(np.asarray(normal_force_n, float), cop.shape)
    grid_p, grid_f, table = _tilt_table(spec, float(contact.sphere_stiffness_n_m),
                                        float(contact.toe_stiffness_nm_rad), float(max_tilt_rad),
                                        float(contact.heel_k_n_m))
    out = np.zeros(cop.shape)
    level = np.interp(np.clip(force, grid_f[0], grid_f[-1]), grid_f, np.arange(len(grid_f)))
    below = np.clip(np.floor(level).astype(int), 0, len(grid_f) - 2)
    weight = level - below
    for rows, share in ((below, 1.0 - weight), (below + 1, weight)):  # interpolated between two loads
        pitch = np.zeros(cop.shape)
        for i in np.unique(rows):
            x = table[i]
            # the pitches whose centre of pressure moves forward with them: heel-only to forefoot-only
            # (a slope of a twentieth of the steepest or more: past the ends only a sphere's own
            # rolling, or the toe bending, moves it on)
            slope = np.diff(x)
            moving = slope > 0.05 * slope.max()
            first = int(np.argmax(moving))
            last = len(moving) - int(np.argmax(moving[::-1]))
            xs, ps = np.maximum.accumulate(x[first:last + 1]), grid_p[first:last + 1]
            sel = rows == i
            pitch[sel] = np.interp(cop[sel], xs, ps)
        out += share * pitch
    # below the table's least load the tilt falls with the load, to none unloaded (a lifting foot is flat)
    return out * np.clip(force / grid_f[0], 0.0, 1.0)


__all__ = ["BLEND_PITCH_RAD", "StanceFoot", "loaded_spheres", "loaded_stiffness", "sole_geometry", "sole_tilt",
           "stance_foot_offset"]
