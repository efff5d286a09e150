"""The trial of a replay: loaded, resampled, cut to its straight stretch, checked against the joint limits.

:func:`load_replay_trial` reads the trial of :class:`~gaitlab.experiments.options.ReplayOptions`
(refusing bad lengths before any run directory exists) and cuts a turning one to its longest
straight stretch (:func:`segment_replay`, :mod:`gaitlab.motion.retarget.heading`: the rig holds
the trunk's heading); :func:`clip_to_limits` clips angles up to CLIP_MARGIN_DEG beyond a joint
limit (and refuses farther ones); :func:`planned_replay_source` is what is planned (a looped trial
with a cycle more at each end). :mod:`gaitlab.experiments.replay_setup` plans it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from gaitlab.errors import InputError
from gaitlab.experiments.options import ReplayOptions
from gaitlab.model import ACTUATED_JOINTS

#: Angles up to this far beyond a joint limit are clipped (and recorded); farther is a bad file (deg).
CLIP_MARGIN_DEG = 30.0


def load_replay_trial(options: ReplayOptions, dt_s: float, spec=None):
    """The trial of ``options`` and its replay resampled at ``dt_s``: ``(trial, replay)``.

    A trial that turns faster than a fixed-heading replay can follow is cut to its longest
    straight stretch (:func:`segment_replay`; ``replay.meta.segmented`` says what was left out,
    with a one-line warning). ``spec``: the body (None: the options' own, :func:`body_of`).
    """
    from gaitlab.motion.trials import loaders
    from gaitlab.motion.trials.resample import resample
    strides, duration_s, lowpass_hz = options.strides, options.duration_s, options.lowpass_hz
    loader_options = dict(pelvis_compensation=options.pelvis_compensation, knee_sign=options.knee_sign,
                          keep_constant=options.keep_constant)
    if options.trial_path is None:
        trial = loaders.default_trial(**loader_options)
    else:
        trial = loaders.load_trial(Path(options.trial_path), allow_missing=options.allow_missing, **loader_options)
    _check_size(trial, options, dt_s)
    if trial.cyclic:
        if duration_s is None:
            replay = resample(trial, dt_s, n_cycles=strides or 10, lowpass_hz=lowpass_hz)
        else:
            replay = resample(trial, dt_s, duration_s=duration_s, lowpass_hz=lowpass_hz)
    else:
        if strides is not None:
            raise InputError(f"--strides: {trial.source} is not one looping cycle; use --duration S "
                             "(or nothing for the whole trial)")
        if duration_s is not None and duration_s > trial.duration_s + 1e-9:
            raise InputError(f"--duration {duration_s}: {trial.source} lasts only {trial.duration_s:.3f} s")
        replay = resample(trial, dt_s, duration_s=duration_s or trial.duration_s, lowpass_hz=lowpass_hz)
        if spec is None:
            from gaitlab.experiments.options import body_of
            spec = body_of(options)[0]
        clip_to_limits(replay.angles_rad, replay.time_s, trial.source)  # a bad column is named before its turns
        replay = segment_replay(replay, spec, dt_s)
    return trial, replay


def segment_replay(replay, spec, dt_s: float):
    """``replay`` (uniformly sampled at ``dt_s``) with ``meta.segmented``: the same angles when it never
    turns faster than a replay can follow, else its longest straight stretch with ``meta.time_offset_s``
    moved to it and a one-line warning naming what was left out. :mod:`gaitlab.motion.retarget.heading`."""
    import warnings

    from gaitlab.motion.retarget.heading import segment, summary, trial_heading
    from gaitlab.motion.retarget.stance import source_timing
    from gaitlab.motion.trials.trial import JointTrial
    timing = source_timing(replay, spec, dt_s)
    offset = float(replay.meta.time_offset_s)
    keep, segmentation = segment(trial_heading(replay, spec, timing.stance, dt_s), timing.stance, dt_s,
                                 timing.stride_s, time_offset_s=offset, source=replay.source)
    if keep.stop - keep.start == len(replay.time_s):
        return replace(replay, meta=replay.meta.replace(segmented=segmentation))
    message = summary(segmentation, replay.source)
    warnings.warn(message, stacklevel=2)
    meta = replay.meta
    per_sample = {key: np.asarray(getattr(meta, key))[keep] for key in ("source_foot_height_m", "source_heading_rad")
                  if getattr(meta, key) is not None and len(getattr(meta, key)) == len(replay.time_s)}
    pelvis = meta.pelvis_path
    if pelvis is not None and len(pelvis.position_m) == len(replay.time_s):  # the person's pelvis, cut alike
        per_sample["pelvis_path"] = pelvis.resampled(lambda v: np.asarray(v)[keep])
    n = keep.stop - keep.start
    resampled = meta.resampled and replace(meta.resampled, duration_s=(n - 1) * dt_s)
    meta = meta.replace(time_offset_s=offset + keep.start * dt_s, segmented=segmentation, resampled=resampled,
                        warnings=meta.warnings + (message,), **per_sample)
    velocities = None if replay.velocities_rad_s is None else replay.velocities_rad_s[keep]
    return JointTrial(np.arange(n) * dt_s, replay.angles_rad[keep], replay.source, cyclic=False,
                      velocities_rad_s=velocities, meta=meta)


def _check_size(trial, options: ReplayOptions, dt_s: float) -> None:
    """Refuse a replay too long for this machine's memory before it is resampled and planned: the samples
    simulated, the cycle planned at each end of a looped trial and its low-pass padding."""
    from gaitlab.experiments.lifecycle import check_run_size
    if trial.cyclic:
        duration_s = options.duration_s if options.duration_s is not None else (options.strides or 10) * trial.period_s
        planned_s = duration_s + 2 * trial.period_s
        if options.lowpass_hz is not None:
            planned_s += 2 * max(trial.period_s, 3.0 / options.lowpass_hz)
    else:
        planned_s = options.duration_s or trial.duration_s
    what, fix = ((f"--strides {options.strides}", "give fewer strides") if options.strides is not None else
                 (f"--duration {options.duration_s:g}", "give a shorter --duration") if options.duration_s is not None
                 else (trial.source, "give a shorter trial, or replay part of it with --duration"))
    check_run_size(planned_s / dt_s, f"{what} (planned with its margins)", fix, dt_s)


def clip_to_limits(q: np.ndarray, time_s: np.ndarray | None = None, source: str = "trial") -> tuple[np.ndarray, dict]:
    """``q`` (n, 12) clipped to the joint limits, and ``{joint: fraction of samples clipped}``.

    Raises InputError when an angle is more than CLIP_MARGIN_DEG beyond its limit.
    """
    from gaitlab.model import joint_limits_rad
    lo = np.array([joint_limits_rad(j)[0] for j in ACTUATED_JOINTS])
    hi = np.array([joint_limits_rad(j)[1] for j in ACTUATED_JOINTS])
    beyond = np.maximum(lo - q, q - hi)
    if beyond.max() > math.radians(CLIP_MARGIN_DEG):
        row, j = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
        when = f" at t = {time_s[row]:.3f} s" if time_s is not None else ""
        raise InputError(f"{source}: {ACTUATED_JOINTS[j]} reaches {math.degrees(q[row, j]):.0f} deg{when}, "
                         f"{math.degrees(beyond[row, j]):.0f} deg beyond its limit [{math.degrees(lo[j]):.0f}, "
                         f"{math.degrees(hi[j]):.0f}] deg: check that column's sign and unit "
                         f"(up to {CLIP_MARGIN_DEG:.0f} deg beyond a limit is clipped)")
    outside = (q < lo) | (q > hi)
    report = {ACTUATED_JOINTS[j]: float(outside[:, j].mean()) for j in range(12) if outside[:, j].any()}
    return np.clip(q, lo, hi), report


def planned_replay_source(trial, replay, dt_s: float, lowpass_hz: float | None):
    """What is planned for ``replay``, and the margin (samples before, after) it holds beyond it.

    A looped trial is planned with one more cycle at each end (clipped like the replay), so
    the plan has no edges where it is simulated; any other trial is planned as it is.
    """
    if not trial.cyclic:
        return replay, (0, 0)
    from gaitlab.motion.trials.resample import resample
    cycle = int(round(trial.period_s / dt_s))
    planned = resample(trial, dt_s, duration_s=replay.duration_s + 2 * cycle * dt_s, lowpass_hz=lowpass_hz)
    planned = replace(planned, angles_rad=clip_to_limits(planned.angles_rad, planned.time_s, trial.source)[0])
    return planned, (cycle, len(planned.time_s) - cycle - len(replay.time_s))
