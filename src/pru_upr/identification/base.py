"""Base parameters: the combinations of the 79 standard parameters that the forces determine.

Many columns of the regressor are zero (a link turning about x alone never shows its Iyy) or
combinations of others (a slider's mass adds to the link's on the same axis). The base
parameters are found numerically (Gautier 1990): stack the regressor over random states,
normalise every column to unit norm (so that the rank decision does not depend on units), and
run a QR decomposition with column pivoting (``scipy.linalg.qr(pivoting=True)``). The rank r is
the number of diagonal entries of R above ``tolerance`` times the largest. The independent
columns are then chosen in the standard order (each column kept when it adds a direction, a QR
without pivoting; the pivoted choice is kept should that scan not find r), so that the names do
not depend on the random states; the others are their combinations:
``Y_dep = Y_ind K`` (K by least squares, checked to rounding), so that

    Y pi = Y_ind beta,   beta = pi_ind + K pi_dep.

Each base parameter is named by its independent column and lists the dependent columns it
absorbs (:attr:`BaseParameters.expressions`).

The motor-side force the data hold carries the drives' efficiency on every column but the
armature's (:func:`~pru_upr.identification.regressor.motor_side_regressor`). A gain that differs
between rows (forward and back efficiencies differ for a lossy drive) separates a slider's
armature from the masses moving with it, which a constant gain merges: :func:`base_parameters`
therefore stacks the motor-side regressor with a gain drawn at random per row in
:data:`GAIN_RANGE` (the efficiencies are unknowns of the fit, :mod:`.efficiency`, so the
structure must not depend on the nominal set's figures), unless told ``efficiency=False``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.errors import InputError
from pru_upr.identification.regressor import motor_side_regressor, regressor
from pru_upr.inertial_parameters import N_PARAMETERS, PARAMETER_NAMES
from pru_upr.parameters import Parameters

Array = NDArray[np.float64]

#: Relative size of a diagonal entry of R (unit-norm columns) below which a direction counts
#: as not determined. Structural zeros sit at ~1e-15; the smallest base direction at ~1e-4.
RANK_TOLERANCE = 1e-8
#: Columns whose norm is below this fraction of the largest are structural zeros.
ZERO_COLUMN = 1e-10
#: Entries of K below this (relative to the column scales) are printed as absent.
_K_PRINT = 1e-9

#: Box of poses the random states are drawn from: z (m), alpha (rad), beta (rad).
STATE_BOX = ((0.10, 0.20), (-0.45, 0.45), (-0.4, 0.3))
#: Spread of the random rates (m/s, rad/s, rad/s) and accelerations (m/s^2, rad/s^2, rad/s^2).
RATE_SCALE = (0.1, 1.0, 1.0)
ACCELERATION_SCALE = (1.0, 10.0, 10.0)
#: Range of the random per-row gains of the motor-side structure (efficiencies 0.7 to 1 / 0.7).
GAIN_RANGE = (0.7, 1.0 / 0.7)


def random_states(params: Parameters, n: int, seed: int = 0, max_condition: float = 1e3) -> tuple[Array, Array, Array]:
    """Random states (eta, eta_dot, eta_ddot), n of each (n, 3), inside the workspace and limits.

    Poses are drawn uniformly in :data:`STATE_BOX` and kept when they are reachable, inside the
    limits and cond(J_d) <= ``max_condition``; rates and accelerations are normal with the
    spreads :data:`RATE_SCALE` and :data:`ACCELERATION_SCALE`.

    Raises:
        InputError: n < 1, or too few poses of the box are usable for this geometry.
    """
    if n < 1:
        raise InputError(f"n must be >= 1, got {n}", name="n")
    rng = np.random.default_rng(seed)
    lo, hi = np.array(STATE_BOX).T
    kept: list[Array] = []
    count = 0
    for _ in range(50):
        e = rng.uniform(lo, hi, size=(4 * n, 3))
        rep = kin.check(params.geometry, e, params.limits)
        ok = rep.reachable & (rep.actuator_condition <= max_condition)
        kept.append(e[ok])
        count += int(ok.sum())
        if count >= n:
            break
    else:
        raise InputError(
            f"only {count} of the poses drawn in {STATE_BOX} are reachable with cond(J_d) <= {max_condition:g}",
            name="params",
        )
    eta = np.concatenate(kept)[:n]
    eta_dot = rng.normal(size=(n, 3)) * RATE_SCALE
    eta_ddot = rng.normal(size=(n, 3)) * ACCELERATION_SCALE
    return eta, eta_dot, eta_ddot


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations of the standard parameters.

    Attributes:
        independent: (r,) standard columns kept, in increasing order.
        dependent: (79 - r,) the other columns.
        K: (r, 79 - r) ``beta = pi[independent] + K pi[dependent]``.
        names: (r,) the standard name of each base parameter's independent column.
        expressions: (r,) each base parameter written out, e.g. ``"link_1.m + 1*slider_1.m"``.
        diagonal: (79,) |R_ii| of the pivoted QR, relative to the largest (unit-norm columns).
        tolerance: The rank tolerance that was used.
        residual: max |Y_dep - Y_ind K| over the stacked regressor, relative to max |Y|.
    """

    independent: tuple[int, ...]
    dependent: tuple[int, ...]
    K: Array
    names: tuple[str, ...]
    expressions: tuple[str, ...]
    diagonal: Array
    tolerance: float
    residual: float

    @property
    def count(self) -> int:
        """Number of base parameters r."""
        return len(self.independent)

    @property
    def matrix(self) -> Array:
        """(r, 79) E with ``beta = E pi``."""
        E = np.zeros((self.count, N_PARAMETERS))
        E[:, list(self.independent)] = np.eye(self.count)
        E[:, list(self.dependent)] = self.K
        return E

    def base_vector(self, pi: ArrayLike) -> Array:
        """The base parameters beta (r,) of standard parameters pi (79,) (or (..., 79))."""
        return np.asarray(pi, dtype=np.float64) @ self.matrix.T

    def base_regressor(self, Y: ArrayLike) -> Array:
        """The independent columns (..., r) of a regressor (..., 79): ``Y pi = Y_ind beta``."""
        return np.asarray(Y, dtype=np.float64)[..., list(self.independent)]

    def table(self) -> str:
        """One line per base parameter: index, expression."""
        return "\n".join(f"{k:3d}  {e}" for k, e in enumerate(self.expressions))


def find_base(Y: ArrayLike, tolerance: float = RANK_TOLERANCE) -> BaseParameters:
    """Base parameters of a stacked regressor (M, 79) (module docstring).

    Raises:
        InputError: Y is not (M, 79) with finite entries, or is all zero.
    """
    W = np.asarray(Y, dtype=np.float64)
    if W.ndim != 2 or W.shape[1] != N_PARAMETERS or not np.isfinite(W).all():
        raise InputError(f"Y must be a finite (M, {N_PARAMETERS}) array, got shape {W.shape}", name="Y")
    norms = np.linalg.norm(W, axis=0)
    if not (norms > 0).any():
        raise InputError("Y is all zero: no parameter shows in these forces", name="Y")
    # a column of rounding noise only (a structural zero) would become a unit vector: zero it
    live = norms > ZERO_COLUMN * norms.max()
    scale = np.where(live, norms, 1.0)
    Wn = np.where(live, W / scale, 0.0)
    _, R, piv = scipy.linalg.qr(Wn, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rel = np.zeros(N_PARAMETERS)
    rel[piv[: d.size]] = d / d[0]
    rank = int(np.sum(d > tolerance * d[0]))
    ind, dep = np.sort(piv[:rank]), np.sort(piv[rank:])
    # name the base parameters after the earliest columns of the standard order: scan it and keep
    # each column that adds a direction (QR without pivoting); the pivoted rank decides the count
    _, R0 = scipy.linalg.qr(Wn, mode="economic")
    scan = np.flatnonzero(np.abs(np.diag(R0)) > tolerance * d[0])
    if scan.size == rank and np.linalg.matrix_rank(Wn[:, scan], tol=tolerance * d[0]) == rank:
        ind, dep = scan, np.setdiff1d(np.arange(N_PARAMETERS), scan)
    Gi = Wn[:, ind].T @ Wn[:, ind]  # small normal equations: the independent columns are well conditioned
    Kn = np.linalg.solve(Gi, Wn[:, ind].T @ Wn[:, dep])
    K = Kn * scale[dep][None, :] / scale[ind][:, None]
    residual = float(np.abs(W[:, dep] - W[:, ind] @ K).max(initial=0.0) / np.abs(W).max())
    K[np.abs(Kn) < _K_PRINT] = 0.0
    names = tuple(PARAMETER_NAMES[i] for i in ind)
    expressions = []
    for r, i in enumerate(ind):
        terms = [PARAMETER_NAMES[i]]
        for c, j in enumerate(dep):
            k = K[r, c]
            if k != 0.0:
                terms.append(f"{'-' if k < 0 else '+'} {abs(k):.6g}*{PARAMETER_NAMES[j]}")
        expressions.append(" ".join(terms))
    for a in (K, rel):
        a.setflags(write=False)
    return BaseParameters(
        independent=tuple(int(i) for i in ind),
        dependent=tuple(int(j) for j in dep),
        K=K,
        names=names,
        expressions=tuple(expressions),
        diagonal=rel,
        tolerance=tolerance,
        residual=residual,
    )


def base_parameters(
    params: Parameters,
    samples: int = 300,
    seed: int = 0,
    tolerance: float = RANK_TOLERANCE,
    efficiency: bool = True,
) -> BaseParameters:
    """The base parameters of this robot, from ``samples`` random states (module docstring).

    The result depends on the geometry, gravity and limits only, and is cached on them.

    Args:
        params: The parameter set (geometry, gravity, limits).
        samples: Random states stacked (3 rows each).
        seed: Seed of the random states.
        tolerance: Rank tolerance (:data:`RANK_TOLERANCE`).
        efficiency: Stack the motor-side regressor with random per-row gains (module
            docstring); False stacks the linear-side one, ``inverse_dynamics(drives=True)``.
    """
    lim = params.limits
    key = (
        params.geometry,
        params.gravity,
        lim.actuator_lower,
        lim.actuator_upper,
        tuple(sorted(lim.passive.items())),
    )
    full_key = (key, samples, seed, tolerance, efficiency)
    if full_key not in _CACHE:
        if len(_CACHE) >= 32:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[full_key] = _base_parameters(params, samples, seed, tolerance, efficiency)
    return _CACHE[full_key]


_CACHE: dict[tuple[object, ...], BaseParameters] = {}


def _base_parameters(params: Parameters, samples: int, seed: int, tolerance: float, efficiency: bool) -> BaseParameters:
    eta, ed, edd = random_states(params, samples, seed)
    Y = regressor(params, eta, ed, edd, enforce_limits=True)
    if efficiency:
        gain = np.random.default_rng(seed + 1).uniform(*GAIN_RANGE, size=(samples, 3))
        Y = motor_side_regressor(Y, gain)
    return find_base(Y.reshape(-1, N_PARAMETERS), tolerance)
