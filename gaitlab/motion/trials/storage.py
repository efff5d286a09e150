"""OpenSim Storage files (``.mot``/``.sto``): the header in every variant writers use, then the table.

The header is every line before ``endheader``. Each line is read as OpenSim's own
``Storage::parseHeaders`` reads it: the key runs up to the first space, tab or ``=``, the
value is the rest. Writers mix two generations of keys, and a file may carry both:

- new (OpenSim 3/4, Moco, AddBiomechanics): ``version=1``, ``nRows=N``, ``nColumns=N``,
  ``inDegrees=yes|no``, ``DataType=double``, ``OpenSimVersion=4.1``;
- old (SIMM, OpenSim 1/2, many lab exporters): ``name NAME``, ``datacolumns N``,
  ``datarows N``, ``range T0 T1``, ``nr``/``nc``, and for the unit ``inDegrees yes`` or the
  sentence ``Angles are in degrees.`` / ``Angles are in radians.``.

The unit: ``inDegrees`` (``=`` or a space; ``yes``/``y``/``no``/``n``, any case), else the
"Angles are in ..." sentence; a kinematics file with neither is refused (the numbers alone
cannot say degrees from radians for every trial). The row and column counts (new or old
keys) are never trusted to read the table: the table is read to its end, and a count that
disagrees with a complete table is a stale header, reported as a warning
(:func:`header_count_warnings`; e.g. a Moco ``.mot`` with ``nRows=230`` over 131 rows).
Blank lines after ``endheader`` are skipped, as OpenSim does; ragged rows are refused, and so
are two columns with one name (:func:`gaitlab.motion.trials.columns.refuse_duplicate_columns`).
A file saved as UTF-16 (Windows "Unicode" text) is read as such
(:func:`gaitlab.motion.trials.columns.text_encoding`).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gaitlab.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

#: Cell texts read as NaN (pandas' defaults except the empty string, which marks a short row).
NA_TEXTS = ["NaN", "nan", "-nan", "-NaN", "NA", "N/A", "n/a", "#N/A", "NULL", "null", "None", "<NA>"]
#: Header keys OpenSim reads without ``=`` (lower case): the old generation's counts, name and range.
SPACE_KEYS = ("name", "datacolumns", "datarows", "range", "nr", "nc", "indegrees", "version", "nrows", "ncolumns")
#: Keys holding the row / column count, either generation.
ROW_KEYS, COLUMN_KEYS = ("nrows", "datarows", "nr"), ("ncolumns", "datacolumns", "nc")
_ANGLES_SENTENCE = re.compile(r"^angles are in (degrees|radians)\.?$", re.IGNORECASE)


@dataclass(frozen=True)
class StorageHeader:
    """The header of a Storage file.

    Attributes
    ----------
    fields : ``key -> value`` (lower-case keys) of every ``key=value`` line and of the
        old-style ``key value`` lines OpenSim knows (:data:`SPACE_KEYS`).
    n_lines : lines up to and including ``endheader``.
    in_degrees : True/False from ``inDegrees`` or the "Angles are in ..." sentence; None
        when the header says neither.
    """

    fields: dict[str, str]
    n_lines: int
    in_degrees: bool | None


def read_storage_header(path: str | Path) -> StorageHeader:
    """The header of ``path`` (see the module doc); InputError without ``endheader``."""
    from gaitlab.motion.trials.columns import text_encoding
    path = Path(path)
    fields: dict[str, str] = {}
    sentence: bool | None = None
    try:
        with open(path, encoding=text_encoding(path), errors="replace") as file:
            for count, line in enumerate(file, start=1):
                text = line.strip()
                if text.lower() == "endheader":
                    return StorageHeader(fields, count, _in_degrees(path, fields, sentence))
                match = _ANGLES_SENTENCE.match(text)
                if match:
                    sentence = match.group(1).lower() == "degrees"
                if "=" in text:
                    key, value = text.split("=", 1)
                    fields[key.strip().lower()] = value.strip()
                    continue
                key, _, value = text.partition(" ") if " " in text else text.partition("\t")
                if key.lower() in SPACE_KEYS and value.strip():
                    fields.setdefault(key.lower(), value.strip())
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error}") from error
    raise InputError(f"{path}: no 'endheader' line: not an OpenSim .mot/.sto file")


def _in_degrees(path: Path, fields: dict[str, str], sentence: bool | None) -> bool | None:
    if "indegrees" not in fields:
        return sentence
    word = fields["indegrees"].strip().lower()
    if word in ("yes", "y", "true"):
        return True
    if word in ("no", "n", "false"):
        return False
    raise InputError(f"{path}: header line inDegrees={fields['indegrees']}: write inDegrees=yes or inDegrees=no")


def read_table(path: str | Path) -> tuple[pd.DataFrame, str, StorageHeader]:
    """Parsed table (cells as text, columns as in the file), angle unit ("deg"/"rad") and header.

    Refuses a header that states no unit and ragged rows; header counts are not checked
    here (see :func:`header_count_warnings`).
    """
    import pandas as pd
    from gaitlab.motion.trials.columns import refuse_duplicate_columns, text_encoding
    path = Path(path)
    header = read_storage_header(path)
    if header.in_degrees is None:
        raise InputError(f"{path}: header has no inDegrees=yes|no line: add one before endheader")
    options = dict(skiprows=header.n_lines, dtype=str, keep_default_na=False, na_values=NA_TEXTS, index_col=False,
                   encoding=text_encoding(path))
    try:
        with warnings.catch_warnings():  # index_col=False drops trailing tabs with a ParserWarning
            warnings.simplefilter("ignore", pd.errors.ParserWarning)
            table = pd.read_csv(path, sep="\t", skipinitialspace=True, **options)
            if table.shape[1] == 1:  # some writers separate with spaces
                table = pd.read_csv(path, sep=r"\s+", **options)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeError) as error:
        raise InputError(f"{path}: cannot read the table after endheader: {' '.join(str(error).split())}: "
                         "fix that line") from error
    table.columns = [str(c).strip() for c in table.columns]
    refuse_duplicate_columns(str(path), table.columns)
    blank = table.eq("")
    trailing = [c for c in table.columns if c.startswith("Unnamed:") and blank[c].all()]
    table = table.drop(columns=trailing)
    blank = blank.drop(columns=trailing)
    if len(table.columns) and blank.iloc[:, -1].any():
        row = int(np.flatnonzero(blank.iloc[:, -1].to_numpy())[0])
        cells = int((~blank.iloc[row].to_numpy()[::-1]).argmax())
        raise InputError(f"{path}: table row {row} (line {header.n_lines + 2 + row}) has {table.shape[1] - cells} "
                         f"cells but the column header names {table.shape[1]}: the file is truncated or was "
                         "edited; fix that line or re-export the file")
    return table.mask(blank), "deg" if header.in_degrees else "rad", header


def header_count_warnings(path: str | Path, header: StorageHeader, table: pd.DataFrame,
                          time_s: np.ndarray) -> list[str]:
    """Messages for header row/column counts (either generation) that disagree with a complete, valid table."""
    messages = []
    for keys, actual, what in ((ROW_KEYS, len(table), "rows"), (COLUMN_KEYS, table.shape[1], "columns")):
        for key in keys:
            declared = header.fields.get(key, "").strip()
            if declared.isdigit() and int(declared) != actual:
                name = {"nrows": "nRows", "ncolumns": "nColumns"}.get(key, key)
                messages.append(f"{path}: header says {name}={declared} but the complete table has {actual} {what} "
                                f"(time {time_s[0]:.3f}-{time_s[-1]:.3f} s): the header count is stale; the table "
                                f"is used as it is (fix {name} to silence this)")
    return messages


__all__ = ["NA_TEXTS", "StorageHeader", "header_count_warnings", "read_storage_header", "read_table"]
