"""Kajita's 3D linear inverted pendulum (3D-LIPM) and the thesis's walking-pattern planner.

The CoM moves on the horizontal plane z = z_c above a point support p (the support foot's
sole point); with no ankle torque its dynamics are ẍ = (g/z_c)(x − p_x), ÿ = (g/z_c)(y − p_y)
(thesis eqs. 13–14), solved in closed form with T_c = sqrt(z_c/g)::

    x(t) = x0 cosh(t/T_c) + T_c ẋ0 sinh(t/T_c),   ẋ(t) = x0/T_c sinh(t/T_c) + ẋ0 cosh(t/T_c)

(x relative to p). Along it the orbital energies E = −(g/2z_c) x² + ẋ²/2 (eqs. 17–18) are
conserved.

Planner (thesis §3.1.3, Kajita's walk primitives): every full step is symmetric about its
support foot — the initial CoM velocity is solved so that x goes from −s/2 to +s/2 and y
returns to the midline in one step period T — so the CoM passes over the foot at mid-step
and the lateral path is mirrored about mid-step. The support switches at the instant of
touch-down (no double support). Because symmetric primitives only join when all steps are
equal, the walk starts and ends with half steps:

* ``stand`` (``stand_s``): standing still, legs nearly straight, CoM between the feet.
* ``lower`` (``lower_s``): quintic lowering of the CoM to z_c (knees bend).
* ``shift`` (``shift_s``): double support, quintic blend of x, y from rest to the launch
  state of the first half step: laterally the LIPM's closest approach to the first support
  foot (at rest), forward ``launch_com_ahead_m`` ahead of it with the velocity that brings the
  CoM onto the periodic orbit after half a step period.
* ``single_right`` / ``single_left``: the first half step (T/2), the full steps (T each) and
  the closing half step (T/2, the swing foot lands beside the last support foot). The first
  and last step lengths are derived (``first_step_m``), the others are ``step_length_m``.
* ``stop`` (``stop_s``): the time mirror of ``shift``: back to rest, CoM between the feet.
* ``hold`` (``hold_s``): standing still at z_c.

Foot positions are SOLE points (on z = 0 in stance). Units: m, s, m/s, m/s².
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BPoly

from gaitlab.constants import STANDARD_GRAVITY_M_S2
from gaitlab.errors import InputError
from gaitlab.motion.swing import SwingPhase
from gaitlab.motion.timeline import Timeline, point_mass_zmp, samples  # noqa: F401 (samples, point_mass_zmp: re-exported)

#: Default g of the patterns, m/s²; every planner takes ``gravity_m_s2`` (walk at the simulation's g).
GRAVITY_M_S2 = STANDARD_GRAVITY_M_S2

#: Support codes of :attr:`CoMPlan.support`.
DOUBLE, LEFT, RIGHT = -1, 0, 1


def time_constant_s(com_height_m: float, gravity_m_s2: float = GRAVITY_M_S2) -> float:
    """T_c = sqrt(z_c / g) in s."""
    return float(np.sqrt(com_height_m / gravity_m_s2))


def lipm_state(position_rel_m, velocity_m_s, time_s, com_height_m: float,
               gravity_m_s2: float = GRAVITY_M_S2) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form 3D-LIPM solution (eqs. 13–14), per horizontal axis.

    Parameters
    ----------
    position_rel_m, velocity_m_s : initial CoM position relative to the support point (m) and
        velocity (m/s); any broadcastable shapes (e.g. (2,) for x, y).
    time_s : time since the initial state, s (negative propagates backward).

    Returns
    -------
    position relative to the support point (m), velocity (m/s), broadcast shapes.
    """
    tc = time_constant_s(com_height_m, gravity_m_s2)
    x0, v0, t = np.asarray(position_rel_m, float), np.asarray(velocity_m_s, float), np.asarray(time_s, float)
    c, s = np.cosh(t / tc), np.sinh(t / tc)
    return x0 * c + tc * v0 * s, x0 / tc * s + v0 * c


def orbital_energy(position_rel_m, velocity_m_s, com_height_m: float,
                   gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """Orbital energy per unit mass, E = −(g/2z_c) x² + ẋ²/2 (eqs. 17–18), J/kg."""
    x, v = np.asarray(position_rel_m, float), np.asarray(velocity_m_s, float)
    return -gravity_m_s2 / (2 * com_height_m) * x**2 + 0.5 * v**2


def initial_velocity_for(position_start_rel_m, position_end_rel_m, duration_s: float, com_height_m: float,
                         gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """Walk primitive: the initial velocity (m/s) that takes the LIPM from start to end in ``duration_s``."""
    tc = time_constant_s(com_height_m, gravity_m_s2)
    x0, x1 = np.asarray(position_start_rel_m, float), np.asarray(position_end_rel_m, float)
    return (x1 - x0 * np.cosh(duration_s / tc)) / (tc * np.sinh(duration_s / tc))


@dataclass(frozen=True)
class CoMPlan:
    """A CoM trajectory with its footholds, shared by the LIPM and preview planners.

    Attributes
    ----------
    time_s : (N,) sample times, s, from 0 in steps of dt.
    com_in_world_m, com_velocity_in_world_m_s, com_acceleration_in_world_m_s2 : (N, 3).
    zmp_in_world_m : (N, 2) point-mass ZMP of the CoM plan, m.
    zmp_reference_in_world_m : (N, 2) the ZMP the planner aimed at (LIPM: = zmp_in_world_m).
    support : (N,) int, −1 double support, 0 left, 1 right.
    phase : (N,) phase labels (see the module docstrings).
    initial_feet_in_world_m : (2, 3) sole points at t = 0 [left, right].
    footholds_in_world_m : (K, 3) sole points of the feet in the order they are planted
        (the first is the first support foot, standing), and ``foothold_sides`` (K,) 0/1.
    swings : the swing phases, in time order.
    com_height_m : z_c, m.
    parameters : every planner parameter (for config.json).
    """

    time_s: np.ndarray
    com_in_world_m: np.ndarray
    com_velocity_in_world_m_s: np.ndarray
    com_acceleration_in_world_m_s2: np.ndarray
    zmp_in_world_m: np.ndarray
    zmp_reference_in_world_m: np.ndarray
    support: np.ndarray
    phase: np.ndarray
    initial_feet_in_world_m: np.ndarray
    footholds_in_world_m: np.ndarray
    foothold_sides: np.ndarray
    swings: tuple[SwingPhase, ...]
    com_height_m: float
    parameters: dict = field(default_factory=dict)


def check_common(step_length_m, step_width_m, step_period_s, steps, com_height_m, dt_s) -> None:
    """InputError for non-physical planner parameters."""
    for name, value in (("step_length_m", step_length_m), ("step_width_m", step_width_m),
                        ("step_period_s", step_period_s), ("com_height_m", com_height_m), ("dt_s", dt_s)):
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise InputError(f"walk plan: {name} must be a positive number, got {value!r}")
    if not isinstance(steps, (int, np.integer)) or steps < 3:
        raise InputError(f"walk plan: steps must be an integer ≥ 3 (first half step, one full step, "
                         f"closing step), got {steps!r}")


def quintic_blend(duration_s: float, start: np.ndarray, end: np.ndarray):
    """Quintic (per axis) from ``start`` to ``end`` = (3, D) rows position, velocity, acceleration."""
    return BPoly.from_derivatives([0.0, duration_s], [np.asarray(start, float), np.asarray(end, float)])


def _blend_segment(blend, constant_z: float | None = None):
    def evaluate(t):
        d1, d2 = blend.derivative(1), blend.derivative(2)
        pos, vel, acc = blend(t), d1(t), d2(t)
        if constant_z is not None:
            z = np.full((len(t), 1), constant_z)
            pos, vel, acc = np.hstack([pos, z]), np.hstack([vel, 0 * z]), np.hstack([acc, 0 * z])
        return pos, vel, acc
    return evaluate


def _lipm_segment(support_xy, rel0, vel0, z_c, g):
    def evaluate(t):
        rel, vel = lipm_state(rel0[None, :], vel0[None, :], t[:, None], z_c, g)
        z = np.full((len(t), 1), z_c)
        return (np.hstack([support_xy + rel, z]), np.hstack([vel, 0 * z]),
                np.hstack([g / z_c * rel, 0 * z]))
    return evaluate


def _still(position_in_world_m):
    def evaluate(t):
        pos = np.broadcast_to(np.asarray(position_in_world_m, float), (len(t), 3)).copy()
        return pos, np.zeros_like(pos), np.zeros_like(pos)
    return evaluate


def lower_segment(timeline: Timeline, com_xy, standing_com_height_m: float, com_height_m: float,
                  duration_s: float, stand_s: float) -> None:
    """Append ``stand`` and ``lower``: CoM still at ``com_xy``, z from standing height to z_c."""
    start = np.append(np.asarray(com_xy, float), standing_com_height_m)
    timeline.add(samples(stand_s, timeline.dt_s, "stand_s"), _still(start), DOUBLE, "stand")
    end = np.append(np.asarray(com_xy, float), com_height_m)
    blend = quintic_blend(duration_s, np.vstack([start, np.zeros((2, 3))]), np.vstack([end, np.zeros((2, 3))]))
    timeline.add(samples(duration_s, timeline.dt_s, "lower_s"), _blend_segment(blend), DOUBLE, "lower")


def plan_lipm_walk(step_length_m: float, step_width_m: float, step_period_s: float, steps: int,
                   com_height_m: float, standing_com_height_m: float, *, dt_s: float = 0.001,
                   launch_com_ahead_m: float = 0.04, stand_s: float = 0.2, lower_s: float = 1.0,
                   shift_s: float = 1.2, stop_s: float = 1.2, hold_s: float = 0.5,
                   gravity_m_s2: float = GRAVITY_M_S2) -> CoMPlan:
    """LIPM walking pattern: symmetric steps, instant support switches, half steps at both ends.

    Parameters
    ----------
    step_length_m : forward distance between consecutive footholds of the full steps, m.
    step_width_m : lateral distance between the feet (sole points), m.
    step_period_s : duration of a full step, s (a multiple of 2·dt_s).
    steps : number of steps (swings) including the first and the closing half step, ≥ 3.
    com_height_m : pendulum height z_c, m.
    standing_com_height_m : CoM height while standing before lowering, m.
    launch_com_ahead_m : CoM ahead of the first support foot when it starts to carry alone, m.
    stand_s, lower_s, shift_s, stop_s, hold_s : phase durations, s (see module docstring).

    Returns
    -------
    CoMPlan; the first support foot is the right one, feet start side by side at x = 0.
    """
    check_common(step_length_m, step_width_m, step_period_s, steps, com_height_m, dt_s)
    g, z_c, s, w, period = gravity_m_s2, com_height_m, step_length_m, step_width_m, step_period_s
    n_half = samples(period / 2, dt_s, "step_period_s / 2")
    omega = 1.0 / time_constant_s(z_c, g)
    n = steps - 1  # index of the last support foot

    # Periodic full step on a foot at lateral offset side_y: start (-s/2, midline), symmetric.
    def full_step_start(side_y):
        rel0 = np.array([-s / 2, -side_y])
        return rel0, initial_velocity_for(rel0, np.array([s / 2, -side_y]), period, z_c, g)

    # First half step on the right foot f0 = (0, -w/2): ends on the periodic orbit's switch
    # state (X, midline) after T/2; X follows from the launch position launch_com_ahead_m.
    _, v_enter = full_step_start(-w / 2)
    v_switch = v_enter * np.array([1.0, -1.0])  # leaving a right-foot step: y velocity mirrored
    c, sh = np.cosh(omega * period / 2), np.sinh(omega * period / 2)
    x_switch = (launch_com_ahead_m + v_switch[0] * sh / omega) / c
    end_rel = np.array([x_switch, w / 2])
    launch_rel, launch_vel = lipm_state(end_rel, v_switch, -period / 2, z_c, g)
    first_step = x_switch + s / 2

    sides = np.array([RIGHT if k % 2 == 0 else LEFT for k in range(n + 1)])
    ys = np.where(sides == LEFT, w / 2, -w / 2)
    xs = np.concatenate([[0.0], first_step + s * np.arange(n - 1), [first_step + s * (n - 2) + first_step]])
    footholds = np.column_stack([xs, ys, np.zeros(n + 1)])
    closing = np.array([xs[-1], ys[-2], 0.0])
    initial_feet = np.array([[0.0, w / 2, 0.0], [0.0, -w / 2, 0.0]])

    timeline = Timeline(dt_s)
    lower_segment(timeline, (0.0, 0.0), standing_com_height_m, z_c, lower_s, stand_s)
    rest = np.zeros((3, 2))
    launch = np.vstack([footholds[0, :2] + launch_rel, launch_vel, omega**2 * launch_rel])
    timeline.add(samples(shift_s, dt_s, "shift_s"), _blend_segment(quintic_blend(shift_s, rest, launch), z_c),
                 DOUBLE, "shift")

    swings = []
    previous = initial_feet[LEFT]
    for k in range(n + 1):
        phase = "single_right" if sides[k] == RIGHT else "single_left"
        if k == 0:
            rel0, vel0, m = launch_rel, launch_vel, n_half
        elif k < n:
            rel0, vel0 = full_step_start(ys[k])
            m = 2 * n_half
        else:
            rel0, vel0 = full_step_start(ys[k])
            rel0 = np.array([-x_switch, rel0[1]])  # enters the closing half step mirrored
            m = n_half
        t0 = timeline.now_s
        timeline.add(m, _lipm_segment(footholds[k, :2], rel0, vel0, z_c, g), int(sides[k]), phase,
                     zmp_ref=footholds[k, :2])
        target = footholds[k + 1] if k < n else closing
        swings.append(SwingPhase(int(1 - sides[k]), t0, timeline.now_s, previous.copy(), target.copy()))
        previous = footholds[k]

    pos, vel, acc = timeline.last[:3]
    final = np.vstack([[xs[-1], 0.0], np.zeros(2), np.zeros(2)])
    timeline.add(samples(stop_s, dt_s, "stop_s"),
                 _blend_segment(quintic_blend(stop_s, np.vstack([pos[:2], vel[:2], acc[:2]]), final), z_c),
                 DOUBLE, "stop")
    timeline.add(samples(hold_s, dt_s, "hold_s"), _still(np.append(final[0], z_c)), DOUBLE, "hold")

    time, pos, vel, acc, zmp, ref, sup, ph = timeline.arrays(g)
    all_footholds = np.vstack([footholds, closing])
    params = dict(pattern="lipm", step_length_m=s, step_width_m=w, step_period_s=period, steps=steps,
                  com_height_m=z_c, standing_com_height_m=standing_com_height_m, dt_s=dt_s,
                  launch_com_ahead_m=launch_com_ahead_m, first_step_m=first_step, stand_s=stand_s,
                  lower_s=lower_s, shift_s=shift_s, stop_s=stop_s, hold_s=hold_s, gravity_m_s2=g)
    return CoMPlan(time, pos, vel, acc, zmp, ref, sup, ph, initial_feet, all_footholds,
                   np.append(sides, 1 - sides[-1]), tuple(swings), z_c, params)
