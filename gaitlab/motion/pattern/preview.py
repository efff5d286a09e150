"""ZMP preview control (Kajita et al. 2003, cart–table model) with double-support phases.

Beyond the thesis: the CoM (height z_c) is a cart on a table; with state x = (c, ċ, c̈) and
jerk input u, per horizontal axis::

    x[k+1] = A x[k] + B u[k],   p[k] = C x[k] = c − (z_c/g) c̈   (the cart–table ZMP)

The controller (Katayama's servo form used by Kajita) minimises Σ Q_e e² + R Δu² with
e = p − p_ref; with P from the discrete algebraic Riccati equation of the augmented system
(scipy.linalg.solve_discrete_are)::

    u[k] = −G_i Σ_{i≤k} e[i] − G_x x[k] − Σ_{j=1..N_L} G_d[j] p_ref[k+j]

(applied in its incremental form, see :func:`preview_track`).

The reference ZMP is piecewise constant under the support foot (its sole point) in single
support and a linear ramp from one foot to the next in double support. The timeline after
``stand`` and ``lower`` (as in :mod:`gaitlab.motion.pattern.lipm`) is: ``hold`` (``start_hold_s``,
ZMP between the feet), ``shift``: the weight shift to the first support foot (one
``step_period_s``), then per step ``single_*`` (``step_period_s − double_support_s``, the other
foot swings) and ``double`` (``double_support_s``), the closing step lands beside the last
support foot, a ``stop`` shift back between the feet (one ``step_period_s``) and a final
``hold`` (the preview horizon plus ``end_hold_s``). Footholds are equally spaced by
``step_length_m`` (the first and the closing step are half strides). Units: m, s.

Heel-to-toe reference (``zmp_heel_m`` and ``zmp_toe_m`` given, foot-frame x of the support
point ahead of the foothold): in single support the reference rolls from the heel point to
the toe point (a quintic smoothstep over the first ``zmp_roll_fraction`` of the single
support, then held at the toe), and in double support it passes from the trailing foot's
toe point to the leading foot's heel point with the load share's time course
(:func:`double_support_share`: half linear, half half-cosine, as force plates show). Without
them the reference sits on the foothold in single support and ramps linearly between the
footholds in double support.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import correlate

from gaitlab.constants import STANDARD_GRAVITY_M_S2
from gaitlab.errors import InputError
from gaitlab.motion.pattern.lipm import DOUBLE, LEFT, RIGHT, CoMPlan, check_common, lower_segment
from gaitlab.motion.pattern.swing import SwingPhase
from gaitlab.motion.pattern.timeline import Timeline, samples


def cart_table_matrices(dt_s: float, com_height_m: float,
                        gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete cart–table system (A (3,3), B (3,1), C (1,3)), state (m, m/s, m/s²), jerk input."""
    a = np.array([[1.0, dt_s, dt_s**2 / 2], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])
    b = np.array([[dt_s**3 / 6], [dt_s**2 / 2], [dt_s]])
    c = np.array([[1.0, 0.0, -com_height_m / gravity_m_s2]])
    return a, b, c


def preview_gains(dt_s: float, com_height_m: float, horizon_s: float = 1.6, q_error: float = 1.0,
                  r_input: float = 1e-6, gravity_m_s2: float = STANDARD_GRAVITY_M_S2):
    """Optimal preview gains (computed once per set of arguments: a walk's plan and its correction use the same).

    Returns
    -------
    g_i : float, integral gain on the ZMP error; g_x : (3,) state gain;
    g_d : (N_L,) preview gains on p_ref[k+1 .. k+N_L], N_L = horizon_s / dt_s.
    """
    g_i, g_x, g_d = _preview_gains(float(dt_s), float(com_height_m), float(horizon_s), float(q_error),
                                   float(r_input), float(gravity_m_s2))
    return g_i, g_x.copy(), g_d.copy()


@lru_cache(maxsize=16)
def _preview_gains(dt_s: float, com_height_m: float, horizon_s: float, q_error: float, r_input: float,
                   gravity_m_s2: float):
    a, b, c = cart_table_matrices(dt_s, com_height_m, gravity_m_s2)
    a_aug = np.block([[np.eye(1), c @ a], [np.zeros((3, 1)), a]])
    b_aug = np.vstack([c @ b, b])
    q_aug = np.zeros((4, 4))
    q_aug[0, 0] = q_error
    r = np.array([[r_input]])
    p = solve_discrete_are(a_aug, b_aug, q_aug, r)
    inv = np.linalg.inv(r + b_aug.T @ p @ b_aug)
    k = inv @ b_aug.T @ p @ a_aug
    g_i, g_x = float(k[0, 0]), k[0, 1:]
    a_closed = a_aug - b_aug @ k
    n_preview = int(round(horizon_s / dt_s))
    g_d = np.empty(n_preview)
    g_d[0] = -g_i
    x = -a_closed.T @ p @ np.array([[1.0], [0.0], [0.0], [0.0]])
    for j in range(1, n_preview):
        g_d[j] = (inv @ b_aug.T @ x)[0, 0]
        x = a_closed.T @ x
    return g_i, g_x, g_d


def preview_track(zmp_reference_m, dt_s: float, com_height_m: float, horizon_s: float = 1.6,
                  gravity_m_s2: float = STANDARD_GRAVITY_M_S2, **weights) -> tuple[np.ndarray, np.ndarray]:
    """CoM states (N, 3) (m, m/s, m/s²) and cart–table ZMP (N,) m tracking a reference (N,) m.

    The CoM starts at rest over ``zmp_reference_m[0]`` (as if it had stood there forever); the
    reference is held at its last value beyond the end for the preview. The law is applied in
    Katayama's incremental form, Δu[k] = −G_i e[k] − G_x Δx[k] − Σ_j G_d[j] Δp_ref[k+j], which is
    exact from the first sample even when the reference changes within the first horizon (the
    summed form above drops the initial-condition term and then kicks the CoM at start).
    """
    ref = np.asarray(zmp_reference_m, float)
    a, b, c = cart_table_matrices(dt_s, com_height_m, gravity_m_s2)
    g_i, g_x, g_d = preview_gains(dt_s, com_height_m, horizon_s, gravity_m_s2=gravity_m_s2, **weights)
    padded = np.concatenate([ref, np.full(len(g_d) + 1, ref[-1])])
    # feed-forward Σ_j G_d[j] Δp_ref[k+j], j = 1..N_L, for every k at once
    preview = correlate(np.diff(padded), g_d, mode="valid")[: len(ref)]
    # the recursion itself on Python floats (A, B, C written out: a 3×3 NumPy product per sample costs ~10x)
    (a01, a02), a12 = a[0, 1:], a[1, 2]
    b0, b1, b2 = b[:, 0]
    c2 = c[0, 2]
    gx0, gx1, gx2 = (float(v) for v in g_x)
    x0, x1, x2 = float(ref[0]), 0.0, 0.0
    d0 = d1 = d2 = u = 0.0
    out = []
    for r, pre in zip(ref.tolist(), preview.tolist()):
        out.append((x0, x1, x2))
        u += -g_i * ((x0 + c2 * x2) - r) - (gx0 * d0 + gx1 * d1 + gx2 * d2) - pre
        n0, n1, n2 = x0 + a01 * x1 + a02 * x2 + b0 * u, x1 + a12 * x2 + b1 * u, x2 + b2 * u
        d0, d1, d2, x0, x1, x2 = n0 - x0, n1 - x1, n2 - x2, n0, n1, n2
    states = np.array(out, float).reshape(len(ref), 3)
    zmp = states @ c[0]
    return states, zmp


def double_support_share(u) -> np.ndarray:
    """Load share (0 → 1) of the leading foot at the fraction ``u`` (0–1) of a double support.

    Half a linear ramp, half a half-cosine (:func:`gaitlab.motion.retarget.stance.load_share`'s shape).
    """
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    return 0.5 * u + 0.25 * (1.0 - np.cos(np.pi * u))


def _smoothstep5(u) -> np.ndarray:
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)


def plan_preview_walk(step_length_m: float, step_width_m: float, step_period_s: float, steps: int,
                      com_height_m: float, standing_com_height_m: float, *, dt_s: float = 0.001,
                      double_support_s: float = 0.05, horizon_s: float = 1.6, stand_s: float = 0.2,
                      lower_s: float = 1.0, start_hold_s: float = 0.5, end_hold_s: float = 0.5,
                      zmp_heel_m: float | None = None, zmp_toe_m: float | None = None,
                      zmp_roll_fraction: float = 0.7, zmp_single_heel_m: float | None = None,
                      stop_ramp_s: float | None = None, gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> CoMPlan:
    """Preview-control walking pattern with double support, on the same kind of step plan as the LIPM.

    Parameters are those of :func:`gaitlab.motion.pattern.lipm.plan_lipm_walk`, plus
    ``double_support_s`` (s, part of every step period), ``horizon_s`` (preview, s) and the
    holds (s). The first support foot is the right one; feet start side by side at x = 0.
    ``zmp_heel_m``, ``zmp_toe_m`` (m, forward of the foothold) and ``zmp_roll_fraction`` give
    the heel-to-toe reference of the module docstring; ``zmp_single_heel_m`` (m, forward of the
    foothold; default ``zmp_heel_m``) is where that reference starts its roll in single support,
    and where each double support's ramp ends. ``stop_ramp_s`` (s; default ``step_period_s``): the
    closing ``stop`` shift ramps the reference to between the feet over this long (shaped like a
    double support's load share when rolling), then holds it there for the rest of the step period.
    """
    check_common(step_length_m, step_width_m, step_period_s, steps, com_height_m, dt_s)
    if not 0 < double_support_s < step_period_s:
        raise InputError(f"preview walk: double_support_s must be in (0, step_period_s), got {double_support_s!r}")
    rolling = zmp_heel_m is not None or zmp_toe_m is not None
    if rolling and not (isinstance(zmp_heel_m, (int, float)) and isinstance(zmp_toe_m, (int, float))
                        and -0.2 < zmp_heel_m < zmp_toe_m < 0.3):
        raise InputError(f"preview walk: give both zmp_heel_m < zmp_toe_m within (-0.2, 0.3) m, "
                         f"got {zmp_heel_m!r}, {zmp_toe_m!r}")
    if not 0 < zmp_roll_fraction <= 1:
        raise InputError(f"preview walk: zmp_roll_fraction must be in (0, 1], got {zmp_roll_fraction!r}")
    g, z_c, s, w, period = gravity_m_s2, com_height_m, step_length_m, step_width_m, step_period_s
    n = steps - 1
    sides = np.array([RIGHT if k % 2 == 0 else LEFT for k in range(n + 1)])
    ys = np.where(sides == LEFT, w / 2, -w / 2)
    footholds = np.column_stack([s * np.arange(n + 1), ys, np.zeros(n + 1)])
    closing = np.array([footholds[-1, 0], ys[-2], 0.0])
    initial_feet = np.array([[0.0, w / 2, 0.0], [0.0, -w / 2, 0.0]])

    heel = np.array([zmp_heel_m if rolling else 0.0, 0.0])
    toe = np.array([zmp_toe_m if rolling else 0.0, 0.0])
    single_heel = heel if zmp_single_heel_m is None or not rolling else np.array([zmp_single_heel_m, 0.0])
    middle = (heel + toe) / 2  # standing: over the middle of the feet
    timeline = Timeline(dt_s)
    lower_segment(timeline, middle, standing_com_height_m, z_c, lower_s, stand_s)
    t_start = timeline.now_s
    n_single = samples(period - double_support_s, dt_s, "step_period_s - double_support_s")
    n_double = samples(double_support_s, dt_s, "double_support_s")
    n_shift = samples(period, dt_s, "step_period_s")
    n_horizon = samples(horizon_s, dt_s, "horizon_s")

    refs, support, phase, swings = [], [], [], []

    def hold(xy, m):
        refs.append(np.broadcast_to(xy, (m, 2)))
        support.append(np.full(m, DOUBLE))
        phase.append(np.full(m, "hold", dtype=object))

    def ramp(a_xy, b_xy, m, label="double", shaped=False, ramp_m=None):
        u = np.clip(np.arange(m) / (m if ramp_m is None else ramp_m), 0.0, 1.0)[:, None]
        if shaped:
            u = double_support_share(u)
        refs.append((1 - u) * a_xy + u * b_xy)
        support.append(np.full(m, DOUBLE))
        phase.append(np.full(m, label, dtype=object))

    hold(middle, samples(start_hold_s, dt_s, "start_hold_s"))
    ramp(middle, footholds[0, :2] + heel, n_shift, "shift")
    previous = initial_feet[LEFT]
    for k in range(n + 1):
        t0 = t_start + sum(len(r) for r in refs) * dt_s
        if rolling:  # heel → toe under the support foot, then held on the toe
            u = _smoothstep5(np.arange(n_single) / (zmp_roll_fraction * n_single))[:, None]
            refs.append(footholds[k, :2] + single_heel + u * (toe - single_heel))
        else:
            refs.append(np.broadcast_to(footholds[k, :2], (n_single, 2)))
        support.append(np.full(n_single, sides[k]))
        phase.append(np.full(n_single, "single_right" if sides[k] == RIGHT else "single_left", dtype=object))
        target = footholds[k + 1] if k < n else closing
        swings.append(SwingPhase(int(1 - sides[k]), t0, t0 + n_single * dt_s, previous.copy(), target.copy()))
        previous = footholds[k]
        if k < n:
            ramp(footholds[k, :2] + toe, footholds[k + 1, :2] + heel, n_double, shaped=rolling)
    final = np.array([footholds[-1, 0], 0.0]) + (heel + toe) / 2
    n_stop = n_shift if stop_ramp_s is None else min(samples(stop_ramp_s, dt_s, "stop_ramp_s"), n_shift)
    ramp(footholds[-1, :2] + toe, final, n_shift, "stop", shaped=rolling and stop_ramp_s is not None, ramp_m=n_stop)
    hold(final, n_horizon + samples(end_hold_s, dt_s, "end_hold_s") + 1)

    ref = np.concatenate(refs)
    states = [preview_track(ref[:, axis], dt_s, z_c, horizon_s, g)[0] for axis in (0, 1)]
    sup, ph = np.concatenate(support), np.concatenate(phase)
    z = np.full((len(ref), 1), z_c)
    timeline.add_samples(np.column_stack([states[0][:, 0], states[1][:, 0], z]),
                         np.column_stack([states[0][:, 1], states[1][:, 1], 0 * z]),
                         np.column_stack([states[0][:, 2], states[1][:, 2], 0 * z]), sup, ph, ref)
    time, pos, vel, acc, zmp, zmp_ref, sup_all, ph_all = timeline.arrays(g)
    params = dict(pattern="preview", step_length_m=s, step_width_m=w, step_period_s=period, steps=steps,
                  com_height_m=z_c, standing_com_height_m=standing_com_height_m, dt_s=dt_s,
                  double_support_s=double_support_s, horizon_s=horizon_s, stand_s=stand_s, lower_s=lower_s,
                  start_hold_s=start_hold_s, end_hold_s=end_hold_s, zmp_heel_m=zmp_heel_m, zmp_toe_m=zmp_toe_m,
                  zmp_roll_fraction=zmp_roll_fraction, zmp_single_heel_m=zmp_single_heel_m, stop_ramp_s=stop_ramp_s,
                  gravity_m_s2=g)
    return CoMPlan(time, pos, vel, acc, zmp, zmp_ref, sup_all, ph_all, initial_feet,
                   np.vstack([footholds, closing]), np.append(sides, 1 - sides[-1]), tuple(swings), z_c, params)
