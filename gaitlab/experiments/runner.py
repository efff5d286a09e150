"""The runner every run goes through: run directory, simulation, analysis, outputs.

:func:`execute` makes a fresh run directory (never overwritten; or adopts the one
:func:`gaitlab.experiments.lifecycle.run_claim` made when the run started), writes
``config.json`` first, simulates (stage ``simulate``, the steps on the run's progress bar),
then analyses and writes: the simulated data first — the signals, ``signals.parquet`` and the
``.rrd`` recording, each atomically, with SIGINT/SIGTERM deferred until both are on disk
(:func:`~gaitlab.experiments.interrupts.deferred_interrupts`) — while the figures are drawn in a
forked worker (:mod:`gaitlab.output.background`), then ``metrics.json`` last (with its status)
once every output is written. A fault (fell, diverged, tracking_lost), an interruption or an
error still leaves a complete, honest run directory: what was simulated is analysed and
recorded, and the status says why it stopped and in which stage (``stopped.stage``). An OS
error while writing (a full disk, no permission) finishes the run ``error`` with the cause
and is raised as one line (:class:`~gaitlab.experiments.lifecycle.RunOSError`, exit 2).
Before the first step the run's memory is estimated and a run too large for the machine is
refused (:func:`~gaitlab.experiments.lifecycle.check_run_size`). :func:`urdf_for` gives the
URDF of a body (the committed file or a cached generated one). The analysis, the table (pandas, pyarrow), the
recording (rerun) and the figures (matplotlib) are imported after the loop, not before the first step.
"""

from __future__ import annotations

import hashlib
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from gaitlab import __version__
from gaitlab.errors import GaitlabError
from gaitlab.experiments import lifecycle
from gaitlab.experiments.interrupts import deferred_interrupts, interrupted_stage
from gaitlab.jsonable import to_jsonable
from gaitlab.model import BodySpec, preset, urdf_text, write_urdf
from gaitlab.output.background import Background
from gaitlab.output.rundir import RunDir, Stage
from gaitlab.sim.feedback import Feedback
from gaitlab.sim.params import FaultLimits, SimParams, TrunkPush
from gaitlab.sim.simlog import SimLog
from gaitlab.sim.simulator import Simulator

REPO_ROOT = Path(__file__).resolve().parents[2]
URDF_DIR = REPO_ROOT / "urdf"
RUNS_ROOT = Path("runs")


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
    #: the servo's feedback law (:class:`gaitlab.sim.feedback.Feedback`), and a push on the trunk (a disturbance)
    feedback: Feedback | None = None
    push: TrunkPush | None = None
    #: Planned trunk origin at the first step (m): the body is placed there and held while its
    #: feet settle under the planned loads, then released with the plan's velocities.
    trunk_start_m: np.ndarray | None = None
    trunk_velocity_start_m_s: np.ndarray | None = None


def urdf_for(spec: BodySpec, rig: bool) -> Path:
    """The URDF of ``spec``: the committed file for the default preset, else one generated into
    ``.gaitlab-cache/`` in the working directory, named by the body's name and a hash of its text
    (two bodies of one name run side by side never load each other's)."""
    name = "wilson_rig.urdf" if rig else "wilson.urdf"
    if spec == preset("wilson") and (URDF_DIR / name).is_file():
        return URDF_DIR / name
    digest = hashlib.sha1(urdf_text(spec, rig).encode()).hexdigest()[:12]
    path = Path(".gaitlab-cache") / f"{spec.name}{'_rig' if rig else ''}-{digest}.urdf"
    return path if path.is_file() else write_urdf(spec, path, rig=rig)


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
        update = lifecycle.progress(len(sim_def.q_target_rad), label)
        log, outcome = sim.run(sim_def.q_target_rad, sim_def.qd_target_rad_s, sim_def.tau_ff_nm,
                               feedback=sim_def.feedback, push=sim_def.push, limits=sim_def.limits,
                               progress=update)
        update(log.n_filled)
    return log, outcome, {"spawn_trunk_height_m": height, "settle_s": sim_def.settle_s}


def execute(experiment: str, spec: BodySpec, sim_def: Simulation, config: dict, *,
            out: Path | None = None, runs_root: Path = RUNS_ROOT,
            extra_metrics: Callable[[SimLog, object], dict] | None = None,
            extra_states: Callable[[SimLog], dict] | None = None,
            extra_figures: Callable[[Path, SimLog, object], list] | None = None,
            run_dir: RunDir | None = None, skip_s: float = 0.0,
            stride_window_s: tuple[float, float] | None = None,
            extra_columns: Callable[[SimLog], dict] | None = None, params: SimParams | None = None,
            trunk_plan_m: np.ndarray | None = None, options=None, body_source: dict | None = None,
            planned_activity: str | None = None,
            before_finish: Callable[[RunResult], None] | None = None) -> RunResult:
    """Run one simulation into its own run directory and analyse it.

    ``extra_metrics(log, signals)`` adds experiment-specific keys; ``extra_states(log)``
    adds state lanes to the recording; ``extra_figures(dir, log, signals)`` more PNGs.
    ``skip_s`` excludes the run's first seconds from the gait metrics (start transient);
    ``stride_window_s`` (s from the start) keeps only the strides inside it
    (:func:`gaitlab.analysis.common_metrics`). ``options`` (the kind's options object) is recorded whole in
    config.json (``options``); its ``analysis`` (:class:`AnalysisParams`, None: the defaults) sets the analysis.
    ``planned_activity`` (``"walking"``/``"running"``, a replay's): the quality block judges the run by it.
    ``before_finish(result)`` writes more outputs once every other one is written, before metrics.json
    (experiment 3's comparison): the run is complete only with them.
    """
    run = run_dir or RunDir.create(runs_root, experiment, out)
    with lifecycle.holding(run):
        return _execute(run, experiment, spec, sim_def, config, extra_metrics=extra_metrics,
                        extra_states=extra_states, extra_figures=extra_figures, skip_s=skip_s,
                        stride_window_s=stride_window_s, extra_columns=extra_columns, params=params,
                        trunk_plan_m=trunk_plan_m, options=options, body_source=body_source,
                        planned_activity=planned_activity, before_finish=before_finish)


def _execute(run: RunDir, experiment: str, spec: BodySpec, sim_def: Simulation, config: dict, *, extra_metrics,
             extra_states, extra_figures, skip_s, stride_window_s, extra_columns, params, trunk_plan_m, options,
             body_source, planned_activity, before_finish) -> RunResult:
    config = {"experiment": experiment, "gaitlab_version": __version__, "body": asdict(spec),
              "body_source": body_source, **config}
    if options is not None:
        config["options"] = to_jsonable(options)
    analysis = getattr(options, "analysis", None)
    metrics: dict = {"experiment": experiment, "model": {"name": spec.name, "mass_kg": spec.total_mass_kg(), "dof": 14,
                                                         "source": (body_source or {}).get("kind", "preset")}}
    status = "error"
    log = signals = None
    outputs = _Outputs(run)
    try:
        run.write_json("config.json", config)
        lifecycle.check_run_size(len(sim_def.q_target_rad), experiment, dt_s=(params or SimParams()).dt_s)
        lifecycle.stage(Stage.SIMULATE)
        t0 = time.perf_counter()
        try:
            log, outcome, settle = _simulate(sim_def, experiment)
        except KeyboardInterrupt as exc:  # before the loop: the simulator catches it inside
            name = lifecycle.signal_name(exc)
            metrics["stopped"] = {"reason": f"interrupted ({name}) before the simulation started (spawning or "
                                            "settling)", "stage": Stage.SIMULATE.value, "signal": name}
            run.finish("interrupted", metrics)
            return RunResult(run.root, "interrupted", metrics)
        status = outcome["status"]
        sim_wall = outcome["wall_s"]
        metrics["sim"] = {"dt_s": log.dt_s, "steps": log.n_filled, "steps_planned": len(sim_def.q_target_rad),
                          "wall_s": sim_wall, "realtime_factor": log.n_filled * log.dt_s / max(sim_wall, 1e-9),
                          **settle, "max_penetration_m": log.meta.get("max_penetration_m")}
        if status != "ok":
            metrics["stopped"] = {"reason": outcome["reason"], "step": outcome["step"], "time_s": outcome["time_s"]}
            if status == "interrupted":
                metrics["stopped"].update(stage=Stage.SIMULATE.value, signal=_signal_in(outcome["reason"]))
        if log.n_filled >= 2:
            t_an = time.perf_counter()
            with deferred_interrupts():  # the simulated data reach the disk whatever arrives meanwhile
                lifecycle.stage(Stage.ANALYSE)
                from gaitlab.analysis.metrics import common_metrics, compute_signals
                from gaitlab.output import figures  # before the figure worker is forked: it inherits matplotlib
                from gaitlab.output.record import write_recording
                from gaitlab.output.table import write_signals_table  # pandas, pyarrow: after the loop
                signals = compute_signals(log, analysis)
                lifecycle.stage(Stage.WRITE)
                # the worker's figures (and the kind's own) vs this process' table, recording and other figures
                worker_figures, own_figures = figures.split_figures(log.n_filled)
                outputs.figures = Background(lambda: _figures(run.root, log, signals, spec, worker_figures,
                                                              extra_figures))
                extra = extra_columns(log) if extra_columns is not None else None
                write_signals_table(run.path("signals.parquet"), log, signals, extra=extra)
                states = extra_states(log) if extra_states is not None else None
                write_recording(run.path("recording.rrd"), log, signals, spec, name=f"{experiment} {run.run_id}",
                                extra_states=states)
                metrics.update(common_metrics(log, signals, skip_s=skip_s if log.time_s[-1] > 2 * skip_s else 0.0,
                                              stride_window_s=stride_window_s))
                metrics["analysis"] = {**signals.params, "skip_s": skip_s,
                                       "stride_window_s": list(stride_window_s) if stride_window_s else None}
                if extra_metrics is not None:
                    metrics.update(extra_metrics(log, signals))
                metrics["quality"] = _quality(log, signals, params or SimParams(), trunk_plan_m, planned_activity)
                metrics.setdefault("trial", {"source": config.get("trial_source", experiment),
                                             "duration_s": len(sim_def.q_target_rad) * log.dt_s})
            written = _figures(run.root, log, signals, spec, own_figures, None)
            written += outputs.figures.result()
            metrics["outputs"] = {"analysis_recording_figures_wall_s": time.perf_counter() - t_an,
                                  "figures": sorted(Path(p).name for p in written)}
        metrics["sim"]["total_wall_s"] = time.perf_counter() - t0
        if before_finish is not None:
            before_finish(RunResult(run.root, status, metrics, log, signals))
    except KeyboardInterrupt as exc:  # after the loop: the data were written first (a second signal abandons them)
        status = "interrupted"
        outputs.cancel()
        name, at = lifecycle.signal_name(exc), interrupted_stage(run.stage)
        kept = [f for f in ("signals.parquet", "recording.rrd") if (run.root / f).is_file()]
        stopped = metrics.setdefault("stopped", {})
        stopped.setdefault("reason", f"interrupted ({name}) while in stage {at.value}"
                           + (f"; {' and '.join(kept)} written first" if kept else ""))
        stopped.update(stage=stopped.get("stage", at.value), signal=stopped.get("signal", name))
    except GaitlabError as exc:
        outputs.cancel()
        metrics["error"] = str(exc)
        metrics["stopped"] = {"stage": run.stage.value}
        run.finish("error", metrics)
        raise
    except OSError as exc:  # a full disk, no permission: one line, the partial run marked error
        outputs.cancel()
        message = lifecycle.os_error_message(exc, run.root)
        metrics.update(error=message, stopped={"stage": run.stage.value})
        run.remove_temporaries()
        try:
            run.finish("error", metrics)
        except OSError:
            pass
        raise lifecycle.RunOSError(message) from exc
    except Exception as exc:  # a bug: keep the traceback in the run, then re-raise
        outputs.cancel()
        metrics["error"] = f"{type(exc).__name__}: {exc}"
        metrics["traceback"] = traceback.format_exc()
        metrics["stopped"] = {"stage": run.stage.value}
        run.finish("error", metrics)
        raise
    run.finish(status, metrics)
    return RunResult(run.root, status, metrics, log, signals)


def _signal_in(reason: str) -> str | None:
    """``SIGTERM`` from the simulator's ``interrupted (SIGTERM)`` (None: stopped otherwise)."""
    import re
    found = re.search(r"\((SIG[A-Z]+)\)", reason)
    return found.group(1) if found else None


def _figures(folder: Path, log: SimLog, signals, spec: BodySpec, names: tuple[str, ...], extra_figures) -> list[str]:
    """The standard figures ``names`` and the kind's own; their file names."""
    from gaitlab.output import figures
    written = figures.write_standard_figures(folder, log, signals, spec, names=names)
    if extra_figures is not None:
        written += extra_figures(folder, log, signals)
    return [Path(p).name for p in written]


class _Outputs:
    """The run's background figure worker, cancelled (its temporary files removed) when the run stops early."""

    def __init__(self, run: RunDir):
        self.run, self.figures = run, None

    def cancel(self) -> None:
        if self.figures is not None:
            self.figures.cancel()
            self.figures = None
        self.run.remove_temporaries()


def _quality(log: SimLog, signals, params: SimParams, trunk_plan_m: np.ndarray | None,
             planned_activity: str | None = None) -> dict:
    """The run's quality block (:mod:`gaitlab.analysis.quality`), after the start transient."""
    from gaitlab.analysis.quality import quality
    from gaitlab.sim.params import torque_limits_nm
    n = log.n_filled
    trunk_error = None
    if trunk_plan_m is not None:
        trunk_error = log.link_frame_position_in_world_m[:n, 0] - trunk_plan_m[:n]
    return quality(dt_s=log.dt_s, torque_nm=log.torque_nm[:n, :12], torque_limit_nm=torque_limits_nm(params),
                   foot_force_n=signals.foot_normal_force_n[:n], body_mass_kg=log.total_mass_kg,
                   gravity_m_s2=log.gravity_m_s2, rig_moment_nm=log.rig_moment_nm[:n] if log.rig else None,
                   trunk_error_m=trunk_error, com_height_m=float(np.nanmean(signals.com_in_world_m[:n, 2])),
                   planned_activity=planned_activity)
