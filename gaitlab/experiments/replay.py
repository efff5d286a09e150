"""Experiments 2 and 3: a human trial's joint angles replayed on the trunk rig (thesis §3.2).

Experiment 2 replays the trial (:mod:`gaitlab.experiments.replay_setup`: loaded, clipped,
retargeted, with its feed-forward); experiment 3 replays it with joints locked at zero
and compares it with an experiment-2 baseline run on the same trial
(:mod:`gaitlab.output.comparison`). Both take a :class:`ReplayOptions`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gaitlab.experiments import lifecycle
from gaitlab.experiments.options import LockedReplayOptions, ReplayOptions, body_of
from gaitlab.experiments.registry import options_for
from gaitlab.experiments.replay_setup import person_feedback, person_of, person_params, plan_replay
from gaitlab.experiments.replay_trial import clip_to_limits, load_replay_trial, planned_replay_source
from gaitlab.experiments.runner import RUNS_ROOT, RunResult, Simulation, execute, urdf_for
from gaitlab.jsonable import to_jsonable
from gaitlab.model import ACTUATED_JOINTS
from gaitlab.output.rundir import RunDir, Stage
from gaitlab.sim.feedback import TrunkFeedback
from gaitlab.sim.params import Servo
from gaitlab.sim.simlog import SimLog
from gaitlab.sim.simulator import Simulator

#: Start of a replay left out of its gait metrics (the first steps after the settled start), s.
REPLAY_SKIP_S = 0.5
#: Trial metadata arrays up to this many elements go to config.json (longer ones stay in the trial).
META_ARRAY_MAX = 16


def replay(experiment: str, lock: tuple[str, ...], options: ReplayOptions, *, out=None, runs_root=RUNS_ROOT,
           run_dir: RunDir | None = None, before_finish=None) -> RunResult:
    """One replay run (``experiment`` names it) with the leg joints ``lock`` held at zero (``before_finish``:
    :func:`gaitlab.experiments.runner.execute`'s hook, e.g. experiment 3's comparison)."""
    params = options.sim_params
    lifecycle.stage(Stage.LOAD)
    spec, body_source = body_of(options)
    trial, source = load_replay_trial(options, params.dt_s, spec)
    spec, person = person_of(options, spec, source)
    params = person_params(params, person)
    if person is not None:  # the subject's trunk lumped in the posture walked in
        body_source = {**body_source, "trunk_com_walked_m": person.trunk_com_m.tolist(), "spec_name": spec.name}
    lifecycle.stage(Stage.PLAN)
    urdf = urdf_for(spec, rig=True)
    # the source's angles are checked (and clipped within CLIP_MARGIN_DEG) before they are planned with
    source_q, clipped = clip_to_limits(source.angles_rad, source.time_s, trial.source)
    if clipped:
        source = replace(source, angles_rad=source_q)
    planned, margin = planned_replay_source(trial, source, params.dt_s, options.lowpass_hz)
    plan, ff, model, locked = plan_replay(planned, spec, lock, options.retarget, params, urdf, margin, person)
    q = clip_to_limits(plan.q_rad, source.time_s, f"{trial.source} (retargeted)")[0]
    qd = ff.qd_rad_s.copy()
    if locked:
        qd[:, [ACTUATED_JOINTS.index(j) for j in locked]] = 0.0
    impedance = params.servo is Servo.IMPEDANCE
    feedback = None
    if impedance and np.any(np.asarray(params.trunk_stiffness_n_m) > 0):
        feedback = TrunkFeedback(ff.trunk_com_in_world_m, ff.trunk_com_velocity_in_world_m_s,
                                 ff.trunk_force_jacobian_t, np.asarray(params.trunk_stiffness_n_m, float),
                                 np.asarray(params.trunk_damping_n_s_m, float))
        feedback = person_feedback(feedback, person, plan, ff, params, model)
    impedance_feedback = feedback is not None
    trunk_plan_m = plan.trunk_position_in_world_m  # (N, 3): the quality block's and the metrics' reference
    sim_def = Simulation(lambda: Simulator(spec, urdf, rig=True, params=params), q, qd, q[0],
                         settle_s=options.settle_s, tau_ff_nm=ff.tau_nm if impedance else None,
                         feedback=feedback, trunk_start_m=trunk_plan_m[0],
                         trunk_velocity_start_m_s=ff.trunk_velocity_in_world_m_s[0].copy())
    segmented = source.meta.segmented
    pelvis, knee = trial.meta.pelvis_compensation, trial.meta.knee_angle_sign  # the loader's Choices (None: none made)
    config = {"trial": {**_trial_config(options, trial),
                        "segmentation": segmented.to_dict() if segmented is not None else None},
              "retarget": to_jsonable(plan.report.get("params", {}), max_array_size=META_ARRAY_MAX) or None,
              "servo": params.servo.value, "locked_joints": locked, "sim": params.to_dict(), "urdf": str(urdf)}
    # what the metrics and the table read of the plan, taken now: the trial, the plan and the feed-forward's
    # other arrays are released before the simulation (a 60 s replay holds ~75 MB less through the loop and the write)
    time_offset_s = float(source.meta.time_offset_s)  # the file's clock of the replay's start (a segment's)
    plan_force_n = np.ascontiguousarray(ff.foot_force_in_world_n[:, :, 2])  # (N, 2) planned normal force, N
    plan_summary = {
        "plan_peak_vertical_force_bw": float(plan_force_n.sum(axis=1).max()
                                             / (model.body_mass_kg * params.gravity_m_s2)),
        "plan_rig_force_rms_n": np.sqrt(np.mean(ff.rig_force_n ** 2, axis=0)).tolist(),
        "feedforward_peak_abs_nm": dict(zip(ACTUATED_JOINTS, np.abs(ff.tau_nm).max(axis=0).tolist())),
    }
    trial_metrics = {"source": trial.source, "duration_s": source.duration_s, "cyclic": trial.cyclic,
                     "time_offset_s": time_offset_s,
                     "pelvis_compensation": pelvis and pelvis.applied,
                     "knee_angle_sign": knee and knee.applied,
                     "filled_with_zeros": list(trial.meta.filled_with_zeros),
                     "constant_columns_zeroed": dict(trial.meta.constant_columns_zeroed),
                     "warnings": list(source.meta.warnings),
                     "heading_from": segmented.heading_from if segmented is not None else None,
                     "replayed_s": list(segmented.replayed_s) if segmented is not None else None,
                     "segments": [seg.to_dict() for seg in segmented.segments] if segmented is not None else None,
                     "fraction_clipped_to_joint_limits": clipped}
    retarget_report = to_jsonable({k: v for k, v in plan.report.items() if k != "params"},
                                  max_array_size=META_ARRAY_MAX)
    from gaitlab.analysis.quality import activity_of
    planned_activity = activity_of(plan.stance, plan.dt_s)["kind"]
    del trial, source, source_q, planned, plan, ff, model, person, feedback, qd, segmented, pelvis, knee

    def replay_metrics(log: SimLog, signals) -> dict:
        n = log.n_filled
        sim_force = signals.foot_normal_force_n[:n]
        trunk = log.link_frame_position_in_world_m[:n, 0]
        tracking = {
            "vgrf_correlation_with_plan": [_corr(sim_force[:, i], plan_force_n[:n, i]) for i in range(2)],
            "trunk_rms_m": np.sqrt(np.mean((trunk - trunk_plan_m[:n]) ** 2, axis=0)).tolist(),
            "joint_rms_deg": {j: float(np.degrees(np.sqrt(np.mean((log.q_rad[:n, c] - q[:n, c]) ** 2))))
                              for c, j in enumerate(ACTUATED_JOINTS)},
            **plan_summary,
        }
        return {"trial": trial_metrics, "retarget": retarget_report, "plan_tracking": tracking,
                "servo": params.servo.value, "constraints": {"locked_joints": locked}}

    def columns(log: SimLog) -> dict:
        log.meta["trial_time_offset_s"] = time_offset_s
        return {f"plan_normal_force_{s}_n": plan_force_n[:, k] for k, s in enumerate(("l", "r"))}

    return execute(experiment, spec, sim_def, config, out=out, runs_root=runs_root, extra_metrics=replay_metrics,
                   run_dir=run_dir, skip_s=REPLAY_SKIP_S, extra_columns=columns, params=params,
                   trunk_plan_m=trunk_plan_m if impedance_feedback else None, options=options,
                   body_source=body_source, planned_activity=planned_activity, before_finish=before_finish)


def _trial_config(options: ReplayOptions, trial) -> dict:
    """config.json's ``trial``: the options as given and what the loader applied (from the trial's meta)."""
    meta = trial.meta
    pelvis, knee = meta.pelvis_compensation, meta.knee_angle_sign
    return {"source": trial.source, "path": str(options.trial_path) if options.trial_path else None,
            "strides": options.strides, "duration_s": options.duration_s, "allow_missing": options.allow_missing,
            "lowpass_hz": options.lowpass_hz, "keep_constant": options.keep_constant,
            "pelvis_compensation": {
                "option": "auto" if options.pelvis_compensation is None else options.pelvis_compensation,
                "applied": pelvis and pelvis.applied, "source": pelvis and pelvis.source,
                "note": pelvis and pelvis.note},
            "knee_sign": {"option": "auto" if options.knee_sign is None else options.knee_sign,
                          "applied": knee and knee.applied, "source": knee and knee.source, "note": knee and knee.note},
            "retarget": options.retarget, "meta": to_jsonable(meta.to_dict(), max_array_size=META_ARRAY_MAX)}


def _corr(a: np.ndarray, b: np.ndarray) -> float | None:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return None
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def experiment_2(options: ReplayOptions | None = None, *, out=None, runs_root=RUNS_ROOT,
                 run_dir: RunDir | None = None, **kwargs) -> RunResult:
    """Experiment 2: replay the trial's joint angles on the trunk rig (thesis §3.2).

    ``options`` (:class:`ReplayOptions`), or its fields as keywords (``kwargs`` replace them).
    """
    return replay("experiment-2", (), options_for("experiment-2", options, **kwargs), out=out, runs_root=runs_root,
                  run_dir=run_dir)


def experiment_3(options: LockedReplayOptions | None = None, *, out=None, runs_root=RUNS_ROOT,
                 **kwargs) -> RunResult:
    """Experiment 3: the same replay with ``options.lock`` held at zero, run with experiment 2 and compared.

    ``options`` (:class:`LockedReplayOptions`), or its fields as keywords (``kwargs`` replace them,
    e.g. ``lock=("ankle_roll",)``).

    The experiment-2 baseline on the same trial is a complete run directory of its own
    inside this one (``baseline-experiment-2/``); ``comparison.json``, ``comparison.md``
    and the overlay figures compare the two metric by metric.
    """
    options = options_for("experiment-3", options, **kwargs)
    lock = options.lock
    load_replay_trial(options, options.sim_params.dt_s)  # bad input fails before any run dir exists
    run = RunDir.create(runs_root, "experiment-3", out)
    # the two runs' lifecycle: an interruption or error anywhere (the baseline, between the runs, the locked
    # run's loading and planning) finishes this run too, with its stage; none is left RUNNING
    with lifecycle.holding(run), lifecycle.guard(run, "experiment-3"):
        unlocked = ReplayOptions(**{f: getattr(options, f) for f in ReplayOptions.__dataclass_fields__})
        try:
            baseline = replay("experiment-2", (), unlocked, out=run.root / "baseline-experiment-2")
        except KeyboardInterrupt as exc:
            name = lifecycle.signal_name(exc)
            run.finish("interrupted", {"experiment": "experiment-3", "stopped": {
                "reason": f"interrupted ({name}) during the experiment-2 baseline (stage {run.stage.value})",
                "stage": run.stage.value, "signal": name}})
            raise
        except Exception as exc:
            lifecycle.finish_quietly(run, "error", {"experiment": "experiment-3", "error": f"the experiment-2 "
                                                    f"baseline failed: {exc}", "stopped": {"stage": run.stage.value}})
            raise
        if baseline.status == "interrupted":
            stopped = baseline.metrics.get("stopped", {})
            run.finish("interrupted", {"experiment": "experiment-3", "stopped": {
                "reason": "interrupted during the experiment-2 baseline", "baseline": str(baseline.run_dir),
                "stage": stopped.get("stage", run.stage.value), "signal": stopped.get("signal")}})
            return RunResult(run.root, "interrupted", {"experiment": "experiment-3", "status": "interrupted",
                                                       "stopped": {"reason": "interrupted during the experiment-2 "
                                                                   "baseline"}}, extra={"baseline": baseline})

        def comparison(result: RunResult) -> None:  # written before metrics.json: the run is complete with it
            from gaitlab.output.comparison import write_comparison
            write_comparison(result.run_dir, baseline, result, lock)

        result = replay("experiment-3", lock, options, run_dir=run, before_finish=comparison)
    result.extra["baseline"] = baseline
    return result


__all__ = ["REPLAY_SKIP_S", "experiment_2", "experiment_3", "replay"]
