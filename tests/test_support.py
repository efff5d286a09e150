"""Support polygon and signed margins, including degenerate supports."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.analysis.support import signed_distance_to_polygon, support_margin, convex_hull_xy

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.2, 0.7]])


def test_hull_drops_interior_points_and_is_counter_clockwise():
    v = convex_hull_xy(SQUARE)
    assert len(v) == 4
    signed_area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    assert signed_area == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("point, expected", [
    ((0.5, 0.5), 0.5),              # centre
    ((0.9, 0.5), 0.1),              # inside, near the right edge
    ((1.0, 0.5), 0.0),              # on the edge
    ((2.0, 0.5), -1.0),             # outside an edge
    ((2.0, 2.0), -np.sqrt(2.0)),    # outside a corner: distance to the vertex
])
def test_signed_distance_to_a_square(point, expected):
    assert signed_distance_to_polygon(point, convex_hull_xy(SQUARE)) == pytest.approx(expected, abs=1e-12)


def test_single_point_support():
    v = convex_hull_xy([[0.1, 0.2], [0.1, 0.2]])  # coincident points are one point
    assert v.shape == (1, 2)
    assert signed_distance_to_polygon((0.1, 0.2), v) == pytest.approx(0.0, abs=1e-12)
    assert signed_distance_to_polygon((0.4, 0.6), v) == pytest.approx(-0.5, abs=1e-12)


def test_two_and_collinear_points_are_a_segment():
    for pts in ([[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.3, 0.0], [1.0, 0.0], [0.6, 0.0]]):
        v = convex_hull_xy(pts)
        assert v.shape == (2, 2)
        assert sorted(v[:, 0]) == pytest.approx([0.0, 1.0])
        assert signed_distance_to_polygon((0.5, 0.0), v) == pytest.approx(0.0, abs=1e-12)
        assert signed_distance_to_polygon((0.5, 0.2), v) == pytest.approx(-0.2, abs=1e-12)
        assert signed_distance_to_polygon((1.3, 0.4), v) == pytest.approx(-0.5, abs=1e-12)


def test_empty_support_is_nan():
    assert np.isnan(signed_distance_to_polygon((0.0, 0.0), convex_hull_xy(np.zeros((0, 2)))))


def test_per_step_margin_matches_single_steps_and_cop_is_never_outside():
    """A force-weighted mean of the contact points lies in their hull: margin ≥ 0."""
    rng = np.random.default_rng(3)
    n, s = 300, 8
    pos = rng.uniform(-0.1, 0.1, (n, s, 3))
    pos[: n // 2] = pos[0]  # a standing stretch: the cached hull is reused
    force = rng.uniform(0, 100, (n, s)) * (rng.random((n, s)) > 0.4)
    in_contact = force > 1.0
    cop = np.einsum("ns,nsk->nk", force, pos[..., :2]) / np.maximum(force.sum(1), 1e-12)[:, None]
    cop[~in_contact.any(1)] = np.nan
    margin = support_margin(cop, pos, in_contact)
    loaded = in_contact.any(1)
    assert np.all(np.isnan(margin[~loaded]))
    assert np.all(margin[loaded] >= -1e-12)
    outside = cop + 0.5  # 0.5 m away: always outside a 0.2 m patch
    m_out = support_margin(outside, pos, in_contact)
    for k in np.flatnonzero(loaded)[::7]:
        v = convex_hull_xy(pos[k, in_contact[k], :2])
        assert m_out[k] == pytest.approx(signed_distance_to_polygon(outside[k], v), abs=1e-12)
        assert m_out[k] < -0.3


def test_hull_reuse_error_is_bounded_by_its_tolerance():
    """Points drifting by 1–20 µm per step: reusing a hull within 0.1 mm moves the margin ≤ 0.1 mm."""
    rng = np.random.default_rng(4)
    n = 2000
    base = rng.uniform(-0.1, 0.1, (1, 8, 3))
    pos = base + np.cumsum(rng.normal(0, 1e-5, (n, 8, 3)), axis=0)
    in_contact = np.ones((n, 8), bool)
    point = np.tile([0.01, -0.02], (n, 1)) + rng.normal(0, 0.05, (n, 2))
    exact = support_margin(point, pos, in_contact, reuse_tol_m=0.0)
    reused = support_margin(point, pos, in_contact, reuse_tol_m=1e-4)
    assert np.max(np.abs(reused - exact)) <= 1e-4 + 1e-12
    assert np.max(np.abs(reused - exact)) > 0  # the hull really was reused


def test_convex_hull_is_the_convex_hull_xy_with_one_degenerate_behaviour():
    """convex_hull_xy is the lab's one hull: a CCW polygon, a segment's ends, a point, or empty; never raises."""
    from gaitlab.analysis.support import convex_hull_xy

    assert convex_hull_xy is convex_hull_xy
    v = convex_hull_xy(SQUARE)
    assert len(v) == 4 and 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]) == 1.0
    line = np.column_stack([np.linspace(0, 0.2, 5), np.full(5, 0.05)])  # collinear: Qhull would raise
    np.testing.assert_allclose(sorted(convex_hull_xy(line)[:, 0]), [0.0, 0.2])
    assert convex_hull_xy(np.tile([[0.1, 0.2]], (4, 1))).shape == (1, 2)
    assert convex_hull_xy(np.zeros((0, 2))).shape == (0, 2)
    assert convex_hull_xy(np.zeros((2, 3, 2)) + [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]).shape == (3, 2)
