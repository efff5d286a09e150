"""Resampling a JointTrial to the control step, looping cycles, zero-phase low-pass.

Splines are scipy's :class:`~scipy.interpolate.CubicSpline`: ``bc_type="periodic"`` over
a closed cycle for cyclic trials (so the loop has no jump in angle, velocity or
acceleration at the wrap), not-a-knot otherwise. Velocities are the spline's
derivative. The low-pass is a Butterworth filter run forward and backward
(:func:`scipy.signal.sosfiltfilt`, zero phase); a cyclic signal is padded with its own
cycles so the filter sees no edge. Since the filter is linear and time-invariant it
commutes with d/dt, so filtered velocities are the filtered spline derivative.

Times in s, angles in rad, velocities in rad/s.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from gaitlab.errors import InputError
from gaitlab.motion.trials.trial import JointTrial, Resampling

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

#: Butterworth order of the low-pass (before the forward-backward pass doubles it).
FILTER_ORDER = 4


def closed_cycle(trial: JointTrial) -> tuple[np.ndarray, np.ndarray]:
    """Times (s, from 0) and angles (rad) of one cycle whose last row equals its first.

    A trial that is not closed is closed one median sample interval after its last
    sample (see :attr:`JointTrial.period_s`).
    """
    time_s = trial.time_s - trial.time_s[0]
    angles = np.array(trial.angles_rad, dtype=float)
    if trial.closed:
        angles[-1] = angles[0]
        return time_s, angles
    period_s = time_s[-1] + float(np.median(np.diff(time_s)))
    return np.append(time_s, period_s), np.vstack([angles, angles[:1]])


def cycle_spline(trial: JointTrial) -> CubicSpline:
    """Periodic cubic spline of the trial's angles over one closed cycle (t in s from 0)."""
    from scipy.interpolate import CubicSpline
    time_s, angles = closed_cycle(trial)
    return CubicSpline(time_s, angles, axis=0, bc_type="periodic")


def _check_wrap(trial: JointTrial) -> None:
    """Warn when looping a trial whose end does not meet its start."""
    steps = np.abs(np.diff(trial.angles_rad, axis=0)).max(axis=0)
    wrap = np.abs(trial.angles_rad[-1] - trial.angles_rad[0])
    if not trial.cyclic and (wrap > 2 * steps).any():
        warnings.warn(f"{trial.source}: looping a non-cyclic trial whose end is up to "
                      f"{math.degrees(wrap.max()):.1f} deg from its start", stacklevel=3)


def repeat(trial: JointTrial, n_cycles: int) -> JointTrial:
    """``n_cycles`` copies of one cycle, looping smoothly (periodic fit, no jump at the wrap).

    Returns a closed cyclic trial on the original sample times of each cycle with the
    velocities of the periodic spline filled in.
    """
    if not (isinstance(n_cycles, int) and n_cycles >= 1):
        raise InputError(f"repeat: n_cycles must be a positive integer, got {n_cycles!r}")
    _check_wrap(trial)
    spline = cycle_spline(trial)
    time_s, angles = closed_cycle(trial)
    period_s = float(time_s[-1])
    time_out = np.concatenate([time_s[:-1] + k * period_s for k in range(n_cycles)] + [[n_cycles * period_s]])
    angles_out = np.vstack([angles[:-1]] * n_cycles + [angles[:1]])
    meta = trial.meta.replace(repeated_cycles=n_cycles * (trial.meta.repeated_cycles or 1))
    return JointTrial(time_out, angles_out, trial.source, cyclic=True,
                      velocities_rad_s=spline(time_out % period_s, 1), meta=meta)


def _lowpass_sos(cutoff_hz: float, dt_s: float, source: str) -> np.ndarray:
    nyquist_hz = 0.5 / dt_s
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < nyquist_hz):
        raise InputError(f"{source}: lowpass_hz must be within 0–{nyquist_hz:.1f} Hz (half the sampling "
                         f"rate), got {cutoff_hz!r}")
    from scipy.signal import butter
    return butter(FILTER_ORDER, cutoff_hz, fs=1.0 / dt_s, output="sos")


def lowpass(trial: JointTrial, cutoff_hz: float) -> JointTrial:
    """Zero-phase Butterworth low-pass of a uniformly sampled trial at its own samples.

    Cyclic trials are filtered with periodic padding and stay closed. Velocities, if
    any, are filtered the same way.
    """
    steps = np.diff(trial.time_s)
    dt_s = float(np.median(steps))
    if np.ptp(steps) > 1e-6 * dt_s + 1e-9:
        raise InputError(f"{trial.source}: low-pass needs uniform sampling (steps {steps.min():.4g}–"
                         f"{steps.max():.4g} s): resample the trial first (resample(..., lowpass_hz=...))")
    from scipy.signal import sosfiltfilt
    sos = _lowpass_sos(cutoff_hz, dt_s, trial.source)
    settle_samples = math.ceil(1.0 / (cutoff_hz * dt_s))  # about the filter's time constant

    def run(values: np.ndarray) -> np.ndarray:
        if not trial.cyclic:
            return sosfiltfilt(sos, values, axis=0)
        closed = trial.closed
        cycle = values[:-1] if closed else values
        n = len(cycle)
        pads = max(1, math.ceil(3 * settle_samples / n))
        filtered = sosfiltfilt(sos, np.vstack([cycle] * (2 * pads + 1)), axis=0, padtype=None)[pads * n:(pads + 1) * n]
        return np.vstack([filtered, filtered[:1]]) if closed else filtered

    velocities = None if trial.velocities_rad_s is None else run(trial.velocities_rad_s)
    return JointTrial(trial.time_s, run(trial.angles_rad), trial.source, trial.cyclic, velocities,
                      trial.meta.replace(lowpass_hz=float(cutoff_hz)))


def _resampled_series(trial: JointTrial, values: np.ndarray, loop: bool, period_s: float,
                      time_eval: np.ndarray) -> np.ndarray:
    """A per-sample meta series (T, ...) on ``time_eval``: a periodic spline closed on its first row when
    looped, not-a-knot otherwise."""
    from scipy.interpolate import CubicSpline
    t0 = trial.time_s - trial.time_s[0]
    if loop:
        times, v = (t0, values.copy()) if trial.closed else (np.append(t0, period_s),
                                                             np.concatenate([values, values[:1]]))
        v[-1] = v[0]
        return CubicSpline(times, v, axis=0, bc_type="periodic")(time_eval)
    return CubicSpline(t0, values, axis=0)(time_eval)


def resample(trial: JointTrial, dt_s: float = 0.001, duration_s: float | None = None,
             n_cycles: int | None = None, lowpass_hz: float | None = None) -> JointTrial:
    """The trial on a uniform grid of step ``dt_s`` with spline velocities.

    Cyclic trials (or any trial when ``n_cycles`` is given) are looped with a periodic
    spline for ``duration_s`` (default ``n_cycles`` periods, default one); other trials
    are interpolated within their own duration only.

    Parameters
    ----------
    dt_s : output step in s (the control step, 1 ms by default).
    duration_s : output length in s (the grid ends at the last step <= duration_s).
    n_cycles : number of cycles to loop; give it or ``duration_s``, not both.
    lowpass_hz : zero-phase Butterworth cutoff in Hz applied on the output grid.

    Returns
    -------
    A non-cyclic JointTrial starting at 0 with ``velocities_rad_s`` filled.
    """
    from scipy.interpolate import CubicSpline
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise InputError(f"resample: dt_s must be a positive number of seconds, got {dt_s!r}")
    if duration_s is not None and n_cycles is not None:
        raise InputError("resample: give duration_s or n_cycles, not both")
    if n_cycles is not None and not (isinstance(n_cycles, int) and n_cycles >= 1):
        raise InputError(f"resample: n_cycles must be a positive integer, got {n_cycles!r}")
    loop = trial.cyclic or n_cycles is not None
    if loop:
        _check_wrap(trial)
        spline = cycle_spline(trial)
        period_s = float(spline.x[-1])
        total_s = duration_s if duration_s is not None else (n_cycles or 1) * period_s
    else:
        spline = CubicSpline(trial.time_s - trial.time_s[0], trial.angles_rad, axis=0)
        period_s = math.inf
        total_s = trial.duration_s if duration_s is None else duration_s
        if total_s > trial.duration_s + 1e-9:
            raise InputError(f"{trial.source}: duration_s={total_s} s exceeds the non-cyclic trial's "
                             f"{trial.duration_s:.3f} s: pass n_cycles to loop it, or a shorter duration_s")
    if not (math.isfinite(total_s) and total_s > 0):
        raise InputError(f"resample: duration_s must be a positive number of seconds, got {duration_s!r}")
    n = int(math.floor(total_s / dt_s + 1e-9)) + 1

    pad = 0
    if lowpass_hz is not None:
        sos = _lowpass_sos(lowpass_hz, dt_s, trial.source)
        if loop:  # pad with the cycle's own samples: no filter edge at the start/end
            pad = int(math.ceil(max(period_s, 3.0 / lowpass_hz) / dt_s))
    index = np.arange(-pad, n + pad)
    time_eval = index * dt_s
    if loop:
        time_eval = np.mod(time_eval, period_s)
    angles, velocities = spline(time_eval), spline(time_eval, 1)
    per_sample = {}  # the source's own per-sample series (its feet's heights, its pelvis heading), same grid
    for key in ("source_foot_height_m", "source_heading_rad"):
        values = getattr(trial.meta, key)
        if values is not None and len(values) == len(trial.time_s):
            per_sample[key] = _resampled_series(trial, np.asarray(values, float), loop, period_s,
                                                time_eval)[pad:pad + n]
    pelvis_out = None
    if trial.meta.pelvis_path is not None and not loop and len(trial.meta.pelvis_path.position_m) == len(trial.time_s):
        t0 = trial.time_s - trial.time_s[0]
        pelvis_out = trial.meta.pelvis_path.resampled(lambda v: CubicSpline(t0, v, axis=0)(time_eval))
    if lowpass_hz is not None:
        from scipy.signal import sosfiltfilt
        padtype = None if loop else "odd"
        angles = sosfiltfilt(sos, angles, axis=0, padtype=padtype)[pad:pad + n]
        velocities = sosfiltfilt(sos, velocities, axis=0, padtype=padtype)[pad:pad + n]
    resampled = Resampling(dt_s=dt_s, duration_s=(n - 1) * dt_s, looped=loop, period_s=period_s if loop else None,
                           lowpass_hz=lowpass_hz)
    meta = trial.meta.replace(resampled=resampled, pelvis_path=pelvis_out, **per_sample)
    return JointTrial(np.arange(n) * dt_s, angles, trial.source, cyclic=False,
                      velocities_rad_s=velocities, meta=meta)
