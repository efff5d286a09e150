"""Frame-unloading feedback: the stance legs take over the moment the rig holds the trunk upright with.

On a replay the trunk hangs from a rig of three passive prismatic joints: it cannot rotate, and the rig's
moment ``M`` (:attr:`SimLog.rig_moment_nm`, the mount joint's reaction; no force, the joints are passive, so
``M`` is a free couple) is the part of the body's balance the frame, not the ground, supplies. A person's
balance control gets that moment from the ground: the centres of pressure move under the feet and the friction
twists. This law does the same from the measured ``M``: a couple ``C`` (N·m, world axes) is added as a ground
reaction couple on the stance feet through each leg's ``τ = −J_ωᵀ C_i`` (the foot's angular Jacobian, the
trunk held: :func:`gaitlab.motion.feedforward.leg_moment_jacobian_t`; by virtual work a couple on the foot
does work only through its rotation, so the foot held on the ground at its centre of pressure carries it,
and the leg passes it to the trunk unchanged: the rig then needs ``M − g C``). Roll and pitch of ``C_i`` are a
shift of foot ``i``'s centre of pressure by ``(−C_y, C_x) / F_i``; its yaw a friction couple.

The law (Euler at the control step ``dt``), with ``M̂`` the measured moment of the previous step low-passed at
``T_f``,

    u̇ = M̂ / T − u / T_leak,     C = u + K_p M̂,     C_i = clip(w_i C),   w_i = F_i / Σ F (loaded feet),

and ``u`` set back to what the feet carried (``Σ C_i − K_p M̂``: no wind-up where a foot cannot carry its
share). ``T`` and ``K_p`` are per world axis (``T`` = ∞ turns an axis off). The plant is nearly algebraic: a
couple through a planted leg reaches the trunk within the step, ``M = M₀ − g C`` (``g`` = 0.79 / 0.90 / 0.99
roll / pitch / yaw on a rig-held crouch, ``tests/test_frame_unload.py``), so with ``K_p = 0`` the legs' couple is
``M₀`` (what the frame would hold without the law) low-passed at ``T / g`` and the frame is left the high-pass of
``M₀`` above ``g / (2π T)``; with the leak a constant ``M₀`` settles at ``M₀ / (1 + g T_leak / T)``. ``T`` is set
against the legs' own modes (≈ 10 Hz, ``1/(2π·10 Hz)`` ≈ 16 ms) and the one-step delay (``dt / T ≪ 1``). A
proportional ``K_p`` on the one-step-old ``M̂`` is a loop of gain ``g K_p`` through ``T_f``: stable only for
``g K_p < π T_f / (2 dt)`` (docs/design.md, "Replays").

The feet's limits (what the foot cannot carry tips it): each loaded foot's couple is kept within what its
loaded contacts can hold — roll and pitch the centre of pressure kept inside the box of its loaded contact
points (world axes; a foot on its heel sphere alone carries no pitch couple), yaw at most ``μ Σ f_j |p_j − p|``
(its contact points' friction about its centre of pressure), each scaled by :attr:`reach_share`. It acts
only on feet above :attr:`loaded_n` (measured) and, with :attr:`single_stance_only`, only while one foot is.

Units: N, N·m, m, s. Pure NumPy; the simulator calls :meth:`FrameUnloadFeedback.torque_nm` each step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaitlab.errors import InputError


@dataclass(frozen=True)
class FrameUnloadFeedback:
    """The rig's measured moment handed to the stance feet as a ground couple (module docstring: the law).

    Attributes
    ----------
    moment_jacobian_t : (N, 12, 3) per leg the joint torques of a unit ground couple on its foot, 1.
    dt_s : the control step, s.
    time_constant_s : ``T`` of the integrator, s: one or (3,) per world axis (roll, pitch, yaw; ``math.inf``: off).
    leak_time_constant_s : ``T_leak``, s (the stored couple fades where the law stops acting).
    lowpass_s : ``T_f`` of the measured moment's first-order low-pass, s (0: none).
    proportional : ``K_p``, 1: one gain or (3,) per world axis.
    loaded_n : a foot acts above this measured vertical force, N.
    reach_share : the share of each foot's reach (its loaded contacts' box, its friction couple) the law uses.
    friction : the contact's friction coefficient μ.
    single_stance_only : act only while exactly one foot is loaded.
    sole_only : roll and pitch reach from the foot link's own contacts (the toe link's carry only what the
        passive toe's spring passes on), else from all of the foot's.
    correction_nm, demand_nm : (N, 3) the couple the feet were given at every step and what the law asked
        before the feet's limits (N·m), filled by the run.
    """

    moment_jacobian_t: np.ndarray
    dt_s: float
    time_constant_s: float | tuple = 0.02
    leak_time_constant_s: float = 3.0
    lowpass_s: float = 0.0
    proportional: float | tuple = 0.0
    loaded_n: float = 20.0
    reach_share: float = 1.0
    friction: float = 0.9
    single_stance_only: bool = False
    sole_only: bool = True
    correction_nm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    demand_nm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    _state: dict = field(default_factory=dict, repr=False, compare=False)

    def check(self, n_steps: int) -> None:
        if np.shape(self.moment_jacobian_t) != (n_steps, 12, 3):
            raise InputError(f"frame-unload feedback must cover the {n_steps} steps: moment_jacobian_t (N, 12, 3), "
                             f"got {np.shape(self.moment_jacobian_t)}")
        if not (np.all(np.asarray(self.time_constant_s) > 0) and self.leak_time_constant_s > 0 and self.lowpass_s >= 0):
            raise InputError(f"frame-unload feedback: time constants must be > 0 s (low-pass ≥ 0), got "
                             f"{self.time_constant_s}, {self.leak_time_constant_s}, {self.lowpass_s}")
        object.__setattr__(self, "correction_nm", np.zeros((n_steps, 3)))
        object.__setattr__(self, "demand_nm", np.zeros((n_steps, 3)))
        self._state.clear()
        self._state.update(u=np.zeros(3), m=np.zeros(3), held=np.zeros((2, 3)))

    def torque_nm(self, k: int, log, row: int) -> np.ndarray:
        """(12,) the legs' torques of the couple after its update from ``log`` row ``row`` (module docstring)."""
        st = self._state
        side = st.get("side")
        if side is None:
            side = st["side"] = np.stack([log.sphere_side == "l", log.sphere_side == "r"])
            toe = np.zeros(side.shape[1], bool)
            if self.sole_only and log.sphere_on_toe is not None:
                toe = log.sphere_on_toe
            st["sole"] = side & ~toe[None, :]
            st["rate"] = self.dt_s / np.broadcast_to(np.asarray(self.time_constant_s, float), (3,))
            st["kp"] = np.broadcast_to(np.asarray(self.proportional, float), (3,)).copy()
            st["lp"] = 1.0 if self.lowpass_s == 0 else self.dt_s / (self.lowpass_s + self.dt_s)
        m, u = st["m"], st["u"]
        m += (log.rig_moment_nm[row] - m) * st["lp"]  # the moment the rig applies to the trunk, low-passed
        u += st["rate"] * m - u * (self.dt_s / self.leak_time_constant_s)
        f = log.sphere_normal_force_n[row]
        fs = np.where(side, f, 0.0)  # (2, S) each foot's contact forces
        load = fs.sum(axis=1)
        acting = load > self.loaded_n
        if self.single_stance_only and acting.all():
            acting[:] = False
        if not acting.any():
            st["held"][:] = 0.0
            return np.zeros(12)
        wanted = u + st["kp"] * m
        share = np.where(acting, load, 0.0) / load[acting].sum()
        couple = share[:, None] * wanted[None, :]  # (2, 3)
        position = log.sphere_contact_position_in_world_m[row, :, :2]  # (S, 2)
        safe = np.maximum(load, 1e-9)
        # the centre of pressure as it would be without the couple the feet already carry (it moved it by
        # (−C_y, C_x) / F): the reach is counted from there
        held = st["held"]
        cop = fs @ position / safe[:, None] + np.column_stack([held[:, 1], -held[:, 0]]) / safe[:, None]
        offset = np.where((fs > 0.0)[:, :, None], position[None] - cop[:, None], 0.0)  # (2, S, 2)
        patch = np.where(st["sole"][:, :, None], offset, 0.0)
        high, low = patch.max(axis=1), patch.min(axis=1)  # (2, 2) the loaded sole's edges from the CoP, ≥ 0, ≤ 0
        reach = self.reach_share * np.where(acting, load, 0.0)
        twist = self.reach_share * self.friction * (fs * np.linalg.norm(offset, axis=2)).sum(axis=1)
        twist = np.where(acting, twist, 0.0)
        # C_x = Δy F, C_y = −Δx F, Δ within [low, high]
        lower = np.column_stack([low[:, 1] * reach, -high[:, 0] * reach, -twist])
        upper = np.column_stack([high[:, 1] * reach, -low[:, 0] * reach, twist])
        couple = np.clip(couple, np.where(acting[:, None], lower, 0.0), np.where(acting[:, None], upper, 0.0))
        carried = couple.sum(axis=0)
        held[:] = couple
        u[:] = carried - st["kp"] * m
        if len(self.correction_nm) > k:
            self.correction_nm[k], self.demand_nm[k] = carried, wanted
        jac = self.moment_jacobian_t[k]
        return np.concatenate([jac[:6] @ couple[0], jac[6:] @ couple[1]])


__all__ = ["FrameUnloadFeedback"]
