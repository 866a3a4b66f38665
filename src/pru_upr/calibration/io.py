"""The campaign file: CSV with the columns q1, q2, q3 (encoder readings) and x, y, z (tracker), in m.

Other columns are ignored (a plan's z, alpha, beta, say); the header names the columns in any
order.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError

Array = NDArray[np.float64]

#: Columns a campaign CSV must have.
CALIBRATION_COLUMNS: tuple[str, ...] = ("q1", "q2", "q3", "x", "y", "z")


def read_csv(path: str | Path) -> tuple[Array, Array]:
    """(q (N, 3), measured (N, 3)) from a campaign CSV.

    Raises:
        InputError: Missing file or columns, a non-numeric, NaN or infinite entry (naming the line,
            the column and the value).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", name=str(p)) from exc
    except OSError as exc:
        raise InputError(f"cannot read the campaign {p}: {exc}", name=str(p)) from exc
    table = list(csv.reader(io.StringIO(text)))
    if not table:
        raise InputError(f"{p}: empty file, expected a header {','.join(CALIBRATION_COLUMNS)}", name=str(p))
    header = [h.strip() for h in table[0]]
    missing = [c for c in CALIBRATION_COLUMNS if c not in header]
    if missing:
        raise InputError(
            f"{p}: line 1: header lacks columns {missing}; expected {list(CALIBRATION_COLUMNS)} (m), got {header}",
            name=str(p),
        )
    idx = [header.index(c) for c in CALIBRATION_COLUMNS]
    values = []
    for k, row in enumerate(table[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{p}: line {k}: {len(row)} fields, the header has {len(header)}", name=str(p))
        vals = []
        for c, i in zip(CALIBRATION_COLUMNS, idx, strict=True):
            try:
                x = float(row[i])
            except ValueError as exc:
                raise InputError(f"{p}: line {k}: column {c} is not a number: {row[i]!r}", name=str(p)) from exc
            if not np.isfinite(x):
                raise InputError(
                    f"{p}: line {k}: column {c} is {row[i]!r}; every value must be finite (drop the row "
                    "of a pose the tracker lost)",
                    name=str(p),
                )
            vals.append(x)
        values.append(vals)
    if not values:
        raise InputError(f"{p}: no data rows", name=str(p))
    a = np.array(values)
    return a[:, 0:3], a[:, 3:6]


def write_csv(path: str | Path, q: ArrayLike, measured: ArrayLike) -> None:
    """Write a campaign CSV (:data:`CALIBRATION_COLUMNS`), full precision."""
    data = np.column_stack([np.asarray(q, dtype=float), np.asarray(measured, dtype=float)])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CALIBRATION_COLUMNS)
    for row in data:
        w.writerow([repr(float(x)) for x in row])
    Path(path).write_text(buf.getvalue(), encoding="utf-8")
