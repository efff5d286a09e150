"""The lab's runs: the standing check and experiments 1–3, wired from the modules below.

Every run goes through :func:`execute`: a fresh run directory (never overwritten),
``config.json`` first, the simulation with a progress bar, then analysis, the signals
table, the ``.rrd`` recording, the figures, and ``metrics.json`` last (with its status).
A fault (fell, diverged, tracking_lost), an interruption (Ctrl-C, SIGTERM) or an error
still leaves a complete, honest run directory: what was simulated is analysed and
recorded, and the status says why it stopped.
"""

from __future__ import annotations

import math
import signal
import sys
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from gaitlab import __version__
from gaitlab.analysis.metrics import common_metrics, compute_signals
from gaitlab.analysis.signals import PHASE_NAMES, PHASE_F
from gaitlab.errors import GaitlabError, InputError
from gaitlab.model import ACTUATED_JOINTS, LEG_JOINTS, BodySpec, preset, write_urdf
from gaitlab.output import figures
from gaitlab.output.record import write_recording
from gaitlab.output.rundir import RunDir
from gaitlab.output.table import write_signals_table
from gaitlab.sim import FaultLimits, SimParams, Simulator, TrunkFeedback
from gaitlab.simlog import SimLog

REPO_ROOT = Path(__file__).resolve().parents[1]
URDF_DIR = REPO_ROOT / "urdf"
RUNS_ROOT = Path("runs")

#: Start of a replay left out of its gait metrics (the first steps after the settled start), s.
REPLAY_SKIP_S = 0.5

#: The exoskeleton's default constraint set (experiment 3): joints held at zero on both legs.
DEFAULT_LOCK = ("hip_roll", "hip_yaw", "ankle_roll")


@dataclass
class RunResult:
    """What a run left behind."""

    run_dir: Path
    status: str
    metrics: dict
    log: SimLog | None = None
    signals: object | None = None
    extra: dict = field(default_factory=dict)


@dataclass
class Simulation:
    """What a run simulates: the simulator factory, the targets, the settling posture."""

    make_simulator: Callable[[], Simulator]
    q_target_rad: np.ndarray
    qd_target_rad_s: np.ndarray
    start_posture_rad: np.ndarray
    settle_s: float = 1.0
    clearance_m: float = 0.005
    trunk_xy_m: tuple = (0.0, 0.0)
    limits: FaultLimits | None = FaultLimits()
    tau_ff_nm: np.ndarray | None = None
    trunk_feedback: TrunkFeedback | None = None
    #: Planned trunk origin at the first step (m): the body is placed there and held while its
    #: feet settle under the planned loads, then released with the plan's velocities.
    trunk_start_m: np.ndarray | None = None
    trunk_velocity_start_m_s: np.ndarray | None = None


# ------------------------------------------------------------------ plumbing
def urdf_for(spec: BodySpec, rig: bool) -> Path:
    """The URDF of ``spec``: the committed file for the default preset, else a generated one.

    Generated URDFs go to ``.gaitlab-cache/`` in the working directory (also when gaitlab
    is installed without its ``urdf/`` folder).
    """
    name = "wilson_rig.urdf" if rig else "wilson.urdf"
    if spec == preset("wilson") and (URDF_DIR / name).is_file():
        return URDF_DIR / name
    path = Path(".gaitlab-cache") / f"{spec.name}{'_rig' if rig else ''}.urdf"
    return write_urdf(spec, path, rig=rig)


@contextmanager
def _sigterm_as_interrupt():
    """Turn SIGTERM into KeyboardInterrupt for the duration of a run."""
    def handler(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt("SIGTERM")
    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread
        previous = None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _progress_bar(total: int, label: str):
    from tqdm import tqdm
    bar = tqdm(total=total, desc=label, unit="step", unit_scale=True, disable=not sys.stderr.isatty(),
               leave=False, dynamic_ncols=True)
    state = {"done": 0}

    def update(done: int) -> None:
        bar.update(done - state["done"])
        state["done"] = done
    return bar, update


def _simulate(sim_def: Simulation, label: str) -> tuple[SimLog, dict, dict]:
    """Spawn, settle, then track the targets; returns (log, outcome, settle info)."""
    with sim_def.make_simulator() as sim:
        tau0 = None if sim_def.tau_ff_nm is None else sim_def.tau_ff_nm[0]
        if sim_def.trunk_start_m is not None:
            start = np.asarray(sim_def.trunk_start_m, float)
            height = sim.set_posture(sim_def.start_posture_rad, tuple(start[:2]), trunk_height_m=float(start[2]))
            sim.hold(sim_def.start_posture_rad, sim_def.settle_s, tau0, hold_trunk=True)
            sim.set_velocities(sim_def.qd_target_rad_s[0], sim_def.trunk_velocity_start_m_s
                               if sim_def.trunk_velocity_start_m_s is not None else np.zeros(3))
        else:
            height = sim.set_posture(sim_def.start_posture_rad, sim_def.trunk_xy_m, clearance_m=sim_def.clearance_m)
            sim.hold(sim_def.start_posture_rad, sim_def.settle_s, tau0)
        bar, update = _progress_bar(len(sim_def.q_target_rad), label)
        try:
            log, outcome = sim.run(sim_def.q_target_rad, sim_def.qd_target_rad_s, sim_def.tau_ff_nm,
                                   trunk_feedback=sim_def.trunk_feedback, limits=sim_def.limits, progress=update)
        finally:
            bar.close()
    return log, outcome, {"spawn_trunk_height_m": height, "settle_s": sim_def.settle_s}


def execute(experiment: str, spec: BodySpec, sim_def: Simulation, config: dict, *,
            out: Path | None = None, runs_root: Path = RUNS_ROOT,
            extra_metrics: Callable[[SimLog, object], dict] | None = None,
            extra_states: Callable[[SimLog], dict] | None = None,
            extra_figures: Callable[[Path, SimLog, object], list] | None = None,
            run_dir: RunDir | None = None, skip_s: float = 0.0,
            stride_window_s: tuple[float, float] | None = None,
            extra_columns: Callable[[SimLog], dict] | None = None, params: SimParams | None = None,
            trunk_plan_m: np.ndarray | None = None) -> RunResult:
    """Run one simulation into its own run directory and analyse it.

    ``extra_metrics(log, signals)`` adds experiment-specific keys; ``extra_states(log)``
    adds state lanes to the recording; ``extra_figures(dir, log, signals)`` more PNGs.
    ``skip_s`` excludes the run's first seconds from the gait metrics (start transient);
    ``stride_window_s`` (s from the start) keeps only the strides inside it
    (:func:`gaitlab.analysis.common_metrics`).
    """
    run = run_dir or RunDir.create(runs_root, experiment, out)
    config = {"experiment": experiment, "gaitlab_version": __version__, "body": _spec_dict(spec), **config}
    run.write_json("config.json", config)
    metrics: dict = {"experiment": experiment, "model": {"name": spec.name, "mass_kg": spec.total_mass_kg(), "dof": 14}}
    status = "error"
    log = signals = None
    try:
        with _sigterm_as_interrupt():
            t0 = time.perf_counter()
            log, outcome, settle = _simulate(sim_def, experiment)
            status = outcome["status"]
            sim_wall = outcome["wall_s"]
            metrics["sim"] = {"dt_s": log.dt_s, "steps": log.n_filled, "steps_planned": len(sim_def.q_target_rad),
                              "wall_s": sim_wall, "realtime_factor": log.n_filled * log.dt_s / max(sim_wall, 1e-9),
                              **settle, "max_penetration_m": log.meta.get("max_penetration_m")}
            if status != "ok":
                metrics["stopped"] = {"reason": outcome["reason"], "step": outcome["step"], "time_s": outcome["time_s"]}
            if log.n_filled >= 2:
                t_an = time.perf_counter()
                signals = compute_signals(log)
                metrics.update(common_metrics(log, signals, skip_s=skip_s if log.time_s[-1] > 2 * skip_s else 0.0,
                                              stride_window_s=stride_window_s))
                metrics["analysis"] = {**signals.params, "skip_s": skip_s,
                                       "stride_window_s": list(stride_window_s) if stride_window_s else None}
                if extra_metrics is not None:
                    metrics.update(extra_metrics(log, signals))
                metrics["quality"] = _quality(log, signals, params or SimParams(), trunk_plan_m)
                metrics.setdefault("trial", {"source": config.get("trial_source", experiment),
                                             "duration_s": len(sim_def.q_target_rad) * log.dt_s})
                extra = extra_columns(log) if extra_columns is not None else None
                write_signals_table(run.path("signals.parquet"), log, signals, extra=extra)
                states = extra_states(log) if extra_states is not None else None
                write_recording(run.path("recording.rrd"), log, signals, spec, name=f"{experiment} {run.run_id}",
                                extra_states=states)
                written = figures.write_standard_figures(run.root, log, signals, spec)
                if extra_figures is not None:
                    written += extra_figures(run.root, log, signals)
                metrics["outputs"] = {"analysis_recording_figures_wall_s": time.perf_counter() - t_an,
                                      "figures": sorted(Path(p).name for p in written)}
            metrics["sim"]["total_wall_s"] = time.perf_counter() - t0
    except KeyboardInterrupt:
        status = "interrupted"
        metrics["stopped"] = {"reason": "interrupted while writing the outputs" if log is not None
                              else "interrupted before the simulation started (spawning or settling)"}
    except GaitlabError as exc:
        status = "error"
        metrics["error"] = str(exc)
        run.finish(status, metrics)
        raise
    except Exception as exc:  # a bug: keep the traceback in the run, then re-raise
        status = "error"
        metrics["error"] = f"{type(exc).__name__}: {exc}"
        metrics["traceback"] = traceback.format_exc()
        run.finish(status, metrics)
        raise
    run.finish(status, metrics)
    return RunResult(run.root, status, metrics, log, signals)


def _quality(log: SimLog, signals, params: SimParams, trunk_plan_m: np.ndarray | None) -> dict:
    """The run's quality block (:mod:`gaitlab.analysis.quality`), after the start transient."""
    from gaitlab.analysis.quality import quality
    from gaitlab.sim import torque_limits_nm
    n = log.n_filled
    trunk_error = None
    if trunk_plan_m is not None:
        trunk_error = log.link_frame_position_in_world_m[:n, 0] - trunk_plan_m[:n]
    return quality(dt_s=log.dt_s, torque_nm=log.torque_nm[:n, :12], torque_limit_nm=torque_limits_nm(params),
                   foot_force_n=signals.foot_normal_force_n[:n], body_mass_kg=log.total_mass_kg,
                   gravity_m_s2=log.gravity_m_s2, rig_moment_nm=log.rig_moment_nm[:n] if log.rig else None,
                   trunk_error_m=trunk_error)


def _spec_dict(spec: BodySpec) -> dict:
    from dataclasses import asdict
    return asdict(spec)


def _phase_summary(signals, index: int) -> dict:
    """Final phase of each foot and whether all its switches are closed."""
    out = {}
    for i, side in enumerate(("left", "right")):
        out[side] = {"phase": PHASE_NAMES[int(signals.phase[index, i])],
                     "switches_closed": [bool(x) for x in signals.switch_closed[index, i]]}
    return out


# ------------------------------------------------------------------ standing
def stand(*, duration_s: float = 3.0, preset_name: str = "wilson", out: Path | None = None,
          runs_root: Path = RUNS_ROOT, params: SimParams | None = None, height_m: float = 1.75,
          mass_kg: float = 75.0) -> RunResult:
    """The standing check: the free biped standing still in its quiet-stance posture.

    A static check of the contact model (Σ N = m g, ZMP over the CoM, the lever rule): by
    default on the thesis's stiff position motor (``SimParams(servo="motor")``). The
    impedance servo holds a rig-held body (its feed-forward and trunk feedback keep the
    trunk on its path while the rig holds its orientation); a free trunk on joint impedance
    alone would need a balance controller for its orientation (measured: it buckles).
    """
    if not (math.isfinite(duration_s) and 1.0 <= duration_s <= 600.0):
        raise InputError(f"--duration {duration_s}: give 1 to 600 s (the analysis uses the last 0.5 s)")
    spec = preset(preset_name, height_m, mass_kg)
    params = params or SimParams(servo="motor")
    urdf = urdf_for(spec, rig=False)
    with Simulator(spec, urdf, rig=False, params=params) as probe:
        q0 = probe.quiet_stance_posture()
        trunk0 = probe.trunk_origin_in_world_m()
    n = int(round(duration_s / params.dt_s))
    tau_ff = feedback = None
    if params.servo == "impedance":  # the impedance servo holds the posture with its static inverse dynamics
        from gaitlab.model.dynamics import BodyModel
        from gaitlab.motion.feedforward import standing_feedforward
        tau0, _, jacobian_t = standing_feedforward(BodyModel(urdf, rig=False), spec, q0, trunk0, params.gravity_m_s2)
        tau_ff = np.tile(tau0, (n, 1))
        trunk_com = trunk0 + np.array([0.0, 0.0, spec.trunk_com_height_m])
        feedback = TrunkFeedback(np.tile(trunk_com, (n, 1)), np.zeros((n, 3)), np.tile(jacobian_t, (n, 1, 1)),
                                 np.asarray(params.trunk_stiffness_n_m, float),
                                 np.asarray(params.trunk_damping_n_s_m, float))
    sim_def = Simulation(lambda: Simulator(spec, urdf, rig=False, params=params), np.tile(q0, (n, 1)),
                         np.zeros((n, 12)), q0, settle_s=0.0, clearance_m=0.0, tau_ff_nm=tau_ff,
                         trunk_feedback=feedback)

    def stand_metrics(log: SimLog, signals) -> dict:
        last = slice(max(0, log.n_filled - int(0.5 / log.dt_s)), log.n_filled)
        weight = log.total_mass_kg * params.gravity_m_s2
        total = signals.total_normal_force_n[last]
        com_xy = signals.com_in_world_m[last, :2]
        zc, zm = signals.zmp_contact_in_world_m[last], signals.zmp_model_in_world_m[last]
        return {"stand": {
            "window_s": [float(log.time_s[last][0]), float(log.time_s[last][-1])],
            "total_normal_force_n": float(np.mean(total)), "weight_n": weight,
            "force_error_pct": float(100 * np.max(np.abs(total - weight)) / weight),
            "zmp_to_com_projection_m": float(np.max(np.linalg.norm(zc - com_xy, axis=1))),
            "model_zmp_to_contact_zmp_m": float(np.max(np.linalg.norm(zm - zc, axis=1))),
            "quiet_stance_lean_deg": math.degrees(float(q0[ACTUATED_JOINTS.index("l_ankle_pitch")])),
            "feet": _phase_summary(signals, log.n_filled - 1),
            "all_switches_closed": bool(np.all(signals.switch_closed[last])),
            "both_feet_flat": bool(np.all(signals.phase[last] == PHASE_F)),
        }}

    config = {"duration_s": duration_s, "trial_source": "quiet-stance posture (constant targets)",
              "sim": params.to_dict(), "posture_rad": q0.tolist(), "urdf": str(urdf)}
    return execute("stand", spec, sim_def, config, out=out, runs_root=runs_root, extra_metrics=stand_metrics)


# ------------------------------------------------------------ experiments 2 and 3
def parse_lock(text: str) -> tuple[str, ...]:
    """Parse ``--lock hip_roll,hip_yaw,ankle_roll`` (joint names without side; both legs)."""
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if not names:
        raise InputError("--lock: give at least one joint, e.g. --lock hip_roll,hip_yaw,ankle_roll")
    unknown = [n for n in names if n not in LEG_JOINTS]
    if unknown:
        raise InputError(f"--lock: unknown joint {unknown[0]!r}; choose from {', '.join(LEG_JOINTS)}")
    return names


def _load_replay_trial(trial_path, strides, duration_s, allow_missing, lowpass_hz, pelvis_compensation, dt_s, *,
                       knee_sign="auto", keep_constant=False):
    from gaitlab.motion import loaders
    from gaitlab.motion.resample import resample
    options = dict(pelvis_compensation=pelvis_compensation, knee_sign=knee_sign, keep_constant=keep_constant)
    if trial_path is None:
        trial = loaders.default_trial(**options)
    else:
        trial = loaders.load_trial(Path(trial_path), allow_missing=allow_missing, **options)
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
    return trial, replay


#: Angles up to this far beyond a joint limit are clipped (and recorded); farther is a bad file (deg).
CLIP_MARGIN_DEG = 30.0


def _clip_to_limits(q: np.ndarray, time_s: np.ndarray | None = None, source: str = "trial") -> tuple[np.ndarray, dict]:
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


#: Retarget modes of a replay: ``stance`` (default; :func:`gaitlab.motion.retarget.retarget`) or
#: ``none`` (the source angles as they are: the thesis's replay).
RETARGET_MODES = ("stance", "none")


def _plan_replay(replay, spec, lock, retarget: str, params: SimParams, urdf: Path, margin: tuple[int, int] = (0, 0)):
    """The plan of a replay (retargeted or not), its feed-forward and the joint targets with the locks.

    ``margin`` (samples before, after): the replay holds that much more than is simulated (a
    looped trial padded with a cycle at each end), so the plan has no ends where it is used.
    """
    from gaitlab.model.dynamics import BodyModel
    from gaitlab.motion.feedforward import feedforward, planned_com
    from gaitlab.motion.retarget import SAGITTAL_LOCKS, RetargetParams, retarget as retarget_trial, source_plan
    model = BodyModel(urdf, rig=True)
    rparams = RetargetParams(contact_stiffness_n_m=params.contact_stiffness_n_m,
                             toe_stiffness_nm_rad=params.toe_stiffness_nm_rad, gravity_m_s2=params.gravity_m_s2)
    sagittal = bool(lock) and set(lock) == set(SAGITTAL_LOCKS)
    if retarget == "stance":
        plan = retarget_trial(replay, spec, model.body_mass_kg,
                              lambda q, toe, trunk: planned_com(model, q, toe, trunk), params=rparams,
                              sagittal=sagittal)
    else:
        plan = source_plan(replay, spec, params=rparams)
    locked = [f"{s}_{j}" for s in ("l", "r") for j in lock]
    if locked and not sagittal:  # the plan's feet were not made for these locks: zero them afterwards
        from dataclasses import replace
        q = plan.q_rad.copy()
        q[:, [ACTUATED_JOINTS.index(j) for j in locked]] = 0.0
        plan = replace(plan, q_rad=q, report={**plan.report, "locks_applied_after_planning": locked})
    ff = feedforward(plan, spec, model, contact_stiffness_n_m=params.contact_stiffness_n_m,
                     toe_stiffness_nm_rad=params.toe_stiffness_nm_rad, gravity_m_s2=params.gravity_m_s2)
    if margin != (0, 0):  # cut after the feed-forward: its smoothing and derivatives end in the margin
        stop = len(plan.time_s) - margin[1]
        plan, ff = plan.window(margin[0], stop), ff.window(margin[0], stop)
    return plan, ff, model, locked


def _replay(experiment: str, lock: tuple[str, ...], *, trial_path=None, strides=None, duration_s=None,
            allow_missing=False, lowpass_hz=None, pelvis_compensation=None, knee_sign="auto",
            keep_constant=False, preset_name="wilson",
            out=None, runs_root=RUNS_ROOT, params: SimParams | None = None, run_dir: RunDir | None = None,
            settle_s: float = 1.0, retarget: str | None = "stance", height_m: float = 1.75,
            mass_kg: float = 75.0) -> RunResult:
    params = params or SimParams()
    spec = preset(preset_name, height_m, mass_kg)
    retarget = retarget or "none"
    if retarget not in RETARGET_MODES:
        raise InputError(f"--retarget {retarget!r}: choose one of {', '.join(RETARGET_MODES)}")
    trial, replay = _load_replay_trial(trial_path, strides, duration_s, allow_missing, lowpass_hz,
                                       pelvis_compensation, params.dt_s, knee_sign=knee_sign,
                                       keep_constant=keep_constant)
    urdf = urdf_for(spec, rig=True)
    # the source's angles are checked (and clipped within CLIP_MARGIN_DEG) before they are planned with
    source_q, clipped = _clip_to_limits(replay.angles_rad, replay.time_s, trial.source)
    if clipped:
        from dataclasses import replace as _replace
        replay = _replace(replay, angles_rad=source_q)
    planned, margin = replay, (0, 0)
    if trial.cyclic:  # a looped trial is planned with one more cycle at each end: no plan edges in the run
        from gaitlab.motion.resample import resample
        cycle = int(round(trial.period_s / params.dt_s))
        planned = resample(trial, params.dt_s, duration_s=replay.duration_s + 2 * cycle * params.dt_s,
                           lowpass_hz=lowpass_hz)
        planned = _replace_angles(planned, _clip_to_limits(planned.angles_rad, planned.time_s, trial.source)[0])
        margin = (cycle, len(planned.time_s) - cycle - len(replay.time_s))
    plan, ff, model, locked = _plan_replay(planned, spec, lock, retarget, params, urdf, margin)
    q = _clip_to_limits(plan.q_rad, replay.time_s, f"{trial.source} (retargeted)")[0]
    qd = ff.qd_rad_s.copy()
    if locked:
        qd[:, [ACTUATED_JOINTS.index(j) for j in locked]] = 0.0
    impedance = params.servo == "impedance"
    feedback = None
    if impedance and np.any(np.asarray(params.trunk_stiffness_n_m) > 0):
        feedback = TrunkFeedback(ff.trunk_com_in_world_m, ff.trunk_com_velocity_in_world_m_s,
                                 ff.trunk_force_jacobian_t, np.asarray(params.trunk_stiffness_n_m, float),
                                 np.asarray(params.trunk_damping_n_s_m, float))
    sim_def = Simulation(lambda: Simulator(spec, urdf, rig=True, params=params), q, qd, q[0], settle_s=settle_s,
                         tau_ff_nm=ff.tau_nm if impedance else None, trunk_feedback=feedback,
                         trunk_start_m=plan.trunk_position_in_world_m[0],
                         trunk_velocity_start_m_s=ff.trunk_velocity_in_world_m_s[0])
    time_offset_s = float(trial.meta.get("time_offset_s", 0.0))
    config = {"trial": {"source": trial.source, "path": str(trial_path) if trial_path else None,
                        "strides": strides, "duration_s": duration_s, "allow_missing": allow_missing,
                        "lowpass_hz": lowpass_hz, "keep_constant": keep_constant,
                        # the option as given and what the loader applied (from the trial's meta)
                        "pelvis_compensation": {
                            "option": "auto" if pelvis_compensation is None else pelvis_compensation,
                            "applied": trial.meta.get("pelvis_compensation"),
                            "source": trial.meta.get("pelvis_compensation_source"),
                            "note": trial.meta.get("pelvis_compensation_note")},
                        "knee_sign": {"option": "auto" if knee_sign is None else knee_sign,
                                      "applied": trial.meta.get("knee_angle_sign"),
                                      "source": trial.meta.get("knee_angle_sign_source"),
                                      "note": trial.meta.get("knee_angle_sign_note")},
                        "retarget": retarget, "meta": _json_meta(trial.meta)},
              "retarget": _json_meta(plan.report.get("params", {})) or None,
              "servo": params.servo, "locked_joints": locked, "sim": params.to_dict(), "urdf": str(urdf)}

    def replay_metrics(log: SimLog, signals) -> dict:
        n = log.n_filled
        plan_force = ff.foot_force_in_world_n[:n, :, 2]
        sim_force = signals.foot_normal_force_n[:n]
        trunk = log.link_frame_position_in_world_m[:n, 0]
        tracking = {
            "vgrf_correlation_with_plan": [_corr(sim_force[:, i], plan_force[:, i]) for i in range(2)],
            "trunk_rms_m": np.sqrt(np.mean((trunk - plan.trunk_position_in_world_m[:n]) ** 2, axis=0)).tolist(),
            "joint_rms_deg": {j: float(np.degrees(np.sqrt(np.mean((log.q_rad[:n, c] - q[:n, c]) ** 2))))
                              for c, j in enumerate(ACTUATED_JOINTS)},
            "plan_peak_vertical_force_bw": float(ff.foot_force_in_world_n[:, :, 2].sum(axis=1).max()
                                                 / (model.body_mass_kg * params.gravity_m_s2)),
            "plan_rig_force_rms_n": np.sqrt(np.mean(ff.rig_force_n ** 2, axis=0)).tolist(),
            "feedforward_peak_abs_nm": dict(zip(ACTUATED_JOINTS, np.abs(ff.tau_nm).max(axis=0).tolist())),
        }
        return {"trial": {"source": trial.source, "duration_s": replay.duration_s, "cyclic": trial.cyclic,
                          "time_offset_s": time_offset_s,
                          "pelvis_compensation": trial.meta.get("pelvis_compensation"),
                          "knee_angle_sign": trial.meta.get("knee_angle_sign"),
                          "filled_with_zeros": trial.meta.get("filled_with_zeros", []),
                          "constant_columns_zeroed": trial.meta.get("constant_columns_zeroed", {}),
                          "warnings": trial.meta.get("warnings", []),
                          "fraction_clipped_to_joint_limits": clipped},
                "retarget": _json_meta({k: v for k, v in plan.report.items() if k != "params"}),
                "plan_tracking": tracking,
                "servo": params.servo, "constraints": {"locked_joints": locked}}

    def columns(log: SimLog) -> dict:
        log.meta["trial_time_offset_s"] = time_offset_s
        return {f"plan_normal_force_{s}_n": ff.foot_force_in_world_n[:, k, 2] for k, s in enumerate(("l", "r"))}

    return execute(experiment, spec, sim_def, config, out=out, runs_root=runs_root, extra_metrics=replay_metrics,
                   run_dir=run_dir, skip_s=REPLAY_SKIP_S, extra_columns=columns, params=params,
                   trunk_plan_m=plan.trunk_position_in_world_m if feedback is not None else None)


def _replace_angles(trial, angles_rad: np.ndarray):
    from dataclasses import replace
    return replace(trial, angles_rad=angles_rad)


def _corr(a: np.ndarray, b: np.ndarray) -> float | None:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return None
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def _json_meta(meta: dict) -> dict:
    """The trial's metadata without its long arrays (those stay in the trial)."""
    out = {}
    for k, v in meta.items():
        if isinstance(v, np.ndarray):
            if v.size <= 16:
                out[k] = v.tolist()
        else:
            out[k] = v
    return out


def experiment_2(**kwargs) -> RunResult:
    """Experiment 2: replay the trial's joint angles on the trunk rig (thesis §3.2)."""
    return _replay("experiment-2", (), **kwargs)


def experiment_3(lock: tuple[str, ...] = DEFAULT_LOCK, *, out=None, runs_root=RUNS_ROOT, **kwargs) -> RunResult:
    """Experiment 3: the same replay with ``lock`` held at zero, run with experiment 2 and compared.

    The experiment-2 baseline on the same trial is a complete run directory of its own
    inside this one (``baseline-experiment-2/``); ``comparison.json``, ``comparison.md``
    and the overlay figures compare the two metric by metric.
    """
    lock = tuple(lock)
    if not lock or any(j not in LEG_JOINTS for j in lock):
        raise InputError(f"lock {lock!r}: give joints from {', '.join(LEG_JOINTS)}")
    trial_keys = ("trial_path", "strides", "duration_s", "allow_missing", "lowpass_hz", "pelvis_compensation")
    _load_replay_trial(*(kwargs.get(k, d) for k, d in zip(trial_keys, (None, None, None, False, None, None))),
                       (kwargs.get("params") or SimParams()).dt_s, knee_sign=kwargs.get("knee_sign", "auto"),
                       keep_constant=kwargs.get("keep_constant", False))  # bad input fails before any run dir exists
    run = RunDir.create(runs_root, "experiment-3", out)
    try:
        baseline = _replay("experiment-2", (), out=run.root / "baseline-experiment-2", **kwargs)
    except BaseException as exc:
        run.finish("interrupted" if isinstance(exc, KeyboardInterrupt) else "error",
                   {"experiment": "experiment-3", "error": f"the experiment-2 baseline failed: {exc}"})
        raise
    if baseline.status == "interrupted":
        run.finish("interrupted", {"experiment": "experiment-3", "stopped": {
            "reason": "interrupted during the experiment-2 baseline", "baseline": str(baseline.run_dir)}})
        return RunResult(run.root, "interrupted", {"experiment": "experiment-3"}, extra={"baseline": baseline})
    result = _replay("experiment-3", lock, run_dir=run, **kwargs)
    if baseline.log is not None and result.log is not None:
        comparison = compare_metrics(baseline.metrics, result.metrics)
        from gaitlab.output.rundir import write_json_atomic
        write_json_atomic(result.run_dir / "comparison.json", {
            "baseline": str(baseline.run_dir), "locked_joints": list(lock), "metrics": comparison})
        (result.run_dir / "comparison.md").write_text(comparison_table(comparison, lock))
        figures.comparison_overlay({"experiment 2 (free)": (baseline.log, baseline.signals),
                                    f"experiment 3 (locked: {', '.join(lock)})": (result.log, result.signals)},
                                   result.run_dir)
    result.extra["baseline"] = baseline
    return result


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_flatten(v, key))
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        for x in v) and len(v) <= 3:
            for axis, x in zip("xyz", v):
                out[f"{key}.{axis}"] = x
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = v
    return out


COMPARED = ("gait.", "zmp.", "cog.", "rig.", "slip.", "torque.")


def compare_metrics(baseline: dict, locked: dict) -> dict:
    """Metric by metric: ``{key: {"experiment_2", "experiment_3", "difference"}}`` (3 minus 2)."""
    a, b = _flatten(baseline), _flatten(locked)
    out = {}
    for key in sorted(set(a) & set(b)):
        if not key.startswith(COMPARED):
            continue
        va, vb = a[key], b[key]
        diff = None if va is None or vb is None else vb - va
        out[key] = {"experiment_2": va, "experiment_3": vb, "difference": diff}
    return out


def comparison_table(comparison: dict, lock) -> str:
    """A Markdown table of :func:`compare_metrics`."""
    def fmt(x):
        return "—" if x is None else f"{x:.4g}"
    lines = [f"# Experiment 3 (locked: {', '.join(lock)}) against experiment 2", "",
             "| metric | experiment 2 | experiment 3 | difference (3 − 2) |", "|---|---:|---:|---:|"]
    for key, row in comparison.items():
        lines.append(f"| {key} | {fmt(row['experiment_2'])} | {fmt(row['experiment_3'])} | {fmt(row['difference'])} |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ experiment 1
#: Experiment 1's default walk: 20 steps of 0.3 m every 0.5 s (0.6 m/s, 120 steps/min).
WALK_STEPS = 20
WALK_STEP_LENGTH_M = 0.3
WALK_STEP_PERIOD_S = 0.5
#: The walk's stabilizer (:class:`gaitlab.sim.BalanceFeedback`): DCM tracking at this rate, 1/s
#: (horizontal CoM gains from :func:`gaitlab.sim.dcm_gains`) ...
BALANCE_DCM_RATE_PER_S = 2.0
#: ... the CoM height held by the legs' own impedance plus this, N/m and N·s/m (1e4 left the trunk
#: 1.8 mm low in every double support, so the swing heel met the ground 15–30 ms early) ...
BALANCE_VERTICAL_STIFFNESS_N_M = 5.0e4
BALANCE_VERTICAL_DAMPING_N_S_M = 3.0e3
#: ... and the trunk's orientation (roll, pitch, yaw), N·m/rad and N·m·s/rad.
BALANCE_ORIENTATION_STIFFNESS_NM_RAD = (1500.0, 1500.0, 300.0)
BALANCE_ORIENTATION_DAMPING_NM_S_RAD = (150.0, 150.0, 30.0)


def walk_balance(plan, ff, body_mass_kg: float, gravity_m_s2: float):
    """The walk's :class:`gaitlab.sim.BalanceFeedback` (gains above) on the feed-forward's plan."""
    from gaitlab.sim import BalanceFeedback, dcm_gains
    n = len(plan.time_s)
    k_xy, d_xy = dcm_gains(body_mass_kg, float(plan.parameters["com_height_m"]), BALANCE_DCM_RATE_PER_S, gravity_m_s2)
    return BalanceFeedback(
        com_in_world_m=ff.com_in_world_m, com_velocity_in_world_m_s=ff.com_velocity_in_world_m_s,
        trunk_quaternion_xyzw=np.tile(plan.initial_trunk_quaternion_xyzw, (n, 1)),
        trunk_angular_velocity_rad_s=np.zeros((n, 3)), wrench_jacobian_t=ff.wrench_jacobian_t,
        com_stiffness_n_m=np.array([k_xy, k_xy, BALANCE_VERTICAL_STIFFNESS_N_M]),
        com_damping_n_s_m=np.array([d_xy, d_xy, BALANCE_VERTICAL_DAMPING_N_S_M]),
        orientation_stiffness_nm_rad=np.array(BALANCE_ORIENTATION_STIFFNESS_NM_RAD),
        orientation_damping_nm_s_rad=np.array(BALANCE_ORIENTATION_DAMPING_NM_S_RAD))


def experiment_1(*, steps: int = WALK_STEPS, step_length_m: float | None = None, step_period_s: float | None = None,
                 pattern: str = "preview", preset_name: str = "wilson", out=None, runs_root=RUNS_ROOT,
                 params: SimParams | None = None, settle_s: float = 0.3, height_m: float = 1.75,
                 mass_kg: float = 75.0, balance: bool = True, push=None) -> RunResult:
    """Experiment 1: a walking pattern (preview control or the thesis's 3D-LIPM) through the closed-form
    IK on the free biped (§3.1).

    On the impedance servo (default) the joints get the plan's inverse dynamics under its own
    contact forces (:func:`gaitlab.motion.feedforward.walk_feedforward`) and the stabilizer
    :func:`walk_balance` (``balance=False`` leaves it out); the plan's stand phase is the
    settling (the body starts in the plan's first posture, its feet sunk as planned). On the
    motor servo (``SimParams(servo="motor")``) the thesis's stiff position motor tracks the
    angles alone, settling ``settle_s`` first. ``push`` = (time s, duration s, force (3,) N)
    pushes the trunk (a disturbance for the stabilizer's tests).
    """
    from gaitlab.motion.walk import plan_walk, steady_stride_window_s
    params = params or SimParams()
    spec = preset(preset_name, height_m, mass_kg)
    step_length_m = WALK_STEP_LENGTH_M if step_length_m is None else step_length_m
    step_period_s = WALK_STEP_PERIOD_S if step_period_s is None else step_period_s
    walk_options = dict(pattern=pattern, steps=steps, dt_s=params.dt_s, step_length_m=step_length_m,
                        step_period_s=step_period_s, contact_stiffness_n_m=params.contact_stiffness_n_m,
                        toe_stiffness_nm_rad=params.toe_stiffness_nm_rad)
    plan = plan_walk(spec, **walk_options)
    urdf = urdf_for(spec, rig=False)
    ff = None
    make = lambda: Simulator(spec, urdf, rig=False, params=params)  # noqa: E731
    if push is not None:
        make = lambda: _PushedSimulator(spec, urdf, rig=False, params=params, push=push)  # noqa: E731
    if params.servo == "impedance":
        from gaitlab.model.dynamics import BodyModel
        from gaitlab.motion.feedforward import walk_feedforward
        model = BodyModel(urdf, rig=False)
        ff = walk_feedforward(plan, model, gravity_m_s2=params.gravity_m_s2)
        # the limbs' angular momentum: the CoM pattern moved so the multibody ZMP follows the planner's
        plan = plan_walk(spec, zmp_correction_m=ff.multibody_zmp_shift_m, **walk_options)
        ff = walk_feedforward(plan, model, gravity_m_s2=params.gravity_m_s2)
        feedback = walk_balance(plan, ff, model.body_mass_kg, params.gravity_m_s2) if balance else None
        sim_def = Simulation(make, plan.q_rad, plan.qd_rad_s, plan.q_rad[0], settle_s=0.0, tau_ff_nm=ff.tau_nm,
                             trunk_feedback=feedback, trunk_start_m=plan.trunk_position_in_world_m[0],
                             trunk_velocity_start_m_s=np.zeros(3))
    else:
        sim_def = Simulation(make, plan.q_rad, plan.qd_rad_s, plan.q_rad[0], settle_s=settle_s, clearance_m=0.0,
                             trunk_xy_m=tuple(plan.initial_trunk_position_in_world_m[:2]))
    config = {"pattern": pattern, "plan": plan.parameters, "sim": params.to_dict(), "urdf": str(urdf),
              "balance": _balance_config(plan, params, spec.total_mass_kg()) if ff is not None and balance else None,
              "push": None if push is None else {"time_s": push[0], "duration_s": push[1],
                                                 "force_n": list(map(float, push[2]))}}
    result = execute("experiment-1", spec, sim_def, config, out=out, runs_root=runs_root,
                   extra_metrics=lambda log, signals: walk_metrics(spec, plan, urdf, log, signals, ff),
                   extra_states=lambda log: _plan_states(plan, log.n_filled),
                   extra_figures=lambda folder, log, signals: _walk_figures(folder, plan, log, signals, ff),
                   stride_window_s=steady_stride_window_s(plan), params=params)  # launch and stop strides left out
    result.extra.update(plan=plan, plan_com=plan.com_plan_in_world_m, feedforward=ff)
    return result


def _balance_config(plan, params: SimParams, body_mass_kg: float) -> dict:
    from gaitlab.sim import dcm_gains
    k_xy, d_xy = dcm_gains(body_mass_kg, float(plan.parameters["com_height_m"]), BALANCE_DCM_RATE_PER_S,
                           params.gravity_m_s2)
    return {"method": "DCM tracking + trunk orientation PD, a wrench about the CoM through the stance legs' "
                      "spatial Jacobians at their CoPs, split by load share",
            "dcm_rate_per_s": BALANCE_DCM_RATE_PER_S,
            "com_stiffness_xy_n_m": k_xy, "com_damping_xy_n_s_m": d_xy, "vertical_stiffness_n_m": BALANCE_VERTICAL_STIFFNESS_N_M,
            "vertical_damping_n_s_m": BALANCE_VERTICAL_DAMPING_N_S_M,
            "orientation_stiffness_nm_rad": list(BALANCE_ORIENTATION_STIFFNESS_NM_RAD),
            "orientation_damping_nm_s_rad": list(BALANCE_ORIENTATION_DAMPING_NM_S_RAD),
            "com_height_m": float(plan.parameters["com_height_m"])}


class _PushedSimulator(Simulator):
    """A :class:`Simulator` whose trunk is pushed by ``push`` = (start s, duration s, force (3,) N), world frame,
    at the trunk's CoM, counted from the first step of :meth:`run`."""

    def __init__(self, *args, push, **kwargs):
        super().__init__(*args, **kwargs)
        self._push = (float(push[0]), float(push[1]), np.asarray(push[2], float))
        self._step = None

    def run(self, *args, **kwargs):
        self._step = 0
        try:
            return super().run(*args, **kwargs)
        finally:
            self._step = None

    def _command(self, *args, **kwargs):
        if self._step is not None:
            start, duration, force = self._push
            t = self._step * self.params.dt_s
            if start <= t < start + duration:
                self.apply_trunk_force(force)
            self._step += 1
        return super()._command(*args, **kwargs)


def _plan_states(plan, n: int) -> dict:
    support = np.array(["double", "left", "right"])[plan.support[:n] + 1]
    return {"plan_support_foot": support, "plan_phase": np.asarray(plan.phase[:n])}


def _walk_figures(folder: Path, plan, log: SimLog, signals, ff=None) -> list:
    try:
        from gaitlab.output import walk_figures
    except ImportError:
        return []
    return walk_figures.write_walk_figures(folder, plan, log, signals,
                                           None if ff is None else ff.zmp_in_world_m)


#: Touch-down window for the touch-down torque peaks: from this long before a planned touch-down ...
TOUCHDOWN_BEFORE_S = 0.01
#: ... to this long after it, s.
TOUCHDOWN_AFTER_S = 0.06


def _rms_distance(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float | None:
    ok = mask & np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    return float(np.sqrt(np.mean(np.sum((a[ok] - b[ok]) ** 2, axis=1)))) if ok.any() else None


def touchdown_torque_ratios(plan, torque_nm: np.ndarray, dt_s: float, window_s: tuple[float, float]) -> dict:
    """Per leg joint: the largest |τ| within touch-down windows over the largest |τ| in the rest of stance.

    For each planned touch-down inside ``window_s`` (s) the landing leg's torques from
    TOUCHDOWN_BEFORE_S before to TOUCHDOWN_AFTER_S after it; stance is the leg's planned
    stance (``plan.feet.stance``, or not swinging) outside those windows. Returns
    ``{joint: ratio}`` over LEG_JOINTS (both legs pooled) and ``"max"``; N·m / N·m.
    """
    n = len(torque_nm)
    t = np.arange(n) * dt_s
    in_window = (t >= window_s[0]) & (t <= window_s[1])
    stance = plan.feet.stance[:n] if plan.feet is not None else np.ones((n, 2), bool)
    if plan.feet is None:
        for sw in plan.swings:
            stance[(t > sw.start_s) & (t < sw.end_s), sw.side] = False
    touch = np.zeros((n, 2), bool)
    for sw in plan.swings:
        if window_s[0] <= sw.end_s <= window_s[1]:
            touch[(t >= sw.end_s - TOUCHDOWN_BEFORE_S) & (t <= sw.end_s + TOUCHDOWN_AFTER_S), sw.side] = True
    out = {}
    for j, joint in enumerate(LEG_JOINTS):
        peaks_td, peaks_st = [0.0], [0.0]
        for k in range(2):
            tau = np.abs(torque_nm[:, 6 * k + j])
            if np.any(touch[:, k]):
                peaks_td.append(float(np.nanmax(tau[touch[:, k]])))
            rest = stance[:, k] & ~touch[:, k] & in_window
            if np.any(rest):
                peaks_st.append(float(np.nanmax(tau[rest])))
        out[joint] = max(peaks_td) / max(max(peaks_st), 1e-9)
    out["max"] = max(out.values())
    return out


def walk_metrics(spec: BodySpec, plan, urdf: Path, log: SimLog, signals, ff=None) -> dict:
    """Experiment 1's own metrics: steps completed, fall, IK against the URDF, tracking of the plan.

    ZMP against the plan: the measured (contact) ZMP against the plan's ZMP (where the
    feed-forward puts the plan's ground force: its multibody ZMP; without a feed-forward the
    point-mass ZMP of the CoM plan), RMS over the
    whole run, over the walk (single and double support phases of the plan), and over its
    single and its (walking) double support separately; and against the planner's reference.
    """
    from gaitlab.motion.walk import steady_stride_window_s
    from gaitlab.sim import forward_kinematics
    n = log.n_filled
    # Touch-downs planned: the support switching to a foot; completed when the run got past them.
    support = plan.support
    touchdowns = np.flatnonzero((support[1:] >= 0) & (support[1:] != support[:-1])) + 1
    steps_completed = int(np.sum(touchdowns < n))
    trunk_z = log.link_frame_position_in_world_m[:n, 0, 2]
    fell = bool(np.any(trunk_z < 0.7 * plan.initial_trunk_position_in_world_m[2]))
    # IK against PyBullet's kinematics of the URDF, every 10 ms of the plan.
    rows = np.arange(0, len(plan.q_rad), 10)
    fk = forward_kinematics(urdf, plan.q_rad[rows], trunk_origin_in_world_m=plan.trunk_position_in_world_m[rows])
    errors = []
    for i, link in enumerate(("l_foot", "r_foot")):
        if plan.feet is not None:
            planned_ankle = plan.feet.ankle_in_world_m[rows, i]
        else:  # flat feet: the ankle is above the sole point
            planned_ankle = plan.foot_position_in_world_m[rows, i] + np.array([0.0, 0.0, spec.ankle_height_m])
        errors.append(np.linalg.norm(fk[link][0] - planned_ankle, axis=1))
    ik_error = float(np.max(errors))
    com, plan_com = signals.com_in_world_m[:n], plan.com_plan_in_world_m[:n]
    zmp, ref = signals.zmp_contact_in_world_m[:n], plan.zmp_reference_in_world_m[:n]
    planned = (ff.zmp_in_world_m if ff is not None else plan.zmp_plan_in_world_m)[:n]
    everywhere = np.ones(n, bool)
    phase = np.asarray(plan.phase[:n]).astype(str)
    single = np.char.startswith(phase, "single_")
    double = phase == "double"
    walking = single | double
    y = com[walking, 1] if walking.any() else com[:, 1]
    window = steady_stride_window_s(plan)
    t = log.time_s[:n]
    steady = (t >= window[0]) & (t <= window[1])
    speed = None
    if steady.sum() > 2:
        speed = float((com[steady][-1, 0] - com[steady][0, 0]) / (t[steady][-1] - t[steady][0]))
    out = {
        "pattern": plan.pattern, "feet": plan.parameters.get("feet", "flat"),
        "steps_planned": int(len(touchdowns)), "steps_completed": steps_completed,
        "fell": fell, "ik_fk_max_error_m": ik_error,
        "com_tracking_rms_m": float(np.sqrt(np.mean(np.sum((com - plan_com) ** 2, axis=1)))),
        "com_tracking_rms_xy_m": [float(np.sqrt(np.mean((com[:, a] - plan_com[:, a]) ** 2))) for a in (0, 1)],
        "zmp_vs_plan_rms_m": _rms_distance(zmp, planned, everywhere),
        "zmp_vs_plan_walking_rms_m": _rms_distance(zmp, planned, walking),
        "zmp_vs_plan_single_support_rms_m": _rms_distance(zmp, planned, single),
        "zmp_vs_plan_double_support_rms_m": _rms_distance(zmp, planned, double),
        "zmp_vs_reference_rms_m": _rms_distance(zmp, ref, everywhere),
        "lateral_cog_amplitude_m": float((np.max(y) - np.min(y)) / 2) if len(y) else None,
        "plan_com_residual_m": float(plan.com_residual_m),
        "forward_speed_m_s": speed, "planned_forward_speed_m_s": float(
            plan.parameters["step_length_m"] / plan.parameters["step_period_s"]),
    }
    if np.all(np.isfinite(log.torque_nm[:n, :12])):
        out["touchdown_torque_ratio"] = touchdown_torque_ratios(plan, log.torque_nm[:n, :12], log.dt_s, window)
    if ff is not None:
        weight = float(log.total_mass_kg * log.gravity_m_s2)
        out["plan_peak_vertical_force_bw"] = float(ff.foot_force_in_world_n[:, :, 2].sum(axis=1).max() / weight)
        out["plan_residual_moment_rms_nm"] = np.sqrt(np.mean(ff.base_residual[:, 3:] ** 2, axis=0)).tolist()
        out["feedforward_peak_abs_nm"] = dict(zip(ACTUATED_JOINTS, np.abs(ff.tau_nm).max(axis=0).tolist()))
    return {"walk": out}
