"""Tests of gaitlab.output.figures: valid PNGs of the expected size that show what they claim."""

from __future__ import annotations

import struct

import matplotlib.colors as mcolors
import matplotlib.image as mimage
import numpy as np
import pytest
from test_record import synthetic_run

from gaitlab.analysis.signals import PHASE_S
from gaitlab.output.style import DPI, PHASE_COLOR, InViewLocator, envelope_rows, vertical_spans
from gaitlab.output.figures import (
    JointPanels, comparison_overlay, draw_zmp_path_top_view, joint_angles, split_figures, stance_footprints, torques,
    write_standard_figures,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _has_colour(path, colour, tol=0.02) -> bool:
    """True if some pixel of the PNG is ``colour`` (a matplotlib colour name) within ``tol``."""
    rgb = np.asarray(mimage.imread(path))[..., :3]
    return bool((np.abs(rgb - np.array(mcolors.to_rgb(colour))).max(axis=-1) < tol).any())


@pytest.fixture(scope="module")
def walk():
    return synthetic_run(duration_s=3.0, dt_s=0.001)


@pytest.fixture(scope="module")
def standard(walk, tmp_path_factory):
    log, signals, spec = walk
    out = tmp_path_factory.mktemp("figures")
    return out, write_standard_figures(out, log, signals, spec)


def test_standard_figures_are_pngs_of_the_expected_size(standard):
    out, paths = standard
    assert [p.name for p in paths] == ["zmp_vs_time.png", "cog_vs_time.png", "foot_switches.png",
                                       "zmp_path_top_view.png", "joint_angles.png", "torques.png"]
    expected_in = {"zmp_vs_time.png": (8, 5.5), "cog_vs_time.png": (8, 6), "foot_switches.png": (8, 5.6),
                   "zmp_path_top_view.png": (8, 4.5), "joint_angles.png": (9, 9), "torques.png": (9, 9)}
    for p in paths:
        w_in, h_in = expected_in[p.name]
        assert _png_size(p) == (round(w_in * DPI), round(h_in * DPI)), p.name
    assert sorted(q.name for q in out.iterdir()) == sorted(p.name for p in paths)  # no temporaries


def test_foot_switch_figure_draws_every_phase_band(standard):
    out, _ = standard
    for colour in PHASE_COLOR[1:]:  # H, F, P bands (S is a light grey)
        assert _has_colour(out / "foot_switches.png", colour), colour


def test_top_view_contains_the_zmp_path_and_one_footprint_per_stance(walk):
    log, signals, _ = walk
    fig = draw_zmp_path_top_view(log, signals)
    fig.draw_without_rendering()  # applies the equal aspect
    ax = fig.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    zmp = signals.zmp_contact_in_world_m
    assert x0 <= np.nanmin(zmp[:, 0]) and np.nanmax(zmp[:, 0]) <= x1
    assert y0 <= np.nanmin(zmp[:, 1]) and np.nanmax(zmp[:, 1]) <= y1
    bbox = ax.get_window_extent()
    # equal aspect: one metre is as long on x as on y (within a pixel)
    assert bbox.width / (x1 - x0) == pytest.approx(bbox.height / (y1 - y0), rel=0.01)
    stances = sum(np.count_nonzero(np.diff((signals.phase[:, s] != PHASE_S).astype(int)) == 1)
                  + int(signals.phase[0, s] != PHASE_S) for s in range(2))
    assert len(ax.patches) == stances == len(stance_footprints(log, signals))
    # each footprint holds its foot's sphere contact points at mid-stance (the sole's print)
    for side, mid_t, poly in stance_footprints(log, signals):
        k = int(round(mid_t / log.dt_s))
        pts = log.sphere_contact_position_in_world_m[k, log.sphere_mask(side), :2]
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        assert np.all(pts >= lo - 1e-12) and np.all(pts <= hi + 1e-12)


def test_top_view_window_limits_the_footprints(walk):
    log, signals, _ = walk
    ax = draw_zmp_path_top_view(log, signals, t_start_s=1.0, t_end_s=2.0).axes[0]
    inside = [f for f in stance_footprints(log, signals) if 1.0 <= f[1] <= 2.0]
    assert 0 < len(ax.patches) == len(inside) < len(stance_footprints(log, signals))


def test_comparison_overlay_draws_each_run_in_its_own_colour(walk, tmp_path):
    log, signals, _ = walk
    other_log, other, _ = synthetic_run(duration_s=3.0, dt_s=0.001, rig=True)
    other.zmp_contact_in_world_m[:, 1] *= 0.5  # a narrower walk, as with locked hip roll
    paths = comparison_overlay({"experiment 2": (log, signals), "experiment 3": (other_log, other)}, tmp_path)
    assert [p.name for p in paths] == ["comparison_zmp_y.png", "comparison_cog_y.png",
                                       "comparison_foot_switches.png", "comparison_joint_angles.png"]
    for p in paths:
        assert _png_size(p)[0] > 0
        assert _has_colour(p, "tab:blue") and _has_colour(p, "tab:orange"), p.name


def test_decimated_line_keeps_every_bins_extremes_and_a_one_sample_spike():
    """A 60 s line at 1 kHz drawn on 1,000 pixel columns: each column's min and max survive (a force spike stays)."""
    t = np.arange(60_000) * 0.001
    rng = np.random.default_rng(3)
    y = 700 + 300 * np.sin(2 * np.pi * t) + rng.normal(0, 5, t.size)
    y[31_234] = 4_000.0  # a one-sample spike of several body weights
    y[40_000:40_050] = np.nan  # a gap (nothing touching)
    n_bins = 1000
    keep = envelope_rows(t, y, n_bins)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == t.size - 1
    assert keep.size <= 5 * n_bins
    assert 31_234 in keep
    assert np.isnan(y[keep]).any()  # the gap is still a gap
    bins = np.minimum((t * (n_bins / t[-1])).astype(int), n_bins - 1)
    for name, reduce in (("min", np.fmin.reduceat), ("max", np.fmax.reduceat)):
        starts = np.flatnonzero(np.r_[True, np.diff(bins) != 0])
        whole = reduce(y, starts)
        kept_starts = np.searchsorted(bins[keep], bins[starts])
        kept = reduce(y[keep], kept_starts)
        np.testing.assert_array_equal(kept, whole, err_msg=name)
    assert np.array_equal(envelope_rows(t[:3000], y[:3000], n_bins), np.arange(3000))  # short lines: every sample


def test_in_view_locator_draws_the_same_pixels_with_fewer_ticks_built():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    t = np.linspace(0.0, 3.8, 500)
    for y in (np.sin(7 * t) * 0.12 - 0.01, 95 * np.cos(3 * t) - 40, 2.0 + 6.0 * t / 3.8):
        pictures, built = [], []
        for in_view in (False, True):
            fig = Figure(figsize=(3, 2), dpi=60)
            ax = fig.subplots()
            ax.plot(t, y)
            ax.grid(True)
            if in_view:
                ax.xaxis.set_major_locator(InViewLocator())
                ax.yaxis.set_major_locator(InViewLocator())
            canvas = FigureCanvasAgg(fig)
            canvas.draw()
            pictures.append(np.asarray(canvas.buffer_rgba()).copy())
            built.append(len(ax.xaxis.majorTicks) + len(ax.yaxis.majorTicks))
        np.testing.assert_array_equal(pictures[1], pictures[0])
        assert built[1] < built[0]


def test_torques_on_the_joint_angles_panels_are_the_same_pixels_as_on_fresh_ones(walk, tmp_path):
    log, signals, _ = walk
    fresh = torques(log, signals, tmp_path / "fresh.png")
    panels = JointPanels()
    joint_angles(log, signals, tmp_path / "angles.png", panels)
    shared = torques(log, signals, tmp_path / "shared.png", panels)
    np.testing.assert_array_equal(mimage.imread(shared), mimage.imread(fresh))
    for n_steps in (3_800, 12_667, 60_000):  # both joint figures on one side, whatever the run's length
        assert all(("joint_angles.png" in side) == ("torques.png" in side) for side in split_figures(n_steps))


def test_vertical_spans_draw_what_axvspan_draws_as_one_artist():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    starts, ends = np.array([0.3, 1.1, 2.05]), np.array([0.6, 1.5, 2.4])
    pictures = []
    for together in (False, True):
        fig = Figure(figsize=(3, 2), dpi=60)
        ax = fig.subplots()
        if together:
            assert vertical_spans(ax, starts, ends, ymin=0.1, ymax=0.8, color="0.5", alpha=0.15, lw=0) is not None
            assert len(ax.collections) == 1 and not ax.patches
        else:
            for a, b in zip(starts, ends):
                ax.axvspan(a, b, ymin=0.1, ymax=0.8, color="0.5", alpha=0.15, lw=0)
        ax.plot([0.5, 2.0], [3.0, 5.0])
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        pictures.append(np.asarray(canvas.buffer_rgba()).copy())
    np.testing.assert_array_equal(pictures[1], pictures[0])
