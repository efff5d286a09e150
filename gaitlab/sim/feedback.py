"""The balance feedback the servo adds to its feed-forward: trunk-path tracking, a free biped's DCM balance and the
feet's load split.

Pure NumPy: one protocol (:class:`Feedback`: ``torque_nm(k, log, row)``, the joint torques of
step ``k`` from the state measured after the previous step, row ``row`` of a SimLog) and its
laws with their gains and planned paths (:class:`TrunkFeedback`, :class:`BalanceFeedback`,
:class:`LoadShareFeedback`; :class:`FeedbackSum` adds laws). The
simulator (:mod:`gaitlab.sim.simulator`) calls it each step; :mod:`gaitlab.motion.feedforward`
builds the laws' Jacobians. A new law is one class here with those two methods. Units: m, s,
kg, rad, N, N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from gaitlab.constants import STANDARD_GRAVITY_M_S2
from gaitlab.errors import InputError


class Feedback(Protocol):
    """A feedback law of the impedance servo: what it adds to the feed-forward at each step."""

    def check(self, n_steps: int) -> None:
        """Raise InputError unless the law's planned paths cover ``n_steps`` steps."""

    def torque_nm(self, k: int, log, row: int) -> np.ndarray:
        """(12,) joint torques of step ``k`` (N·m) from the state measured in row ``row`` of ``log`` (a SimLog)."""


@dataclass(frozen=True)
class TrunkFeedback:
    """Task-space feedback that keeps the trunk on its planned path, through the stance legs.

    Each step the servo adds ``τ_fb = J[k] (K (p*[k] − p) + D (v*[k] − v))`` to the joint
    torques, where ``p``, ``v`` are the trunk CoM's measured position and velocity (world)
    and ``J[k]`` (12, 3) maps a force on the trunk to the stance legs' joint torques that
    produce it against the ground (each leg weighted by its share of the load; zero for a
    swing leg). It stands for the balance a person's trunk muscles and a controller supply:
    without it, a few newtons of horizontal force error over a stride leave the trunk
    centimetres behind its plan (measured: 56 mm after 1.3 s of a real walk).

    Attributes
    ----------
    position_in_world_m, velocity_in_world_m_s : (N, 3) planned trunk CoM path, m and m/s.
    jacobian_t : (N, 12, 3) the force-to-torque maps, m (N·m per N).
    stiffness_n_m, damping_n_s_m : (3,) gains per world axis, N/m and N·s/m.
    """

    position_in_world_m: np.ndarray
    velocity_in_world_m_s: np.ndarray
    jacobian_t: np.ndarray
    stiffness_n_m: np.ndarray
    damping_n_s_m: np.ndarray

    def __post_init__(self) -> None:
        for name in ("stiffness_n_m", "damping_n_s_m"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float))

    def check(self, n_steps: int) -> None:
        if np.shape(self.jacobian_t) != (n_steps, 12, 3) or np.shape(self.position_in_world_m) != (n_steps, 3):
            raise InputError(f"trunk feedback must cover the {n_steps} steps: jacobian_t (N, 12, 3), position (N, 3)")

    def torque_nm(self, k: int, log, row: int) -> np.ndarray:
        """``J[k] (K (p*[k] − p) + D (v*[k] − v))`` with the trunk's CoM ``p``, ``v`` of ``log`` row ``row``."""
        force = (self.stiffness_n_m * (self.position_in_world_m[k] - log.link_com_position_in_world_m[row, 0])
                 + self.damping_n_s_m * (self.velocity_in_world_m_s[k] - log.link_com_velocity_in_world_m_s[row, 0]))
        return self.jacobian_t[k] @ force


@dataclass(frozen=True)
class BalanceFeedback:
    """A free biped's balance: a wrench on the body about its CoM, held by the stance legs.

    Each step the servo adds ``τ_fb = W[k] (f, m)`` to the joint torques, with

    - ``f = K_c (c*[k] − c) + D_c (ċ*[k] − ċ)``: the whole-body CoM ``c`` (measured from
      the links' CoMs and masses) pulled to its plan. With ``K_c = M ω (ω + k_ξ)`` and
      ``D_c = M (ω + k_ξ)`` horizontally (ω = √(g / z_c)) this is DCM tracking (Englsberger
      et al. 2015): the divergent component ``ξ = c + ċ / ω`` returns to its plan at the rate
      ``k_ξ`` by moving the centre of pressure by ``(1 + k_ξ / ω)(ξ − ξ*)`` (see
      :func:`dcm_gains`).
    - ``m = K_R e_R + D_R (ω*[k] − ω)``: the trunk's orientation error ``e_R`` (rotation
      vector from the measured to the planned orientation, world axes) and angular velocity.
    - ``W[k]`` (12, 6) splits the wrench between the stance feet by load share: a force at
      each centre of pressure and a couple, held by the legs' spatial Jacobians
      (:func:`gaitlab.motion.feedforward.walk_feedforward`). The moments end up as ankle
      torques (the centre of pressure moves) and hip torques (the trunk turns back).

    Attributes
    ----------
    com_in_world_m, com_velocity_in_world_m_s : (N, 3) planned whole-body CoM, m, m/s.
    trunk_quaternion_xyzw : (N, 4) planned trunk orientation; trunk_angular_velocity_rad_s : (N, 3).
    wrench_jacobian_t : (N, 12, 6) the maps, m and 1.
    com_stiffness_n_m, com_damping_n_s_m : (3,) per world axis, N/m, N·s/m.
    orientation_stiffness_nm_rad, orientation_damping_nm_s_rad : (3,) per world axis, N·m/rad, N·m·s/rad.
    """

    com_in_world_m: np.ndarray
    com_velocity_in_world_m_s: np.ndarray
    trunk_quaternion_xyzw: np.ndarray
    trunk_angular_velocity_rad_s: np.ndarray
    wrench_jacobian_t: np.ndarray
    com_stiffness_n_m: np.ndarray
    com_damping_n_s_m: np.ndarray
    orientation_stiffness_nm_rad: np.ndarray
    orientation_damping_nm_s_rad: np.ndarray

    def check(self, n_steps: int) -> None:
        if np.shape(self.wrench_jacobian_t) != (n_steps, 12, 6) or np.shape(self.com_in_world_m) != (n_steps, 3):
            raise InputError(f"balance feedback must cover the {n_steps} steps: wrench_jacobian_t (N, 12, 6), "
                             "com (N, 3)")

    def torque_nm(self, k: int, log, row: int) -> np.ndarray:
        """``W[k] (f, m)``: :meth:`wrench` of the whole body measured in ``log`` row ``row``."""
        state = balance_state(log.link_mass_kg, log.link_com_position_in_world_m[row],
                              log.link_com_velocity_in_world_m_s[row], log.link_orientation_xyzw[row, 0],
                              log.link_angular_velocity_in_world_rad_s[row, 0])
        return self.wrench_jacobian_t[k] @ self.wrench(k, *state)

    def wrench(self, k: int, com_m, com_velocity_m_s, quaternion_xyzw, angular_velocity_rad_s) -> np.ndarray:
        """(6,) the feedback wrench (N, N·m) at step ``k`` for a measured state."""
        force = (self.com_stiffness_n_m * (self.com_in_world_m[k] - com_m)
                 + self.com_damping_n_s_m * (self.com_velocity_in_world_m_s[k] - com_velocity_m_s))
        moment = (self.orientation_stiffness_nm_rad * orientation_error_rad(self.trunk_quaternion_xyzw[k],
                                                                           quaternion_xyzw)
                  + self.orientation_damping_nm_s_rad * (self.trunk_angular_velocity_rad_s[k] - angular_velocity_rad_s))
        return np.concatenate([force, moment])


@dataclass(frozen=True)
class LoadShareFeedback:
    """Foot-force-difference control: in double support the measured load split tracks the plan's.

    Two stance legs held in position on the ground make the split of the body's weight between them statically
    indeterminate: millimetres of disagreement between the legs' targets and the ground set it, not the plan's
    load share (measured on a real walk: the landing heel 0.6–0.76 BW 10 ms after it touches where the plan
    asks 0.12–0.19). This law is Kajita et al.'s foot force difference control (2010, "Biped walking
    stabilization based on linear inverted pendulum tracking", IROS): a correction ``u`` (N) of the difference
    ``F_l − F_r`` of the feet's measured vertical forces, added as ``+u/2`` at the left foot's planned centre of
    pressure and ``−u/2`` at the right's through each leg's ``−Jᵀ`` (:attr:`FeedForward.leg_force_jacobian_t`),

        u̇ = (ΔF* − ΔF) / T − u / T_leak,   ΔF* = (s_l − s_r) (F_l + F_r),

    with ``s`` the plan's load share and the measured total (the total is the trunk feedback's job; this law
    only splits it). Kajita's form moves the legs' lengths by ``Δz`` (``Δż = K (ΔF* − ΔF) − Δz / T_leak``); on
    the impedance servo a torque ``−Jᵀ f`` on a leg is the same as moving its target by ``f / k_leg`` along the
    leg (``k_leg`` its servo's stiffness there), so ``u`` is ``k_leg Δz`` and no leg stiffness enters the
    gains. The pair of forces has no resultant: the trunk's path is not pushed; their couple is what the frame
    held for the wrong split. A unit of ``u`` is ``g = k_c / (k_c + k_leg)`` of ``ΔF`` (the contact's share
    of the leg's and the contact's compliance in series; a sphere's 2·10⁵ N/m against a leg's 10⁴: measured
    0.88 on a rig-held crouch, ``tests/test_load_share.py``), so the split error decays as ``exp(−g t / T)``
    and, with the leak, settles at ``e₀ / (1 + g T_leak / T)``. :attr:`time_constant_s` (50 ms) is set
    against the loading ramp (the plates reach 0.12 BW 30 ms after a heel strike, 0.63 BW at 100 ms) and
    against the legs' own antisymmetric mode (≈ 10 Hz: 1/(2π·10 Hz) ≈ 16 ms): on the development walk 30–20 ms
    raised the peak vertical force to 2.0 BW (a forefoot slap) and ≤ 10 ms bounced the landing heel off the
    ground. :attr:`leak_time_constant_s` (0.1 s, about a double support) returns ``u`` to zero where the law
    stops acting, so what it held does not carry into the next double support.

    It acts only while both feet carry more than :attr:`loaded_n` (measured: a foot in the air is not pushed)
    and both planned shares are at least :attr:`min_planned_share` (a foot the plan has not loaded yet or has
    unloaded is left to the plan's timing). ``|u|`` is bounded by :attr:`max_correction_ratio` × the measured
    total. :meth:`check` (called at the start of each run) resets the state; :attr:`correction_n` holds ``u``
    of every step where it acts (N), for the run's analysis. It cannot soften the first 10 ms of a heel strike
    (the heel's approach speed into a stiff sphere; no torque moves a leg a millimetre that fast: docs/design.md,
    "The feet's load split").

    Attributes
    ----------
    load_share : (N, 2) the plan's load share [left, right], 0–1.
    leg_force_jacobian_t : (N, 12, 3) per leg the joint torques of a unit ground reaction at its planned CoP, m.
    dt_s : the step, s.
    time_constant_s, leak_time_constant_s : ``T`` and ``T_leak``, s.
    loaded_n : both feet above this measured vertical force for the law to act, N.
    max_correction_ratio : ``|u|`` at most this times the measured total force.
    min_planned_share : both planned shares at least this for the law to act (0: whenever both feet are loaded).
    """

    load_share: np.ndarray
    leg_force_jacobian_t: np.ndarray
    dt_s: float
    time_constant_s: float = 0.05
    leak_time_constant_s: float = 0.1
    loaded_n: float = 20.0
    max_correction_ratio: float = 3.0
    min_planned_share: float = 0.0
    correction_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _state: dict = field(default_factory=dict, repr=False, compare=False)

    def check(self, n_steps: int) -> None:
        if np.shape(self.leg_force_jacobian_t) != (n_steps, 12, 3) or np.shape(self.load_share) != (n_steps, 2):
            raise InputError(f"load-share feedback must cover the {n_steps} steps: leg_force_jacobian_t (N, 12, 3), "
                             "load_share (N, 2)")
        if not (self.time_constant_s > 0 and self.leak_time_constant_s > 0):
            raise InputError(f"load-share feedback: time constants must be > 0 s, got {self.time_constant_s} "
                             f"and {self.leak_time_constant_s}")
        object.__setattr__(self, "correction_n", np.zeros(n_steps))
        self._state.clear()
        self._state["u"] = 0.0

    def torque_nm(self, k: int, log, row: int) -> np.ndarray:
        """The torques of ``u`` after its update from the feet's forces in ``log`` row ``row`` (class docstring)."""
        masks = self._state.get("masks")
        if masks is None:
            masks = self._state["masks"] = (log.sphere_side == "l", log.sphere_side == "r")
        forces = log.sphere_normal_force_n[row]
        f_l, f_r = float(forces[masks[0]].sum()), float(forces[masks[1]].sum())
        u = self._state.get("u", 0.0)
        u -= u * self.dt_s / self.leak_time_constant_s
        share = self.load_share[k]
        acting = (f_l > self.loaded_n and f_r > self.loaded_n
                  and min(share[0], share[1]) >= self.min_planned_share)
        if acting:
            total = f_l + f_r
            u += ((share[0] - share[1]) * total - (f_l - f_r)) * self.dt_s / self.time_constant_s
            limit = self.max_correction_ratio * total
            u = min(max(u, -limit), limit)
        self._state["u"] = u
        if len(self.correction_n) > k:
            self.correction_n[k] = u if acting else 0.0
        tau = np.zeros(12)
        if acting:
            jac = self.leg_force_jacobian_t[k, :, 2]
            tau[:6] = 0.5 * u * jac[:6]
            tau[6:] = -0.5 * u * jac[6:]
        return tau


@dataclass(frozen=True)
class FeedbackSum:
    """Several feedback laws at once: their torques add (e.g. :class:`TrunkFeedback` + :class:`LoadShareFeedback`)."""

    laws: tuple

    def check(self, n_steps: int) -> None:
        for law in self.laws:
            law.check(n_steps)

    def torque_nm(self, k: int, log, row: int) -> np.ndarray:
        return sum(law.torque_nm(k, log, row) for law in self.laws)


def dcm_gains(mass_kg: float, com_height_m: float, rate_per_s: float,
              gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> tuple[float, float]:
    """Horizontal CoM stiffness (N/m) and damping (N·s/m) of DCM tracking at ``rate_per_s`` (1/s).

    ``ξ̇ = ω (ξ − p)``; moving the CoP by ``Δp = (1 + k/ω) Δξ`` gives ``Δξ̇ = −k Δξ``; the CoP shift is
    a horizontal force ``−M ω² Δp`` on the CoM, i.e. ``−M ω (ω + k) Δc − M (ω + k) Δċ``.
    """
    omega = math.sqrt(gravity_m_s2 / com_height_m)
    return mass_kg * omega * (omega + rate_per_s), mass_kg * (omega + rate_per_s)


def orientation_error_rad(target_xyzw, measured_xyzw) -> np.ndarray:
    """(3,) rotation vector (rad, world axes) that turns ``measured`` into ``target`` (both x, y, z, w)."""
    x1, y1, z1, w1 = target_xyzw
    x2, y2, z2, w2 = -measured_xyzw[0], -measured_xyzw[1], -measured_xyzw[2], measured_xyzw[3]  # inverse
    # q = target ⊗ measured⁻¹
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    v = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    if w < 0:
        v, w = -v, -w
    sin_half = float(np.linalg.norm(v))
    if sin_half < 1e-12:
        return 2.0 * v
    return v * (2.0 * math.atan2(sin_half, w) / sin_half)


def balance_state(link_mass_kg: np.ndarray, com_position_in_world_m: np.ndarray, com_velocity_in_world_m_s: np.ndarray,
                  trunk_quaternion_xyzw: np.ndarray, trunk_angular_velocity_rad_s: np.ndarray) -> tuple:
    """What :meth:`BalanceFeedback.wrench` measures: (whole-body CoM m, its velocity m/s, trunk quaternion,
    trunk angular velocity rad/s) from the links' CoM positions and velocities (L, 3) and masses (L,) kg."""
    total = link_mass_kg.sum()
    return (link_mass_kg @ com_position_in_world_m / total, link_mass_kg @ com_velocity_in_world_m_s / total,
            trunk_quaternion_xyzw, trunk_angular_velocity_rad_s)


__all__ = ["BalanceFeedback", "Feedback", "FeedbackSum", "LoadShareFeedback", "TrunkFeedback", "balance_state",
           "dcm_gains", "orientation_error_rad"]
