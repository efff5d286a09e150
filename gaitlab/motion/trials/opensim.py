"""OpenSim ``.mot`` / ``.sto`` joint-angle files (inverse kinematics, Moco, AddBiomechanics).

Format: header lines up to ``endheader`` (``inDegrees=yes|no`` states the unit; the
file is refused without it), then a tab-separated table with a ``time`` column (s) and
one column per coordinate. Column names are either plain coordinate names
(``hip_flexion_r``, IK output) or OpenSim 4 / Moco state paths
(``/jointset/hip_r/hip_flexion_r/value``): a path ending in ``/value`` is read as its
coordinate (the segment before ``/value``; so is a plain ``pro_sup_r/value``), every
other path (``.../speed``, ``/forceset/.../activation``, ...) is ignored. A file that
holds one coordinate we use under both forms is refused (keep one column). Extra
columns are ignored. Columns used (``_r``/``_l``):

- ``hip_flexion``, ``hip_adduction``, ``hip_rotation``: the hip joint of gait2392,
  Hamner and Rajagopal applies flexion -> adduction -> internal rotation about axes
  that are our clinical axes; the thigh rotation is rebuilt in that order and
  decomposed into our chain order yaw -> roll -> pitch (see :mod:`gaitlab.motion.trials.trial`),
  so the thigh ends up where the model puts it;
- ``knee_angle``: NEGATIVE in flexion in gait2392/Hamner, POSITIVE in Rajagopal and
  AddBiomechanics models. ``knee_flexion_sign=None`` (default, ``--knee-sign auto``)
  reads the convention from the data: a walking knee's largest excursions are
  flexion, so the sign of the mean of the 10 % largest-magnitude ``knee_angle``
  samples (both knees) is the flexion sign — unlike the median, this is not fooled by
  a mostly static trial standing in slight hyperextension. The sign applied and how it
  was chosen (``"auto"`` or ``"option"``) and why are ``meta.knee_angle_sign``;
- ``ankle_angle`` (dorsiflexion +) -> ankle pitch; ``subtalar_angle`` (inversion +) ->
  ankle roll. The models' talocrural and subtalar axes are oblique; mapping them onto
  Wilson's orthogonal pitch/roll axes is an approximation. Models that lock the
  subtalar joint write it as a constant (0 in Rajagopal, often 15 deg in gait2392
  subjects); constant joint columns are taken as 0 (see
  :func:`gaitlab.motion.trials.trial.validated_columns`, ``keep_constant``);
- ``pelvis_tilt``, ``pelvis_list``, ``pelvis_rotation`` (ground -> pelvis applied tilt
  about z, list about x, rotation about y of OpenSim's y-up ground, x forward, z right)
  for ``pelvis_compensation``: hip angles relative to the world-upright,
  heading-aligned frame instead of the pelvis.

Pelvis compensation is AUTO by default (``pelvis_compensation=None``): ON when the file
has the three pelvis orientation columns, OFF otherwise (with a warning when only some
are there). Why on: the rig holds Wilson's trunk upright and heading-aligned, so hip
angles referenced to the world-upright frame put the thighs — and so the feet — where
the subject's were. Pelvis-relative angles replayed under an upright trunk would leave
out the subject's pelvis tilt, list and rotation (in the walk_subject11 development
trial: tilt -1.9..2.4 deg, list -2.8..5.5 deg, rotation -1.2..8.2 deg; any static
forward tilt of a model's pelvis frame adds to all of them), misplacing the feet. The
replayed hip angles then differ from the numbers the IK reported by that pelvis
motion; ``pelvis_compensation=False`` (``--pelvis-compensation off``) replays the raw
pelvis-relative angles, and ``True`` requires the pelvis columns. ``meta`` says which
was applied (``pelvis_compensation``, ``pelvis_compensation_source``, ``..._note``).

The file's syntax (header lines of both generations, ``inDegrees`` in either form,
stale counts, blank lines, ragged rows) is :mod:`gaitlab.motion.trials.storage`'s; rows that
repeat exactly are dropped, repeated times with other values and times going backward
refused (:mod:`gaitlab.motion.trials.columns`).

Models without a subtalar joint (no ``subtalar_angle`` column on either side): ankle roll
is replayed at 0 with a one-line warning, listed in ``meta.joints_not_in_model``; no
option needed (``--allow-missing`` is for the main joints, and for one side missing).
``mtp_angle`` is never read (Wilson's foot is one rigid body), so models without it load
as they are.

The mapping from coordinates to our joints (:func:`trial_from_coordinates`) is shared by
every source in OpenSim coordinates: ``.mot``/``.sto`` here, the AddBiomechanics CSV and
``.b3d`` (:mod:`gaitlab.motion.trials.addbiomechanics`).

``meta.time_offset_s`` is the file's first time; the trial's time starts at 0.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS, SIDES
from gaitlab.motion.trials.columns import validated_columns
from gaitlab.motion.trials.storage import header_count_warnings, read_table
from gaitlab.motion.trials.trial import (Choice, JointTrial, PelvisPath, TrialMeta, clinical_hip_rotation,
                                         heading_rad, hip_angles, upright_hip_rotation)

if TYPE_CHECKING:
    import pandas as pd

PELVIS_COLUMNS = ("pelvis_tilt", "pelvis_list", "pelvis_rotation")
#: The pelvis translation (m, OpenSim ground) and the lumbar angles, read when present (:class:`PelvisPath`).
PELVIS_TRANSLATION_COLUMNS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
LUMBAR_COLUMNS = ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
#: Fraction of the knee samples, the largest in magnitude, whose mean sign is the flexion sign.
KNEE_SIGN_TOP_FRACTION = 0.10
#: Joints a model may lack (absent on both sides: replayed at 0 with a note).
OPTIONAL_JOINT_GROUPS = (("subtalar_angle_l", "subtalar_angle_r"),)


def side_columns(side: str) -> dict[str, str]:
    """OpenSim coordinate name for each of our joints on ``side`` (hips: see module doc)."""
    return {"hip_flexion": f"hip_flexion_{side}", "hip_adduction": f"hip_adduction_{side}",
            "hip_rotation": f"hip_rotation_{side}", "knee": f"knee_angle_{side}",
            "ankle_pitch": f"ankle_angle_{side}", "ankle_roll": f"subtalar_angle_{side}"}


def coordinate_of(column: str) -> str | None:
    """The coordinate whose value a column holds, or None for other state columns.

    ``/jointset/hip_r/hip_flexion_r/value`` -> ``hip_flexion_r``; ``pro_sup_r/value`` ->
    ``pro_sup_r``; ``hip_flexion_r`` -> itself; ``/jointset/hip_r/hip_flexion_r/speed``,
    ``/forceset/soleus_r/activation`` -> None.
    """
    name = column.strip()
    if name.endswith("/value"):
        return name[: -len("/value")].rstrip("/").rsplit("/", 1)[-1] or None
    return None if "/" in name else name


def read_header(path: Path) -> tuple[dict[str, str], int]:
    """Header ``key=value`` pairs (lower-case keys) and the number of header lines."""
    header: dict[str, str] = {}
    try:
        with open(path, encoding="utf-8", errors="replace") as file:
            for count, line in enumerate(file, start=1):
                text = line.strip()
                if text.lower() == "endheader":
                    return header, count
                if "=" in text:
                    key, value = text.split("=", 1)
                    header[key.strip().lower()] = value.strip()
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error}") from error
    raise InputError(f"{path}: no 'endheader' line: not an OpenSim .mot/.sto file")


def coordinate_table(path: Path, table: pd.DataFrame, used: set[str]) -> tuple[pd.DataFrame, dict[str, str]]:
    """The table with one column per coordinate value, named by coordinate.

    Returns the renamed table (``time`` and coordinate columns; other states dropped)
    and ``{coordinate: column in the file}`` for the coordinates in ``used``.
    """
    sources: dict[str, list[str]] = {}
    for column in table.columns:
        coordinate = "time" if column == "time" else coordinate_of(column)
        if coordinate is not None:
            sources.setdefault(coordinate, []).append(column)
    for coordinate, columns in sources.items():
        if len(columns) > 1 and coordinate in used | {"time"}:
            raise InputError(f"{path}: columns {' and '.join(repr(c) for c in columns)} both hold coordinate "
                             f"{coordinate!r}: keep one of them")
    keep = {columns[0]: coordinate for coordinate, columns in sources.items()}
    renamed = table[list(keep)].rename(columns=keep)
    return renamed, {c: sources[c][0] for c in sorted(used) if c in sources}


def guess_knee_sign(knees: list[np.ndarray]) -> tuple[int, str]:
    """Flexion sign (+1/-1) of ``knee_angle`` columns from their largest-magnitude samples."""
    values = np.concatenate(knees) if knees else np.zeros(0)
    if not values.size or not np.any(values):
        return 1, "auto: no moving knee_angle column to read; +1 (flexion positive) assumed"
    magnitude = np.abs(values)
    top = values[magnitude >= np.quantile(magnitude, 1.0 - KNEE_SIGN_TOP_FRACTION)]
    mean = float(top.mean())
    sign = -1 if mean < 0 else 1
    model = "flexion negative (gait2392/Hamner)" if sign < 0 else "flexion positive (Rajagopal/AddBiomechanics)"
    return sign, (f"auto: the {KNEE_SIGN_TOP_FRACTION:.0%} largest-magnitude knee_angle samples average "
                  f"{mean:+.3g} (file unit): {model}")


def _from_opensim_frame(rotation: Rotation) -> Rotation:
    """A rotation in OpenSim's y-up frame (x forward, z right) expressed in ours."""
    y_up_to_z_up = Rotation.from_euler("x", 90, degrees=True)
    return y_up_to_z_up * rotation * y_up_to_z_up.inv()


def _pelvis_path(values: dict, scale: float) -> PelvisPath | None:
    """The pelvis's pose (and the lumbar angles) per sample, when the file has its six coordinates."""
    if not all(c in values for c in PELVIS_COLUMNS + PELVIS_TRANSLATION_COLUMNS):
        return None
    tx, ty, tz = (np.asarray(values[c], float) for c in PELVIS_TRANSLATION_COLUMNS)  # m in every unit
    lumbar = (np.column_stack([values[c] for c in LUMBAR_COLUMNS]) * scale
              if all(c in values for c in LUMBAR_COLUMNS) else None)
    return PelvisPath(np.column_stack([tx, -tz, ty]), np.column_stack([values[c] for c in PELVIS_COLUMNS]) * scale,
                      lumbar)


def _check_options(source, pelvis_compensation, knee_flexion_sign) -> None:
    if pelvis_compensation not in (None, True, False):
        raise InputError(f"{source}: pelvis_compensation must be None (auto), True or False, "
                         f"got {pelvis_compensation!r}")
    if knee_flexion_sign not in (None, -1, 1):
        raise InputError(f"{source}: knee_flexion_sign must be -1, +1 or None, got {knee_flexion_sign!r}")


def load_opensim(path: str | Path, *, allow_missing: bool = False, pelvis_compensation: bool | None = None,
                 knee_flexion_sign: int | None = None, keep_constant: bool = False) -> JointTrial:
    """Load an OpenSim ``.mot``/``.sto`` file as a JointTrial.

    Parameters
    ----------
    path : the file.
    allow_missing : fill missing joint columns with zeros (listed in meta; at most 6 of 12).
    pelvis_compensation : reference hip angles to the world-upright, heading-aligned
        frame using the pelvis columns. None (auto): when the file has all three pelvis
        orientation columns; True: required (InputError naming the missing columns);
        False: hip angles stay relative to the pelvis.
    knee_flexion_sign : +1 when ``knee_angle`` is positive in flexion (Rajagopal), -1
        when negative (gait2392); None reads it from the data (module doc).
    keep_constant : keep constant joint columns as given instead of taking them as 0.

    Returns
    -------
    A JointTrial starting at t = 0; ``meta`` (:class:`TrialMeta`) holds ``time_offset_s``
    (the file's first time, s), the pelvis and knee choices, the columns zeroed or filled,
    the warnings, and in ``extra`` the ``header`` and ``source_columns`` (coordinate ->
    column in the file).
    """
    path = Path(path)
    _check_options(path, pelvis_compensation, knee_flexion_sign)
    raw, unit, header = read_table(path)
    required = [c for side in SIDES for c in side_columns(side).values()]
    table, source_columns = coordinate_table(path, raw, set(required) | set(PELVIS_COLUMNS)
                                             | set(PELVIS_TRANSLATION_COLUMNS) | set(LUMBAR_COLUMNS))
    return trial_from_coordinates(
        path, table, unit, format="opensim", extra={"header": header.fields, "source_columns": source_columns},
        count_warnings=lambda time_s: header_count_warnings(path, header, raw, time_s), allow_missing=allow_missing,
        pelvis_compensation=pelvis_compensation, knee_flexion_sign=knee_flexion_sign, keep_constant=keep_constant)


def trial_from_coordinates(source, table: pd.DataFrame, unit: str, *, format: str, extra: dict | None = None,
                           count_warnings=None, allow_missing: bool = False, pelvis_compensation: bool | None = None,
                           knee_flexion_sign: int | None = None, keep_constant: bool = False) -> JointTrial:
    """A JointTrial from a table of OpenSim coordinates (``time`` and coordinate columns, ``unit`` deg/rad).

    The one mapping of every source in OpenSim coordinates (module doc): the shared
    validation, the pelvis compensation, the knee sign, the hip re-sequencing. ``format``
    and ``extra`` go to the meta; ``count_warnings(time_s)`` adds the file's header-count
    messages. Options as in :func:`load_opensim`.
    """
    _check_options(source, pelvis_compensation, knee_flexion_sign)
    names = {side: side_columns(side) for side in SIDES}
    required = [c for side in SIDES for c in names[side].values()]
    pelvis_found = [c for c in PELVIS_COLUMNS if c in table.columns]
    pelvis_missing = [c for c in PELVIS_COLUMNS if c not in table.columns]
    pelvis_warning = None
    if pelvis_compensation is None:
        compensate = not pelvis_missing
        pelvis = Choice(compensate, "auto", "auto: the file has " + ", ".join(PELVIS_COLUMNS) if compensate else
                        "auto: no " + "/".join(pelvis_missing) + " column(s): hip angles stay pelvis-relative")
        if pelvis_found and pelvis_missing:
            pelvis_warning = (f"{source}: pelvis compensation is off: the file has {', '.join(pelvis_found)} but no "
                              f"{', '.join(pelvis_missing)}; add them to reference the hips to the upright trunk")
    else:
        compensate = bool(pelvis_compensation)
        pelvis = Choice(compensate, "option", "option: " + ("on" if compensate else "off"))
        if compensate and pelvis_missing:
            raise InputError(f"{source}: pelvis compensation needs the pelvis orientation but column(s) "
                             f"{', '.join(pelvis_missing)} are missing: add them, or use --pelvis-compensation "
                             "auto|off (pelvis_compensation=None/False)")
    time_s, values, checks = validated_columns(str(source), table, time_column="time", columns=required, unit=unit,
                                               allow_missing=allow_missing, keep_constant=keep_constant,
                                               optional=(PELVIS_COLUMNS if compensate else ())
                                               + PELVIS_TRANSLATION_COLUMNS + LUMBAR_COLUMNS,
                                               joints_a_model_may_lack=OPTIONAL_JOINT_GROUPS)
    more = (list(count_warnings(time_s)) if count_warnings else []) + ([pelvis_warning] if pelvis_warning else [])
    for message in more:
        warnings.warn(message, stacklevel=3)
    scale = np.pi / 180.0 if unit == "deg" else 1.0
    rad = {name: v * scale for name, v in values.items()}

    if knee_flexion_sign is None:
        unused = set(checks.filled_with_zeros) | set(checks.constant_columns_zeroed)
        knee_flexion_sign, knee_note = guess_knee_sign(
            [values[names[s]["knee"]] for s in SIDES if names[s]["knee"] not in unused])
        knee = Choice(int(knee_flexion_sign), "auto", knee_note)
    else:
        knee = Choice(int(knee_flexion_sign), "option",
                      "option: knee_angle " + ("positive" if knee_flexion_sign > 0 else "negative") + " in flexion")

    rotation_pelvis = None
    if compensate:
        tilt, tilt_list, rotation = (rad[c] for c in PELVIS_COLUMNS)
        rotation_pelvis = _from_opensim_frame(Rotation.from_euler("ZXY", np.column_stack([tilt, tilt_list, rotation])))

    columns: dict[str, np.ndarray] = {}
    for side in SIDES:
        n = names[side]
        rotation_thigh = clinical_hip_rotation(side, rad[n["hip_flexion"]], rad[n["hip_adduction"]],
                                               rad[n["hip_rotation"]])
        if rotation_pelvis is not None:
            rotation_thigh = upright_hip_rotation(rotation_pelvis, rotation_thigh)
        yaw, roll, pitch = hip_angles(side, rotation_thigh).T
        columns.update({f"{side}_hip_yaw": yaw, f"{side}_hip_roll": roll, f"{side}_hip_pitch": pitch,
                        f"{side}_knee": knee_flexion_sign * rad[n["knee"]],
                        f"{side}_ankle_pitch": rad[n["ankle_pitch"]], f"{side}_ankle_roll": rad[n["ankle_roll"]]})
    meta = TrialMeta.from_checks(checks, warnings=more, format=format, angle_units_in_file=unit,
                                 extra=dict(extra or {}), pelvis_compensation=pelvis, knee_angle_sign=knee,
                                 time_offset_s=float(time_s[0]), pelvis_path=_pelvis_path(values, scale),
                                 source_heading_rad=None if rotation_pelvis is None else
                                 np.unwrap(heading_rad(rotation_pelvis)))
    angles = np.column_stack([columns[j] for j in ACTUATED_JOINTS])
    return JointTrial(time_s - time_s[0], angles, str(source), cyclic=False, meta=meta)
