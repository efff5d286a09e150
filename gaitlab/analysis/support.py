"""Support polygon (convex hull of the loaded contact points) and signed distance to its edge.

Horizontal plane, world frame, metres. Degenerate supports are handled: one point
(or several coincident ones) is a point, collinear points are a segment; a point of
the plane is never strictly inside those, so its signed distance is ``−distance``.
"""

from __future__ import annotations

import numpy as np

#: Points closer than this to a line (m) count as collinear.
COLLINEAR_TOL_M = 1e-7


def _hull(points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(vertices, Qhull facet equations or None for a degenerate support)."""
    from scipy.spatial import ConvexHull, QhullError
    pts = np.asarray(points_xy, float).reshape(-1, 2)
    if len(pts) >= 3:
        try:
            hull = ConvexHull(pts)  # raises on flat (collinear or coincident) input
        except QhullError:
            pass
        else:
            if hull.volume > COLLINEAR_TOL_M * np.ptp(pts, axis=0).max():
                return pts[hull.vertices], hull.equations  # 2-D hulls are counter-clockwise
    if len(pts) == 0:
        return pts, None
    centre = pts.mean(axis=0)
    _, sing, vt = np.linalg.svd(pts - centre, full_matrices=False)
    if sing[0] / np.sqrt(len(pts)) < COLLINEAR_TOL_M:
        return centre[None, :], None
    along = (pts - centre) @ vt[0]
    return pts[[np.argmin(along), np.argmax(along)]], None


def convex_hull_xy(points_xy: np.ndarray) -> np.ndarray:
    """Convex hull of points of the plane: the lab's one hull (support polygon, footprints, viewer).

    Parameters
    ----------
    points_xy : (K, 2) points in m (any (..., 2) shape is flattened to rows).

    Returns
    -------
    (V, 2) vertices in m: counter-clockwise polygon (V ≥ 3), a segment's two ends (V = 2)
    when the points are collinear (hull area below ``COLLINEAR_TOL_M`` × extent), a single
    point (V = 1) when they coincide, or empty (V = 0). Flat input never raises; callers
    that need an area test ``len(vertices) >= 3``.
    """
    return _hull(points_xy)[0]


def _distance_to_segments(point_xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of a point to each segment a[k]–b[k], m."""
    ab = b - a
    length2 = np.einsum("kd,kd->k", ab, ab)
    t = np.where(length2 > 0, np.einsum("kd,kd->k", point_xy - a, ab) / np.where(length2 > 0, length2, 1), 0.0)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return np.linalg.norm(point_xy - closest, axis=1)


def signed_distance_to_polygon(point_xy: np.ndarray, vertices_xy: np.ndarray) -> float:
    """Signed distance of a point to the boundary of a support polygon, m (positive inside).

    ``vertices_xy`` as returned by :func:`convex_hull_xy`; NaN if it is empty.
    """
    p = np.asarray(point_xy, float)
    v = np.asarray(vertices_xy, float).reshape(-1, 2)
    if len(v) == 0 or not np.all(np.isfinite(p)):
        return float("nan")
    if len(v) == 1:
        return -float(np.linalg.norm(p - v[0]))
    if len(v) == 2:
        return -float(_distance_to_segments(p, v[:1], v[1:])[0])
    nxt = np.roll(v, -1, axis=0)
    edge = nxt - v
    outward = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1)[:, None]
    beyond = np.einsum("kd,kd->k", p - v, outward)  # > 0 outside that edge's line
    if np.all(beyond <= 0.0):
        return float(-beyond.max())
    return -float(_distance_to_segments(p, v, nxt).min())


def support_margin(point_xy: np.ndarray, sphere_contact_position_in_world_m: np.ndarray,
                   in_contact: np.ndarray, reuse_tol_m: float = 1e-4) -> np.ndarray:
    """Per-step signed distance of a point (e.g. the ZMP) to the support polygon, m.

    Parameters
    ----------
    point_xy : (N, 2) query point per step in m (NaN rows give NaN).
    sphere_contact_position_in_world_m : (N, S, 2 or 3) contact points in m.
    in_contact : (N, S) bool, spheres that belong to the support at each step.
    reuse_tol_m : the last hull is reused while the contact set is unchanged and no contact
        point has moved more than this (m) since that hull was computed; the margin is then
        off by at most ``reuse_tol_m`` (the hulls' Hausdorff distance). 0 recomputes every
        time the points change at all.

    Returns
    -------
    (N,) margin in m, positive inside, NaN where the point is NaN or nothing is in contact.

    A loop over steps: one Qhull call (~30 µs) where the hull must be recomputed, and the
    inside test from the hull's facet equations. Measured for 60 000 steps (scripted walk
    with 10 µm contact jitter, or all 16 spheres loaded): 0.6–0.7 s with the default reuse,
    2.7–3.4 s recomputing every step.
    """
    point_xy = np.asarray(point_xy, float)
    pos = np.asarray(sphere_contact_position_in_world_m, float)[..., :2]
    in_contact = np.asarray(in_contact, bool)
    margin = np.full(len(point_xy), np.nan)
    valid = np.all(np.isfinite(point_xy), axis=1) & in_contact.any(axis=1)
    tol2 = reuse_tol_m**2
    ref_mask, ref_pts, vertices, equations = None, None, None, None
    for k in np.flatnonzero(valid):
        mask = in_contact[k]
        pts = pos[k, mask]
        if (ref_mask is None or not np.array_equal(ref_mask, mask)
                or np.einsum("kd,kd->k", pts - ref_pts, pts - ref_pts).max() > tol2):
            vertices, equations = _hull(pts)
            ref_mask, ref_pts = mask, pts
        if equations is not None:
            beyond = equations[:, :2] @ point_xy[k] + equations[:, 2]  # Qhull: unit outward normals
            if beyond.max() <= 0.0:
                margin[k] = -beyond.max()
                continue
        margin[k] = signed_distance_to_polygon(point_xy[k], vertices)
    return margin
