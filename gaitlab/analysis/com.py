"""Whole-body centre of mass, linear and angular momentum, and their time derivatives.

All inputs are SimLog arrays (world frame, SI units, quaternions x, y, z, w).
``N`` steps, ``L`` links.
"""

from __future__ import annotations

import numpy as np

from gaitlab.analysis.params import DERIVATIVES
from gaitlab.errors import InputError


def com_position(link_mass_kg: np.ndarray, link_com_position_in_world_m: np.ndarray) -> np.ndarray:
    """Whole-body CoM (thesis eq. 3): ``Σ m_i p_i / Σ m_i``.

    Parameters
    ----------
    link_mass_kg : (L,) link masses in kg.
    link_com_position_in_world_m : (N, L, 3) link CoM positions in m.

    Returns
    -------
    (N, 3) CoM position in the world frame, m.
    """
    m = np.asarray(link_mass_kg, float)
    return np.einsum("l,nlk->nk", m, link_com_position_in_world_m) / m.sum()


def com_velocity(link_mass_kg: np.ndarray, link_com_velocity_in_world_m_s: np.ndarray) -> np.ndarray:
    """Whole-body CoM velocity ``Σ m_i v_i / Σ m_i``, (N, 3) in m/s."""
    m = np.asarray(link_mass_kg, float)
    return np.einsum("l,nlk->nk", m, link_com_velocity_in_world_m_s) / m.sum()


def linear_momentum(link_mass_kg: np.ndarray, link_com_velocity_in_world_m_s: np.ndarray) -> np.ndarray:
    """Total linear momentum ``P = Σ m_i v_i``, (N, 3) in kg·m/s."""
    return np.einsum("l,nlk->nk", np.asarray(link_mass_kg, float), link_com_velocity_in_world_m_s)


def angular_momentum_about_origin(link_mass_kg: np.ndarray, link_inertia_diag_kg_m2: np.ndarray,
                                  link_com_position_in_world_m: np.ndarray,
                                  link_com_velocity_in_world_m_s: np.ndarray,
                                  link_orientation_xyzw: np.ndarray,
                                  link_angular_velocity_in_world_rad_s: np.ndarray) -> np.ndarray:
    """Total angular momentum about the world origin, (N, 3) in kg·m²/s.

    ``L = Σ m_i r_i × v_i + R_i I_i R_iᵀ ω_i`` with ``r_i``, ``v_i`` the link CoM position
    and velocity, ``I_i`` the principal inertia (diagonal in the link's inertial frame,
    parallel to the link frame) and ``R_i`` the link orientation (quaternion x, y, z, w).
    Rows with a non-finite or zero quaternion are NaN.
    """
    m = np.asarray(link_mass_kg, float)
    r = np.asarray(link_com_position_in_world_m, float)
    v = np.asarray(link_com_velocity_in_world_m_s, float)
    w = np.asarray(link_angular_velocity_in_world_rad_s, float)
    q = np.asarray(link_orientation_xyzw, float)
    inertia = np.asarray(link_inertia_diag_kg_m2, float)
    total = np.empty((r.shape[0], 3))
    for a in range(0, r.shape[0], _CHUNK_ROWS):  # chunks: long runs need no large temporaries
        b = a + _CHUNK_ROWS
        total[a:b] = _angular_momentum(m, inertia, r[a:b], v[a:b], q[a:b], w[a:b])
    return total


_CHUNK_ROWS = 4096


def _angular_momentum(m, inertia_diag, r, v, quat_xyzw, w) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    n, n_links = r.shape[:2]
    orbital = np.einsum("l,nlk->nk", m, np.cross(r, v))
    quat = quat_xyzw.reshape(-1, 4)
    bad = ~(np.all(np.isfinite(quat), axis=1) & (np.linalg.norm(quat, axis=1) > 0.5))  # e.g. a diverged last row
    quat = np.where(bad[:, None], [0.0, 0.0, 0.0, 1.0], quat)
    rot = Rotation.from_quat(quat)
    w_local = rot.inv().apply(w.reshape(-1, 3))
    inertia = np.broadcast_to(inertia_diag, (n, n_links, 3)).reshape(-1, 3)
    spin = rot.apply(inertia * w_local).reshape(n, n_links, 3).sum(axis=1)
    total = orbital + spin
    total[bad.reshape(n, n_links).any(axis=1)] = np.nan
    return total


def _savgol_filter(*args, **kwargs):
    from scipy.signal import savgol_filter  # imported where used: scipy.signal costs ~1 s to import
    return savgol_filter(*args, **kwargs)


def time_derivative(x: np.ndarray, dt_s: float, method: str = "backward",
                    savgol_window_ms: float = 11.0, savgol_order: int = 3) -> np.ndarray:
    """Time derivative along axis 0 of a uniformly sampled signal, units of ``x`` per s.

    Methods
    -------
    "backward" (default for simulation logs): ``(x_k − x_{k−1}) / dt``, first row copied
        from the second. PyBullet integrates semi-implicitly and a SimLog row holds the
        post-step velocities with the contact forces of that same step, so the backward
        difference of the momentum *is* the force that acted: on a throwaway PyBullet
        stance run it reproduced Σ N − M g to 0.01 N RMS (central differences: 1.9 N) and
        kept the multibody ZMP within 1.4 mm of the contact ZMP at every step (central
        differences: 6 mm peaks at contact transients).
    "central": second-order central differences (``np.gradient``), no lag; use for
        sampled smooth data (e.g. analytic trajectories, O(dt²) error).
    "savgol": Savitzky–Golay derivative (``scipy.signal.savgol_filter``, a local
        polynomial of ``savgol_order`` over ``savgol_window_ms``), for measured, noisy data.
    """
    x = np.asarray(x, float)
    if method not in DERIVATIVES:
        raise InputError(f"derivative method {method!r}: choose one of {', '.join(DERIVATIVES)}")
    if len(x) < 2:
        return np.zeros_like(x)
    if method == "backward":
        d = np.diff(x, axis=0) / dt_s
        return np.concatenate([d[:1], d], axis=0)
    if method == "central":
        return np.gradient(x, dt_s, axis=0, edge_order=2 if len(x) > 2 else 1)
    window = int(round(savgol_window_ms * 1e-3 / dt_s)) | 1  # odd number of samples
    if window <= savgol_order or window > len(x):
        raise InputError(f"savgol_window_ms={savgol_window_ms}: the window must span more than "
                         f"{savgol_order} samples and fewer than the log's {len(x)}; choose another window")
    return _savgol_filter(x, window, savgol_order, deriv=1, delta=dt_s, axis=0)
