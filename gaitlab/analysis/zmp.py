"""Zero-moment point: from the contact forces (thesis eqs. 6–7) and from the multibody (eqs. 4–5).

Ground plane z = 0, world frame, SI units. ``N`` steps, ``S`` contact spheres.
"""

from __future__ import annotations

import numpy as np

from gaitlab.analysis.params import MIN_LOAD_BW  # noqa: F401 (re-exported: the default of min_load_n)


def center_of_pressure(sphere_normal_force_n: np.ndarray, sphere_contact_position_in_world_m: np.ndarray,
                       sphere_mask: np.ndarray | None = None, min_load_n: float = 0.0) -> np.ndarray:
    """Force-weighted mean of the contact points (eqs. 6–7): ``Σ N_i p_i / Σ N_i``.

    Over all spheres this is the contact ZMP; with one foot's ``sphere_mask`` it is that
    foot's CoP.

    Parameters
    ----------
    sphere_normal_force_n : (N, S) normal forces in N.
    sphere_contact_position_in_world_m : (N, S, 3) contact points in m.
    sphere_mask : (S,) bool, spheres to include (default all).
    min_load_n : total load in N below which the result is NaN (default 0: NaN only
        without any load; the analysis passes ``MIN_LOAD_BW`` × body weight).

    Returns
    -------
    (N, 2) x, y in m; NaN where ``Σ N < min_load_n`` or nothing is loaded.
    """
    force = np.clip(np.asarray(sphere_normal_force_n, float), 0.0, None)
    pos = np.asarray(sphere_contact_position_in_world_m, float)[..., :2]
    if sphere_mask is not None:
        force = force[:, np.asarray(sphere_mask, bool)]
        pos = pos[:, np.asarray(sphere_mask, bool)]
    total = force.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cop = np.einsum("ns,nsk->nk", force, pos) / total[:, None]
    cop[(total < min_load_n) | (total <= 0.0)] = np.nan
    return cop


def multibody_zmp(total_mass_kg: float, com_in_world_m: np.ndarray, linear_momentum_rate_n: np.ndarray,
                  angular_momentum_rate_about_origin_nm: np.ndarray,
                  gravity_m_s2: float) -> np.ndarray:
    """ZMP on the ground plane z = 0 from the whole-body dynamics (thesis eqs. 4–5, corrected).

    Newton–Euler about the world origin with the ground wrench acting at ``p = (p_x, p_y, 0)``
    with no horizontal moment there: ``F = Ṗ + M g ẑ`` and ``L̇ = c × (−M g ẑ) + p × F + τ_z ẑ``.
    Solving the x and y rows (Kajita et al., *Introduction to Humanoid Robotics*, ch. 3)::

        p_x = (M g x_c + p_z Ṗ_x − L̇_y) / (M g + Ṗ_z)
        p_y = (M g y_c + p_z Ṗ_y + L̇_x) / (M g + Ṗ_z),   p_z = 0

    The thesis prints ``m g_y`` in the denominator (it is ``m g_z``) and ``− Ḣ_x`` in
    eq. 5 (it is ``+ L̇_x`` for L about the origin). Only external forces other than the
    ground and gravity (e.g. a rig) make this differ from the contact ZMP.

    Parameters
    ----------
    total_mass_kg : M in kg.
    com_in_world_m : (N, 3) CoM in m.
    linear_momentum_rate_n : (N, 3) Ṗ in N.
    angular_momentum_rate_about_origin_nm : (N, 3) L̇ about the world origin in N·m.
    gravity_m_s2 : g in m/s² (``SimLog.gravity_m_s2``).

    Returns
    -------
    (N, 2) ZMP x, y in m; NaN where the vertical ground force ``M g + Ṗ_z`` is not positive.
    """
    c = np.asarray(com_in_world_m, float)
    p_dot = np.asarray(linear_momentum_rate_n, float)
    l_dot = np.asarray(angular_momentum_rate_about_origin_nm, float)
    weight = total_mass_kg * gravity_m_s2
    vertical = weight + p_dot[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        zmp = np.stack([(weight * c[:, 0] - l_dot[:, 1]) / vertical,
                        (weight * c[:, 1] + l_dot[:, 0]) / vertical], axis=1)
    zmp[vertical <= 0.0] = np.nan
    return zmp
