"""The signals of a run as one table (Parquet): one row per control step.

Columns (SI units, the unit is the name's suffix; sides ``l``/``r``):

- ``step``, ``time_s``
- ``q_<joint>_rad`` (14 joints), ``q_target_<joint>_rad`` (12 actuated), ``torque_<joint>_nm``
- ``com_{x,y,z}_m``; ``zmp_contact_{x,y}_m``, ``zmp_model_{x,y}_m``, ``zmp_margin_m``
- ``cop_<side>_{x,y}_m``, ``normal_force_<side>_n``, ``total_normal_force_n``
- ``ground_force_<side>_{x,y,z}_n``: the ground's whole force on each foot in world axes
  (friction x, y and normal z summed over its spheres; z equals ``normal_force_<side>_n``),
  acting at ``cop_<side>``
- ``switch_<side>_<heel|met1|met5>_closed`` (bool), ``basograph_<side>``
  (closed switches summed, low-passed; dimensionless 0–3)
- ``loaded_<side>`` (bool: any sphere of the foot, toe spheres included, above the threshold;
  the raw mask the phase debounces)
- ``phase_<side>`` (categorical letters S/H/F/P), ``stride_<side>``, ``gait_cycle_<side>_pct``
- ``rig_moment_{x,y,z}_nm`` (zero when the trunk is free)
- ``trial_time_s`` (replays): the source file's own clock of the targets tracked at that step
  (the file's first time, ``SimLog.meta["trial_time_offset_s"]``, plus the step index × dt)
- experiment-specific columns passed as ``extra`` (replays: ``plan_normal_force_<side>_n``,
  the planned vertical ground force on each foot)

NaN marks undefined values (e.g. the ZMP when nothing touches the ground).

Precision: the contact columns — ZMP, CoP, the foot forces (``normal_force_*``, ``ground_force_*``,
``total_normal_force_n``, ``plan_normal_force_*``), the basograph, the gait-cycle percentage and the
rig moments (:data:`FLOAT32_COLUMNS`) — are stored as float32: a relative rounding of at most
6e-8, i.e. under 1.2e-4 N on a 2 kN force (1.3e-7 body weights), under 1 µm on a CoP or ZMP 15 m
down the walk, 1.5e-5 N·m on the rig's 250 N·m; the finest figure read from them is validate's
20 N contact threshold on forces that change by 10-100 N per 1 ms sample when a foot loads or
unloads. Time, joint angles, targets, torques and the CoM stay float64 (they are differentiated:
float32 angles would put 0.2 rad/s² of rounding into a second difference at 1 ms).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from gaitlab.analysis.signals import PHASE_NAMES, GaitSignals
from gaitlab.errors import InputError
from gaitlab.model.body import SIDES, SWITCHES
from gaitlab.output.memory import release_freed_memory
from gaitlab.output.rundir import atomic_path
from gaitlab.sim.simlog import SimLog

SIGNALS_FILE = "signals.parquet"
_XYZ = ("x", "y", "z")
#: Name prefixes of the columns stored as float32 (module doc, "Precision").
FLOAT32_COLUMNS = ("zmp_", "cop_", "normal_force_", "ground_force_", "total_normal_force_n", "plan_normal_force_",
                   "basograph_", "gait_cycle_", "rig_moment_")


def signals_table(log: SimLog, signals: GaitSignals, *, every_k: int = 1,
                  steps: tuple[int, int] | None = None, extra: dict | None = None) -> pd.DataFrame:
    """The per-step signals of a run as a DataFrame, keeping every ``every_k``-th step.

    Parameters
    ----------
    log, signals
        The run's log (its ``n_filled`` rows are used) and the signals derived from it (the contact
        columns in float32: module doc, "Precision").
    every_k
        Decimation: keep steps 0, k, 2k, ... (1 = full rate).
    steps
        Only the kept steps in ``[start, stop)`` (for writing long runs in chunks).
    extra
        More per-step columns, ``{name: (N,) array}`` (N at least the filled rows).
    """
    if not (isinstance(every_k, (int, np.integer)) and every_k >= 1):
        raise InputError(f"signals table: every_k must be an integer >= 1, got {every_k!r}")
    n = log.n_filled
    if signals.com_in_world_m.shape[0] < n:
        raise ValueError(f"signals have {signals.com_in_world_m.shape[0]} rows, the log {n}")
    rows = np.arange(0, n, every_k)
    if steps is not None:
        rows = rows[(rows >= steps[0]) & (rows < steps[1])]
    actuated = log.joint_names[: log.q_target_rad.shape[1]]
    cols: dict[str, np.ndarray] = {"step": rows.astype(np.int64), "time_s": log.time_s[rows]}
    offset = log.meta.get("trial_time_offset_s")
    if offset is not None:
        cols["trial_time_s"] = float(offset) + rows * log.dt_s
    for j, name in enumerate(log.joint_names):
        cols[f"q_{name}_rad"] = log.q_rad[rows, j]
    for j, name in enumerate(actuated):
        cols[f"q_target_{name}_rad"] = log.q_target_rad[rows, j]
    for j, name in enumerate(log.joint_names):
        cols[f"torque_{name}_nm"] = log.torque_nm[rows, j]
    for a, axis in enumerate(_XYZ):
        cols[f"com_{axis}_m"] = signals.com_in_world_m[rows, a]
    for a, axis in enumerate(_XYZ[:2]):
        cols[f"zmp_contact_{axis}_m"] = signals.zmp_contact_in_world_m[rows, a]
    for a, axis in enumerate(_XYZ[:2]):
        cols[f"zmp_model_{axis}_m"] = signals.zmp_model_in_world_m[rows, a]
    cols["zmp_margin_m"] = signals.zmp_margin_m[rows]
    for s, side in enumerate(SIDES):
        for a, axis in enumerate(_XYZ[:2]):
            cols[f"cop_{side}_{axis}_m"] = signals.cop_in_world_m[rows, s, a]
    for s, side in enumerate(SIDES):
        cols[f"normal_force_{side}_n"] = signals.foot_normal_force_n[rows, s]
    for s, side in enumerate(SIDES):
        for a, axis in enumerate(_XYZ):
            cols[f"ground_force_{side}_{axis}_n"] = signals.foot_force_in_world_n[rows, s, a]
    cols["total_normal_force_n"] = signals.total_normal_force_n[rows]
    for s, side in enumerate(SIDES):
        for w, switch in enumerate(SWITCHES):
            cols[f"switch_{side}_{switch}_closed"] = signals.switch_closed[rows, s, w].astype(bool)
        cols[f"basograph_{side}"] = signals.basograph[rows, s]
    letters = np.asarray(PHASE_NAMES)
    for s, side in enumerate(SIDES):
        cols[f"loaded_{side}"] = signals.foot_loaded[rows, s].astype(bool)
        cols[f"phase_{side}"] = pd.Categorical(letters[signals.phase[rows, s]], categories=list(PHASE_NAMES))
        cols[f"stride_{side}"] = signals.stride_index[rows, s].astype(np.int64)
        cols[f"gait_cycle_{side}_pct"] = signals.gait_cycle_pct[rows, s]
    for a, axis in enumerate(_XYZ):
        cols[f"rig_moment_{axis}_nm"] = log.rig_moment_nm[rows, a]
    for name, values in (extra or {}).items():
        cols[name] = np.asarray(values)[rows]
    for name, values in cols.items():
        if name.startswith(FLOAT32_COLUMNS) and isinstance(values, np.ndarray) and values.dtype == np.float64:
            cols[name] = values.astype(np.float32)
    table = pd.DataFrame(cols)
    table.attrs = {"dt_s": float(log.dt_s), "every_k": int(every_k)}
    return table


def write_signals_table(path: Path | str, log: SimLog, signals: GaitSignals, *, every_k: int = 1,
                        chunk_steps: int = 10_000, extra: dict | None = None) -> Path:
    """Write :func:`signals_table` to ``path`` as Parquet (atomically) and return the path.

    Written in row groups of ``chunk_steps`` steps, so a long run needs no full-size copy; the memory
    freed before (the analysis' temporaries) and by the writing is handed back to the OS
    (:func:`gaitlab.output.memory.release_freed_memory`), so the recording written next starts lower.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    release_freed_memory()
    path = Path(path)
    with atomic_path(path) as tmp:
        writer = None
        try:
            for start in range(0, max(log.n_filled, 1), chunk_steps):
                part = signals_table(log, signals, every_k=every_k, steps=(start, start + chunk_steps), extra=extra)
                if len(part) == 0 and writer is not None:
                    continue
                arrow = pa.Table.from_pandas(part, preserve_index=False)
                if writer is None:
                    writer = pq.ParquetWriter(tmp, arrow.schema)
                writer.write_table(arrow)
        finally:
            if writer is not None:
                writer.close()
            release_freed_memory()
    return path


def read_signals_table(path: Path | str) -> pd.DataFrame:
    """Read a signals table written by :func:`write_signals_table`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"signals table {path}: file not found; give the signals.parquet of a run")
    return pd.read_parquet(path, engine="pyarrow")
