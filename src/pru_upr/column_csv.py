"""Small CSV tables of named float columns: read them naming the bad line, write them exactly.

The identification data (t, q, tau) and the calibration campaign (q, tracker x, y, z) are such
tables: a header names the columns in any order, other columns are ignored, blank lines are
skipped, and a missing column, a short row, a non-number or a non-finite value is refused with
the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError

Array = NDArray[np.float64]


def read_columns(
    path: str | Path, columns: Sequence[str], *, what: str, unit: str = "", nonfinite: str = "values must be finite"
) -> Array:
    """The named columns of a CSV file, (N, len(columns)), in the order of ``columns``.

    Args:
        path: The file.
        columns: The columns it must have.
        what: What the file holds, for the message of a file that cannot be read ("the campaign").
        unit: Said after the expected columns in the message of a missing one (" (m)").
        nonfinite: The end of the message of a NaN or infinite value (what to do about it).

    Raises:
        InputError: Missing file or columns, a row of the wrong length, a non-numeric, NaN or
            infinite entry (naming the line, the column and the value), or no data row.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", name=str(p)) from exc
    except OSError as exc:
        raise InputError(f"cannot read {what} {p}: {exc}", name=str(p)) from exc
    table = list(csv.reader(io.StringIO(text)))
    if not table:
        raise InputError(f"{p}: empty file, expected a header {','.join(columns)}", name=str(p))
    header = [h.strip() for h in table[0]]
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(
            f"{p}: line 1: header lacks columns {missing}; expected {list(columns)}{unit}, got {header}",
            name=str(p),
        )
    idx = [header.index(c) for c in columns]
    values = []
    for k, row in enumerate(table[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{p}: line {k}: {len(row)} fields, the header has {len(header)}", name=str(p))
        vals = []
        for c, i in zip(columns, idx, strict=True):
            try:
                x = float(row[i])
            except ValueError as exc:
                raise InputError(f"{p}: line {k}: column {c} is not a number: {row[i]!r}", name=str(p)) from exc
            if not np.isfinite(x):
                raise InputError(f"{p}: line {k}: column {c} is {row[i]!r}; {nonfinite}", name=str(p))
            vals.append(x)
        values.append(vals)
    if not values:
        raise InputError(f"{p}: no data rows", name=str(p))
    return np.array(values)


def write_columns(path: str | Path, columns: Sequence[str], *blocks: ArrayLike) -> None:
    """Write the blocks side by side under the header ``columns``, every value to full precision."""
    data = np.column_stack([np.asarray(b, dtype=float) for b in blocks])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in data:
        w.writerow([repr(float(x)) for x in row])
    Path(path).write_text(buf.getvalue(), encoding="utf-8")
