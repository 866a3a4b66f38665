"""The identification data file: CSV with the columns t, q1, q2, q3, tau1, tau2, tau3.

t in s, q in m, tau the motor-side force in N (motor torque x 2 pi / lead). Other columns are
ignored; the header names the columns in any order.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError

Array = NDArray[np.float64]

#: Columns an identification CSV must have.
IDENTIFY_COLUMNS: tuple[str, ...] = ("t", "q1", "q2", "q3", "tau1", "tau2", "tau3")


def read_csv(path: str | Path) -> tuple[Array, Array, Array]:
    """(t (N,), q (N, 3), tau (N, 3)) from an identification CSV.

    Raises:
        InputError: Missing file or columns, a non-numeric or non-finite entry (naming the line
            and column).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", name=str(p)) from exc
    except OSError as exc:
        raise InputError(f"cannot read identification data {p}: {exc}", name=str(p)) from exc
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputError(f"{p}: empty file, expected a header {','.join(IDENTIFY_COLUMNS)}", name=str(p))
    header = [h.strip() for h in rows[0]]
    missing = [c for c in IDENTIFY_COLUMNS if c not in header]
    if missing:
        raise InputError(
            f"{p}: line 1: header lacks columns {missing}; expected {list(IDENTIFY_COLUMNS)}, got {header}",
            name=str(p),
        )
    idx = [header.index(c) for c in IDENTIFY_COLUMNS]
    values = []
    for k, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{p}: line {k}: {len(row)} fields, the header has {len(header)}", name=str(p))
        vals = []
        for c, i in zip(IDENTIFY_COLUMNS, idx, strict=True):
            try:
                x = float(row[i])
            except ValueError as exc:
                raise InputError(f"{p}: line {k}: column {c} is not a number: {row[i]!r}", name=str(p)) from exc
            if not np.isfinite(x):
                raise InputError(f"{p}: line {k}: column {c} is {row[i]!r}; values must be finite", name=str(p))
            vals.append(x)
        values.append(vals)
    if not values:
        raise InputError(f"{p}: no data rows", name=str(p))
    a = np.array(values)
    return a[:, 0], a[:, 1:4], a[:, 4:7]


def write_csv(path: str | Path, t: ArrayLike, q: ArrayLike, tau: ArrayLike) -> None:
    """Write an identification CSV (:data:`IDENTIFY_COLUMNS`), full precision."""
    data = np.column_stack([np.asarray(t, dtype=float), np.asarray(q, dtype=float), np.asarray(tau, dtype=float)])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(IDENTIFY_COLUMNS)
    for row in data:
        w.writerow([repr(float(x)) for x in row])
    Path(path).write_text(buf.getvalue(), encoding="utf-8")
