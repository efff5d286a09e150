"""AddBiomechanics outputs in OpenSim coordinates: the kinematics CSV and the ``.b3d`` subject file.

AddBiomechanics (Werling et al. 2023, addbiomechanics.org) fits a scaled OpenSim model
(Rajagopal-based, or the lab's own gait2392/Hamner model) to marker data and exports
its coordinates. Both outputs go through the same mapping as an OpenSim ``.mot``
(:func:`gaitlab.motion.trials.opensim.trial_from_coordinates`): the knee sign read from
the data, pelvis compensation from ``pelvis_tilt``/``_list``/``_rotation``, the hip
re-sequenced, ``subtalar_angle`` at 0 when the model has none, ``mtp_angle`` unused.

CSV (``.csv``), recognised by its columns (:func:`is_addbiomechanics_csv`): a time column
``timestamp`` (or ``time``, s) and one column per coordinate and quantity, either
``<coordinate>_pos`` / ``_vel`` / ``_acc`` / ``_tau`` (the per-trial export) or
``pos_<coordinate>`` / ``vel_...`` (the processed ``plot.csv``). Positions are in SI units:
radians for rotational coordinates (m for the pelvis translations, not read). Only the
positions are read; velocities come from the resampling spline, as for every trial (our
hip angles are a re-sequencing of the file's, so the file's hip velocities do not carry
over). Other columns (contact, residuals, marker errors) are ignored.

B3D (``.b3d``, optional: nimblephysics, see :data:`INSTALL_HINT`): one subject with its
trials, processing passes (kinematics, dynamics, filters), mass, height, the scaled model
(OpenSim XML) and the raw force plates. :func:`load_b3d` returns one trial's coordinates
(default: trial 0, its last — most processed — pass) as a JointTrial;
:func:`read_b3d_subject` the subject (mass, height, trial names, model text) and
:func:`read_b3d_plates` a trial's plates, in the file's ground frame (OpenSim's: y up),
for the force-plate side of the lab. nimblephysics' top-level package imports torch; its
compiled module (``nimblephysics_libs._nimblephysics``, which holds ``biomechanics``) does
not, so that is what is imported. Measured with nimblephysics 0.10.52.1 (Python
3.11, x86_64): reading works under NumPy 1 and 2; writing a ``.b3d`` (handing NumPy arrays
to it) crashes the interpreter under NumPy 2, so a ``.b3d`` can only be made with NumPy < 2.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model import SIDES
from gaitlab.motion.trials.opensim import side_columns, trial_from_coordinates
from gaitlab.motion.trials.trial import JointTrial

#: Time columns of the CSV, in the order looked for (s).
TIME_COLUMNS = ("timestamp", "time")
_POSITION = re.compile(r"^(?:pos_(?P<prefixed>.+)|(?P<suffixed>.+)_pos)$")
#: How to install the ``.b3d`` reader (the torch-free route first).
INSTALL_HINT = ("pip install --no-deps 'nimblephysics>=0.10.52' (the biomechanics module needs no torch), "
                "or pip install 'gaitlab[b3d]' (pulls torch)")


def coordinate_of_csv_column(column: str) -> str | None:
    """``hip_flexion_r_pos`` or ``pos_hip_flexion_r`` -> ``hip_flexion_r``; other columns -> None."""
    match = _POSITION.match(column.strip())
    return None if match is None else (match.group("prefixed") or match.group("suffixed"))


def _required() -> set[str]:
    return {c for side in SIDES for c in side_columns(side).values()}


def is_addbiomechanics_csv(columns) -> bool:
    """True when ``columns`` (a CSV's header) are AddBiomechanics coordinate positions with a time column."""
    names = [str(c).strip() for c in columns]
    coordinates = {coordinate_of_csv_column(c) for c in names}
    return any(t in names for t in TIME_COLUMNS) and bool(coordinates & _required())


def load_addbiomechanics_csv(path: str | Path, *, allow_missing: bool = False, pelvis_compensation: bool | None = None,
                             knee_flexion_sign: int | None = None, keep_constant: bool = False) -> JointTrial:
    """Load an AddBiomechanics kinematics CSV (module doc) as a JointTrial; options as in ``load_opensim``."""
    import pandas as pd
    path = Path(path)
    try:
        raw = pd.read_csv(path, dtype=str, skipinitialspace=True, encoding="utf-8", keep_default_na=False,
                          na_values=["NaN", "nan", "NA", ""])
    except (OSError, UnicodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise InputError(f"{path}: cannot parse as CSV: {' '.join(str(error).split())}: fix that line") from error
    raw.columns = [str(c).strip() for c in raw.columns]
    time_column = next((t for t in TIME_COLUMNS if t in raw.columns), None)
    if time_column is None:
        raise InputError(f"{path}: an AddBiomechanics CSV needs a 'timestamp' (or 'time') column in s: add one")
    sources: dict[str, list[str]] = {}
    for column in raw.columns:
        coordinate = coordinate_of_csv_column(column)
        if coordinate is not None:
            sources.setdefault(coordinate, []).append(column)
    used = _required() | {"pelvis_tilt", "pelvis_list", "pelvis_rotation"}
    for coordinate, columns in sources.items():
        if len(columns) > 1 and coordinate in used:
            raise InputError(f"{path}: columns {' and '.join(repr(c) for c in columns)} both hold coordinate "
                             f"{coordinate!r}: keep one of them")
    table = raw[[time_column, *(columns[0] for columns in sources.values())]]
    table.columns = ["time", *sources]
    return trial_from_coordinates(
        path, table, "rad", format="addbiomechanics-csv",
        extra={"time_column": time_column, "source_columns": {c: sources[c][0] for c in sorted(used) if c in sources}},
        allow_missing=allow_missing, pelvis_compensation=pelvis_compensation, knee_flexion_sign=knee_flexion_sign,
        keep_constant=keep_constant)


# --------------------------------------------------------------------------------------
# .b3d subject files (nimblephysics)
# --------------------------------------------------------------------------------------

def _biomechanics():
    """nimblephysics' biomechanics module, or an InputError saying how to install it.

    The compiled module first: the top-level ``nimblephysics`` package imports torch (and
    its GUI server) only to re-export it.
    """
    try:
        from nimblephysics_libs import _nimblephysics as nimble  # the compiled module: no torch needed
    except ImportError as error:
        raise InputError(f"reading .b3d files needs nimblephysics: {INSTALL_HINT}") from error
    return nimble.biomechanics


def _open(path: Path):
    if not path.is_file():
        raise InputError(f"{path}: no such file: check the path")
    biomechanics = _biomechanics()
    try:
        return biomechanics.SubjectOnDisk(str(path))
    except (RuntimeError, ValueError, OSError) as error:
        raise InputError(f"{path}: not a readable .b3d file: {error}") from error


def _trial_index(path: Path, subject, trial: int | str) -> int:
    names = [subject.getTrialName(i) for i in range(subject.getNumTrials())]
    if isinstance(trial, str) and trial in names:
        return names.index(trial)
    if isinstance(trial, int) and not isinstance(trial, bool) and 0 <= trial < len(names):
        return trial
    raise InputError(f"{path}: no trial {trial!r}: choose an index 0-{len(names) - 1} or a name "
                     f"({', '.join(names[:8])}{', ...' if len(names) > 8 else ''})")


@dataclass(frozen=True)
class B3dSubject:
    """A ``.b3d`` subject: mass (kg), height (m), its trials and the scaled model (OpenSim XML of the last pass)."""

    source: Path
    mass_kg: float
    height_m: float
    trial_names: tuple[str, ...]
    processing_passes: tuple[str, ...]
    model_osim_text: str


def read_b3d_subject(path: str | Path) -> B3dSubject:
    """The subject of a ``.b3d`` file (see :class:`B3dSubject`)."""
    path = Path(path)
    subject = _open(path)
    n_passes = subject.getNumProcessingPasses()
    return B3dSubject(path, float(subject.getMassKg()), float(subject.getHeightM()),
                      tuple(subject.getTrialName(i) for i in range(subject.getNumTrials())),
                      tuple(subject.getProcessingPassType(p).name for p in range(n_passes)),
                      subject.getOpensimFileText(n_passes - 1) if n_passes else "")


@dataclass(frozen=True)
class B3dPlates:
    """One trial's force plates from a ``.b3d``: (P, N, 3) arrays in the file's ground frame (OpenSim: y up)."""

    time_s: np.ndarray
    force_in_ground_n: np.ndarray
    cop_in_ground_m: np.ndarray
    moment_in_ground_nm: np.ndarray


def read_b3d_plates(path: str | Path, trial: int | str = 0) -> B3dPlates:
    """The raw force plates of one trial (at the trial's own samples, t from 0)."""
    path = Path(path)
    subject = _open(path)
    index = _trial_index(path, subject, trial)
    plates = subject.readForcePlates(index)
    n = subject.getTrialLength(index)

    def stack(attribute: str) -> np.ndarray:
        return np.array([np.asarray(getattr(p, attribute), float).reshape(-1, 3) for p in plates]).reshape(len(plates),
                                                                                                           -1, 3)

    return B3dPlates(np.arange(n) * float(subject.getTrialTimestep(index)), stack("forces"), stack("centersOfPressure"),
                     stack("moments"))


def load_b3d(path: str | Path, *, trial: int | str = 0, processing_pass: int | None = None,
             allow_missing: bool = False, pelvis_compensation: bool | None = None, knee_flexion_sign: int | None = None,
             keep_constant: bool = False) -> JointTrial:
    """One trial of a ``.b3d`` subject file as a JointTrial.

    Parameters
    ----------
    path : the file.
    trial : trial index or name (default the first).
    processing_pass : pass index (default the trial's last: the most processed).
    allow_missing, pelvis_compensation, knee_flexion_sign, keep_constant : as in
        :func:`gaitlab.motion.trials.opensim.load_opensim`.

    Returns
    -------
    A JointTrial whose ``meta.extra`` names the trial, the pass, and the subject's mass and height.
    """
    import pandas as pd
    path = Path(path)
    subject = _open(path)
    index = _trial_index(path, subject, trial)
    n_passes = subject.getTrialNumProcessingPasses(index)
    chosen = n_passes - 1 if processing_pass is None else processing_pass
    if not (isinstance(chosen, int) and 0 <= chosen < n_passes):
        raise InputError(f"{path}: trial {index} has {n_passes} processing pass(es): choose processing_pass "
                         f"0-{n_passes - 1}")
    skeleton = subject.readSkel(chosen, "", True)
    names = [skeleton.getDofByIndex(i).getName() for i in range(skeleton.getNumDofs())]
    n = subject.getTrialLength(index)
    frames = subject.readFrames(index, 0, n, False, True)
    poses = np.array([np.asarray(frame.processingPasses[chosen].pos, float) for frame in frames])  # (N, dofs)
    time_s = np.arange(len(poses)) * float(subject.getTrialTimestep(index))
    table = pd.DataFrame({"time": time_s, **{name: poses[:, i] for i, name in enumerate(names)}})
    extra = {"trial": subject.getTrialName(index), "processing_pass": chosen,
             "processing_pass_type": subject.getProcessingPassType(chosen).name,
             "subject_mass_kg": float(subject.getMassKg()), "subject_height_m": float(subject.getHeightM())}
    return trial_from_coordinates(path, table, "rad", format="b3d", extra=extra, allow_missing=allow_missing,
                                  pelvis_compensation=pelvis_compensation, knee_flexion_sign=knee_flexion_sign,
                                  keep_constant=keep_constant)


__all__ = ["INSTALL_HINT", "B3dPlates", "B3dSubject", "coordinate_of_csv_column", "is_addbiomechanics_csv",
           "load_addbiomechanics_csv", "load_b3d", "read_b3d_plates", "read_b3d_subject"]
