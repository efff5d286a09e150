"""The lab's plot style, shared by every figure module and the rerun recording.

Matplotlib side (:mod:`gaitlab.output.figures`, :mod:`~gaitlab.output.walk_figures`,
:mod:`~gaitlab.validation.figures`): :data:`STYLE` (rc parameters), :func:`figure`
(a Figure with fixed margins), :func:`trace` (a time line decimated to the axes' pixel columns, spikes
kept), :func:`rows` (decimation of a path to ``MAX_POINTS``), :func:`joint_grid` and :class:`JointPanels`
(the joint figures' panels, built once per run), :func:`vertical_spans` (bands as one artist), :func:`save`
(atomic PNG at ``DPI``) and the colours of the sides and phases.

Viewer side (:mod:`gaitlab.output.record`; :mod:`gaitlab.tools.viewcheck` looks for
these colours in screenshots): the same colours as 0–255 RGB triples. ``SIDE_COLOR`` is
matplotlib's ``tab:blue`` / ``tab:red``, which are :data:`SIDE_RGB`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.ticker import AutoLocator

from gaitlab.analysis.signals import SIDE_WORD
from gaitlab.output.rundir import atomic_path

DPI = 150
#: Paths that are not functions of time (top views) are decimated to at most this many samples (:func:`rows`);
#: time lines are decimated per pixel column (:func:`trace`).
MAX_POINTS = 4000

#: Side colours, 0–255 RGB (matplotlib's tab:blue and tab:red).
SIDE_RGB = {"l": (31, 119, 180), "r": (214, 39, 40)}
#: Lighter side colours (the recording's joint-angle targets).
SIDE_RGB_LIGHT = {"l": (150, 190, 230), "r": (240, 150, 150)}
#: Side colours for matplotlib.
SIDE_COLOR = {s: to_hex(np.divide(rgb, 255)) for s, rgb in SIDE_RGB.items()}
#: Phase band colours of the figures in PHASE_NAMES order (S, H, F, P).
PHASE_COLOR = ("0.85", "tab:orange", "tab:green", "tab:purple")
#: Phase colours of the recording's state lanes, 0–255 RGB, in PHASE_NAMES order (S, H, F, P).
PHASE_RGB = ((170, 170, 170), (230, 85, 13), (49, 163, 84), (117, 107, 177))
#: Colours of the recording's extra state lanes' values (matplotlib's tab10), 0–255 RGB.
STATE_RGB = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
             (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))

#: matplotlib rc parameters of every figure (``with mpl.rc_context(STYLE):``).
STYLE = {
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8,
    "axes.grid": True, "grid.alpha": 0.35, "grid.linewidth": 0.6, "lines.linewidth": 1.1,
    "axes.spines.top": False, "axes.spines.right": False, "savefig.dpi": DPI,
    # titles at the axes' top (no x ticks there): matplotlib's automatic placement measures every y tick label
    # of the panel first (a quarter of the 12-panel figures' drawing)
    "axes.titley": 1.0,
}
#: zlib level of the PNGs (lossless: the same pixels; 3 encodes in about half the time of PIL's 6 for 10 %
#: larger files).
PNG_COMPRESS_LEVEL = 3


def envelope_rows(x: np.ndarray, y: np.ndarray, n_bins: int) -> np.ndarray:
    """Indices of the samples of the line ``y(x)`` that draw it as it is at ``n_bins`` columns (sorted).

    M4 decimation (Jugel et al., "M4: a visualization-oriented time series data aggregation",
    PVLDB 7(10), 2014): ``x`` (increasing) is cut into ``n_bins`` equal bins from its first to its
    last value, and each bin keeps its first and last sample and the first sample of its minimum and
    of its maximum (NaNs ignored), plus its first NaN so a gap stays a gap. With at least one bin per
    pixel column, every column shows the line's whole vertical extent there: a one-sample spike is
    kept whatever the run's length. At most ``5 * n_bins`` samples; all of them when there are no
    more than ``4 * n_bins``.
    """
    x, y = np.asarray(x), np.asarray(y)
    n = y.size
    if n <= 4 * n_bins or not x[-1] > x[0]:
        return np.arange(n)
    b = np.minimum(((x - x[0]) * (n_bins / (x[-1] - x[0]))).astype(np.int64), n_bins - 1)
    starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
    ends = np.r_[starts[1:], n] - 1
    seg = np.repeat(np.arange(starts.size), ends - starts + 1)
    nan = np.isnan(y)
    lo, hi = np.where(nan, np.inf, y), np.where(nan, -np.inf, y)
    low, high = np.minimum.reduceat(lo, starts), np.maximum.reduceat(hi, starts)

    def first(mask: np.ndarray) -> np.ndarray:
        idx = np.flatnonzero(mask)
        return idx[np.r_[True, seg[idx][1:] != seg[idx][:-1]]] if idx.size else idx

    return np.unique(np.concatenate([starts, ends, first(~nan & (lo == low[seg])), first(~nan & (hi == high[seg])),
                                     first(nan)]))


def trace(ax, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)`` of a time line decimated for ``ax`` (:func:`envelope_rows`, one bin per pixel column of the axes'
    width: the axes' data span covers no more columns than that)."""
    fig = ax.figure
    n_bins = max(1, int(np.ceil(ax.get_position().width * fig.get_figwidth() * fig.dpi)))
    keep = envelope_rows(x, y, n_bins)
    return np.asarray(x)[keep], np.asarray(y)[keep]


def vertical_spans(ax, starts, ends, ymin: float = 0.0, ymax: float = 1.0, **kwargs) -> PolyCollection | None:
    """Bands from ``starts[i]`` to ``ends[i]`` (data x) over the axes' height fraction ``ymin``–``ymax``, as one
    artist: ``ax.axvspan`` for many spans (a long run's hundred double supports) without a patch each.

    ``kwargs`` are :class:`~matplotlib.collections.PolyCollection`'s (``color``, ``alpha``, ``lw``, ...). Like
    ``axvspan``, the spans widen the x data limits and leave y alone. None when there is no span.
    """
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    if starts.size == 0:
        return None
    y0, y1 = np.full(starts.size, ymin), np.full(starts.size, ymax)
    boxes = np.stack([np.column_stack(c) for c in ((starts, y0), (starts, y1), (ends, y1), (ends, y0))], axis=1)
    bands = PolyCollection(boxes, transform=ax.get_xaxis_transform(), **kwargs)
    ax.add_collection(bands, autolim=False)
    ax.update_datalim(np.column_stack([np.r_[starts, ends], np.zeros(2 * starts.size)]), updatey=False)
    ax.autoscale_view(scaley=False)
    return bands


def rows(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of every k-th row so that at most ``max_points`` remain (the last row included)."""
    k = max(1, int(np.ceil(n / max_points)))
    out = np.arange(0, n, k)
    return out if n == 0 or out[-1] == n - 1 else np.r_[out, n - 1]


class InViewLocator(AutoLocator):
    """matplotlib's default tick locator, less the ticks outside the view limits.

    The default one also returns a tick beyond each end of the axis, which matplotlib builds (a
    tick is five artists: a quarter of a figure's drawing time) and then does not draw. The kept
    ticks are the same values, so the figure's pixels are the same (a tick at an end within a
    ``1e-9`` of the axis' span is kept, as matplotlib draws it).
    """

    def __call__(self):
        lo, hi = sorted(self.axis.get_view_interval())
        locs = super().__call__()
        slack = 1e-9 * (hi - lo)
        return locs[(locs >= lo - slack) & (locs <= hi + slack)]


def in_view_ticks(fig: Figure) -> None:
    """Swap each axis' default locator (``AutoLocator``) for :class:`InViewLocator` (fixed ticks are kept)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if type(axis.get_major_locator()) is AutoLocator and axis.get_scale() == "linear":
                axis.set_major_locator(InViewLocator())


def save(fig: Figure, path: Path | str) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI` to ``path`` (atomically, parents created); returns the path.

    Ticks are located by :class:`InViewLocator` (the same ticks, fewer built)."""
    in_view_ticks(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path


def figure(width_in: float, height_in: float, **margins) -> Figure:
    """A figure with fixed margins (fractions; matplotlib's layout engines cost ~0.15 s per figure)."""
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    fig.subplots_adjust(**({"left": 0.8 / width_in, "right": 1 - 0.2 / width_in, "bottom": 0.5 / height_in,
                            "top": 1 - 0.35 / height_in, "hspace": 0.15, "wspace": 0.25} | margins))
    return fig


def joint_grid(fig: Figure, joints: list[str]):
    """Two columns of panels, one per joint; returns (panels, bottom-row panels, spare panel or None)."""
    ncols = 2
    nrows = int(np.ceil(len(joints) / ncols))
    axes = fig.subplots(nrows, ncols, sharex=True).ravel()
    for ax in axes[len(joints):]:
        ax.axis("off")
    bottom = axes[max(0, len(joints) - ncols): len(joints)]
    for ax in bottom:  # sharex hides the labels of panels above an empty one: show them again
        ax.tick_params(labelbottom=True)
    spare = axes[len(joints)] if len(axes) > len(joints) else None
    return axes[: len(joints)], bottom, spare


class JointPanels:
    """The joint figures' grid of panels, built once and drawn on twice (angles, then torques).

    Building a panel (its axes and ticks) is most of a panel figure's drawing time; the two joint
    figures have the same grid, so the second one takes the first's panels cleared of their lines
    and legend (:meth:`take`), which draws the same pixels as a fresh grid
    (``tests/test_figures.py``). One instance per run's figures
    (:func:`gaitlab.output.figures.write_standard_figures`).
    """

    def __init__(self):
        self._kept = None

    def take(self, joints: list[str]):
        """(figure, panels, bottom-row panels, spare panel or None): the kept grid cleared, or a new one."""
        kept, self._kept = self._kept, None
        if kept is not None and kept[0] == joints:
            fig = kept[1]
            for ax in fig.axes:
                for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts]:
                    artist.remove()
                if ax.get_legend() is not None:
                    ax.get_legend().remove()
                ax.relim()
            return kept[1:]
        fig = figure(9, 9, top=1 - 0.6 / 9, hspace=0.45)
        return (fig, *joint_grid(fig, joints))

    def keep(self, joints: list[str], panels) -> None:
        """Keep ``panels`` (as :meth:`take` returned them) for the next joint figure."""
        self._kept = (joints, *panels)


__all__ = ["DPI", "MAX_POINTS", "PNG_COMPRESS_LEVEL", "PHASE_COLOR", "PHASE_RGB", "SIDE_COLOR", "SIDE_RGB",
           "SIDE_RGB_LIGHT", "SIDE_WORD", "STATE_RGB", "STYLE", "InViewLocator", "envelope_rows", "figure",
           "JointPanels", "in_view_ticks", "joint_grid", "rows", "save", "trace",
           "vertical_spans"]
