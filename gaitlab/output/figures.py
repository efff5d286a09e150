"""Publication-style PNG figures of a run (matplotlib, Agg, 150 dpi).

Every function takes the run's :class:`SimLog` and :class:`GaitSignals` (and an output
path) and returns the path it wrote. Figures use matplotlib's object API
(:class:`matplotlib.figure.Figure`, no pyplot state), so they are safe to draw from
any thread and never open a window. Time lines are decimated to the pixel columns of their axes
(:func:`gaitlab.output.style.trace`: a one-sample force spike stays visible), top-view paths to at most
:data:`gaitlab.output.style.MAX_POINTS` samples; phase bands use the exact phase changes. Double support (both feet
on the ground) is shaded grey in the time plots.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Polygon

from gaitlab.analysis.signals import PHASE_LABELS, PHASE_NAMES, PHASE_S, GaitSignals
from gaitlab.analysis.support import convex_hull_xy
from gaitlab.model.body import SIDES, SWITCHES, BodySpec
from gaitlab.output.style import (
    PHASE_COLOR, SIDE_COLOR, SIDE_WORD, STYLE, JointPanels, figure, joint_grid, rows, save, trace, vertical_spans,
)
from gaitlab.runlength import runs
from gaitlab.sim.simlog import SimLog

#: The standard top view shows this many seconds from the start (a whole long walk at equal
#: aspect would be a thin line).
TOP_VIEW_WINDOW_S = 5.0


def _shade_double_support(ax, t: np.ndarray, signals: GaitSignals) -> None:
    """Grey bands where both feet are on the ground (neither foot in swing)."""
    n = t.size
    both = np.all(signals.phase[:n] != PHASE_S, axis=1)
    dt = float(t[1] - t[0]) if n > 1 else 0.0
    spans = [(t[a], t[b - 1] + dt) for a, b, on in runs(both.astype(int)) if on]
    vertical_spans(ax, [a for a, _ in spans], [b for _, b in spans], color="0.5", alpha=0.15, lw=0)


def _double_support_patch() -> Patch:
    return Patch(color="0.5", alpha=0.15, label="double support")


def _n(log: SimLog) -> int:
    return log.n_filled


def zmp_vs_time(log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """ZMP (from contacts and, for a free trunk, from the multibody) and CoG projection vs time, x and y."""
    n = _n(log)
    t = log.time_s[:n]
    with mpl.rc_context(STYLE):
        fig = figure(8, 5.5)
        axes = fig.subplots(2, 1, sharex=True)
        for a, (ax, axis) in enumerate(zip(axes, ("x (forward)", "y (lateral)"))):
            _shade_double_support(ax, t, signals)
            ax.plot(*trace(ax, t, signals.zmp_contact_in_world_m[:n, a]), color="k", label="ZMP (contacts)")
            if not log.rig:  # on the rig the multibody ZMP carries the rig's moments: not a ground point
                ax.plot(*trace(ax, t, signals.zmp_model_in_world_m[:n, a]), color="0.5", ls="--",
                        label="ZMP (multibody)")
            ax.plot(*trace(ax, t, signals.com_in_world_m[:n, a]), color="tab:green", label="CoG projection")
            ax.set_ylabel(f"{axis} (m)")
        axes[0].set_title("Zero-moment point")
        axes[-1].set_xlabel("time (s)")
        handles, _ = axes[0].get_legend_handles_labels()
        axes[0].legend(handles=handles + [_double_support_patch()], loc="best", ncols=2)
        return save(fig, path)


def cog_vs_time(log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """Whole-body centre of gravity x, y, z vs time."""
    n = _n(log)
    t = log.time_s[:n]
    with mpl.rc_context(STYLE):
        fig = figure(8, 6)
        axes = fig.subplots(3, 1, sharex=True)
        for a, (ax, label) in enumerate(zip(axes, ("x forward", "y lateral", "z vertical"))):
            _shade_double_support(ax, t, signals)
            ax.plot(*trace(ax, t, signals.com_in_world_m[:n, a]), color="tab:green")
            ax.set_ylabel(f"CoG {label} (m)")
        axes[0].set_title("Centre of gravity")
        axes[0].legend(handles=[_double_support_patch()], loc="best")
        axes[-1].set_xlabel("time (s)")
        return save(fig, path)


def _phase_bands(ax, t: np.ndarray, phase: np.ndarray, y0: float, height: float) -> None:
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    for code in range(len(PHASE_NAMES)):
        spans = [(t[a], t[b - 1] + dt - t[a]) for a, b, c in runs(phase) if c == code]
        if spans:
            ax.broken_barh(spans, (y0, height), facecolors=PHASE_COLOR[code], lw=0)


def foot_switches(log: SimLog, signals: GaitSignals, path: Path | str) -> Path:
    """Basograph of each foot (closed switches summed and low-passed) over its phase bands and
    its raw loaded mask (any sphere, toe spheres included, above the threshold)."""
    n = _n(log)
    t = log.time_s[:n]
    with mpl.rc_context(STYLE):
        fig = figure(8, 5.6, bottom=1.0 / 5.6)  # the legend below the axes, clear of the data
        axes = fig.subplots(2, 1, sharex=True)
        for s, (ax, side) in enumerate(zip(axes, SIDES)):
            _phase_bands(ax, t, signals.phase[:n, s], -0.45, 0.3)
            loaded = [(t[a], t[b - 1] - t[a] + (t[1] - t[0] if n > 1 else 0.0))
                      for a, b, c in runs(signals.foot_loaded[:n, s].astype(int)) if c]
            ax.broken_barh(loaded, (-0.13, 0.06), facecolors="0.15", lw=0, label="loaded (any sphere)")
            ax.step(*trace(ax, t, signals.switch_closed[:n, s].sum(axis=1)), where="post", color="0.6", lw=0.8,
                    label="closed switches")
            ax.plot(*trace(ax, t, signals.basograph[:n, s]), color=SIDE_COLOR[side], label="basograph (low-passed)")
            ax.set_ylim(-0.5, len(SWITCHES) + 0.4)
            ax.set_yticks(range(len(SWITCHES) + 1))
            ax.set_ylabel(f"{SIDE_WORD[side]} foot\nswitches closed (-)")
        bands = [Patch(color=c, label=f"{name} {label}")
                 for c, name, label in zip(PHASE_COLOR, PHASE_NAMES, PHASE_LABELS)]
        handles, _ = axes[0].get_legend_handles_labels()
        fig.legend(handles=handles + bands, loc="lower center", ncols=4, frameon=False)
        axes[0].set_title("Foot switches (basography) and gait phases")
        axes[-1].set_xlabel("time (s)")
        return save(fig, path)


def stance_footprints(log: SimLog, signals: GaitSignals) -> list[tuple[str, float, np.ndarray]]:
    """(side, mid-stance time in s, (k, 2) polygon in m) of every stance: the sole's print.

    Each stance (a run of non-swing phase) is drawn at its middle step from the ground
    contact points of all that foot's spheres (free spheres are projected straight
    down) and outlined by their convex hull.
    """
    n = _n(log)
    out = []
    for s, side in enumerate(SIDES):
        mask = log.sphere_mask(side)
        for a, b, stance in runs((signals.phase[:n, s] != PHASE_S).astype(int)):
            if not stance:
                continue
            mid = (a + b - 1) // 2
            pts = convex_hull_xy(log.sphere_contact_position_in_world_m[mid, mask, :2])
            if len(pts) < 3:  # a flat print (collinear or coincident points) has no outline to draw
                continue
            out.append((side, float(log.time_s[mid]), pts))
    return out


def zmp_path_top_view(log: SimLog, signals: GaitSignals, path: Path | str, *,
                      t_start_s: float | None = None, t_end_s: float | None = None) -> Path:
    """Save :func:`draw_zmp_path_top_view` to ``path``."""
    return save(draw_zmp_path_top_view(log, signals, t_start_s=t_start_s, t_end_s=t_end_s), path)


def draw_zmp_path_top_view(log: SimLog, signals: GaitSignals, *, t_start_s: float | None = None,
                           t_end_s: float | None = None) -> Figure:
    """ZMP path over the stance footprints, seen from above (equal aspect), in a time window.

    ``t_start_s`` / ``t_end_s`` (s) limit the window (default: the whole run). Returns
    the figure (the ``Axes`` is ``fig.axes[0]``) so it can be adjusted before saving.
    """
    n = _n(log)
    t = log.time_s[:n]
    lo = t_start_s if t_start_s is not None else -np.inf
    hi = t_end_s if t_end_s is not None else np.inf
    window = (t >= lo) & (t <= hi)
    idx = np.flatnonzero(window)
    r = idx[rows(idx.size)] if idx.size else idx
    zmp, model, com = signals.zmp_contact_in_world_m, signals.zmp_model_in_world_m, signals.com_in_world_m
    with mpl.rc_context(STYLE):
        fig = figure(8, 4.5)
        ax = fig.subplots()
        for side, mid_t, poly in stance_footprints(log, signals):
            if not lo <= mid_t <= hi:
                continue
            ax.add_patch(Polygon(poly, closed=True, facecolor=SIDE_COLOR[side], alpha=0.18,
                                 edgecolor=SIDE_COLOR[side], lw=0.8))
        ax.plot(zmp[r, 0], zmp[r, 1], color="k", lw=1.0, label="ZMP (contacts)")
        if not log.rig:  # on the rig the multibody ZMP carries the rig's moments: not a ground point
            ax.plot(model[r, 0], model[r, 1], color="0.5", ls="--", lw=0.8, label="ZMP (multibody)")
        ax.plot(com[r, 0], com[r, 1], color="tab:green", lw=1.0, label="CoG projection")
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.set_xlabel("x forward (m)")
        ax.set_ylabel("y lateral (m)")
        shown = t[idx] if idx.size else np.zeros(1)
        ax.set_title(f"ZMP path over the footprints (top view, t = {shown[0]:.1f}–{shown[-1]:.1f} s)")
        handles, _ = ax.get_legend_handles_labels()
        feet = [Patch(facecolor=SIDE_COLOR[s], alpha=0.3, label=f"{SIDE_WORD[s]} footprint") for s in SIDES]
        ax.legend(handles=handles + feet, loc="best", ncols=2)
        return fig


def _grid_legend(axes, spare, **kwargs) -> None:
    """The legend of the first panel, in the spare panel if there is one."""
    handles, labels = axes[0].get_legend_handles_labels()
    (spare if spare is not None else axes[0]).legend(handles, labels, loc="center" if spare is not None else "best",
                                                     **kwargs)


def _joint_types(log: SimLog) -> list[str]:
    return list(dict.fromkeys(name[2:] for name in log.joint_names))


def joint_angles(log: SimLog, signals: GaitSignals, path: Path | str, panels: JointPanels | None = None) -> Path:
    """Joint angles in degrees, target (dashed) vs actual (solid), both sides, one panel per joint.

    ``panels``: a :class:`JointPanels` to draw on and keep the grid in (default: a grid of its own)."""
    n = _n(log)
    t = log.time_s[:n]
    n_act = log.q_target_rad.shape[1]
    joints = _joint_types(log)
    panels = panels or JointPanels()
    with mpl.rc_context(STYLE):
        grid = panels.take(joints)
        fig, axes, bottom, spare = grid
        for ax, joint in zip(axes, joints):
            for side in SIDES:
                j = log.joint_index(f"{side}_{joint}")
                ax.plot(*trace(ax, t, np.degrees(log.q_rad[:n, j])), color=SIDE_COLOR[side],
                        label=f"{SIDE_WORD[side]} actual")
                if j < n_act:
                    ax.plot(*trace(ax, t, np.degrees(log.q_target_rad[:n, j])), color=SIDE_COLOR[side], ls="--", lw=0.8,
                            alpha=0.8, label=f"{SIDE_WORD[side]} target")
            ax.set_title(joint.replace("_", " "))
            ax.set_ylabel("angle (deg)")
        for ax in bottom:
            ax.set_xlabel("time (s)")
        _grid_legend(axes, spare, ncols=2)
        fig.suptitle("Joint angles (clinical signs: flexion, adduction, internal rotation, dorsiflexion, inversion +)")
        saved = save(fig, path)
        panels.keep(joints, grid)
        return saved


def torques(log: SimLog, signals: GaitSignals, path: Path | str, panels: JointPanels | None = None) -> Path:
    """Joint torques in N·m, both sides, one panel per joint (the actuator requirement).

    ``panels``: a :class:`JointPanels` to draw on and keep the grid in (default: a grid of its own)."""
    n = _n(log)
    t = log.time_s[:n]
    joints = _joint_types(log)
    panels = panels or JointPanels()
    with mpl.rc_context(STYLE):
        grid = panels.take(joints)
        fig, axes, bottom, spare = grid
        for ax, joint in zip(axes, joints):
            for side in SIDES:
                j = log.joint_index(f"{side}_{joint}")
                ax.plot(*trace(ax, t, log.torque_nm[:n, j]), color=SIDE_COLOR[side], label=SIDE_WORD[side])
            ax.set_title(joint.replace("_", " "))
            ax.set_ylabel("torque (N·m)")
        for ax in bottom:
            ax.set_xlabel("time (s)")
        _grid_legend(axes, spare)
        fig.suptitle("Joint torques")
        saved = save(fig, path)
        panels.keep(joints, grid)
        return saved


def write_standard_figures(out_dir: Path | str, log: SimLog, signals: GaitSignals, spec: BodySpec,
                           names: tuple[str, ...] | None = None) -> list[Path]:
    """Write the standard figures of a run into ``out_dir`` and return their paths.

    ``spec`` is accepted for a uniform output signature; the footprints come from the
    logged sphere positions. The top view shows the first :data:`TOP_VIEW_WINDOW_S` s.
    ``names``: only these of :data:`STANDARD_FIGURES` (the runner draws them in two processes).
    """
    out_dir = Path(out_dir)
    t0 = float(log.time_s[0]) if log.n_filled else None
    panels = JointPanels()  # the joint figures share one grid of panels
    draw = {
        "zmp_vs_time.png": lambda p: zmp_vs_time(log, signals, p),
        "cog_vs_time.png": lambda p: cog_vs_time(log, signals, p),
        "foot_switches.png": lambda p: foot_switches(log, signals, p),
        "zmp_path_top_view.png": lambda p: zmp_path_top_view(
            log, signals, p, t_start_s=t0, t_end_s=t0 + TOP_VIEW_WINDOW_S if t0 is not None else None),
        "joint_angles.png": lambda p: joint_angles(log, signals, p, panels),
        "torques.png": lambda p: torques(log, signals, p, panels),
    }
    return [draw[name](out_dir / name) for name in STANDARD_FIGURES if names is None or name in names]


#: The standard figures, in the order :func:`write_standard_figures` draws them.
STANDARD_FIGURES = ("zmp_vs_time.png", "cog_vs_time.png", "foot_switches.png", "zmp_path_top_view.png",
                    "joint_angles.png", "torques.png")
#: Wall time of each standard figure, (s, s per logged step): a line through its times on a 3-stride replay
#: (3,800 steps) and a 60 s one (60,000), this machine; ``"table+recording"`` is what the run's own process
#: writes besides (signals.parquet and recording.rrd).
OUTPUT_COST_S = {"zmp_vs_time.png": (0.115, 3.8e-6), "cog_vs_time.png": (0.124, 4.1e-6),
                 "foot_switches.png": (0.126, 1.0e-6), "zmp_path_top_view.png": (0.087, 0.7e-6),
                 "joint_angles.png": (0.365, 1.2e-6), "torques.png": (0.275, 4.0e-6),
                 "table+recording": (0.084, 25e-6)}


#: Figures drawn by one process, in one call (:class:`JointPanels`: the second reuses the first's panels).
DRAWN_TOGETHER = (("joint_angles.png", "torques.png"),)


def split_figures(n_steps: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(worker's, this process') standard figures for a run of ``n_steps`` logged steps: the longest first, each
    to whichever of the two is done sooner (:data:`OUTPUT_COST_S`; this process also writes the table and the
    recording, which grow with the run: a long run's time plots go to the worker, a short run's to this one).
    The joint angles and the torques go to one side together (:data:`DRAWN_TOGETHER`: one grid of panels)."""
    cost = {name: a + b * n_steps for name, (a, b) in OUTPUT_COST_S.items()}
    load = {"worker": 0.0, "here": cost["table+recording"]}
    picked: dict[str, list[str]] = {"worker": [], "here": []}
    grouped = [g for g in DRAWN_TOGETHER if all(n in STANDARD_FIGURES for n in g)]
    units = grouped + [(n,) for n in STANDARD_FIGURES if not any(n in g for g in grouped)]
    for unit in sorted(units, key=lambda u: -sum(cost[n] for n in u)):
        side = min(load, key=load.get)
        picked[side].extend(unit)
        load[side] += sum(cost[n] for n in unit)
    return tuple(n for n in STANDARD_FIGURES if n in picked["worker"]), tuple(
        n for n in STANDARD_FIGURES if n in picked["here"])


def comparison_overlay(runs: dict, out_dir: Path | str) -> list[Path]:
    """Overlay figures of several runs (e.g. experiment 2 vs 3): ZMP y, CoG y, basographs, joint angles.

    Parameters
    ----------
    runs
        ``{label: (log, signals)}``; each run is drawn against its own time axis.
    out_dir
        Folder for ``comparison_*.png``.
    """
    out_dir = Path(out_dir)
    colors = mpl.colormaps["tab10"].colors
    items = [(label, log, sig, colors[i % len(colors)]) for i, (label, (log, sig)) in enumerate(runs.items())]
    paths = []
    with mpl.rc_context(STYLE):
        lateral = (("zmp_y", "ZMP lateral position (from contacts)", "ZMP y (m)",
                    lambda sig: sig.zmp_contact_in_world_m[:, 1]),
                   ("cog_y", "CoG lateral position", "CoG y (m)", lambda sig: sig.com_in_world_m[:, 1]))
        for name, title, ylabel, values in lateral:
            fig = figure(8, 3.5)
            ax = fig.subplots()
            for label, log, sig, color in items:
                n = _n(log)
                ax.plot(*trace(ax, log.time_s[:n], values(sig)[:n]), color=color, label=label)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(ylabel)
            ax.set_title(title)
            ax.legend(loc="best")
            paths.append(save(fig, out_dir / f"comparison_{name}.png"))

        fig = figure(8, 5.6, bottom=1.0 / 5.6)  # the legend below the axes, clear of the data
        axes = fig.subplots(2, 1, sharex=True)
        for s, (ax, side) in enumerate(zip(axes, SIDES)):
            for label, log, sig, color in items:
                n = _n(log)
                ax.plot(*trace(ax, log.time_s[:n], sig.basograph[:n, s]), color=color, label=label)
            ax.set_ylabel(f"{SIDE_WORD[side]} basograph (-)")
        axes[0].set_title("Foot switches (basograph)")
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("time (s)")
        paths.append(save(fig, out_dir / "comparison_foot_switches.png"))

        joints = _joint_types(items[0][1]) if items else []
        fig = figure(9, 9, top=1 - 0.6 / 9, hspace=0.45)
        axes, bottom, spare = joint_grid(fig, joints) if joints else ([], [], None)
        for ax, joint in zip(axes, joints):
            for label, log, sig, color in items:
                n = _n(log)
                for side, ls in (("l", "-"), ("r", "--")):
                    j = log.joint_index(f"{side}_{joint}")
                    ax.plot(*trace(ax, log.time_s[:n], np.degrees(log.q_rad[:n, j])), color=color, ls=ls,
                            label=f"{label} {SIDE_WORD[side]}")
            ax.set_title(joint.replace("_", " "))
            ax.set_ylabel("angle (deg)")
        for ax in bottom:
            ax.set_xlabel("time (s)")
        if joints:
            _grid_legend(axes, spare, ncols=2)
        fig.suptitle("Joint angles (actual; left solid, right dashed)")
        paths.append(save(fig, out_dir / "comparison_joint_angles.png"))
    return paths
