"""Load a joint-angle trial from any supported file, by extension.

=================  ======================================  ================================  =======================================  ======================================
our joint (+)      DeepMimic humanoid3d (.txt)             OpenSim .mot/.sto, AddBio. [5]_   Plug-in Gait C3D                         CSV (.csv)
=================  ======================================  ================================  =======================================  ======================================
hip_yaw (int.      hip quaternion -> "ZXY" decomposition   hip_rotation (+), re-sequenced    HipAngles z (+), re-sequenced            <side>_hip_yaw_<deg|rad>
rotation)          (yaw) about our signed axes [1]_        [2]_                              [2]_
hip_roll (add.)    ... roll                                hip_adduction (+), re-sequenced   HipAngles y (+), re-sequenced            <side>_hip_roll_<deg|rad>
hip_pitch (flex.)  ... pitch                               hip_flexion (+), re-sequenced     HipAngles x (+), re-sequenced            <side>_hip_pitch_<deg|rad>
knee (flexion)     −knee (revolute about +z = right)       −knee_angle (gait2392, Hamner);   KneeAngles x (+)                         <side>_knee_<deg|rad>
                                                           +knee_angle (Rajagopal, AddBio.)
                                                           — auto-detected [3]_
ankle_pitch        ankle quaternion -> "YXZ" (pitch)       ankle_angle (+)                   AnkleAngles x (+)                        <side>_ankle_pitch_<deg|rad>
(dorsiflexion)
ankle_roll         ... roll; residual foot yaw dropped     subtalar_angle (+); 0 without one AnkleAngles y (+)                        <side>_ankle_roll_<deg|rad>
(inversion)
pelvis comp. [4]_  auto: ON (the root rotation is the      auto: ON when pelvis_tilt,        OFF (PelvisAngles are not read;          OFF (hips already relative to the
                   pelvis orientation)                     pelvis_list, pelvis_rotation are  on is refused)                           trunk; on is refused)
                                                           all there, else OFF; on without
                                                           them is refused
units              quaternions, rad                        inDegrees=yes|no header           degrees                                  column suffix _deg or _rad
time_offset_s      0 (the clip has no clock of its own)    first ``time``                    first_frame / rate                       first ``time``
=================  ======================================  ================================  =======================================  ======================================

.. [1] DeepMimic is y-up with z to the character's right; rotations are mapped to our
   frame (x forward, y left, z up) by +90 deg about x, then decomposed in our chain
   order trunk -> yaw -> roll -> pitch (hip) and pitch -> roll (ankle); see
   :mod:`gaitlab.motion.trials.deepmimic`.
.. [2] OpenSim's and Plug-in Gait's hip angles are applied flexion -> adduction ->
   rotation; the thigh rotation is rebuilt in that order and decomposed into our
   yaw -> roll -> pitch, so the numbers differ slightly from the file's when more than
   one hip angle is non-zero, but the thigh's orientation is the same.
.. [3] A walking knee's largest excursions are flexion, so ``knee_angle`` columns whose
   10 % largest-magnitude samples are negative on average are read as gait2392-style
   (``knee_sign="auto"``, ``--knee-sign auto``); ``knee_sign="flexion-positive"`` or
   ``"flexion-negative"`` overrides (OpenSim files only: the other formats fix the knee
   sign, and an explicit ``knee_sign`` for them is an InputError). The sign applied,
   how it was chosen (``"auto"``, ``"option"`` or ``"format"``) and why are
   ``meta.knee_angle_sign`` (a :class:`~gaitlab.motion.trials.trial.Choice`).
.. [4] ``pelvis_compensation=None`` (auto, the default; ``--pelvis-compensation auto``)
   is on when the source carries the pelvis orientation: the rig holds Wilson's trunk
   upright and heading-aligned, so hip angles referenced to the world-upright frame
   put the thighs where the subject's were. ``True`` (``on``) requires the pelvis
   orientation (InputError naming the file and the missing columns), ``False``
   (``off``) replays pelvis-relative hip angles. Applied value, source and note:
   ``meta.pelvis_compensation``.
.. [5] AddBiomechanics' kinematics CSV (``timestamp``, ``<coordinate>_pos`` in rad) and
   ``.b3d`` subject files carry OpenSim coordinates and take the same mapping
   (:mod:`gaitlab.motion.trials.addbiomechanics`); ``.b3d`` needs nimblephysics.

Every loader's table goes through :func:`gaitlab.motion.trials.columns.validated_columns`
(missing columns — at most half of them filled with ``allow_missing`` —, a subtalar joint
the model lacks at 0, NaN gaps, inf, non-numeric cells, time order and exact repeated
rows, duration, unit sanity, constant joint columns taken as 0 unless ``keep_constant``,
listed in ``meta.constant_columns_zeroed``).
"""

from __future__ import annotations

import json
from pathlib import Path

from gaitlab.errors import InputError
from gaitlab.motion.trials.addbiomechanics import is_addbiomechanics_csv, load_addbiomechanics_csv, load_b3d
from gaitlab.motion.trials.c3d import load_c3d
from gaitlab.motion.trials.csvtrial import load_csv
from gaitlab.motion.trials.deepmimic import load_deepmimic
from gaitlab.motion.trials.opensim import load_opensim
from gaitlab.motion.trials.resample import lowpass
from gaitlab.motion.trials.trial import JointTrial

EXTENSIONS = (".mot", ".sto", ".csv", ".c3d", ".b3d", ".txt", ".json")


def _csv_columns(path: Path) -> list[str]:
    """The header of a CSV file (comment lines skipped); [] when it cannot be read (load_csv says why)."""
    import pandas as pd
    try:
        return list(pd.read_csv(path, comment="#", nrows=0, encoding="utf-8").columns)
    except (OSError, ValueError, UnicodeError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return []


def _is_deepmimic(path: Path) -> bool:
    try:
        return "Frames" in json.loads(path.read_text())
    except (OSError, ValueError, TypeError):
        return False


#: ``knee_sign`` values and the flexion sign of OpenSim's ``knee_angle`` each stands for.
KNEE_SIGNS = {"auto": None, "flexion-positive": 1, "flexion-negative": -1}
#: ``pelvis_compensation`` values (CLI words and Python values) and what they mean.
PELVIS_OPTIONS = {"auto": None, "on": True, "off": False}


def knee_flexion_sign(knee_sign: str | int | None) -> int | None:
    """``knee_sign`` ("auto"/None, "flexion-positive"/+1, "flexion-negative"/-1) -> None, +1 or -1."""
    if knee_sign is None or (isinstance(knee_sign, int) and not isinstance(knee_sign, bool) and knee_sign in (-1, 1)):
        return knee_sign
    if isinstance(knee_sign, str) and knee_sign in KNEE_SIGNS:
        return KNEE_SIGNS[knee_sign]
    raise InputError(f"knee_sign {knee_sign!r}: choose {', '.join(KNEE_SIGNS)} (or None, +1, -1)")


def pelvis_option(pelvis_compensation: bool | str | None) -> bool | None:
    """``pelvis_compensation`` (None/"auto", True/"on", False/"off") -> None, True or False."""
    if pelvis_compensation is None or isinstance(pelvis_compensation, bool):
        return pelvis_compensation
    if isinstance(pelvis_compensation, str) and pelvis_compensation in PELVIS_OPTIONS:
        return PELVIS_OPTIONS[pelvis_compensation]
    raise InputError(f"pelvis_compensation {pelvis_compensation!r}: choose auto, on or off (None, True, False)")


def _no_knee_sign(path, knee_sign, kind: str) -> None:
    if knee_flexion_sign(knee_sign) is not None:
        raise InputError(f"{path}: --knee-sign {knee_sign} (knee_sign) applies to OpenSim files only; {kind} "
                         "fixes the knee sign itself: drop the option or use --knee-sign auto")


def load_trial(path: str | Path, *, allow_missing: bool = False, lowpass_hz: float | None = None,
               pelvis_compensation: bool | str | None = None, knee_sign: str | int | None = "auto",
               keep_constant: bool = False) -> JointTrial:
    """Load a trial by its extension: ``.mot``/``.sto`` (OpenSim), ``.csv`` (ours, or AddBiomechanics' recognised
    by its columns), ``.b3d`` (AddBiomechanics, needs nimblephysics), ``.c3d``, ``.txt``/``.json`` (DeepMimic).

    Parameters
    ----------
    path : the file.
    allow_missing : fill missing joint columns with zeros (listed in ``meta.filled_with_zeros``);
        more than half of the 12 missing is still an InputError.
    lowpass_hz : zero-phase Butterworth cutoff in Hz applied at the file's own samples.
    pelvis_compensation : None ("auto", default): on when the source carries the pelvis
        orientation (OpenSim pelvis_tilt/list/rotation, the DeepMimic root), off
        otherwise; True ("on"): required, InputError when the file cannot provide it;
        False ("off"): hip angles relative to the source's pelvis.
    knee_sign : "auto" (default), "flexion-positive" or "flexion-negative": the sign of
        OpenSim's ``knee_angle`` in flexion. Other formats fix their knee sign; an
        explicit value for them is an InputError.
    keep_constant : keep constant joint columns (zero variance: locked coordinates) as
        given instead of taking them as 0.

    Returns
    -------
    JointTrial whose ``meta`` (:class:`~gaitlab.motion.trials.trial.TrialMeta`) always holds
    ``format``, ``time_offset_s`` (the file's first time, s), ``pelvis_compensation`` and
    ``knee_angle_sign`` (applied, source, note), ``filled_with_zeros``,
    ``joints_not_in_model``, ``constant_columns_zeroed``, ``constant_columns_kept`` and
    ``warnings``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file: check the path")
    pelvis = pelvis_option(pelvis_compensation)
    options = dict(allow_missing=allow_missing, keep_constant=keep_constant, pelvis_compensation=pelvis)
    suffix = path.suffix.lower()
    if suffix in (".mot", ".sto"):
        trial = load_opensim(path, knee_flexion_sign=knee_flexion_sign(knee_sign), **options)
    elif suffix == ".csv" and is_addbiomechanics_csv(_csv_columns(path)):
        trial = load_addbiomechanics_csv(path, knee_flexion_sign=knee_flexion_sign(knee_sign), **options)
    elif suffix == ".csv":
        _no_knee_sign(path, knee_sign, "a gaitlab CSV (flexion positive)")
        trial = load_csv(path, **options)
    elif suffix == ".b3d":
        trial = load_b3d(path, knee_flexion_sign=knee_flexion_sign(knee_sign), **options)
    elif suffix == ".c3d":
        _no_knee_sign(path, knee_sign, "Plug-in Gait (flexion positive)")
        trial = load_c3d(path, **options)
    elif suffix in (".txt", ".json") and _is_deepmimic(path):
        _no_knee_sign(path, knee_sign, "a DeepMimic clip")
        trial = load_deepmimic(path, **options)
    else:
        raise InputError(f"{path}: unsupported trial file: use one of {', '.join(EXTENSIONS)} "
                         "(.txt/.json must be a DeepMimic motion with 'Frames')")
    return trial if lowpass_hz is None else lowpass(trial, lowpass_hz)


def default_trial(*, pelvis_compensation: bool | str | None = None, knee_sign: str | int | None = "auto",
                  keep_constant: bool = False) -> JointTrial:
    """The embedded default: DeepMimic's humanoid3d_walk as one closed cycle.

    ``pelvis_compensation`` None (auto, default) or True references the hip angles to
    the world-upright, heading-aligned frame; False keeps them relative to the clip's
    pelvis. ``knee_sign`` must be "auto" (the clip fixes its knee sign).
    """
    _no_knee_sign("deepmimic:humanoid3d_walk", knee_sign, "the embedded DeepMimic clip")
    return load_deepmimic(pelvis_compensation=pelvis_option(pelvis_compensation), keep_constant=keep_constant)
