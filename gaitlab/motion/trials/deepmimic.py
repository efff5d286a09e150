"""The embedded default trial: DeepMimic's ``humanoid3d_walk`` clip, in our convention.

Source: ``pybullet_data/data/motions/humanoid3d_walk.txt`` (ships with pybullet), JSON
with ``"Loop"`` and ``"Frames"``. Each frame holds 44 numbers: duration (s), root
position (3), root rotation, chest, neck, right hip (4 each), right knee (1), right
ankle, right shoulder (4 each), right elbow (1), left hip (4), left knee (1), left
ankle, left shoulder (4 each), left elbow (1). Quaternions are w, x, y, z.

Frames. DeepMimic's world and its humanoid (``pybullet_data/humanoid/humanoid.urdf``)
are y-up: x forward (the clip walks along +x), y up, z to the character's RIGHT (the
right hip sits at +z, the feet's boxes extend to +x). Every joint frame is parallel to
its parent's in the zero pose, which is upright with flat feet. A vector maps to our
frame (x forward, y left, z up) by ``M`` = rotation of +90 deg about x, and a rotation by
``M R M⁻¹``. Root rotation is the pelvis in the world; hip rotations are the thigh in
the pelvis; ankle rotations the foot in the shank; the knee is a revolute joint about
+z (right), so its angle is negative in flexion.

Conversion (Euler sequences of :mod:`gaitlab.motion.trials.trial`, intrinsic):

- hip: yaw -> roll -> pitch about our signed axes (``"ZXY"``) of the thigh rotation,
  either relative to the pelvis (``pelvis_compensation=False``) or relative to the
  world-upright, heading-aligned frame (``True``; ``None``, the default "auto", is on
  because every clip carries its root (pelvis) rotation: our trunk is held upright
  on the rig while the clip's pelvis tilts 3.5–6 deg, rolls ±4.5 deg and yaws ±7 deg;
  measured late touch-downs and large lateral trunk motion without it);
- knee flexion = −(clip knee angle);
- ankle: pitch -> roll (``"YXZ"``); the remaining foot yaw about the shank has no joint
  on Wilson and is dropped (its range is reported in ``meta.extra["ankle_residual_yaw_deg"]``).

Loop: 39 frames at 1/30 s; frame 38 is not frame 0 (the loop jumps; the right ankle
moves about 7 cm at the wrap), so the last frame is dropped and the cycle closed on
frame 0 one interval later: the trial is one closed cycle of 38 intervals (1.2666 s),
``cyclic=True``, fitted with a periodic spline when resampled. The landing foot snaps
toward the midline in the last frame of each swing; that is in the data and kept.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS
from gaitlab.motion.trials.columns import validated_columns
from gaitlab.motion.trials.trial import (Choice, JointTrial, TrialMeta, ankle_angles, heading_rad, hip_angles,
                                         upright_hip_rotation)

CLIP_NAME = "humanoid3d_walk"
FRAME_LENGTH = 44
#: Offsets of each part in a frame (after the duration at 0).
_ROOT_POSITION = slice(1, 4)
_ROOT_ROTATION = slice(4, 8)
_PARTS = {  # side -> (hip quaternion, knee angle, ankle quaternion)
    "r": (slice(16, 20), 20, slice(21, 25)),
    "l": (slice(30, 34), 34, slice(35, 39)),
}
#: DeepMimic (y-up, z right) -> ours (z up, y left): +90 deg about x.
Y_UP_TO_Z_UP = Rotation.from_euler("x", 90, degrees=True)


def default_clip_path() -> Path:
    """Path of ``humanoid3d_walk.txt`` inside the installed pybullet_data."""
    try:
        import pybullet_data  # data package only: pybullet itself is not imported here
    except ImportError as error:  # pragma: no cover - pybullet is a dependency
        raise InputError("the default clip ships with pybullet: pip install pybullet") from error
    return Path(pybullet_data.getDataPath()) / "data" / "motions" / f"{CLIP_NAME}.txt"


#: The DeepMimic humanoid's leg (``pybullet_data/humanoid/humanoid.urdf``, DeepMimic's frame,
#: before its global scaling of 0.25): hip offsets from the root (z is the character's right),
#: knee below the hip, ankle below the knee, and the foot box (centre and size) in the ankle frame.
HUMANOID_SCALING = 0.25
HUMANOID_HIP_Z = {"r": 0.339548, "l": -0.339548}
HUMANOID_KNEE = np.array([0.0, -1.686184, 0.0])
HUMANOID_ANKLE = np.array([0.0, -1.639480, 0.0])
HUMANOID_FOOT_CENTRE = np.array([0.180000, -0.090000, 0.0])
HUMANOID_FOOT_SIZE = np.array([0.708000, 0.220000, 0.360000])


def humanoid_foot_heights(rows: np.ndarray) -> np.ndarray:
    """(N, 2) [left, right] height of each foot box's lowest corner in DeepMimic's world, m.

    The clip's own feet, from its root trajectory and joint rotations through the humanoid's
    own leg (the same numbers PyBullet's AABB of the humanoid gives): where the source
    character's feet meet its ground, independently of Wilson's different legs.
    """
    s = HUMANOID_SCALING
    root_position = rows[:, _ROOT_POSITION]
    root = Rotation.from_quat(rows[:, _ROOT_ROTATION], scalar_first=True)
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    corners = HUMANOID_FOOT_CENTRE + corners * HUMANOID_FOOT_SIZE
    heights = []
    for side in ("l", "r"):
        hip, knee, ankle = _PARTS[side]
        thigh = root * Rotation.from_quat(rows[:, hip], scalar_first=True)
        shin = thigh * Rotation.from_rotvec(np.outer(rows[:, knee], [0.0, 0.0, 1.0]))
        foot = shin * Rotation.from_quat(rows[:, ankle], scalar_first=True)
        hip_position = root_position + root.apply(np.array([0.0, 0.0, HUMANOID_HIP_Z[side]]) * s)
        ankle_position = hip_position + thigh.apply(HUMANOID_KNEE * s) + shin.apply(HUMANOID_ANKLE * s)
        y = np.stack([ankle_position[:, 1] + foot.apply(c * s)[:, 1] for c in corners], axis=1)
        heights.append(y.min(axis=1))
    return np.column_stack(heights)




def _heights_above_ground(heights: np.ndarray, cyclic: bool) -> np.ndarray:
    above = heights - heights.min()
    return np.vstack([above, above[:1]]) if cyclic else above


def _rotations_wxyz(block: np.ndarray) -> Rotation:
    """Rotations from (N, 4) w,x,y,z quaternions in DeepMimic's frame, expressed in ours."""
    rotation = Rotation.from_quat(block, scalar_first=True)
    return Y_UP_TO_Z_UP * rotation * Y_UP_TO_Z_UP.inv()


def read_frames(path: str | Path) -> tuple[np.ndarray, str]:
    """(N, 44) frames and the ``"Loop"`` mode of a DeepMimic motion file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        frames = np.asarray(data["Frames"], dtype=float)
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputError(f"{path}: not a DeepMimic motion file (JSON with 'Frames'): {error}") from error
    if frames.ndim != 2 or frames.shape[1] != FRAME_LENGTH:
        raise InputError(f"{path}: 'Frames' must be rows of {FRAME_LENGTH} numbers (humanoid3d layout), "
                         f"got shape {frames.shape}")
    if not np.isfinite(frames).all():
        raise InputError(f"{path}: 'Frames' holds NaN or infinite numbers: fix the file")
    quaternions = {"root": _ROOT_ROTATION, **{f"{side} {part}": _PARTS[side][k] for side in ("l", "r")
                                             for k, part in ((0, "hip"), (2, "ankle"))}}
    for part, columns in quaternions.items():
        norms = np.linalg.norm(frames[:, columns], axis=1)
        if (norms < 1e-6).any():
            row = int(np.argmax(norms < 1e-6))
            raise InputError(f"{path}: frame {row}: the {part} quaternion is zero (it holds no rotation): fix that "
                             "frame (a unit quaternion w, x, y, z)")
    return frames, str(data.get("Loop", "none"))


def load_deepmimic(path: str | Path | None = None, *, pelvis_compensation: bool | None = None,
                   allow_missing: bool = False, keep_constant: bool = False) -> JointTrial:
    """Load a DeepMimic humanoid3d clip (default: the embedded walk) as a JointTrial.

    Parameters
    ----------
    path : motion file; None for ``humanoid3d_walk``.
    pelvis_compensation : hip angles relative to the world-upright, heading-aligned
        frame (True, and None: auto, on since the root rotation is always there) or to
        the clip's pelvis (False).
    allow_missing, keep_constant : as in :func:`gaitlab.motion.trials.trial.validated_columns`
        (applied to the converted joint columns).

    Returns
    -------
    A JointTrial; looping clips (``"Loop": "wrap"``) are one closed cycle with
    ``cyclic=True``. ``meta`` holds the root trajectory in our world frame
    (``root_position_in_world_m``, one row per source frame, including the last),
    ``root_advance_m``, ``forward_speed_m_s``, the pelvis angle ranges and the
    compensation used.
    """
    path = default_clip_path() if path is None else Path(path)
    if pelvis_compensation not in (None, True, False):
        raise InputError(f"{path}: pelvis_compensation must be None (auto), True or False, "
                         f"got {pelvis_compensation!r}")
    pelvis_source = "auto" if pelvis_compensation is None else "option"
    pelvis_compensation = True if pelvis_compensation is None else pelvis_compensation
    frames, loop_mode = read_frames(path)
    cyclic = loop_mode == "wrap"
    if len(frames) < 3:
        raise InputError(f"{path}: only {len(frames)} frames: a clip needs at least 3")
    time_s = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    rows = frames[:-1] if cyclic else frames  # drop the jumping last frame of a loop

    rotation_root = _rotations_wxyz(rows[:, _ROOT_ROTATION])
    columns: dict[str, np.ndarray] = {}
    residual_yaw = {}
    for side, (hip, knee, ankle) in _PARTS.items():
        rotation_hip = _rotations_wxyz(rows[:, hip])
        if pelvis_compensation:
            rotation_hip = upright_hip_rotation(rotation_root, rotation_hip)
        yaw, roll, pitch = hip_angles(side, rotation_hip).T
        ankle_pitch, ankle_roll, foot_yaw = ankle_angles(side, _rotations_wxyz(rows[:, ankle])).T
        columns.update({f"{side}_hip_yaw": yaw, f"{side}_hip_roll": roll, f"{side}_hip_pitch": pitch,
                        f"{side}_knee": -rows[:, knee], f"{side}_ankle_pitch": ankle_pitch,
                        f"{side}_ankle_roll": ankle_roll})
        residual_yaw[side] = [round(math.degrees(v), 2) for v in (foot_yaw.min(), foot_yaw.max())]
    table = {"time": time_s[:len(rows)], **columns}  # the channels are numbers already: no text table to parse
    if cyclic:  # close the cycle on frame 0, one interval after the last kept frame
        table = {name: np.append(values, time_s[-1] if name == "time" else values[0]) for name, values in table.items()}
    time_out, values, checks = validated_columns(str(path), table, time_column="time",
                                               columns=ACTUATED_JOINTS, unit="rad",
                                               allow_missing=allow_missing, keep_constant=keep_constant)

    position_in_world = Y_UP_TO_Z_UP.apply(frames[:, _ROOT_POSITION])
    pelvis = Rotation.from_euler("z", -heading_rad(rotation_root)[:, None]) * rotation_root
    tilt_roll = pelvis.as_euler("YXZ", degrees=True)  # + = forward tilt, roll to the right
    heading = np.degrees(np.unwrap(heading_rad(rotation_root)))
    advance_m = float(np.linalg.norm(position_in_world[-1, :2] - position_in_world[0, :2]))
    pelvis_note = (f"{pelvis_source}: " + ("on" if pelvis_compensation else "off")
                   + (" (the clip's root rotation is the pelvis orientation)" if pelvis_source == "auto" else ""))
    meta = TrialMeta.from_checks(
        checks, format="deepmimic", angle_units_in_file="quaternion (w,x,y,z) and rad", time_offset_s=0.0,
        pelvis_compensation=Choice(bool(pelvis_compensation), pelvis_source, pelvis_note),
        knee_angle_sign=Choice(-1, "format", "format: the DeepMimic knee is a revolute joint about +z (right), "
                                             "negative in flexion"),
        # the clip's own feet: lowest foot-box point above the clip's ground (its lowest), one row per
        # trial sample (the closing row repeats the first); used for the source's own contact timing
        source_foot_height_m=_heights_above_ground(humanoid_foot_heights(rows), cyclic),
        source_heading_rad=np.radians(np.append(heading, heading[:1]) if cyclic else heading),
        extra={
            "clip": path.stem,
            "loop": loop_mode,
            "source_frames": len(frames),
            "frame_interval_s": float(np.median(frames[:-1, 0])),
            "root_position_in_world_m": np.round(position_in_world, 6).tolist(),
            "root_advance_m": advance_m,
            "forward_speed_m_s": advance_m / float(time_s[-1]),
            "pelvis_tilt_range_deg": [round(float(v), 2) for v in (tilt_roll[:, 0].min(), tilt_roll[:, 0].max())],
            "pelvis_roll_range_deg": [round(float(v), 2) for v in (tilt_roll[:, 1].min(), tilt_roll[:, 1].max())],
            "pelvis_heading_range_deg": [round(float(v), 2) for v in (heading.min(), heading.max())],
            "ankle_residual_yaw_deg": residual_yaw,
        })
    angles = np.column_stack([values[j] for j in ACTUATED_JOINTS])
    return JointTrial(time_out - time_out[0], angles, f"deepmimic:{path.stem}", cyclic=cyclic, meta=meta)
