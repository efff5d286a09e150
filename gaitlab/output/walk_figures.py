"""Experiment 1's figures: the walking plan against what the robot did (matplotlib, Agg, 150 dpi).

:func:`write_walk_figures` writes five PNGs into a run directory:

* ``walk_cog.png`` — CoG x and y against time with the plan's CoG and support point (the
  thesis's Fig. 3.8: the CoG's lateral sinusoid between the feet).
* ``walk_tracking.png`` — plan against robot: CoG error, sole heights and sole x of both feet.
* ``walk_feet.png`` — the soles' trajectories, side view (x–z) and top view (x–y).
* ``walk_zmp.png`` — measured ZMP against the plan's over time, with the measured gait
  phases of both feet (heel strike, foot flat, push-off) and the plan's double support.
* ``walk_zmp_top.png`` — ZMP and CoG paths over the planned and the actual footprints, seen
  from above (long walks are cut into rows of at most :data:`TOP_VIEW_ROW_M` m).

The plan is a :class:`gaitlab.motion.pattern.walk.WalkPlan` (row k of the plan is the target of
log row k). Planned footprints are the logged sphere layout (sphere centres in the foot
frame, first logged step) placed at the planned footholds; actual footprints are the
stance prints of :func:`gaitlab.output.figures.stance_footprints`. Soles of the robot are
``ankle_height_m`` (from the plan's parameters) below the foot frame, along the foot's z axis.
Single support of the plan is shaded (left foot blue, right foot red) in the time plots.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
from scipy.spatial.transform import Rotation

from gaitlab.analysis.signals import GaitSignals
from gaitlab.analysis.support import convex_hull_xy
from gaitlab.model.body import SIDES
from gaitlab.output.figures import stance_footprints
from gaitlab.output.style import SIDE_COLOR, SIDE_WORD, STYLE, figure, rows, save, trace, vertical_spans
from gaitlab.runlength import runs
from gaitlab.sim.simlog import SimLog

#: Longest stretch of walk (m, along x) drawn in one row of the top views.
TOP_VIEW_ROW_M = 1.6
PLANSTYLE = {"color": "k", "ls": "--", "lw": 0.9}


def robot_soles_in_world_m(log: SimLog, ankle_height_m: float) -> np.ndarray:
    """Sole points (n_filled, 2, 3) of the robot's feet [left, right]: ``ankle_height_m`` below the ankle, m."""
    n = log.n_filled
    out = np.empty((n, 2, 3))
    for k, side in enumerate(SIDES):
        col = log.link_names.index(f"{side}_foot")
        rotation = Rotation.from_quat(log.link_orientation_xyzw[:n, col])
        out[:, k] = log.link_frame_position_in_world_m[:n, col] + rotation.apply([0.0, 0.0, -ankle_height_m])
    return out


def sphere_layout_in_foot_m(log: SimLog, side: str, ankle_height_m: float) -> np.ndarray:
    """(k, 2) convex hull of one foot's sphere centres in its sole frame (x forward, y left), m.

    Read from the first logged step (toes at rest); the sole point is the origin.
    """
    col = log.link_names.index(f"{side}_foot")
    rotation = Rotation.from_quat(log.link_orientation_xyzw[0, col])
    centres = log.sphere_center_in_world_m[0, log.sphere_mask(side)] - log.link_frame_position_in_world_m[0, col]
    local = rotation.inv().apply(centres)[:, :2]
    return convex_hull_xy(local)


def _support_bands(ax, t: np.ndarray, support: np.ndarray) -> None:
    """Shade the plan's single-support intervals by the support foot's colour."""
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    for code, side in enumerate(SIDES):
        spans = [(t[a], t[b - 1] + dt) for a, b, c in runs(support) if c == code]
        vertical_spans(ax, [a for a, _ in spans], [b for _, b in spans], color=SIDE_COLOR[side], alpha=0.08, lw=0)


def _support_patches() -> list[Patch]:
    return [Patch(color=SIDE_COLOR[s], alpha=0.15, label=f"plan: {SIDE_WORD[s]} support") for s in SIDES]


def _n(plan, log: SimLog) -> int:
    return min(log.n_filled, len(plan.time_s))


def cog_against_plan(plan, log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """CoG x and y against time: robot, plan, and the plan's support point (ZMP reference)."""
    n = _n(plan, log)
    t = log.time_s[:n]
    with mpl.rc_context(STYLE):
        fig = figure(8, 5.5)
        axes = fig.subplots(2, 1, sharex=True)
        for a, (ax, label) in enumerate(zip(axes, ("x forward", "y lateral"))):
            _support_bands(ax, t, plan.support[:n])
            ax.plot(*trace(ax, t, plan.zmp_reference_in_world_m[:n, a]), color="0.55", lw=0.8,
                    label="plan: ZMP reference")
            ax.plot(*trace(ax, t, plan.com_plan_in_world_m[:n, a]), **PLANSTYLE, label="plan: CoG")
            ax.plot(*trace(ax, t, signals.com_in_world_m[:n, a]), color="tab:green", label="robot: CoG")
            ax.set_ylabel(f"{label} (m)")
        axes[0].set_title(f"Centre of gravity against the {plan.pattern} plan")
        axes[-1].set_xlabel("time (s)")
        handles, _ = axes[0].get_legend_handles_labels()  # x rises left to right: upper left is free
        axes[0].legend(handles=handles + _support_patches(), loc="upper left", ncols=2)
        return save(fig, path)


def tracking(plan, log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """Plan against robot: CoG error (mm), sole heights (mm) and sole x (m) of both feet."""
    n = _n(plan, log)
    t = log.time_s[:n]
    soles = robot_soles_in_world_m(log, plan.parameters["ankle_height_m"])
    planned = plan.foot_position_in_world_m[:n]
    error_mm = 1000 * (signals.com_in_world_m[:n] - plan.com_plan_in_world_m[:n])
    with mpl.rc_context(STYLE):
        fig = figure(8, 7.5)
        axes = fig.subplots(3, 1, sharex=True)
        for ax in axes:
            _support_bands(ax, t, plan.support[:n])
        for a, color in enumerate(("tab:purple", "tab:green", "tab:brown")):
            rms = float(np.sqrt(np.mean(error_mm[:, a] ** 2)))
            axes[0].plot(*trace(axes[0], t, error_mm[:, a]), color=color, label=f"{'xyz'[a]} (RMS {rms:.1f} mm)")
        axes[0].axhline(0.0, color="k", lw=0.6)
        axes[0].set_ylabel("CoG robot − plan (mm)")
        axes[0].legend(loc="upper left", ncols=3)
        for k, side in enumerate(SIDES):
            c = SIDE_COLOR[side]
            axes[1].plot(*trace(axes[1], t, 1000 * soles[:n, k, 2]), color=c, label=f"{SIDE_WORD[side]} robot")
            axes[1].plot(*trace(axes[1], t, 1000 * planned[:n, k, 2]), color=c, ls="--", lw=0.8,
                         label=f"{SIDE_WORD[side]} plan")
            axes[2].plot(*trace(axes[2], t, soles[:n, k, 0]), color=c, label=f"{SIDE_WORD[side]} robot")
            axes[2].plot(*trace(axes[2], t, planned[:n, k, 0]), color=c, ls="--", lw=0.8,
                         label=f"{SIDE_WORD[side]} plan")
        axes[1].set_ylabel("sole height z (mm)")
        axes[1].set_ylim(top=1000 * 1.45 * float(np.max(planned[:, :, 2])) + 5.0)  # room for the legend
        axes[2].set_ylabel("sole x forward (m)")
        axes[1].legend(loc="upper left", ncols=4)
        axes[2].legend(handles=axes[2].get_legend_handles_labels()[0] + _support_patches(), loc="upper left", ncols=3)
        axes[0].set_title(f"Plan ({plan.pattern}) against the robot: CoG and feet")
        axes[-1].set_xlabel("time (s)")
        return save(fig, path)


def _top_view_axes(x_lo: float, x_hi: float, y_lo: float, y_hi: float, title: str):
    """A column of equal-aspect x–y panels, each at most TOP_VIEW_ROW_M long, filling the width."""
    n_rows = max(1, int(np.ceil((x_hi - x_lo) / TOP_VIEW_ROW_M - 1e-9)))
    edges = np.linspace(x_lo, x_hi, n_rows + 1)
    width_in, left_in, right_in, gap_in, top_in, bottom_in = 10.0, 0.8, 0.2, 0.45, 0.4, 1.0
    panel_in = (width_in - left_in - right_in) * (y_hi - y_lo) / (edges[1] - edges[0])
    height_in = top_in + bottom_in + n_rows * panel_in + (n_rows - 1) * gap_in
    fig = figure(width_in, height_in, left=left_in / width_in, right=1 - right_in / width_in,
                 bottom=bottom_in / height_in, top=1 - top_in / height_in, hspace=gap_in / panel_in)
    axes = fig.subplots(n_rows, 1, squeeze=False)[:, 0]
    for ax, a, b in zip(axes, edges[:-1], edges[1:]):
        ax.set_xlim(a, b)
        ax.set_ylim(y_lo, y_hi)
        ax.set_aspect("equal", adjustable="box")
        ax.set_ylabel("y lateral (m)")
    axes[-1].set_xlabel("x forward (m)")
    axes[0].set_title(title)
    return fig, axes


def feet_trajectories(plan, log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """Sole trajectories of both feet, robot against plan: side view (x–z, mm) and top view (x–y)."""
    n = _n(plan, log)
    r = rows(n)
    soles = robot_soles_in_world_m(log, plan.parameters["ankle_height_m"])
    planned = plan.foot_position_in_world_m[:n]
    with mpl.rc_context(STYLE):
        fig = figure(10, 6.5, hspace=0.4)
        side_ax, top_ax = fig.subplots(2, 1)
        for k, side in enumerate(SIDES):
            c = SIDE_COLOR[side]
            side_ax.plot(soles[r, k, 0], 1000 * soles[r, k, 2], color=c, label=f"{SIDE_WORD[side]} robot")
            side_ax.plot(planned[r, k, 0], 1000 * planned[r, k, 2], color=c, ls="--", lw=0.8,
                         label=f"{SIDE_WORD[side]} plan")
            top_ax.plot(soles[r, k, 0], soles[r, k, 1], color=c, label=f"{SIDE_WORD[side]} robot")
            top_ax.plot(planned[r, k, 0], planned[r, k, 1], color=c, ls="--", lw=0.8,
                        label=f"{SIDE_WORD[side]} plan")
        holds = plan.footholds_in_world_m
        top_ax.scatter(holds[:, 0], holds[:, 1], s=14, marker="+", color="k", zorder=3, label="plan: footholds")
        side_ax.set_xlabel("x forward (m)")
        side_ax.set_ylabel("sole height z (mm)")
        side_ax.set_title("Sole trajectories, side view (height exaggerated)")
        side_ax.legend(loc="upper left", ncols=4)
        top_ax.set_xlabel("x forward (m)")
        top_ax.set_ylabel("y lateral (m)")
        top_ax.set_title("Sole trajectories, top view")
        y_lo, y_hi = np.min(holds[:, 1]), np.max(holds[:, 1])
        top_ax.set_ylim(y_lo - 0.12, y_hi + 0.12)
        top_ax.legend(loc="upper left", ncols=5)
        return save(fig, path)


def zmp_top_view(plan, log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """ZMP and CoG paths over the planned (outlines) and actual (filled) footprints, from above."""
    n = _n(plan, log)
    r = rows(n)
    ankle_height = plan.parameters["ankle_height_m"]
    layout = {side: sphere_layout_in_foot_m(log, side, ankle_height) for side in SIDES}
    holds, sides = plan.footholds_in_world_m, plan.foothold_sides
    initial = plan.foot_position_in_world_m[0]
    planned_prints = [(SIDES[k], initial[k, :2]) for k in range(2)] + [
        (SIDES[int(s)], h[:2]) for h, s in zip(holds, sides)]
    actual_prints = stance_footprints(log, signals)
    xs = np.concatenate([[p[0] + layout[s][:, 0].min(), p[0] + layout[s][:, 0].max()] for s, p in planned_prints])
    zmp, com = signals.zmp_contact_in_world_m, signals.com_in_world_m
    ref, plan_com = plan.zmp_reference_in_world_m, plan.com_plan_in_world_m
    with mpl.rc_context(STYLE):
        y = np.concatenate([holds[:, 1], initial[:, 1]])
        fig, axes = _top_view_axes(float(xs.min()) - 0.03, float(xs.max()) + 0.03, float(y.min()) - 0.08,
                                   float(y.max()) + 0.08, f"ZMP over the footprints, top view ({plan.pattern} plan)")
        for ax in axes:
            for side, _, poly in actual_prints:
                ax.add_patch(Polygon(poly, closed=True, facecolor=SIDE_COLOR[side], alpha=0.18, lw=0))
            for side, p in planned_prints:
                ax.add_patch(Polygon(layout[side] + p, closed=True, fill=False, edgecolor=SIDE_COLOR[side],
                                     lw=0.8, ls="--"))
            ax.plot(ref[r, 0], ref[r, 1], color="0.55", lw=0.8)
            ax.plot(plan_com[r, 0], plan_com[r, 1], **PLANSTYLE)
            ax.plot(zmp[r, 0], zmp[r, 1], color="k", lw=0.9)
            ax.plot(com[r, 0], com[r, 1], color="tab:green", lw=1.1)
        handles = [Line2D([], [], color="k", lw=0.9, label="robot: ZMP (contacts)"),
                   Line2D([], [], color="tab:green", lw=1.1, label="robot: CoG"),
                   Line2D([], [], color="0.55", lw=0.8, label="plan: ZMP reference"),
                   Line2D([], [], **PLANSTYLE, label="plan: CoG")]
        handles += [Patch(facecolor=SIDE_COLOR[s], alpha=0.3, label=f"{SIDE_WORD[s]} footprint (robot)")
                    for s in SIDES]
        handles += [Patch(fill=False, edgecolor=SIDE_COLOR[s], ls="--", label=f"{SIDE_WORD[s]} footprint (plan)")
                    for s in SIDES]
        fig.legend(handles=handles, loc="lower center", ncols=4, frameon=False)
        return save(fig, path)


#: Colours of the measured gait phases (swing, heel strike, foot flat, push-off) in :func:`zmp_against_plan`.
PHASE_COLORS = ("white", "tab:orange", "tab:green", "tab:purple")


def zmp_against_plan(plan, log: SimLog, signals: GaitSignals, path: Path | str,
                     planned_zmp_in_world_m: np.ndarray | None = None) -> Path:
    """ZMP x and y against time, measured (contact spheres) and planned, over the gait phases.

    ``planned_zmp_in_world_m`` (N, 2): the plan's ZMP (the feed-forward's; default the
    point-mass ZMP of the CoM plan). Bottom panel: each foot's measured phase (H, F, P; swing
    blank) as coloured lanes, the plan's double support hatched.
    """
    from gaitlab.analysis.signals import PHASE_LABELS
    n = _n(plan, log)
    t = log.time_s[:n]
    planned = plan.zmp_plan_in_world_m if planned_zmp_in_world_m is None else planned_zmp_in_world_m
    with mpl.rc_context(STYLE):
        fig = figure(8, 7.4, bottom=0.85 / 7.4)  # the phase lanes' legend below the axes, clear of the bars
        axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.4]})
        for a, (ax, label) in enumerate(zip(axes[:2], ("x forward", "y lateral"))):
            _support_bands(ax, t, plan.support[:n])
            ax.plot(*trace(ax, t, planned[:n, a]), **PLANSTYLE, label="plan: ZMP")
            ax.plot(*trace(ax, t, signals.zmp_contact_in_world_m[:n, a]), color="tab:red", lw=0.8, label="robot: ZMP")
            ax.set_ylabel(f"{label} (m)")
        error = np.linalg.norm(signals.zmp_contact_in_world_m[:n] - planned[:n], axis=1)
        ok = np.isfinite(error)
        axes[0].set_title(f"ZMP against the {plan.pattern} plan (RMS {1000 * np.sqrt(np.mean(error[ok] ** 2)):.0f} mm)")
        handles, _ = axes[0].get_legend_handles_labels()
        axes[0].legend(handles=handles + _support_patches(), loc="upper left", ncols=2)
        lanes = axes[2]
        dt = float(t[1] - t[0]) if n > 1 else 0.0
        for k, side in enumerate(SIDES):
            phase_runs = runs(signals.phase[:n, k])
            for code in range(1, len(PHASE_COLORS)):
                spans = [(t[a], t[b - 1] + dt) for a, b, c in phase_runs if c == code]
                vertical_spans(lanes, [a for a, _ in spans], [b for _, b in spans], ymin=0.55 - 0.5 * k,
                               ymax=0.95 - 0.5 * k, color=PHASE_COLORS[code], lw=0)
        for a, b, code in runs(plan.support[:n]):
            if code < 0 and np.all(np.asarray(plan.phase[a:b]).astype(str) == "double"):
                lanes.axvspan(t[a], t[b - 1] + dt, ymin=0.02, ymax=0.98, facecolor="none", hatch="///", ec="0.35",
                              lw=0, zorder=3)
        lanes.set_yticks([0.75, 0.25], [SIDE_WORD[s] for s in SIDES])
        lanes.set_ylim(0, 1)
        fig.legend(handles=[Patch(color=PHASE_COLORS[c], label=PHASE_LABELS[c]) for c in (1, 2, 3)]
                   + [Patch(facecolor="none", hatch="///", ec="0.35", label="plan: double support")],
                   loc="lower center", ncols=4, frameon=False)
        lanes.set_xlabel("time (s)")
        return save(fig, path)


def write_walk_figures(folder: Path | str, plan, log: SimLog, signals: GaitSignals,
                       planned_zmp_in_world_m: np.ndarray | None = None) -> list[Path]:
    """Write experiment 1's five figures into ``folder``; returns their paths (none for an empty log)."""
    folder = Path(folder)
    if _n(plan, log) < 2:
        return []
    return [
        zmp_against_plan(plan, log, signals, folder / "walk_zmp.png", planned_zmp_in_world_m),
        cog_against_plan(plan, log, signals, folder / "walk_cog.png"),
        tracking(plan, log, signals, folder / "walk_tracking.png"),
        feet_trajectories(plan, log, signals, folder / "walk_feet.png"),
        zmp_top_view(plan, log, signals, folder / "walk_zmp_top.png"),
    ]
