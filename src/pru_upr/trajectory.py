"""Platform trajectories in the independent coordinates eta = (z, alpha, beta).

A :class:`Trajectory` holds samples of eta and its first two time derivatives. The
constructors here give exact derivatives: the paper's helix (eq. 48) and tool-point paths are
differentiated by forward propagation of hyper-dual numbers through their closed forms, not by
finite differences.
"""

from __future__ import annotations

import csv
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _jets as J
from pru_upr import kinematics
from pru_upr.errors import TrajectoryError
from pru_upr.parameters import Geometry

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Column names of the CSV layout.
CSV_COLUMNS: tuple[str, ...] = (
    "t",
    "z",
    "alpha",
    "beta",
    "z_dot",
    "alpha_dot",
    "beta_dot",
    "z_ddot",
    "alpha_ddot",
    "beta_ddot",
)


@dataclass(frozen=True)
class Trajectory:
    """Samples of a platform motion.

    Attributes:
        t: (N,) strictly increasing times (s).
        eta: (N, 3) poses (z, alpha, beta) in m and rad.
        eta_dot: (N, 3) rates.
        eta_ddot: (N, 3) accelerations.

    The arrays are copied and made read-only on construction.

    Raises:
        TrajectoryError: Shapes disagree, values are not finite, or t is not increasing.
    """

    t: Array
    eta: Array
    eta_dot: Array
    eta_ddot: Array

    def __post_init__(self) -> None:
        t = _float_array(self.t, "t")
        if t.ndim != 1 or t.size == 0:
            raise TrajectoryError(f"t must be a non-empty 1-D array, got shape {t.shape}")
        n = t.size
        for name in ("eta", "eta_dot", "eta_ddot"):
            a = _float_array(getattr(self, name), name)
            if a.shape != (n, 3):
                raise TrajectoryError(f"{name} must have shape ({n}, 3) to match t, got {a.shape}")
            bad = ~np.isfinite(a)
            if bad.any():
                i, j = np.argwhere(bad)[0]
                raise TrajectoryError(f"{name}[{i}, {j}] is {a[i, j]}; samples must be finite", index=int(i))
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if not np.isfinite(t).all():
            i = int(np.argmax(~np.isfinite(t)))
            raise TrajectoryError(f"t[{i}] is {t[i]}; times must be finite", index=i)
        dt = np.diff(t)
        if (dt <= 0).any():
            i = int(np.argmax(dt <= 0)) + 1
            raise TrajectoryError(
                f"t must be strictly increasing: t[{i}] = {t[i]} follows t[{i - 1}] = {t[i - 1]}", index=i
            )
        t.setflags(write=False)
        object.__setattr__(self, "t", t)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """t[-1] - t[0] (s)."""
        return float(self.t[-1] - self.t[0])

    def slice(self, start: int, stop: int | None = None, step: int = 1) -> Trajectory:
        """A sub-trajectory of samples start:stop:step."""
        s = slice(start, stop, step)
        return Trajectory(self.t[s], self.eta[s], self.eta_dot[s], self.eta_ddot[s])

    # CSV ---------------------------------------------------------------------------------------
    def to_csv(self, path: str | Path) -> None:
        """Write the trajectory as CSV with the header :data:`CSV_COLUMNS` (17 significant digits)."""
        data = np.column_stack([self.t, self.eta, self.eta_dot, self.eta_ddot])
        np.savetxt(path, data, fmt="%.17g", delimiter=",", header=",".join(CSV_COLUMNS), comments="", encoding="utf-8")

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`to_csv` (see :func:`read_csv`).

        The header must name the columns of :data:`CSV_COLUMNS` (any order). Bad rows are
        reported by their line number in the file.

        Raises:
            TrajectoryError: Missing file or column, a non-numeric or non-finite entry, or
                times that do not increase.
        """
        return read_csv(path)[0]

    @classmethod
    def _trusted(cls, t: Array, eta: Array, eta_dot: Array, eta_ddot: Array) -> Trajectory:
        """A trajectory of arrays already checked (shapes, finite, t increasing), without copies."""
        out = object.__new__(cls)
        for name, a in (("t", t), ("eta", eta), ("eta_dot", eta_dot), ("eta_ddot", eta_ddot)):
            a.setflags(write=False)
            object.__setattr__(out, name, a)
        return out


def read_csv(path: str | Path) -> tuple[Trajectory, NDArray[np.int64]]:
    """Read a trajectory CSV; also return the file line number of every sample, (N,) int64.

    The numbers are parsed by pyarrow's multi-threaded CSV reader, straight into the
    trajectory's arrays (one copy of the data beside Arrow's buffers). A UTF-8 byte-order mark
    (spreadsheet exports write one) is skipped. A file pyarrow refuses (a non-numeric field, a
    row with the wrong number of fields, a blank line, padding spaces) is read again line by
    line with the :mod:`csv` module, which accepts what it can (blank lines, spaces around
    numbers) and reports the first bad row by its line number.

    Raises:
        TrajectoryError: As :meth:`Trajectory.from_csv`.
    """
    if not isinstance(path, str | os.PathLike):
        raise TrajectoryError(f"path must be a str or pathlib.Path, got {type(path).__name__} {path!r:.60}")
    p = Path(path)
    header = _read_header(p)
    idx = [header.index(c) for c in CSV_COLUMNS]
    columns = _read_columns_fast(p, len(header), idx)
    if columns is None:
        return _read_csv_by_line(p, header, idx)
    t, eta, eta_dot, eta_ddot = columns
    n = t.size
    if n == 0:
        raise TrajectoryError(f"{p}: no data rows", line=2)
    lines = np.arange(2, n + 2, dtype=np.int64)  # no blank lines on this path
    for name, a in (("eta", eta), ("eta_dot", eta_dot), ("eta_ddot", eta_ddot), ("t", t[:, None])):
        finite = np.isfinite(a)
        if not finite.all():
            i, j = np.argwhere(~finite)[0]
            col = "t" if name == "t" else CSV_COLUMNS[1 + 3 * ("eta", "eta_dot", "eta_ddot").index(name) + int(j)]
            raise TrajectoryError(f"{p}: line {lines[i]}: {col} is not finite", line=int(lines[i]), index=int(i))
    _check_increasing(p, t, lines)
    return Trajectory._trusted(t, eta, eta_dot, eta_ddot), lines


def _read_header(p: Path) -> list[str]:
    """The stripped header fields of a trajectory CSV (BOM skipped), checked for the columns."""
    try:
        with p.open(encoding="utf-8-sig", newline="") as fh:
            first = fh.readline()
    except UnicodeDecodeError as exc:
        raise TrajectoryError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", line=1) from exc
    except OSError as exc:
        raise TrajectoryError(f"cannot read trajectory file {p}: {exc}") from exc
    if not first.strip():
        raise TrajectoryError(f"{p}: empty file, expected a header {','.join(CSV_COLUMNS)}", line=1)
    header = [h.strip() for h in next(csv.reader([first]))]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        try:  # a binary file whose first line happens to decode: say what it is
            p.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise TrajectoryError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", line=1) from exc
        raise TrajectoryError(f"{p}: line 1: header lacks columns {missing}; expected {list(CSV_COLUMNS)}", line=1)
    return header


def _read_columns_fast(p: Path, width: int, idx: list[int]) -> tuple[Array, Array, Array, Array] | None:
    """The columns t (N,), eta, eta_dot, eta_ddot (N, 3) by pyarrow; None when pyarrow refuses the file."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:  # a dependency, but the line reader still works without it
        logger.warning("pyarrow is not installed: reading %s line by line (slow)", p)
        return None

    names = [f"c{k}" for k in range(width)]
    wanted = [names[k] for k in idx]
    try:
        table = pacsv.read_csv(
            p,
            read_options=pacsv.ReadOptions(skip_rows=1, column_names=names),
            parse_options=pacsv.ParseOptions(delimiter=",", quote_char='"', ignore_empty_lines=False),
            convert_options=pacsv.ConvertOptions(
                column_types=dict.fromkeys(wanted, pa.float64()),
                include_columns=wanted,
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, UnicodeDecodeError) as exc:
        logger.debug("%s: pyarrow refused the file (%s); reading it line by line", p, exc)
        return None
    except OSError as exc:
        raise TrajectoryError(f"cannot read trajectory file {p}: {exc}") from exc
    n = table.num_rows
    out = (np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))
    for k, name in enumerate(wanted):
        dest = out[0] if k == 0 else out[1 + (k - 1) // 3][:, (k - 1) % 3]
        pos = 0
        for chunk in table.column(name).chunks:  # zero-copy views of Arrow's buffers
            m = len(chunk)
            dest[pos : pos + m] = chunk.to_numpy(zero_copy_only=True)
            pos += m
    return out


def _check_increasing(p: Path, t: Array, lines: NDArray[np.int64]) -> None:
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        raise TrajectoryError(f"{p}: line {lines[i]}: t = {t[i]} does not increase", line=int(lines[i]), index=i)


def _read_csv_by_line(p: Path, header: list[str], idx: list[int]) -> tuple[Trajectory, NDArray[np.int64]]:
    """The line-by-line reader (:mod:`csv`): blank lines skipped, the first bad row named."""
    values: list[list[float]] = []
    lines: list[int] = []
    try:
        with p.open(encoding="utf-8-sig", newline="") as fh:
            rows = csv.reader(fh)
            next(rows)
            for k, row in enumerate(rows, start=2):
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) != len(header):
                    raise TrajectoryError(f"{p}: line {k}: {len(row)} fields, header has {len(header)}", line=k)
                try:
                    vals = [float(row[i]) for i in idx]
                except ValueError as exc:
                    raise TrajectoryError(f"{p}: line {k}: not a number ({exc})", line=k) from exc
                if not all(np.isfinite(vals)):
                    col = CSV_COLUMNS[int(np.argmax(~np.isfinite(vals)))]
                    raise TrajectoryError(f"{p}: line {k}: {col} is not finite", line=k)
                values.append(vals)
                lines.append(k)
    except UnicodeDecodeError as exc:
        raise TrajectoryError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", line=1) from exc
    except OSError as exc:
        raise TrajectoryError(f"cannot read trajectory file {p}: {exc}") from exc
    if not values:
        raise TrajectoryError(f"{p}: no data rows", line=2)
    a = np.array(values)
    line_numbers = np.array(lines, dtype=np.int64)
    _check_increasing(p, a[:, 0], line_numbers)
    return Trajectory(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10]), line_numbers


def _time_jet(t: Array) -> J.Jet:
    one = np.ones_like(t)
    return J.Jet(t, one, one, np.zeros_like(t))


def _from_jets(t: Array, z: J.Jet, a: J.Jet, b: J.Jet) -> Trajectory:
    n = t.size
    parts = [[np.broadcast_to(getattr(c, part), (n,)) for c in (z, a, b)] for part in ("x", "da", "dab")]
    return Trajectory(t, np.stack(parts[0], -1), np.stack(parts[1], -1), np.stack(parts[2], -1))


#: Most samples a generated trajectory may have (a guard against typos that exhaust memory).
MAX_SAMPLES = 10_000_000


def _float_array(x: ArrayLike, name: str) -> Array:
    """A float64 copy of x; booleans, complex numbers, strings and objects are refused."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(f"{name} must be numeric with a regular shape, got {x!r:.80}") from exc
    if raw.dtype.kind not in "iuf":
        raise TrajectoryError(f"{name} must hold real numbers (int or float), got dtype {raw.dtype}: {x!r:.80}")
    return np.array(raw, dtype=np.float64, copy=True)


def _times(t: ArrayLike | None, duration: float, samples: int) -> Array:
    if t is None:
        if not isinstance(samples, int | np.integer) or isinstance(samples, bool):
            raise TrajectoryError(f"samples must be a whole number, got {samples!r}")
        if not 2 <= samples <= MAX_SAMPLES:
            raise TrajectoryError(f"samples must be in [2, {MAX_SAMPLES}], got {samples}")
        return np.linspace(0.0, duration, int(samples))
    arr = np.atleast_1d(_float_array(t, "t"))
    if arr.ndim != 1:
        raise TrajectoryError(f"t must be 1-D, got shape {arr.shape}")
    return arr


def paper_helix(t: ArrayLike | None = None, *, samples: int = 601, H: float = 0.049) -> Trajectory:
    """The paper's reference trajectory (eq. 48), with exact derivatives.

    alpha = atan(0.015 sin(pi t) / (0.15 + 0.03 pi t)), beta = asin(0.015 cos(pi t) / H),
    z = 0.15 + 0.03 pi t - H cos(alpha) cos(beta). The tool point traces the helix
    x' = 0.015 cos(pi t), y' = 0.015 sin(pi t), z' = 0.15 + 0.03 pi t.

    Args:
        t: Times (s). By default ``samples`` points over [0, 0.6] s.
        samples: Number of samples when t is not given.
        H: Tool offset oo' (m); eq. 48 uses 0.049.
    """
    if not (isinstance(H, int | float | np.floating) and np.isfinite(H) and H > 0.015):
        raise TrajectoryError(f"H must be a length above the helix radius 0.015 m (asin(0.015/H)), got {H!r}")
    tt = _times(t, 0.6, samples)
    tj = _time_jet(tt)
    x = 0.015 * J.cos(np.pi * tj)
    y = 0.015 * J.sin(np.pi * tj)
    zt = 0.15 + 0.03 * np.pi * tj
    a = J.arctan(y / zt)
    b = J.arcsin(x / H)
    z = zt - H * J.cos(a) * J.cos(b)
    return _from_jets(tt, z, a, b)


def tool_path(
    geometry: Geometry,
    t: ArrayLike,
    position: ArrayLike,
    velocity: ArrayLike,
    acceleration: ArrayLike,
) -> Trajectory:
    """A platform trajectory that moves the tool point o' along a given path.

    Uses the closed form alpha = atan(y'/z'), beta = asin(x'/H), z = z' - H c(alpha) c(beta),
    differentiated exactly along the path.

    Args:
        geometry: Lengths (only H is used on the ideal robot; a built one goes through
            :func:`pru_upr.kinematics.eta_of_tool_motion`).
        t: (N,) times (s).
        position: (N, 3) tool-point positions (m).
        velocity: (N, 3) their time derivatives.
        acceleration: (N, 3) their second derivatives.

    Raises:
        TrajectoryError: Shapes disagree, or the path leaves |x'| < H, z' > 0.
    """
    tt = _times(t, 0.0, 0)
    n = tt.size
    arrays = []
    for name, arr in (("position", position), ("velocity", velocity), ("acceleration", acceleration)):
        a = _float_array(arr, name)
        if a.shape != (n, 3):
            raise TrajectoryError(f"{name} must have shape ({n}, 3), got {a.shape}")
        arrays.append(a)
    P, V, A = arrays
    H = geometry.H
    bad = (np.abs(P[:, 0]) >= H) | (P[:, 2] <= 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise TrajectoryError(
            f"tool path sample {i} at {P[i]} m is unreachable: need |x'| < H = {H} m and z' > 0", index=i
        )
    if not geometry.is_ideal:  # the built robot: Newton on o'(eta), exact rates (kinematics)
        eta, ed, edd = kinematics.eta_of_tool_motion(geometry, P, V, A)
        return Trajectory(tt, eta, ed, edd)
    x, y, z = (J.Jet(P[:, k], V[:, k], V[:, k], A[:, k]) for k in range(3))
    a = J.arctan(y / z)
    b = J.arcsin(x / H)
    zz = z - H * J.cos(a) * J.cos(b)
    return _from_jets(tt, zz, a, b)


def tool_path_from_function(
    geometry: Geometry, t: ArrayLike, path: Callable[[J.Jet], tuple[J.Jet, J.Jet, J.Jet]]
) -> Trajectory:
    """A trajectory from a tool-point path given as a closed-form function of time.

    ``path`` receives a jet of time and returns the jets of (x', y', z'); write it with the
    functions of :mod:`pru_upr._jets` (``sin``, ``cos``, ...), which also accept arrays.
    """
    tt = _times(t, 0.0, 0)
    x, y, z = path(_time_jet(tt))
    n = tt.size
    stack = [np.stack([np.broadcast_to(getattr(c, p), (n,)) for c in (x, y, z)], -1) for p in ("x", "da", "dab")]
    return tool_path(geometry, tt, *stack)


def quintic(
    eta_start: ArrayLike,
    eta_end: ArrayLike,
    duration: float,
    *,
    samples: int = 201,
) -> Trajectory:
    """Point-to-point motion with zero rate and acceleration at both ends (quintic in time).

    eta(t) = eta_start + (eta_end - eta_start) s(t/T), s(x) = 10 x^3 - 15 x^4 + 6 x^5.
    """
    e0 = _float_array(eta_start, "eta_start")
    e1 = _float_array(eta_end, "eta_end")
    if e0.shape != (3,) or e1.shape != (3,):
        raise TrajectoryError(f"eta_start and eta_end must have shape (3,), got {e0.shape} and {e1.shape}")
    if not (np.isfinite(e0).all() and np.isfinite(e1).all()):
        raise TrajectoryError("eta_start and eta_end must be finite")
    try:
        duration = float(duration)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(f"duration must be a number of seconds, got {duration!r}") from exc
    if not (np.isfinite(duration) and duration > 0):
        raise TrajectoryError(f"duration must be > 0 s, got {duration}")
    tt = _times(None, duration, samples)
    x = tt / duration
    s = 10 * x**3 - 15 * x**4 + 6 * x**5
    sd = (30 * x**2 - 60 * x**3 + 30 * x**4) / duration
    sdd = (60 * x - 180 * x**2 + 120 * x**3) / duration**2
    d = e1 - e0
    return Trajectory(tt, e0 + s[:, None] * d, sd[:, None] * d, sdd[:, None] * d)
