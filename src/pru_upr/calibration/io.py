"""The campaign file: CSV with the columns q1, q2, q3 (encoder readings) and x, y, z (tracker), in m.

Other columns are ignored (a plan's z, alpha, beta, say); the header names the columns in any
order (:mod:`pru_upr.column_csv` reads and writes it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.column_csv import read_columns, write_columns

Array = NDArray[np.float64]

#: Columns a campaign CSV must have.
CALIBRATION_COLUMNS: tuple[str, ...] = ("q1", "q2", "q3", "x", "y", "z")


def read_csv(path: str | Path) -> tuple[Array, Array]:
    """(q (N, 3), measured (N, 3)) from a campaign CSV.

    Raises:
        InputError: Missing file or columns, a non-numeric, NaN or infinite entry (naming the line,
            the column and the value).
    """
    a = read_columns(
        path, CALIBRATION_COLUMNS, what="the campaign", unit=" (m)",
        nonfinite="every value must be finite (drop the row of a pose the tracker lost)",
    )  # fmt: skip
    return a[:, 0:3], a[:, 3:6]


def write_csv(path: str | Path, q: ArrayLike, measured: ArrayLike) -> None:
    """Write a campaign CSV (:data:`CALIBRATION_COLUMNS`), full precision."""
    write_columns(path, CALIBRATION_COLUMNS, q, measured)
