"""From a SimLog to its GaitSignals and to the common metrics of ``metrics.json``."""

from __future__ import annotations

import numpy as np

from gaitlab.analysis import com, footswitch, gait, support, zmp
from gaitlab.analysis.params import SPHERE_CONTACT_BW, SUPPORT_TOLERANCE_M, AnalysisParams
from gaitlab.analysis.signals import PHASE_S, GaitSignals
from gaitlab.errors import InputError
from gaitlab.jsonable import to_jsonable
from gaitlab.model.body import SIDES
from gaitlab.sim.simlog import SimLog


def foot_ground_force(log: SimLog) -> np.ndarray:
    """(N, 2, 3) the ground's force on each foot [step, side (``SIDES`` order), xyz], N, world axes.

    The sum over the foot's spheres of each sphere's lateral friction
    (``sphere_friction_force_n``, x and y) and normal force (``sphere_normal_force_n``, along
    +z: the ground is the plane z = 0). The simulator logs friction only where a sphere
    carries a normal force, so an unloaded foot's force is zero.
    """
    per_sphere = np.concatenate([log.sphere_friction_force_n, np.clip(log.sphere_normal_force_n, 0, None)[..., None]],
                                axis=2)  # (N, S, 3)
    return np.stack([per_sphere[:, log.sphere_mask(s)].sum(axis=1) for s in SIDES], axis=1)


def compute_signals(log: SimLog, params: AnalysisParams | None = None, **overrides) -> GaitSignals:
    """Every derived signal of a run (the filled rows of ``log``).

    Force thresholds are fractions of the body weight ``log.total_mass_kg * log.gravity_m_s2``
    (the defaults give 10 / 20 / 1 N for Wilson's 96.8 kg); the multibody ZMP uses the log's g.
    ``signals.params`` holds every setting and the newtons used (the experiments write it into
    ``metrics["analysis"]``).

    Parameters
    ----------
    log : the run.
    params : the analysis settings (default :class:`AnalysisParams`()).
    overrides : fields of :class:`AnalysisParams` to change, e.g. ``derivative="central"``
        or ``force_threshold_bw=0.02``.
    """
    p = (params or AnalysisParams()).with_overrides(**overrides) if overrides else (params or AnalysisParams())
    if log.n_filled < 2:
        raise InputError(f"SimLog has {log.n_filled} filled steps: analysis needs at least 2 (set n_filled)")
    gravity = log.gravity_m_s2
    if not (np.isfinite(gravity) and gravity > 0):
        raise InputError(f"SimLog.gravity_m_s2={gravity!r}: must be a positive acceleration in m/s²")
    weight_n = log.body_weight_n
    force_threshold_n = p.force_threshold_bw * weight_n
    min_load_n = p.min_load_bw * weight_n
    contact_threshold_n = p.contact_threshold_bw * weight_n
    log = log.truncated()
    dt = log.dt_s
    mass = log.link_mass_kg
    com_pos = com.com_position(mass, log.link_com_position_in_world_m)
    com_vel = com.com_velocity(mass, log.link_com_velocity_in_world_m_s)
    momentum = com.linear_momentum(mass, log.link_com_velocity_in_world_m_s)
    angular = com.angular_momentum_about_origin(
        mass, log.link_inertia_diag_kg_m2, log.link_com_position_in_world_m, log.link_com_velocity_in_world_m_s,
        log.link_orientation_xyzw, log.link_angular_velocity_in_world_rad_s)
    zmp_model = zmp.multibody_zmp(log.total_mass_kg, com_pos, com.time_derivative(momentum, dt, p.derivative),
                                  com.time_derivative(angular, dt, p.derivative), gravity)

    force, contact = log.sphere_normal_force_n, log.sphere_contact_position_in_world_m
    zmp_contact = zmp.center_of_pressure(force, contact, None, min_load_n)
    # Without ground load the ZMP is undefined (a rig or a flight phase carries the body): the
    # multibody formula's denominator M g + dP_z then goes to zero and the point to infinity.
    zmp_model[np.clip(force, 0, None).sum(axis=1) < min_load_n] = np.nan
    cop = np.stack([zmp.center_of_pressure(force, contact, log.sphere_mask(s), min_load_n) for s in SIDES], axis=1)
    foot_force = np.stack([np.clip(force[:, log.sphere_mask(s)], 0, None).sum(axis=1) for s in SIDES], axis=1)
    margin = support.support_margin(zmp_contact, contact, force > contact_threshold_n)

    closed = footswitch.switch_closed(force, log.sphere_side, log.sphere_switch, force_threshold_n)
    regions = footswitch.sphere_regions(log.sphere_switch, log.toe_sphere_mask())
    loaded = footswitch.region_loaded(force, log.sphere_side, regions, force_threshold_n)
    phase = footswitch.foot_phase(loaded, dt, p.debounce_ms, p.contact_debounce_ms)
    events = [gait.gait_events(phase[:, i]) for i in range(len(SIDES))]
    heel_strikes = [e[0] for e in events]
    stride_index, cycle_pct = gait.stride_arrays(heel_strikes, len(phase))
    return GaitSignals(
        com_in_world_m=com_pos, com_velocity_in_world_m_s=com_vel,
        zmp_contact_in_world_m=zmp_contact, zmp_model_in_world_m=zmp_model, cop_in_world_m=cop,
        total_normal_force_n=foot_force.sum(axis=1), foot_normal_force_n=foot_force,
        foot_force_in_world_n=foot_ground_force(log), zmp_margin_m=margin,
        switch_closed=closed, basograph=footswitch.basograph(closed, dt, p.cutoff_hz, p.basograph_order),
        region_loaded=loaded, foot_loaded=loaded.any(axis=2), phase=phase,
        heel_strike_idx=heel_strikes, toe_off_idx=[e[1] for e in events],
        stride_index=stride_index, gait_cycle_pct=cycle_pct,
        params={"body_weight_n": weight_n, "gravity_m_s2": gravity,
                "force_threshold_bw": p.force_threshold_bw, "force_threshold_n": force_threshold_n,
                "min_load_bw": p.min_load_bw, "min_load_n": min_load_n,
                "contact_threshold_bw": p.contact_threshold_bw, "contact_threshold_n": contact_threshold_n,
                "debounce_ms": p.debounce_ms, "contact_debounce_ms": p.contact_debounce_ms,
                "cutoff_hz": p.cutoff_hz, "basograph_order": p.basograph_order, "momentum_derivative": p.derivative,
                "support_tolerance_m": p.support_tolerance_m,
                "phase_regions": _region_names(log.sphere_names, regions)},
    )


def _region_names(sphere_names, regions) -> dict:
    """{region: sphere names without their side prefix} (e.g. ``l_sphere_met1`` -> ``met1``)."""
    out = {}
    for name, region in zip(sphere_names, regions):
        names = out.setdefault(footswitch.REGIONS[region], [])
        short = name.split("_sphere_", 1)[-1]
        if short not in names:
            names.append(short)
    return out


def _rms(x: np.ndarray, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis)) if len(x) else np.full(np.shape(x)[1:], np.nan)


def _nanmax_abs(x: np.ndarray) -> float:
    x = np.abs(x[np.isfinite(x)])
    return float(x.max()) if len(x) else float("nan")


def _window_percentages(t: np.ndarray, signals: GaitSignals, a: int, b: int) -> dict:
    """Stance and double support over the analysed samples themselves, from the phases and the loaded masks.

    Defined also for a trial too short for a complete stride (a single real walk of 1.3 s);
    over many strides it approaches the stride-based figures.
    """
    loaded = signals.phase[a:b] != PHASE_S
    raw = np.asarray(signals.foot_loaded[a:b], bool)
    if len(loaded) == 0:
        return {}
    names = ("left", "right")
    return {"start_s": float(t[a]), "end_s": float(t[b - 1]),
            "stance_pct": {n: 100.0 * float(loaded[:, i].mean()) for i, n in enumerate(names)},
            "loaded_stance_pct": {n: 100.0 * float(raw[:, i].mean()) for i, n in enumerate(names)},
            "double_support_pct": 100.0 * float(loaded.all(axis=1).mean()),
            "loaded_double_support_pct": 100.0 * float(raw.all(axis=1).mean())}


def common_metrics(log: SimLog, signals: GaitSignals, skip_s: float = 0.0,
                   stride_window_s: tuple[float, float] | None = None) -> dict:
    """The common ``metrics.json`` keys (gait, zmp, cog, torque, slip, rig) of a run.

    ``torque`` maps each joint name to its peak absolute torque in N·m.

    Steps before ``time_s[0] + skip_s`` (settling) are excluded; gait parameters use the
    strides and stances that start after it. ``stride_window_s = (start, end)``, in s from
    ``time_s[0]`` like ``skip_s``, narrows the gait parameters (strides, stances, steps,
    slip) further to the strides and stances that start at or after ``start`` and end at or
    before ``end`` (experiment 1: the planned steady steps, without launch and stop), and the
    ``cog`` block (forward speed, lateral drift and RMS) to the samples between them. ZMP
    lateral RMS is about its mean; CoM lateral RMS is about its linear trend (the trend is
    the drift, reported per stride).

    ``gait`` holds, per side, ``stance_pct``/``swing_pct`` (from the debounced phases),
    ``loaded_stance_pct`` (from the raw loaded mask, any sphere above the threshold, over the
    same strides: the cross-check of the phases), strides, stride time, phase sequences; and
    ``double_support_pct`` (phases) with ``loaded_double_support_pct`` (loaded masks),
    ``window``: stance and double support over the analysed samples themselves (defined for
    trials shorter than a stride), ``cadence_steps_per_min``, ``step_length_m`` and ``step_width_m``: the clinical
    (full) step width, the lateral distance between consecutive opposite feet's mid-stance CoPs
    (not the half width from the line of progression to one foot). Returns plain Python
    values (NaN → None).
    """
    from scipy.signal import detrend
    log = log.truncated(len(signals.phase))
    t = log.time_s
    i0 = int(np.searchsorted(t, t[0] + skip_s - 1e-6 * log.dt_s)) if skip_s >= 0 else -1
    if not 0 <= i0 < len(t) - 1:
        raise InputError(f"skip_s={skip_s}: must be >= 0 and shorter than the run ({t[-1] - t[0]:.3f} s)")
    g0, g1 = i0, len(t)  # gait events kept: g0 <= index < g1
    if stride_window_s is not None:
        start_s, end_s = (float(x) for x in stride_window_s)
        if not (np.isfinite(start_s) and np.isfinite(end_s) and 0.0 <= start_s < end_s):
            raise InputError(f"stride_window_s={stride_window_s!r}: give (start, end) s with 0 <= start < end")
        g0 = max(i0, int(np.searchsorted(t, t[0] + start_s - 1e-6 * log.dt_s)))
        g1 = int(np.searchsorted(t, t[0] + end_s + 1e-6 * log.dt_s, side="right"))
    hs = [h[(h >= g0) & (h < g1)] for h in signals.heel_strike_idx]
    to = [x[(x >= g0) & (x < g1)] for x in signals.toe_off_idx]

    sides = {}
    for i, name in enumerate(("left", "right")):
        sides[name] = gait.side_parameters(signals.phase[:, i], hs[i], log.dt_s)
        sides[name]["loaded_stance_pct"] = gait.stance_pct(signals.foot_loaded[:, i], hs[i])
    stride_times = [sides[s]["stride_time_s"] for s in sides]
    length_m, width_m = gait.step_length_width(signals.cop_in_world_m, hs, to)
    gait_out = {**sides, "double_support_pct": gait.double_support_pct(signals.phase != PHASE_S, hs),
                "loaded_double_support_pct": gait.double_support_pct(signals.foot_loaded, hs),
                "cadence_steps_per_min": gait.cadence_steps_per_min(stride_times),
                "step_length_m": length_m, "step_width_m": width_m,
                "window": _window_percentages(t, signals, g0, g1)}

    zc, zm = signals.zmp_contact_in_world_m[i0:], signals.zmp_model_in_world_m[i0:]
    loaded = np.all(np.isfinite(zc), axis=1)
    both = loaded & np.all(np.isfinite(zm), axis=1)
    margin = signals.zmp_margin_m[i0:][loaded]
    tolerance_m = signals.params.get("support_tolerance_m", SUPPORT_TOLERANCE_M)
    zmp_out = {
        "support_fraction": float(np.mean(np.nan_to_num(margin, nan=-np.inf) >= -tolerance_m))
        if len(margin) else float("nan"),
        "lateral_rms_m": float(np.std(zc[loaded, 1])) if loaded.any() else float("nan"),
        "model_vs_contact_rms_m": float(_rms(np.linalg.norm(zm[both] - zc[both], axis=1))),
    }

    tw, c = t[g0:g1], signals.com_in_world_m[g0:g1]  # the gait window: experiment 1's steady steps
    finite = np.all(np.isfinite(c), axis=1)  # a diverged run ends on a non-finite row: still evenly spaced
    tw, c = tw[finite], c[finite]
    slope_y = np.polyfit(tw, c[:, 1], 1)[0] if len(tw) >= 2 else np.nan
    finite_strides = [x for x in stride_times if np.isfinite(x)]
    cog_out = {
        "lateral_drift_m_per_stride": float(slope_y * np.mean(finite_strides)) if finite_strides else float("nan"),
        "lateral_rms_m": float(_rms(detrend(c[:, 1], type="linear"))) if len(tw) >= 2 else float("nan"),
        "forward_speed_m_s": float(np.polyfit(tw, c[:, 0], 1)[0]) if len(tw) >= 2 else float("nan"),
    }

    torque_out = {name: _nanmax_abs(log.torque_nm[i0:, j]) for j, name in enumerate(log.joint_names)}

    slip_out = {}
    for i, side in enumerate(SIDES):
        mask = log.sphere_mask(side)
        disp = gait.contact_displacement(log.sphere_normal_force_n[:, mask],
                                         log.sphere_contact_position_in_world_m[:, mask],
                                         signals.params.get("contact_threshold_n",
                                                            SPHERE_CONTACT_BW * log.body_weight_n))
        slip = gait.slip_per_stance_mm(disp, gait.stances(hs[i], to[i]))
        slip_out[f"{('left', 'right')[i]}_mm_per_stance"] = float(np.mean(slip)) if len(slip) else float("nan")

    out = {"gait": gait_out, "zmp": zmp_out, "cog": cog_out, "torque": torque_out, "slip": slip_out}
    if log.rig:
        moment, force = log.rig_moment_nm[i0:], log.rig_force_n[i0:]
        ok = np.all(np.isfinite(moment), axis=1) & np.all(np.isfinite(force), axis=1)
        out["rig"] = {"moment_rms_nm": _rms(moment[ok]),
                      "moment_peak_nm": [_nanmax_abs(moment[ok, i]) for i in range(3)],
                      "force_rms_n": _rms(force[ok])}
    return to_jsonable(out)
