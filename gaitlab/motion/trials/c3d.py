"""C3D files with Plug-in Gait joint-angle outputs (optional: ``pip install gaitlab[c3d]``).

Read through ezc3d. Plug-in Gait stores each joint's angles as a "point" (degrees,
per frame) named ``LHipAngles``, ``RHipAngles``, ``LKneeAngles``, ``RKneeAngles``,
``LAnkleAngles``, ``RAnkleAngles`` (a ``Subject:`` prefix is allowed). Components, with
the clinical signs Plug-in Gait already applies to both sides alike:

- hip: x = flexion, y = adduction, z = internal rotation, from PiG's YXZ Cardan
  sequence (flexion -> adduction -> rotation); the thigh rotation is rebuilt in that
  order and decomposed into our yaw -> roll -> pitch chain order;
- knee: x = flexion (+) -> knee; y (varus) and z (rotation) have no joint on Wilson;
- ankle: x = dorsiflexion (+) -> ankle pitch, y = inversion (+) -> ankle roll; z (foot
  rotation) has no joint. PiG's ankle flexion already removes the 90 deg foot offset.

Samples marked invalid by the C3D residual (< 0) are treated as gaps (NaN), so the
shared validation interpolates short ones and refuses long ones.

Time: frame ``i`` of the file is at ``(first_frame + i) / rate`` s, ``first_frame`` being
the header's first frame counted from 0 (ezc3d's ``header/points/first_frame``; frame 1
of the capture is t = 0). ``meta.time_offset_s`` is that first time; the trial's time
starts at 0. The knee sign is Plug-in Gait's (flexion +). Pelvis compensation is off:
PiG's ``PelvisAngles`` are not read (the hips stay pelvis-relative) and
``pelvis_compensation=True`` is refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS, SIDES
from gaitlab.motion.trials.columns import validated_columns
from gaitlab.motion.trials.trial import Choice, JointTrial, TrialMeta, clinical_hip_rotation, hip_angles

if TYPE_CHECKING:
    import pandas as pd

#: (point suffix, component index) of each channel we use, per side letter L/R.
CHANNELS = {
    "hip_flexion": ("HipAngles", 0), "hip_adduction": ("HipAngles", 1), "hip_rotation": ("HipAngles", 2),
    "knee": ("KneeAngles", 0), "ankle_pitch": ("AnkleAngles", 0), "ankle_roll": ("AnkleAngles", 1),
}
INSTALL_HINT = "pip install 'gaitlab[c3d]' (or pip install ezc3d)"


def _ezc3d():
    try:
        import ezc3d
    except ImportError as error:
        raise InputError(f"reading C3D files needs ezc3d: {INSTALL_HINT}") from error
    return ezc3d


def read_angle_table(path: str | Path) -> pd.DataFrame:
    """A table with ``time`` (s) and ``<L|R><Joint>Angles_<x|y|z>`` columns in degrees."""
    import pandas as pd
    path = Path(path)
    ezc3d = _ezc3d()
    try:
        c3d = ezc3d.c3d(str(path))
    except (RuntimeError, OSError, ValueError) as error:
        raise InputError(f"{path}: not a readable C3D file: {error}") from error
    labels = [str(label).split(":")[-1].strip() for label in c3d["parameters"]["POINT"]["LABELS"]["value"]]
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, n_points, n_frames)
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)  # (1, n_points, n_frames)
    rate_hz = float(c3d["header"]["points"]["frame_rate"])
    angle_labels = [label for label in labels if label.endswith("Angles")]
    if not any(label[1:] in {"HipAngles", "KneeAngles", "AnkleAngles"} for label in angle_labels):
        raise InputError(f"{path}: no Plug-in Gait angle outputs (LHipAngles, LKneeAngles, LAnkleAngles, ...): "
                         "export the model outputs from the gait pipeline into the C3D")
    n_frames = points.shape[2]
    first_frame = int(c3d["header"]["points"].get("first_frame", 0))
    table = {"time": (first_frame + np.arange(n_frames)) / rate_hz}
    for index, label in enumerate(labels):
        if label not in angle_labels:
            continue
        values = points[:3, index, :].copy()
        values[:, residuals[0, index, :] < 0] = np.nan
        for axis, component in enumerate("xyz"):
            table[f"{label}_{component}"] = values[axis]
    return pd.DataFrame(table)


def load_c3d(path: str | Path, *, allow_missing: bool = False, keep_constant: bool = False,
             pelvis_compensation: bool | None = None) -> JointTrial:
    """Load Plug-in Gait angles from a C3D file as a JointTrial (see the module doc).

    Parameters
    ----------
    path : the file.
    allow_missing : fill missing angle components with zeros (at most 6 of 12).
    keep_constant : keep constant angle components as given instead of taking them as 0.
    pelvis_compensation : None or False; True is an InputError (not supported for C3D).
    """
    path = Path(path)
    if pelvis_compensation:
        raise InputError(f"{path}: pelvis compensation needs the pelvis orientation, which gaitlab does not read "
                         "from C3D (LPelvisAngles/RPelvisAngles are not used): use --pelvis-compensation auto|off")
    table = read_angle_table(path)
    names = {side: {key: f"{side.upper()}{point}_{'xyz'[axis]}" for key, (point, axis) in CHANNELS.items()}
             for side in SIDES}
    required = [c for side in SIDES for c in names[side].values()]
    time_s, values, checks = validated_columns(str(path), table, time_column="time", columns=required,
                                             unit="deg", allow_missing=allow_missing, keep_constant=keep_constant)
    rad = {name: np.radians(v) for name, v in values.items()}
    columns: dict[str, np.ndarray] = {}
    for side in SIDES:
        n = names[side]
        rotation = clinical_hip_rotation(side, rad[n["hip_flexion"]], rad[n["hip_adduction"]], rad[n["hip_rotation"]])
        yaw, roll, pitch = hip_angles(side, rotation).T
        columns.update({f"{side}_hip_yaw": yaw, f"{side}_hip_roll": roll, f"{side}_hip_pitch": pitch,
                        f"{side}_knee": rad[n["knee"]], f"{side}_ankle_pitch": rad[n["ankle_pitch"]],
                        f"{side}_ankle_roll": rad[n["ankle_roll"]]})
    meta = TrialMeta.from_checks(
        checks, format="c3d", angle_units_in_file="deg", time_offset_s=float(time_s[0]),
        pelvis_compensation=Choice(False, "format",
                                   "format: Plug-in Gait hip angles stay pelvis-relative (PelvisAngles unused)"),
        knee_angle_sign=Choice(1, "format", "format: Plug-in Gait KneeAngles x is flexion positive"),
        extra={"model": "Plug-in Gait", "sampling_rate_hz": float(1.0 / np.median(np.diff(time_s)))})
    angles = np.column_stack([columns[j] for j in ACTUATED_JOINTS])
    return JointTrial(time_s - time_s[0], angles, str(path), cyclic=False, meta=meta)
