"""Checks of a campaign's data: shapes, NaN rows, units, poses inside the workspace, enough poses."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.errors import IdentificationError, InputError, WorkspaceError
from pru_upr.parameters import Parameters

Array = NDArray[np.float64]
Measure = Literal["position"]

#: Ratio of the spread of the measured points to that of the model's above which (or below its
#: inverse) the measurements are taken to be in other units than m (mm gives 1000).
UNITS_RATIO = 30.0
#: Final rms residual per axis, in units of the stated noise, above which the fit reports
#: "units?" rather than a result: a fit in m of data in mm leaves ~1e5 sigma.
UNITS_RESIDUAL = 1000.0


def check_measure(measure: str) -> Measure:
    """Refuse a measurement kind other than ``"position"`` (one reflector, three coordinates)."""
    if measure != "position":
        raise InputError(f"measure must be 'position' (the position of one reflector), got {measure!r}", name="measure")
    return "position"


def check_seed(seed: object, name: str = "seed") -> int:
    """Refuse a random seed that is not a whole number >= 0 (numpy's generators need one)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"{name} must be a whole number >= 0, got {seed!r}", name=name)
    return int(seed)


def check_noise(sigma: object) -> float:
    """Refuse a simulated tracker noise that is not a finite number >= 0 (m per axis)."""
    if isinstance(sigma, bool) or not (isinstance(sigma, int | float) and np.isfinite(sigma) and sigma >= 0):
        raise InputError(f"sigma must be a noise level >= 0 in m, got {sigma!r}", name="sigma")
    return float(sigma)


def point(x: ArrayLike, name: str) -> Array:
    """A (3,) array of finite numbers (m), refusing anything else with the value."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be 3 numbers (u, v, w) in m, got {x!r:.80}", name=name) from exc
    if a.shape != (3,) or not np.isfinite(a).all():
        raise InputError(
            f"{name} must be 3 finite numbers (u, v, w) in m, got {np.array2string(a, precision=6)}",
            name=name,
            shape=a.shape,
        )
    return a


def rows(x: ArrayLike, name: str, width: int = 3, first_row: int = 0) -> Array:
    """A (N, width) float array, refusing bad shapes and NaN or infinite rows (naming the first).

    Args:
        x: The array.
        name: Its name in messages (``"q"``, ``"measured"``).
        width: Columns expected.
        first_row: Number of the first row in messages (a CSV's first data line, say).

    Raises:
        InputError: Not (N, width), or a row holds NaN or infinity.
    """
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an array of numbers, got {type(x).__name__}", name=name) from exc
    if a.ndim != 2 or a.shape[1] != width:
        raise InputError(f"{name} must have shape (N, {width}), got {a.shape}", name=name, shape=a.shape)
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise InputError(
            f"{name} row {i + first_row} column {j + 1} is {a[i, j]} (not a finite number); "
            f"{int(bad.any(axis=1).sum())} of {a.shape[0]} rows hold NaN or infinity: drop them",
            name=name,
            shape=a.shape,
        )
    a.setflags(write=False)
    return a


def same_rows(q: Array, measured: Array) -> None:
    """Refuse readings and measurements of different lengths."""
    if q.shape[0] != measured.shape[0]:
        raise InputError(
            f"q has {q.shape[0]} rows but measured has {measured.shape[0]}; one measurement per pose",
            name="measured",
            shape=measured.shape,
        )


def readings_inside(params: Parameters, q: Array, first_row: int = 0) -> None:
    """Refuse encoder readings outside the actuator limits, naming the row and the value."""
    lo, hi = np.asarray(params.limits.actuator_lower), np.asarray(params.limits.actuator_upper)
    bad = (q < lo) | (q > hi)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise WorkspaceError(
            f"row {i + first_row}: q{j + 1} = {q[i, j]:.6g} m is outside the actuator limits "
            f"[{lo[j]:.6g}, {hi[j]:.6g}] m: that pose is outside the workspace",
            limb=j + 1,
            condition="actuator_limit",
            value=float(q[i, j]),
            limit=(float(lo[j]), float(hi[j])),
            index=i,
        )


def poses_inside(params: Parameters, eta: Array, first_row: int = 0) -> None:
    """Refuse poses outside the workspace or too near a singularity, naming the row."""
    err = kin.first_violation(params.geometry, eta, params.limits)
    if err is None:
        err = kin.first_singularity(params.geometry, eta, params.limits.actuator_condition)  # type: ignore[assignment]
    if err is not None:
        i = err.index if err.index is not None else 0
        err.args = (f"row {i + first_row}: eta = {np.array2string(eta[i], precision=6)}: {err}",)
        raise err


def spread(points: Array) -> float:
    """Rms distance of points (N, 3) to their centroid (m)."""
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def units(model_points: Array, measured: Array) -> None:
    """Refuse measurements whose spread is far from the model's: not in m ("units?").

    Raises:
        InputError: The ratio of the spreads is above :data:`UNITS_RATIO` or below its inverse.
    """
    s_model, s_meas = spread(model_points), spread(measured)
    ratio = s_meas / s_model if s_model > 0 else math.inf
    if ratio > UNITS_RATIO or ratio < 1.0 / UNITS_RATIO:
        guess = " (mm? divide by 1000)" if 300 < ratio < 3000 else ""
        raise InputError(
            f"units? the measured points spread over {s_meas:.4g} (rms about their centroid) but the "
            f"model's over {s_model:.4g} m, {ratio:.4g} times as much{guess}; the tracker readings must be in m",
            name="measured",
            shape=measured.shape,
        )


def enough_poses(n: int, unknowns: int, build_errors: tuple[str, ...]) -> None:
    """Refuse a campaign with fewer poses than its unknowns need (three readings per pose).

    ``unknowns`` counts the nine tracker and reflector ones and the identifiable build errors;
    the fit needs 3 N > unknowns (one reading more than unknowns, to estimate the noise).
    """
    need = unknowns // 3 + 1
    if n < need:
        raise IdentificationError(
            f"{n} poses give {3 * n} readings, but the {unknowns} identifiable combinations (9 for the "
            f"tracker frame and the reflector, {unknowns - 9} build errors: {', '.join(build_errors)}) "
            f"need at least {need} poses (3 N > {unknowns}); several times that for a useful accuracy",
            rank=3 * n,
            expected=unknowns,
            undetermined=build_errors,
        )
