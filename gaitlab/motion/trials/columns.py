"""The one shared check of a loaded trial table: columns, cells, time, units, locked joints.

Every loader (:mod:`~gaitlab.motion.trials.loaders`) parses its file into a table of one
column per source channel and hands it to :func:`validated_columns`, which returns the
time and joint columns in the file's unit and a
:class:`~gaitlab.motion.trials.trial.ColumnChecks` saying what it filled, zeroed, dropped or
tolerated. Every refusal is an :class:`~gaitlab.errors.InputError` naming the file, the
column (and row) and the fix.

Repeated rows: a row whose time equals the previous row's and whose every used cell
equals it too is a writer's repeat (OpenSim's RRA/CMC results print some steps twice);
it is dropped with a warning. A repeated time with different values, and a time that goes
backward, are refused — as OpenSim 4's own ``TimeSeriesTable`` refuses them (a time
that jumps back is usually two takes pasted together, which sorting would interleave).

Refused as well, because each would otherwise be read silently wrong: two columns with one
name (:func:`refuse_duplicate_columns`; a table reader keeps the first and renames the
second ``name.1``), a time column that is not in seconds (a median sample spacing over
:data:`MAX_SAMPLE_SPACING_S`: milliseconds read as seconds make a trial 1000 times slower),
a gap in time longer than :data:`MAX_GAP_S` and :data:`MAX_GAP_SAMPLES` samples (the
resampling would interpolate across it), and a constant joint column beyond any joint's
range (:data:`CONSTANT_MAX_DEG`: a code for missing data, not a locked coordinate).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from gaitlab.errors import InputError
from gaitlab.motion.trials.trial import ColumnChecks
from gaitlab.runlength import true_runs

if TYPE_CHECKING:
    import pandas as pd

#: Shortest trial that can hold a stride (s).
MIN_DURATION_S = 0.4
#: Longest NaN gap (time between the valid samples around it, s) that is interpolated; a gap between two
#: rows' times is accepted up to this or MAX_GAP_SAMPLES sample spacings, whichever is longer.
MAX_GAP_S = 0.050
MAX_GAP_SAMPLES = 2.5
#: Largest median spacing of the time column, s (10 Hz): a joint-angle capture samples faster; a time column
#: in milliseconds (a 100 Hz capture: spacing 10) is caught here.
MAX_SAMPLE_SPACING_S = 0.1
#: A constant joint column beyond this (deg, or its radians) is not a locked coordinate but a bad value.
CONSTANT_MAX_DEG = 180.0
#: A joint column whose peak-to-peak range is below this (in the file's unit, deg or rad)
#: over the whole trial is *constant*: a coordinate locked in the source model.
CONSTANT_PTP = 1e-6
#: "deg" declared but radians suspected when every |value| <= this (pi/2: no walking
#: joint passes 90 deg in radians) ...
RADIANS_PEAK_MAX = float(np.pi / 2)
#: ... and some column moves at least this much (0.5: 29 deg in radians, less than a
#: walking knee or hip moves; 0.5 deg in degrees, more than the rest of such a file).
RADIANS_RANGE_MIN = 0.5


def validated_columns(
    source: str,
    table: pd.DataFrame | Mapping[str, np.ndarray],
    *,
    time_column: str,
    columns: Sequence[str],
    unit: str,
    allow_missing: bool = False,
    optional: Sequence[str] = (),
    keep_constant: bool = False,
    joints_a_model_may_lack: Sequence[Sequence[str]] = (),
) -> tuple[np.ndarray, dict[str, np.ndarray], ColumnChecks]:
    """Check a loaded table and return its time and angle columns in the file's unit.

    Checks, each raising :class:`InputError` naming ``source`` and the column:

    - the time column and every joint column in ``columns`` exist; with ``allow_missing``
      missing ones are filled with zeros and listed in ``filled_with_zeros``, but
      not more than half of ``columns`` (a table whose columns mostly fail to match is
      not a trial of these joints). A group of ``joints_a_model_may_lack`` (e.g. both
      ``subtalar_angle`` columns) absent as a whole is a joint the source model does not
      have: zeros, a one-line warning, listed in ``joints_not_in_model``, no option
      needed; one column of such a group missing is an ordinary missing column;
    - every cell is numeric and finite; time is strictly increasing (exact repeated rows
      are dropped with a warning, see the module doc); the trial lasts at least
      :data:`MIN_DURATION_S`;
    - NaN gaps last at most :data:`MAX_GAP_S` (measured between the valid samples around
      the gap); shorter gaps are interpolated linearly in time, with a warning;
    - the values fit the declared unit (joint columns only). A "rad" table with any
      |value| > 2π looks like degrees. A "deg" table looks like radians when every
      |value| <= :data:`RADIANS_PEAK_MAX` (π/2) *and* some column moves at least
      :data:`RADIANS_RANGE_MIN` (0.5): read as radians that is a walk (a joint swinging
      >= 29 deg, none beyond 90 deg), read as degrees a pose held within ±1.6 deg that
      still moves half a degree. A nearly static degrees trial (every angle under a few
      degrees) passes as long as some angle exceeds 1.6 deg or nothing moves 0.5 deg.
      Limits: a degrees file held within ±1.6 deg at every joint yet moving >= 0.5 deg
      is refused, and a radians file labelled degrees that moves less than 29 deg (not
      a walk) is not caught.

    Constant joint columns: a column of ``columns`` whose peak-to-peak range over the
    trial is below :data:`CONSTANT_PTP` (1e-6 of the file's unit) is a coordinate locked
    in the source model (e.g. gait2392's ``subtalar_angle`` at 15 deg: replayed it puts
    the foot on its edge). It is set to 0 with a warning naming it and its value, and
    listed in ``constant_columns_zeroed`` (column -> value in the file's unit);
    ``keep_constant`` keeps it as given (listed in ``constant_columns_kept``).

    Parameters
    ----------
    source : file name (or label) used in messages.
    table : the parsed table, one column per source channel: a DataFrame of a file's cells, or a mapping of
        column name to a float array (a format whose channels are numbers already, such as DeepMimic's JSON
        clip: no cell to parse, so no pandas needed).
    time_column : name of the time column (s).
    columns : required joint columns; ``optional`` (e.g. pelvis orientation) are
        validated when present but never zero-filled, zeroed or unit-checked.
    unit : "deg" or "rad", the unit the file declares for the angle columns.
    allow_missing : fill missing joint columns with zeros (at most half of them).
    keep_constant : keep constant joint columns instead of zeroing them.
    joints_a_model_may_lack : groups of ``columns`` that are 0 when the whole group is absent.

    Returns
    -------
    time_s : (T,) the file's times in s (not shifted).
    values : column name -> (T,) float array in the file's unit (zeros when filled or
        zeroed).
    checks : what was filled, zeroed, kept and tolerated (:class:`ColumnChecks`).
    """
    if unit not in ("deg", "rad"):
        raise InputError(f"{source}: unknown angle unit {unit!r}: declare deg or rad")
    names = list(getattr(table, "columns", table))  # a DataFrame's columns, a mapping's keys
    refuse_duplicate_columns(source, names)
    messages: list[str] = []
    if time_column not in names:
        raise InputError(f"{source}: no {time_column!r} column (seconds): add one")
    absent = [c for c in columns if c not in names]
    lacking = [c for group in joints_a_model_may_lack if all(g not in names for g in group) for c in group]
    missing = [c for c in absent if c not in lacking]
    if missing and not allow_missing:
        raise InputError(f"{source}: missing column(s) {', '.join(missing)}: add them, "
                         "or pass --allow-missing (allow_missing=True) to fill them with zeros")
    if len(absent) > len(columns) / 2:
        raise InputError(f"{source}: {len(absent)} of {len(columns)} joint columns are missing "
                         f"({', '.join(absent[:4])}{', ...' if len(absent) > 4 else ''}): --allow-missing fills "
                         "at most half of them; rename the columns to the expected names")
    if lacking:
        _warn(messages, f"{source}: no {', '.join(lacking)} column(s): the source model has no such joint; "
                        "replayed at 0")
    present = [c for c in (*columns, *optional) if c in names]
    joints = [c for c in columns if c in names]

    numeric: dict[str, np.ndarray] = {}
    for name in (time_column, *present):
        raw = table[name]
        if isinstance(raw, np.ndarray) and raw.dtype.kind == "f":  # numbers already: every cell is numeric
            values = raw.astype(float)
        else:
            import pandas as pd
            values = pd.to_numeric(raw, errors="coerce")
            bad = values.isna() & raw.notna() & (raw.astype(str).str.strip().str.lower() != "nan")
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                raise InputError(f"{source}: column {name!r} row {row}: non-numeric cell {raw.iloc[row]!r}: "
                                 "fix or remove that cell")
            values = values.to_numpy(dtype=float)
        if np.isinf(values).any():
            row = int(np.flatnonzero(np.isinf(values))[0])
            raise InputError(f"{source}: column {name!r} row {row}: infinite value: fix or remove that cell")
        numeric[name] = values

    time_s = numeric.pop(time_column)
    if len(time_s) < 2:
        raise InputError(f"{source}: only {len(time_s)} row(s): a trial needs at least "
                         f"{MIN_DURATION_S} s of samples")
    if np.isnan(time_s).any():
        row = int(np.flatnonzero(np.isnan(time_s))[0])
        raise InputError(f"{source}: column {time_column!r} row {row}: time is missing: fill it in")
    time_s, numeric = _drop_repeated_rows(source, time_column, time_s, numeric, messages)
    steps = np.diff(time_s)
    if (steps <= 0).any():
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        kind = "duplicate" if steps[row - 1] == 0 else "decreasing"
        detail = " with different values" if kind == "duplicate" else ""
        raise InputError(f"{source}: column {time_column!r} row {row}: {kind} time {float(time_s[row])!r} after "
                         f"{float(time_s[row - 1])!r}{detail}: sort the rows and remove duplicates")
    spacing_s = float(np.median(steps))
    if spacing_s > MAX_SAMPLE_SPACING_S:
        raise InputError(f"{source}: column {time_column!r}: samples {spacing_s:g} apart (median), "
                         f"{1 / spacing_s:.3g} per second if that is seconds — not a joint-angle capture; a time "
                         f"column in milliseconds? give the time in seconds (divide it by 1000)")
    if time_s[-1] - time_s[0] < MIN_DURATION_S:
        raise InputError(f"{source}: column {time_column!r}: lasts {time_s[-1] - time_s[0]:.3f} s, "
                         f"too short to hold a stride (needs >= {MIN_DURATION_S} s)")
    longest = max(MAX_GAP_S, MAX_GAP_SAMPLES * spacing_s)
    gaps = np.flatnonzero(steps > longest + 1e-12)
    if gaps.size:
        row = int(gaps[0]) + 1
        raise InputError(f"{source}: column {time_column!r} rows {row - 1}-{row}: no samples for "
                         f"{steps[row - 1]:.3f} s (t = {time_s[row - 1]:.3f} to {time_s[row]:.3f} s; the file samples "
                         f"every {spacing_s * 1e3:.3g} ms): a gap over {longest * 1e3:.0f} ms is not interpolated; "
                         "cut the trial at the gap, or fill it in the source")

    for name, values in numeric.items():
        nan = np.isnan(values)
        if not nan.any():
            continue
        for start, stop in true_runs(nan):
            if start == 0 or stop == len(values):
                raise InputError(f"{source}: column {name!r}: NaN at the {'start' if start == 0 else 'end'} "
                                 f"(rows {start}-{stop - 1}) cannot be interpolated: trim those rows")
            gap_s = time_s[stop] - time_s[start - 1]
            if gap_s > MAX_GAP_S + 1e-12:
                raise InputError(f"{source}: column {name!r}: NaN gap of {gap_s * 1e3:.0f} ms at "
                                 f"t = {time_s[start]:.3f} s (rows {start}-{stop - 1}) is longer than "
                                 f"{MAX_GAP_S * 1e3:.0f} ms: fill it in the source or trim the trial")
        import pandas as pd
        series = pd.Series(values, index=time_s)
        numeric[name] = series.interpolate(method="index", limit_area="inside").to_numpy()
        _warn(messages, f"{source}: column {name!r}: interpolated {int(nan.sum())} NaN sample(s) in gaps <= 50 ms")

    zeroed: dict[str, float] = {}
    kept: dict[str, float] = {}
    if joints:
        _check_unit(source, {c: numeric[c] for c in joints}, unit)
        for name in joints:
            values = numeric[name]
            if np.ptp(values) >= CONSTANT_PTP:
                continue
            value = round(float(np.mean(values)), 9) + 0.0  # + 0.0: no "-0.0"
            limit = CONSTANT_MAX_DEG if unit == "deg" else float(np.radians(CONSTANT_MAX_DEG))
            if abs(value) > limit:
                raise InputError(f"{source}: column {name!r} is constant at {value:g} {unit}, beyond any joint's "
                                 f"range (±{limit:g} {unit}): not a locked coordinate; fix the column (a code for "
                                 "missing data?) or remove it")
            if keep_constant:
                kept[name] = value
                continue
            zeroed[name] = value
            numeric[name] = np.zeros_like(values)
            if abs(value) < CONSTANT_PTP:  # already 0 (a locked joint at neutral): recorded, nothing to warn of
                continue
            _warn(messages, f"{source}: column {name!r} is constant at {value:g} {unit} over the whole trial "
                            "(a coordinate locked in the model): taken as 0 rad; pass --keep-constant "
                            "(keep_constant=True) to replay it as given")

    for name in absent:
        numeric[name] = np.zeros_like(time_s)
    checks = ColumnChecks(filled_with_zeros=tuple(missing), joints_not_in_model=tuple(lacking),
                          constant_columns_zeroed=zeroed, constant_columns_kept=kept, warnings=tuple(messages))
    return time_s, numeric, checks


def text_encoding(path) -> str:
    """The text encoding of a table file: UTF-16 (LE/BE, with its byte-order mark, or without one when every
    other byte of the first line is NUL — as Windows tools save "Unicode" text), UTF-8 with a BOM, else UTF-8."""
    import codecs
    try:
        with open(path, "rb") as file:
            head = file.read(512)
    except OSError:
        return "utf-8"
    if head.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return "utf-16"
    if head.startswith(codecs.BOM_UTF8):
        return "utf-8-sig"
    if len(head) >= 8:
        if head[1::2].count(0) > 0.9 * len(head[1::2]) and head[0::2].count(0) < 0.1 * len(head[0::2]):
            return "utf-16-le"
        if head[0::2].count(0) > 0.9 * len(head[0::2]) and head[1::2].count(0) < 0.1 * len(head[1::2]):
            return "utf-16-be"
    return "utf-8"


def refuse_duplicate_columns(source: str, names) -> None:
    """Refuse two columns with one name, naming both positions. A table reader keeps the first and renames the
    later ones ``name.1``, ``name.2`` (pandas); either spelling is caught."""
    names = [str(n) for n in names]
    seen: dict[str, int] = {}
    for k, name in enumerate(names):
        base, dot, suffix = name.rpartition(".")
        original = base if dot and suffix.isdigit() and base in seen else name
        if original in seen:
            raise InputError(f"{source}: columns {seen[original] + 1} and {k + 1} are both named {original!r}: "
                             "the file holds two such channels; remove or rename one")
        seen[original] = k


def _drop_repeated_rows(source: str, time_column: str, time_s: np.ndarray, numeric: dict[str, np.ndarray],
                        messages: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Drop rows that repeat the previous row exactly (time and every used cell), with a warning."""
    repeated = np.flatnonzero(np.diff(time_s) == 0) + 1
    if not repeated.size:
        return time_s, numeric
    identical = np.ones(len(repeated), bool)
    for values in numeric.values():
        a, b = values[repeated], values[repeated - 1]
        identical &= (a == b) | (np.isnan(a) & np.isnan(b))
    if not identical.all():  # a repeated time with other values: refused by the caller's time check
        return time_s, numeric
    _warn(messages, f"{source}: column {time_column!r}: {len(repeated)} row(s) repeat the row before them exactly "
                    f"(first at row {int(repeated[0])}, t = {time_s[repeated[0]]:g} s): dropped")
    keep = np.ones(len(time_s), bool)
    keep[repeated] = False
    return time_s[keep], {name: values[keep] for name, values in numeric.items()}


def _warn(messages: list[str], message: str) -> None:
    """Record a loader warning and emit it as a UserWarning."""
    warnings.warn(message, stacklevel=4)
    messages.append(message)


def _check_unit(source: str, joints: dict[str, np.ndarray], unit: str) -> None:
    """Refuse joint columns whose numbers contradict the declared unit (see validated_columns)."""
    peak = {c: float(np.abs(v).max()) for c, v in joints.items()}
    if unit == "rad":
        worst = max(peak, key=peak.get)
        if peak[worst] > 2 * np.pi:
            raise InputError(f"{source}: column {worst!r}: angles declared in radians but |value| reaches "
                             f"{peak[worst]:.1f} > 2*pi: they look like degrees; declare deg")
        return
    ranges = {c: float(np.ptp(v)) for c, v in joints.items()}
    widest = max(ranges, key=ranges.get)
    if max(peak.values()) <= RADIANS_PEAK_MAX and ranges[widest] >= RADIANS_RANGE_MIN:
        raise InputError(f"{source}: angles declared in degrees but every |value| <= {max(peak.values()):.2f} "
                         f"(< pi/2) while column {widest!r} moves {ranges[widest]:.2f}: that is a walk in radians "
                         "(a pose held within 1.6 deg in degrees); they look like radians; declare rad")


__all__ = ["CONSTANT_MAX_DEG", "CONSTANT_PTP", "MAX_GAP_S", "MAX_GAP_SAMPLES", "MAX_SAMPLE_SPACING_S",
           "MIN_DURATION_S", "RADIANS_PEAK_MAX", "RADIANS_RANGE_MIN", "refuse_duplicate_columns", "text_encoding",
           "validated_columns"]
