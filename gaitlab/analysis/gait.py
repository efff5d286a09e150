"""Gait events, strides and spatiotemporal parameters from the debounced foot phase.

Heel strike = transition from swing (S) into a loaded phase (H, F or P); toe off =
transition into S. A stride runs from one heel strike to the next of the same foot.
Indices are step indices into the log; side index 0 = left, 1 = right.
"""

from __future__ import annotations

import numpy as np

from gaitlab.analysis.signals import PHASE_NAMES, PHASE_S
from gaitlab.runlength import run_lengths


def gait_events(phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heel strikes and toe offs of one foot.

    Parameters
    ----------
    phase : (N,) debounced phase codes of one foot.

    Returns
    -------
    heel_strike_idx : sorted int indices of the first loaded sample after swing.
    toe_off_idx : sorted int indices of the first swing sample after a loaded one.
    strike_phase : phase code entered at each heel strike (H for a heel-first gait,
        F for a flat-foot one).
    """
    phase = np.asarray(phase)
    swing = phase == PHASE_S
    heel_strike = np.flatnonzero(swing[:-1] & ~swing[1:]) + 1
    toe_off = np.flatnonzero(~swing[:-1] & swing[1:]) + 1
    return heel_strike, toe_off, phase[heel_strike]


def stride_arrays(heel_strike_idx: list[np.ndarray], n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Stride number and gait-cycle percentage per step and side.

    Returns
    -------
    stride_index : (N, 2) int, stride number (-1 before the first heel strike; the last,
        incomplete stride keeps its number).
    gait_cycle_pct : (N, 2) percent 0–100 of the current complete stride, NaN outside.
    """
    steps = np.arange(n_steps)
    stride_index = np.full((n_steps, len(heel_strike_idx)), -1, int)
    pct = np.full((n_steps, len(heel_strike_idx)), np.nan)
    for side, hs in enumerate(heel_strike_idx):
        hs = np.asarray(hs, int)
        k = np.searchsorted(hs, steps, side="right") - 1
        stride_index[:, side] = k
        complete = (k >= 0) & (k < len(hs) - 1)
        start, end = hs[k[complete]], hs[k[complete] + 1]
        pct[complete, side] = 100.0 * (steps[complete] - start) / (end - start)
    return stride_index, pct


def _phase_string(phase: np.ndarray) -> str:
    return "".join(PHASE_NAMES[v] for v in run_lengths(phase)[2])


def side_parameters(phase: np.ndarray, heel_strike_idx: np.ndarray, dt_s: float) -> dict:
    """Temporal parameters of one foot over its complete strides.

    Parameters
    ----------
    phase : (N,) debounced phase codes.
    heel_strike_idx : heel strikes delimiting the strides to use.
    dt_s : step in s.

    Returns
    -------
    dict with stance_pct, swing_pct (means over strides, %), strides (count),
    stride_time_s (mean, s), phases_seen (one string per stride: the sequence of
    phases with repeats collapsed, e.g. "HFPS") and hfps_fraction (fraction of strides
    whose sequence is exactly "HFPS"). NaN where there is no complete stride.
    """
    phase = np.asarray(phase)
    hs = np.asarray(heel_strike_idx, int)
    seen = [_phase_string(phase[start:end]) for start, end in zip(hs[:-1], hs[1:])]
    n = len(seen)
    stance = stance_pct(phase != PHASE_S, hs)
    return {
        "stance_pct": stance,
        "swing_pct": 100.0 - stance,
        "strides": n,
        "stride_time_s": float(np.mean(np.diff(hs)) * dt_s) if n else float("nan"),
        "phases_seen": seen,
        "hfps_fraction": float(np.mean([s == "HFPS" for s in seen])) if n else float("nan"),
    }


def stance_pct(stance: np.ndarray, heel_strike_idx: np.ndarray) -> float:
    """Percent of each complete stride spent in stance, averaged over the strides.

    Parameters
    ----------
    stance : (N,) bool, the foot in stance (``phase != PHASE_S``, or a raw loaded mask).
    heel_strike_idx : heel strikes delimiting the strides.

    Returns
    -------
    Mean stance percentage over the strides; NaN without a complete stride.
    """
    stance = np.asarray(stance, bool)
    hs = np.asarray(heel_strike_idx, int)
    per_stride = [100.0 * np.mean(stance[a:b]) for a, b in zip(hs[:-1], hs[1:])]
    return float(np.mean(per_stride)) if per_stride else float("nan")


def double_support_pct(stance: np.ndarray, heel_strike_idx: list[np.ndarray]) -> float:
    """Percent of time both feet are in stance, over complete strides.

    Computed within each foot's complete strides and averaged over the feet that have any.

    Parameters
    ----------
    stance : (N, 2) bool per foot (``phase != PHASE_S``, or the raw loaded masks).
    heel_strike_idx : per side, the heel strikes delimiting the strides.
    """
    both = np.all(np.asarray(stance, bool), axis=1)
    per_side = [100.0 * np.mean(both[hs[0]:hs[-1]]) for hs in heel_strike_idx if len(hs) >= 2]
    return float(np.mean(per_side)) if per_side else float("nan")


def cadence_steps_per_min(stride_time_s: list[float]) -> float:
    """Cadence from the mean stride time of the feet (two steps per stride), steps/min."""
    t = np.asarray([x for x in stride_time_s if np.isfinite(x)], float)
    return float(120.0 / t.mean()) if len(t) else float("nan")


def stances(heel_strike_idx: np.ndarray, toe_off_idx: np.ndarray) -> np.ndarray:
    """(K, 2) [heel strike, toe off) index pairs of the complete stances of one foot."""
    hs, to = np.asarray(heel_strike_idx, int), np.asarray(toe_off_idx, int)
    j = np.searchsorted(to, hs, side="right")
    ok = j < len(to)
    return np.stack([hs[ok], to[j[ok]]], axis=1).reshape(-1, 2)


def step_length_width(cop_in_world_m: np.ndarray, heel_strike_idx: list[np.ndarray],
                      toe_off_idx: list[np.ndarray]) -> tuple[float, float]:
    """Step length and (full, clinical) step width in m, medians over the steps, from mid-stance CoPs.

    Each stance is placed at its foot's CoP at mid-stance (halfway between heel strike
    and toe off, foot flat: the same part of the foot for both feet, unlike the CoP at
    heel strike, which sits under the heel of one foot and the forefoot of the other);
    the stance's mean CoP if that sample is undefined. A step joins consecutive stances
    of opposite feet; its length is along the mean walking direction (the mean stride
    vector, same foot to same foot, which carries no left-right alternation; the mean step
    vector without strides; +x when the walker does not advance 1 cm), its width is the
    absolute perpendicular distance between the two feet: the clinical step width (base of
    support), about twice the distance of each foot from the line of progression (the
    half width). Medians, so the short first and last steps of a walk that starts and stops
    (experiment 1's launch and stop) do not pull the steady value.

    Parameters
    ----------
    cop_in_world_m : (N, 2, 2) per-foot CoP [step, side, xy] in m.
    heel_strike_idx, toe_off_idx : per side, event indices.

    Returns
    -------
    step_length_m, step_width_m : NaN without a step.
    """
    places = []
    for side in range(len(heel_strike_idx)):
        for start, end in stances(heel_strike_idx[side], toe_off_idx[side]):
            p = cop_in_world_m[(start + end) // 2, side]
            if not np.all(np.isfinite(p)):
                segment = cop_in_world_m[start:end, side]
                segment = segment[np.all(np.isfinite(segment), axis=1)]
                if len(segment) == 0:
                    continue
                p = segment.mean(axis=0)
            places.append((start, side, p[0], p[1]))
    places.sort()
    steps = [np.subtract(b[2:], a[2:]) for a, b in zip(places[:-1], places[1:]) if a[1] != b[1]]
    if not steps:
        return float("nan"), float("nan")
    steps = np.asarray(steps)
    # the walking direction from the strides (same foot to same foot), which carry no
    # left-right alternation; the mean step would tilt by ~width / (n·length) for an odd n
    strides = []
    for side in range(len(heel_strike_idx)):
        own = [p[2:] for p in places if p[1] == side]
        strides += [np.subtract(b, a) for a, b in zip(own[:-1], own[1:])]
    direction = np.mean(strides, axis=0) if strides else steps.mean(axis=0)
    norm = np.linalg.norm(direction)
    forward = direction / norm if norm > 0.01 else np.array([1.0, 0.0])
    lateral = np.array([-forward[1], forward[0]])
    return float(np.median(steps @ forward)), float(np.median(np.abs(steps @ lateral)))


def contact_displacement(sphere_normal_force_n: np.ndarray, sphere_contact_position_in_world_m: np.ndarray,
                         min_force_n: float = 1.0) -> np.ndarray:
    """Per-step horizontal displacement of a foot's loaded contact points, m.

    The force-weighted mean of ``p_i(k) − p_i(k−1)`` over the spheres loaded (> ``min_force_n``)
    at both steps ``k−1`` and ``k``: a foot that holds still gives zeros whatever its CoP does
    (the CoP rolls from heel to toe without any slip). Rolling of a sphere moves its contact
    point too (r·Δθ, a few mm at push-off for a 1 cm sphere), so this bounds slip from above.

    Parameters
    ----------
    sphere_normal_force_n : (N, S) forces of one foot's spheres in N.
    sphere_contact_position_in_world_m : (N, S, 2 or 3) their contact points in m.

    Returns
    -------
    (N, 2) displacement per step (row 0 is zero).
    """
    force = np.asarray(sphere_normal_force_n, float)
    pos = np.asarray(sphere_contact_position_in_world_m, float)[..., :2]
    both = (force[1:] > min_force_n) & (force[:-1] > min_force_n)
    weight = np.where(both, force[1:], 0.0)
    total = weight.sum(axis=1)
    weight = weight / np.where(total > 0, total, 1.0)[:, None]
    step = np.where(both[..., None], pos[1:] - pos[:-1], 0.0)  # no NaN leaks from unloaded spheres
    delta = np.einsum("ns,nsk->nk", weight, step)
    return np.vstack([np.zeros((1, 2)), delta])


def slip_per_stance_mm(displacement_m: np.ndarray, stance_idx: np.ndarray) -> np.ndarray:
    """Net horizontal travel of the stance foot's contact points during each stance, mm.

    Parameters
    ----------
    displacement_m : (N, 2) from :func:`contact_displacement`.
    stance_idx : (K, 2) [heel strike, toe off) pairs from :func:`stances`.
    """
    cum = np.cumsum(displacement_m, axis=0)
    stance_idx = np.asarray(stance_idx, int).reshape(-1, 2)
    travel = cum[stance_idx[:, 1] - 1] - cum[stance_idx[:, 0]]
    return 1000.0 * np.linalg.norm(travel, axis=1)
