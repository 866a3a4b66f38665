"""The identification data file: CSV with the columns t, q1, q2, q3, tau1, tau2, tau3.

t in s, q in m, tau the motor-side force in N (motor torque x 2 pi / lead). Other columns are
ignored; the header names the columns in any order (:mod:`pru_upr.column_csv` reads and writes it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.column_csv import read_columns, write_columns

Array = NDArray[np.float64]

#: Columns an identification CSV must have.
IDENTIFY_COLUMNS: tuple[str, ...] = ("t", "q1", "q2", "q3", "tau1", "tau2", "tau3")


def read_csv(path: str | Path) -> tuple[Array, Array, Array]:
    """(t (N,), q (N, 3), tau (N, 3)) from an identification CSV.

    Raises:
        InputError: Missing file or columns, a non-numeric or non-finite entry (naming the line
            and column).
    """
    a = read_columns(path, IDENTIFY_COLUMNS, what="identification data")
    return a[:, 0], a[:, 1:4], a[:, 4:7]


def write_csv(path: str | Path, t: ArrayLike, q: ArrayLike, tau: ArrayLike) -> None:
    """Write an identification CSV (:data:`IDENTIFY_COLUMNS`), full precision."""
    write_columns(path, IDENTIFY_COLUMNS, t, q, tau)
