"""The retarget's trunk path and footholds by least squares (its step 4), window by window.

Unknowns: the trunk position ``x_i`` at every sample and each stance's foothold (x, y; the
first one, the anchor, is held). Residuals, each row weighted to radians of joint angle:

- **legs**: each stance leg's joint angles minus the source's, the closed-form IK of the
  planted foot (foothold + the loaded foot's ankle offset) from the trunk
  (:class:`gaitlab.motion.retarget.reach.ReachLimitedLegs`), and ``reach_weight_rad_per_m``
  times how far a saturated leg falls short of its ankle;
- **smoothness**: ``λ (ẍ_i − target)`` with λ the acceleration weight (rad per m/s²) and the
  target 0, or −g on z in a flight phase (a run's vertical: its own target), second differences;
  optionally the jerk (third);
- **balance** (x, y; x only in the sagittal retarget): the unbalanced horizontal CoM
  acceleration ``c̈ − ω² (c − p)`` (+ the limbs' spin, :class:`BalanceTerms`) with ``c = x +
  com_offset`` (from the last pass), ``p = Σ share (foothold + cop_offset)`` the planned centre
  of pressure and ``ω² = (g + c̈_z) / c_z``, times the balance weight;
- **reference** (when the person's own trunk path is given): ``(x_i − x_ref,i)`` times the reference
  weight (rad per m);
- **sagittal**: the trunk's y held at 0 (weight ``SAGITTAL_PIN_PER_M``).

Gauss–Newton: ``(JᵀJ + εI) δ = −Jᵀ r`` with the legs' rows linearised by the IK's analytic
derivative (each stance sample contributes a 5×5 block in its trunk position and foothold,
summed into the normal matrix directly), the linear rows' part of ``JᵀJ`` formed once per
window and pass, solved by block elimination (:class:`gaitlab.motion.retarget.normal_matrix.NormalMatrix`:
the trunk's banded block by Cholesky, the few footholds by their Schur complement;
``ε = REGULARISATION``); at
most ``iterations`` steps, stopping when no unknown moves more than ``convergence_m``.

**Windows** (memory bounded for a trial of any length). The samples are split into kept
ranges of ``trunk_window_s``; each is solved in sequence together with ``trunk_lookahead_s``
beyond it (and beyond the end of every stance that begins in it, so that each foothold sees
its whole stance), with everything before it held at what the windows before found: the
smoothness and balance rows that straddle the boundary hold the trunk's position and
velocity there, and stances begun earlier keep their footholds. Every residual depends on
differences of positions (trunk to foothold, trunk to trunk), so a change far ahead moves a
kept sample only through the smoothness chain, and the legs' rows, which tie the trunk to the
footholds every stance sample, damp it within a few tenths of a second (a beam on an elastic
foundation: length ``(4 λ² / |∂q/∂x|²)^¼`` ≈ 0.2 s): with a 2 s lookahead the windows' solution
is the whole-trial one to well under a micrometre (``tests/test_retarget.py`` compares them on
the clip and the development walk with 1 s windows). Units: m, s, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from gaitlab.model.body import LEG_JOINTS, SAGITTAL_LOCK, SIDES
from gaitlab.motion.retarget.footholds import TrunkPath
from gaitlab.motion.retarget.normal_matrix import CouplingPattern, NormalMatrix
from gaitlab.motion.retarget.plan import RetargetParams
from gaitlab.motion.retarget.reach import ReachLimitedLegs

#: Weight of the sagittal retarget's rows that hold the trunk's y at 0, per m.
SAGITTAL_PIN_PER_M = 1.0e3
#: Tikhonov term ε of the normal equations (keeps unconstrained footholds' coordinates where they are).
REGULARISATION = 1.0e-10


@dataclass(frozen=True)
class StanceTiming:
    """Which foot stands when: what the solve's structure is built from.

    Attributes
    ----------
    stances : per side, the ``[start, stop)`` sample runs of its stances.
    stance_id : per side, (N,) the index of the stance each sample is in, −1 in swing.
    anchor : ``(side, stance index)`` of the held foothold (the walk's first).
    flight : (N,) bool, no foot on the ground.
    """

    stances: dict[str, list[tuple[int, int]]]
    stance_id: dict[str, np.ndarray]
    anchor: tuple[str, int]
    flight: np.ndarray


@dataclass(frozen=True)
class BalanceTerms:
    """What the balance residual ``c̈ − ω² (c − p)`` needs from the last pass (module docstring).

    Attributes
    ----------
    com_offset_m, com_offset_dd_m_s2 : (N, 3) the CoM minus the trunk position, and its second derivative.
    omega2_1_s2 : (N,) ω² = (g + c̈_z) / c_z, 1/s².
    cop_offset_m : per side, (N, 3) the foot's centre of pressure minus its foothold (world axes), m.
    share : (N, 2) load share [left, right].
    spin_m_s2 : (N, 2) or None, ``(L̇_y, −L̇_x) / (M c_z)`` (``L̇`` the body's angular momentum rate about its
        CoM): the residual is then the multibody balance ``c̈ − ω² (c − p) + spin`` (no moment left for the frame).
    """

    com_offset_m: np.ndarray
    com_offset_dd_m_s2: np.ndarray
    omega2_1_s2: np.ndarray
    cop_offset_m: dict[str, np.ndarray]
    share: np.ndarray
    spin_m_s2: np.ndarray | None = None


@dataclass(frozen=True)
class TrunkTargets:
    """One pass's targets: the source angles and where each planted ankle sits on its foothold.

    Attributes
    ----------
    q_ref_rad : (N, 12) the source angles (locked joints 0), rad.
    ankle_offset_in_world_m : per side, (N, 3) the stance ankle minus its foothold, m.
    rotation_stance : per side, (N, 3, 3) the stance foot's orientation.
    balance : the balance rows' terms, or None for none.
    trunk_reference_m : (N, 3) the person's own trunk path (the hip centres' midpoint), or None: rows
        ``reference_weight_deg_per_mm`` × (trunk − reference) keep the trunk on it.
    leg_row_weight : (N, 2) per-sample weights of each stance leg's joint-angle rows [left, right], or None (1).
    vertical_acceleration_m_s2 : (N,) the trunk's vertical acceleration target, m/s², or None: 0, or −g in a
        flight phase (a run's: the person's CoM acceleration less the limbs', :mod:`gaitlab.motion.retarget.pipeline`).
    """

    q_ref_rad: np.ndarray
    ankle_offset_in_world_m: dict[str, np.ndarray]
    rotation_stance: dict[str, np.ndarray]
    balance: BalanceTerms | None = None
    trunk_reference_m: np.ndarray | None = None
    leg_row_weight: np.ndarray | None = None
    vertical_acceleration_m_s2: np.ndarray | None = None


@dataclass(frozen=True)
class _Window:
    """Samples ``[lo, end)``: ``[lo, start)`` held, ``[start, end)`` free, ``[start, keep)`` kept; free footholds."""

    lo: int
    start: int
    keep: int
    end: int
    free: dict[str, np.ndarray]  # per side, the stance indices whose footholds are unknowns here
    column: dict[str, np.ndarray]  # per side, (stances,) first column of each free foothold, −1 if held


@dataclass(frozen=True)
class _LegLayout:
    """One side's stance samples in a window: local index ``ii``, stance index ``ids``, global ``samples``;
    ``free`` those whose foothold is an unknown here, ``foot`` its first column among the footholds (and
    ``ii_free`` their local index)."""

    ii: np.ndarray; ids: np.ndarray; samples: np.ndarray  # noqa: E702
    free: np.ndarray; foot: np.ndarray; ii_free: np.ndarray  # noqa: E702


class TrunkSolver:
    """Gauss–Newton on the trunk path and the footholds, window by window (module docstring).

    Built once per retarget (the windows, the unknowns' layout, the locks); :meth:`solve` runs
    one pass from a start (the last pass's result: warm).
    """

    def __init__(self, legs: ReachLimitedLegs, timing: StanceTiming, *, dt_s: float, params: RetargetParams,
                 sagittal: bool):
        self.legs, self.timing, self.dt_s, self.params, self.sagittal = legs, timing, dt_s, params, sagittal
        self.n = len(timing.flight)
        self.lock = np.array([j in SAGITTAL_LOCK for j in LEG_JOINTS]) if sagittal else np.zeros(6, bool)
        self._stance_starts = {s: np.array([a for a, _ in timing.stances[s]], int) for s in SIDES}
        self.windows = self._windows()
        self._layouts: dict = {}  # per window, the legs' layout (the same every pass)

    def _windows(self) -> list[_Window]:
        n, timing, p = self.n, self.timing, self.params
        span = n if math.isinf(p.trunk_window_s) else max(1, int(round(p.trunk_window_s / self.dt_s)))
        ahead = int(round(p.trunk_lookahead_s / self.dt_s))
        starts = {s: np.array([a for a, _ in timing.stances[s]], int) for s in SIDES}
        stops = {s: np.array([b for _, b in timing.stances[s]], int) for s in SIDES}
        out, start = [], 0
        while start < n:
            keep = min(n, start + span)
            end = keep + ahead
            for s in SIDES:  # each foothold fixed here sees its whole stance, and the lookahead beyond it
                begun = (starts[s] >= start) & (starts[s] < keep)
                if begun.any():
                    end = max(end, int(stops[s][begun].max()) + ahead)
            end = min(n, end)
            free, column, col = {}, {}, 3 * (end - start)
            for s in SIDES:
                is_free = (starts[s] >= start) & (starts[s] < end)
                if timing.anchor[0] == s:
                    is_free[timing.anchor[1]] = False
                free[s] = np.flatnonzero(is_free)
                column[s] = np.full(len(starts[s]), -1)
                column[s][free[s]] = col + 2 * np.arange(len(free[s]))
                col += 2 * len(free[s])
            out.append(_Window(max(0, start - 3), start, keep, end, free, column))
            start = keep
        return out

    def solve(self, targets: TrunkTargets, start: TrunkPath) -> TrunkPath:
        """One pass: the trunk path and footholds from ``start`` (module docstring)."""
        trunk = start.trunk_in_world_m.copy()
        footholds = {s: start.footholds[s].copy() for s in SIDES}
        for w in self.windows:
            before = trunk[w.end - 1, :2].copy()
            self._solve_window(w, targets, trunk, footholds)
            # the samples and footholds beyond the window follow it where it ended (a warm start for the
            # next window: the trunk's horizontal drift over many strides is not left for it to undo)
            shift = trunk[w.end - 1, :2] - before
            trunk[w.end:, :2] += shift
            for s in SIDES:
                footholds[s][self._stance_starts[s] >= w.end, :2] += shift
        return TrunkPath(trunk, footholds)

    # ------------------------------------------------------------------ one window
    def _n_var(self, w: _Window) -> int:
        return 3 * (w.end - w.start) + 2 * sum(len(w.free[s]) for s in SIDES)

    def _solve_window(self, w: _Window, targets: TrunkTargets, trunk: np.ndarray, footholds: dict) -> None:
        """Gauss–Newton on window ``w``, updating ``trunk`` and ``footholds`` in place (its free part)."""
        n_var, n_trunk = self._n_var(w), 3 * (w.end - w.start)
        linear, offset = self._linear_rows(w, targets, trunk, footholds)  # r_lin = linear @ x + offset
        base = NormalMatrix.from_sparse((linear.T @ linear + REGULARISATION * sp.identity(n_var, format="csr")).tocsr(),
                                        n_trunk)
        legs = self._leg_layout(w)
        # the legs' trunk–foothold blocks, per stance sample with a free foothold rows 3 ii + (0, 1, 2), columns
        # foot + (0, 1): where they go, once
        coupling = CouplingPattern(base.coupling, np.concatenate(
            [((3 * g.ii_free[:, None, None] + np.arange(3)[:, None]) + 0 * np.arange(2)).ravel() for g in legs]),
            np.concatenate([(g.foot[:, None, None] + np.arange(2) + 0 * np.arange(3)[:, None]).ravel() for g in legs]))
        linear_t = linear.T.tocsr()
        for _ in range(self.params.iterations):
            x = self._unknowns(w, trunk, footholds)
            normal = base.copy()
            gradient = linear_t @ (linear @ x + offset)  # the residual first: its terms cancel
            self._add_legs(w, legs, targets, trunk, footholds, normal, gradient, coupling)
            step = normal.solve(-gradient)
            trunk[w.start:w.end] += step[:n_trunk].reshape(-1, 3)
            for s in SIDES:
                footholds[s][w.free[s], :2] += step[w.column[s][w.free[s]][:, None] + np.arange(2)]
            if np.abs(step).max() < self.params.convergence_m:
                break

    def _unknowns(self, w: _Window, trunk, footholds) -> np.ndarray:
        x = np.zeros(self._n_var(w))
        x[:3 * (w.end - w.start)] = trunk[w.start:w.end].ravel()
        for s in SIDES:
            x[w.column[s][w.free[s]][:, None] + np.arange(2)] = footholds[s][w.free[s], :2]
        return x

    def _leg_layout(self, w: _Window) -> list:
        """Per side, the window's stance samples and where their blocks go (the same every pass: kept)."""
        key = (w.start, w.end)
        if key not in self._layouts:
            n_trunk = 3 * (w.end - w.start)
            out = []
            for s in SIDES:
                ids = self.timing.stance_id[s][w.start:w.end]
                ii = np.flatnonzero(ids >= 0)
                ids = ids[ii]
                foot = w.column[s][ids] - n_trunk  # the foothold's first unknown among the footholds; < 0: held
                free = foot >= 0
                out.append(_LegLayout(ii, ids, ii + w.start, free, foot[free], ii[free]))
            self._layouts[key] = out
        return self._layouts[key]

    def _add_legs(self, w: _Window, layout: list, targets: TrunkTargets, trunk, footholds, normal: NormalMatrix,
                  gradient: np.ndarray, coupling: CouplingPattern) -> None:
        """Add the legs' rows' ``JᵀJ`` to ``normal`` and ``Jᵀ r`` to ``gradient`` at the current unknowns:
        per stance sample a 5×5 block in its trunk position (3) and its foothold (2). With ``J_a`` the rows'
        derivative w.r.t. the ankle relative to the trunk (``foothold + offset − trunk``), the block is
        ``[[G, −G₂], [−G₂ᵀ, G₂₂]]`` with ``G = J_aᵀ J_a`` (its first two columns, rows: ``G₂``, ``G₂₂``; the
        foothold's y column 0 in the sagittal retarget)."""
        n_trunk = 3 * (w.end - w.start)
        n_feet = len(gradient) - n_trunk
        reach_weight = self.params.reach_weight_rad_per_m
        keep = ~self.lock
        joint_weight = np.asarray(self.params.leg_joint_weights, float)[keep][None, :]
        leg_values = []
        for k, (s, legs) in enumerate(zip(SIDES, layout)):
            if len(legs.ii) == 0:
                continue
            ids, samples, ii = legs.ids, legs.samples, legs.ii
            ankle_rel = footholds[s][ids] + targets.ankle_offset_in_world_m[s][samples] - trunk[samples]
            q, short, dq, dshort = self.legs.ik_with_jacobian(s, ankle_rel, targets.rotation_stance[s][samples])
            weight = joint_weight
            if targets.leg_row_weight is not None:  # per sample: how much this stance leg's angles count
                weight = weight * targets.leg_row_weight[samples, k][:, None]
            res = weight * (q - targets.q_ref_rad[samples, 6 * k:6 * k + 6])[:, keep]
            rows_r = np.concatenate([res, reach_weight * short[:, None]], axis=1)  # (m, rows)
            rows_j = np.concatenate([weight[:, :, None] * dq[:, keep], reach_weight * dshort[:, None, :]],
                                    axis=1)  # ∂/∂ankle_rel, (m, rows, 3)
            rows_jt = np.swapaxes(rows_j, 1, 2)
            gram = rows_jt @ rows_j  # (m, 3, 3)
            g_ankle = (rows_jt @ rows_r[:, :, None])[:, :, 0]  # (m, 3)
            for r in range(3):  # trunk: each sample's 3×3 block on the band's diagonals 0–2 (lower part)
                gradient[3 * ii + r] -= g_ankle[:, r]
                for c in range(r + 1):
                    normal.band[r - c, 3 * ii + c] += gram[:, r, c]
            free = legs.free
            foot, gram, g_ankle, feet_axes = legs.foot, gram[free], g_ankle[free], 1 if self.sagittal else 2
            leg_values.append(-gram[:, :, :2] if not self.sagittal else
                              np.concatenate([-gram[:, :, :1], np.zeros((len(gram), 3, 1))], axis=2))
            for r in range(feet_axes):
                gradient[n_trunk:] += np.bincount(foot + r, g_ankle[:, r], minlength=n_feet)
                for c in range(feet_axes):
                    normal.feet += np.bincount((foot + r) * n_feet + foot + c, gram[:, r, c],
                                               minlength=n_feet * n_feet).reshape(n_feet, n_feet)
        normal.coupling = coupling.with_values(leg_values)

    def _linear_rows(self, w: _Window, targets: TrunkTargets, trunk, footholds):
        """The smoothness, balance and sagittal rows of window ``w``: ``(J (sparse), r0)`` with the residual
        ``J x + r0`` in the window's unknowns ``x`` (held samples and footholds folded into ``r0``)."""
        p, dt, n = self.params, self.dt_s, self.n
        lam = math.radians(p.acceleration_weight_deg_per_m_s2)
        n_var, n_free = self._n_var(w), w.end - w.start
        held = trunk[w.lo:w.start]  # samples before the window: constants
        blocks, consts = [], []

        def trunk_columns(samples, axis):
            """Columns of trunk samples (−1: held) and their held values."""
            local = samples - w.start
            cols = np.where(local >= 0, 3 * local + axis, -1)
            values = np.where(local >= 0, 0.0, held[np.clip(samples - w.lo, 0, len(held) - 1), axis] if len(held)
                              else 0.0)
            return cols, values

        def add(rows, cols, vals, const, n_rows):
            free = cols >= 0
            blocks.append(sp.csr_matrix((vals[free], (rows[free], cols[free])), shape=(n_rows, n_var)))
            np.add.at(const, rows[~free], vals[~free])  # held unknowns enter as constants (their value × weight)
            consts.append(const)

        # smoothness: λ (x[r] − 2 x[r+1] + x[r+2]) / dt² − λ target, stencils inside [lo, end) that touch the window
        first = w.lo
        centers = np.arange(first + 1, w.end - 1)
        if len(centers):
            for axis in range(3):
                target = np.where(self.timing.flight[centers], -p.gravity_m_s2, 0.0) if axis == 2 else 0.0 * centers
                if axis == 2 and targets.vertical_acceleration_m_s2 is not None:
                    target = np.asarray(targets.vertical_acceleration_m_s2, float)[centers]
                r = np.arange(len(centers))
                stencil = centers[:, None] + np.arange(-1, 2)
                cols, held_values = trunk_columns(stencil, axis)
                vals = np.broadcast_to(np.array([1.0, -2.0, 1.0]) * lam / dt**2, stencil.shape)
                # held samples: value × coefficient into the constant
                vals = np.where(cols >= 0, vals, vals * held_values)
                add(np.repeat(r, 3), cols.ravel(), vals.ravel(), -lam * target, len(centers))
        # jerk: λ_j (−x[r] + 3 x[r+1] − 3 x[r+2] + x[r+3]) / dt³ (a ballistic flight has none either)
        lam_j, centers = math.radians(p.jerk_weight_deg_per_m_s3), np.arange(first + 1, w.end - 2)
        if lam_j > 0 and len(centers):
            for axis in range(3):
                r, stencil = np.arange(len(centers)), centers[:, None] + np.arange(-1, 3)
                cols, held_values = trunk_columns(stencil, axis)
                vals = np.array([-1.0, 3.0, -3.0, 1.0]) * lam_j / dt**3 * np.where(cols >= 0, 1.0, held_values)
                add(np.repeat(r, 4), cols.ravel(), vals.ravel(), np.zeros(len(centers)), len(centers))
        # balance: c̈ − ω² (c − p) on x (and y), the stencil inside [lo, end)
        bal = targets.balance
        if bal is not None and p.balance_weight_deg_per_m_s2 > 0:
            weight = math.radians(p.balance_weight_deg_per_m_s2)
            centers = np.arange(max(1, first + 1), min(n - 1, w.end - 1))
            centers = centers[~self.timing.flight[centers]]
            w2 = bal.omega2_1_s2[centers]
            for axis in ((0,) if self.sagittal else (0, 1)):
                r = np.arange(len(centers))
                stencil = centers[:, None] + np.arange(-1, 2)
                cols, held_values = trunk_columns(stencil, axis)
                coef = np.array([1.0, -2.0, 1.0]) / dt**2 + np.array([0.0, -1.0, 0.0]) * w2[:, None]
                vals = weight * np.where(cols >= 0, coef, coef * held_values)
                rows, all_cols, all_vals = [np.repeat(r, 3)], [cols.ravel()], [vals.ravel()]
                const = (bal.com_offset_dd_m_s2[centers, axis] - w2 * bal.com_offset_m[centers, axis])
                const = const + (0.0 if bal.spin_m_s2 is None else bal.spin_m_s2[centers, axis])
                for k, s in enumerate(SIDES):
                    ids = self.timing.stance_id[s][centers]
                    share = bal.share[centers, k]
                    on = ids >= 0
                    const = const + w2 * share * bal.cop_offset_m[s][centers, axis]
                    fcol = np.where(on, w.column[s][np.maximum(ids, 0)], -1)
                    value = np.where(on, footholds[s][np.maximum(ids, 0), axis], 0.0)
                    fixed = on & (fcol < 0)
                    const[fixed] += w2[fixed] * share[fixed] * value[fixed]
                    free = fcol >= 0
                    rows.append(r[free])
                    all_cols.append(fcol[free] + axis)
                    all_vals.append(weight * w2[free] * share[free])
                add(np.concatenate(rows), np.concatenate(all_cols), np.concatenate(all_vals), weight * const,
                    len(centers))
        reference = targets.trunk_reference_m
        if reference is not None and p.reference_weight_deg_per_mm > 0:  # the person's own trunk path
            r = np.arange(n_free)
            for axis in ((0, 2) if self.sagittal else (0, 1, 2)):
                per_mm = p.reference_weight_deg_per_mm if axis < 2 else p.reference_weight_z_deg_per_mm
                weight = math.radians(per_mm) * 1e3
                add(r, 3 * r + axis, np.full(n_free, weight), -weight * reference[w.start:w.end, axis], n_free)
        if self.sagittal:  # no lateral trunk motion: pin y
            r = np.arange(n_free)
            add(r, 3 * r + 1, np.full(n_free, SAGITTAL_PIN_PER_M), np.zeros(n_free), n_free)
        return sp.vstack(blocks).tocsr(), np.concatenate(consts)


__all__ = ["BalanceTerms", "REGULARISATION", "SAGITTAL_PIN_PER_M", "StanceTiming", "TrunkPath",
           "TrunkSolver", "TrunkTargets"]
