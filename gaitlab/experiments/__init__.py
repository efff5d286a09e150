"""The lab's runs, one module per kind, on one runner and one registry.

- :mod:`~gaitlab.experiments.registry`: the registry of run kinds (:class:`RunKind`), which the
  CLI, the sweep and the bench dispatch from; :func:`run` runs any kind in one call.
- :mod:`~gaitlab.experiments.runner`: :func:`execute` (run directory, simulation with a
  progress bar and SIGTERM as Ctrl-C, analysis, outputs, metrics.json last), :class:`Simulation`,
  :class:`RunResult`, :func:`urdf_for`.
- :mod:`~gaitlab.experiments.options`: one frozen options type per kind (:class:`StandOptions`,
  :class:`WalkOptions`, :class:`ReplayOptions`, :class:`LockedReplayOptions`), :func:`parse_lock`.
- :mod:`~gaitlab.experiments.standing`: the standing check.
- :mod:`~gaitlab.experiments.walk`: experiment 1 (a walking pattern on the free biped).
- :mod:`~gaitlab.experiments.replay_setup` and :mod:`~gaitlab.experiments.replay`: experiments
  2 and 3 (a human trial replayed on the rig; 3 with locked joints, compared with 2).
"""

from importlib import import_module

#: Where each public name lives (imported on first use, so that ``gaitlab --help`` and the
#: registry stay cheap: a run's modules load PyBullet, pinocchio and matplotlib).
_NAMES = {
    "options": ("RETARGET_MODES", "WALK_STEPS", "WALK_STEP_LENGTH_M", "WALK_STEP_PERIOD_S", "LockedReplayOptions",
                "ReplayOptions", "StandOptions", "WalkOptions", "parse_lock"),
    "registry": ("RunKind", "register", "run", "run_kind", "run_kinds"),
    "replay": ("REPLAY_SKIP_S", "experiment_2", "experiment_3"),
    "replay_setup": ("plan_replay",),
    "replay_trial": ("CLIP_MARGIN_DEG", "clip_to_limits", "load_replay_trial"),
    "runner": ("RUNS_ROOT", "URDF_DIR", "RunResult", "Simulation", "execute", "urdf_for"),
    "standing": ("stand",),
    "walk": ("experiment_1", "walk_balance"),
}
_MODULE_OF = {name: module for module, names in _NAMES.items() for name in names}
__all__ = sorted(_MODULE_OF)


def __getattr__(name: str):
    if name in _MODULE_OF:
        return getattr(import_module(f"gaitlab.experiments.{_MODULE_OF[name]}"), name)
    raise AttributeError(f"module 'gaitlab.experiments' has no attribute {name!r}")
