"""CSV joint-angle trials in our own convention.

The rule: a ``time`` column in seconds, and one column per joint named
``<joint>_deg`` or ``<joint>_rad`` with our joint names (``l_hip_yaw`` ... ``r_ankle_roll``,
see :data:`gaitlab.model.ACTUATED_JOINTS`) and our clinical signs. The suffix IS the
unit; every joint column must carry the same one. A joint column without a suffix or
with any other suffix is refused. Other columns are ignored, and lines starting with
``#`` are comments (provenance notes). A trial that is one gait cycle meant to loop
says so with a comment line ``# cyclic: true``.

The angles are already gaitlab's (knee flexion positive, hips relative to the trunk):
there is no knee sign to choose and no pelvis orientation, so pelvis compensation is
off (``pelvis_compensation=True`` is refused). ``meta.time_offset_s`` is the file's
first time; the trial's time starts at 0.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS
from gaitlab.motion.trials.columns import refuse_duplicate_columns, text_encoding, validated_columns
from gaitlab.motion.trials.trial import Choice, JointTrial, TrialMeta

UNITS = ("deg", "rad")


def _joint_of(column: str) -> tuple[str, str] | None:
    """(joint, suffix) when ``column`` names one of our joints, else None."""
    for joint in sorted(ACTUATED_JOINTS, key=len, reverse=True):
        if column == joint:
            return joint, ""
        if column.startswith(joint + "_"):
            return joint, column[len(joint) + 1:]
    return None


def _comments(path: Path, encoding: str = "utf-8") -> dict[str, str]:
    """``# key: value`` comment lines (lower-case keys)."""
    notes: dict[str, str] = {}
    with open(path, encoding=encoding, errors="replace") as file:
        for line in file:
            if line.startswith("#") and ":" in line:
                key, value = line[1:].split(":", 1)
                notes[key.strip().lower()] = value.strip()
    return notes


def load_csv(path: str | Path, *, allow_missing: bool = False, keep_constant: bool = False,
             pelvis_compensation: bool | None = None) -> JointTrial:
    """Load a CSV trial (see the module docstring for the columns and units).

    Parameters
    ----------
    path : the file.
    allow_missing : fill missing joint columns with zeros (at most 6 of 12).
    keep_constant : keep constant joint columns as given instead of taking them as 0.
    pelvis_compensation : None or False (the file has no pelvis orientation); True is
        an InputError.
    """
    import pandas as pd
    path = Path(path)
    if pelvis_compensation:
        raise InputError(f"{path}: pelvis compensation needs the pelvis orientation (pelvis_tilt, pelvis_list, "
                         "pelvis_rotation), which a gaitlab CSV does not carry (its hips are already relative to "
                         "the trunk): use --pelvis-compensation auto|off")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the file is empty: export the trial again (a 'time' column and one column "
                         "per joint)")
    encoding = text_encoding(path)
    try:
        table = pd.read_csv(path, comment="#", dtype=str, skipinitialspace=True, encoding=encoding)
        notes = _comments(path, encoding)
    except UnicodeError as error:
        raise InputError(f"{path}: not a text CSV file (not UTF-8 text at byte {getattr(error, 'start', '?')}): "
                         "export the trial as CSV") from error
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise InputError(f"{path}: cannot parse as CSV: {' '.join(str(error).split())}: fix that line") from error
    table.columns = [str(c).strip() for c in table.columns]
    refuse_duplicate_columns(str(path), table.columns)
    columns: dict[str, str] = {}
    units: set[str] = set()
    for column in table.columns:
        match = _joint_of(column)
        if match is None:
            names = [f"{j}_{u}" for j in ACTUATED_JOINTS for u in UNITS]
            close = difflib.get_close_matches(column, names, n=1, cutoff=0.85)
            if close and close[0] not in table.columns:
                raise InputError(f"{path}: column {column!r} is not a joint column: did you mean {close[0]!r}? "
                                 "rename it (columns that are not joints are ignored)")
            continue
        joint, suffix = match
        if suffix not in UNITS:
            what = "no unit" if not suffix else f"unknown unit {suffix!r}"
            raise InputError(f"{path}: column {column!r} has {what}: "
                             f"rename it {joint}_deg or {joint}_rad")
        if joint in columns:
            raise InputError(f"{path}: column {column!r}: joint {joint} appears twice: keep one column")
        columns[joint] = column
        units.add(suffix)
    if len(units) > 1:
        raise InputError(f"{path}: joint columns mix _deg and _rad: use one unit for all of them")
    unit = units.pop() if units else "deg"
    wanted = [columns.get(j, f"{j}_{unit}") for j in ACTUATED_JOINTS]
    time_s, values, checks = validated_columns(str(path), table, time_column="time", columns=wanted,
                                             unit=unit, allow_missing=allow_missing, keep_constant=keep_constant)
    scale = np.pi / 180.0 if unit == "deg" else 1.0
    angles = np.column_stack([values[c] * scale for c in wanted])
    cyclic = notes.get("cyclic", "false").lower() in ("true", "yes", "1")
    meta = TrialMeta.from_checks(
        checks, format="csv", angle_units_in_file=unit, time_offset_s=float(time_s[0]), extra={"comments": notes},
        pelvis_compensation=Choice(False, "format", "format: gaitlab CSV hip angles are relative to the trunk; "
                                                    "no pelvis columns"),
        knee_angle_sign=Choice(1, "format", "format: gaitlab CSV knee is flexion positive"))
    return JointTrial(time_s - time_s[0], angles, str(path), cyclic=cyclic, meta=meta)


def write_csv(trial: JointTrial, path: str | Path, *, unit: str = "deg",
              comments: dict[str, str] | None = None) -> Path:
    """Write a trial in the format :func:`load_csv` reads (angles in ``unit``)."""
    import pandas as pd
    if unit not in UNITS:
        raise InputError(f"write_csv: unit must be deg or rad, got {unit!r}")
    path = Path(path)
    scale = 180.0 / np.pi if unit == "deg" else 1.0
    table = pd.DataFrame({"time": trial.time_s})
    for j, joint in enumerate(ACTUATED_JOINTS):
        table[f"{joint}_{unit}"] = trial.angles_rad[:, j] * scale
    notes = {"source": trial.source, "cyclic": str(bool(trial.cyclic)).lower(), **(comments or {})}
    with open(path, "w", encoding="utf-8", newline="") as file:
        for key, value in notes.items():
            file.write(f"# {key}: {value}\n")
        table.to_csv(file, index=False, float_format="%.10g")
    return path
