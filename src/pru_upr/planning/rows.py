"""The drive-limit rows of the time-optimal problem in toppra's canonical form, and their solve."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pru_upr import options
from pru_upr._extras import require
from pru_upr.planning.limits import PlanLimits
from pru_upr.planning.path import PathSample, SplinePath

if TYPE_CHECKING:
    from pru_upr.mechanism import Mechanism

Array = NDArray[np.float64]

#: toppra's solver wrappers this module accepts (those installed here: seidel and cvxpy).
TOPPRA_SOLVERS = ("seidel", "cvxpy", "hotqpoases", "qpoases", "ecos")

#: Sides of the polygon that holds the tool acceleration inside its disc (cos(pi/32) = 0.9952).
ACCEL_SIDES = 32


# ---------------------------------------------------------------------------------------------
# The constraint rows
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rows:
    """Rows ``alpha u + beta x + gamma <= 1`` per grid point, and the bound x <= xmax."""

    alpha: Array  # (n, m)
    beta: Array
    gamma: Array
    group: NDArray[np.intp]  # (m,) index of the limit each row belongs to
    xmax: Array  # (n,)
    xmax_by: Array  # (n, n_limits): the x bound each speed-type limit alone gives


def dynamics_coefficients(mech: Mechanism, p: PathSample, backend: options.Backend) -> tuple[Array, Array, Array]:
    """a, b, c (n, 3) of tau = a s_ddot + b s_dot^2 + c, exact, from three screw-solver calls."""
    n = p.s.size
    zeros = np.zeros_like(p.eta)
    tau = mech.inverse_dynamics(
        np.concatenate([p.eta, p.eta, p.eta]),
        np.concatenate([zeros, zeros, p.eta_s]),
        np.concatenate([zeros, p.eta_s, p.eta_ss]),
        solver="screw",
        backend=backend,
    )
    c = tau[:n]
    return tau[n : 2 * n] - c, tau[2 * n :] - c, c


def build_rows(
    mech: Mechanism,
    p: PathSample,
    limits: PlanLimits,
    abc: tuple[Array, Array, Array],
    shrink: Array,
    x0: Array,
) -> Rows:
    """The drive-limit rows on the grid samples ``p`` (module docstring of :mod:`pru_upr.planning`).

    ``abc`` is the force decomposition of :func:`dynamics_coefficients`, ``shrink`` (n, n_limits)
    the tightening of each limit at each grid point (1 = none), ``x0`` (n,) the previous round's
    s_dot^2 (the tangent point of the viscous term).
    """
    d = mech.drive_arrays
    a, b, c = abc
    _, q1, q2 = mech.actuator_motion(p.eta, p.eta_s, p.eta_ss)  # q' and q'' along s
    n = p.s.size
    sigma = np.sign(q1)
    # At rest (the path's two ends, q_dot = 0) motor_torque takes the motoring branch whatever the
    # force's sign and no coulomb force: two more rows per drive, active there only. The other
    # rows hold the limits s -> 0+ and s -> L- of the segments that end there.
    at_rest = np.zeros((n, 1), dtype=bool)
    at_rest[[0, -1]] = True
    Jr = d.inertia * d.ratio  # motor torque per unit q_ddot
    arm_u, arm_x = Jr * q1, Jr * q2
    sqrt_x0 = np.sqrt(np.maximum(x0, 1e-12))[:, None]
    alphas, betas, gammas, groups = [], [], [], []
    branches = (
        ("back", d.back_efficiency / d.ratio),
        ("motor", 1.0 / (d.efficiency * d.ratio)),
        ("rest", 1.0 / (d.efficiency * d.ratio)),
    )
    for branch, gain in branches:
        for side in (1.0, -1.0):
            al = side * (gain * a + arm_u)
            be = side * (gain * b + arm_x)
            ga = side * gain * (c + (d.coulomb * sigma if branch != "rest" else 0.0))
            k = side * gain * d.viscous * q1  # row coefficient of s_dot
            hurt = k > 0
            be = be + np.where(hurt, k / (2 * sqrt_x0), 0.0)
            ga = ga + np.where(hurt, k * sqrt_x0 / 2, 0.0)
            if branch == "motor":
                # the motoring row binds on the side of q' only (module docstring)
                keep = (sigma == 0) | (sigma == side)
                al, be, ga = (np.where(keep, v, 0.0) for v in (al, be, ga))
            elif branch == "rest":
                al, be, ga = (np.where(at_rest, v, 0.0) for v in (al, be, ga))
            scale = limits.peak_torque * shrink[:, :3]
            alphas.append(al / scale)
            betas.append(be / scale)
            gammas.append(ga / scale)
            groups.append(np.arange(3))
    names = limits.names()
    n_lim = len(names)
    if limits.tool_acceleration is not None:
        gi = names.index("tool_acceleration")
        e1 = p.tool_s / np.linalg.norm(p.tool_s, axis=1, keepdims=True)
        r = p.tool_ss - np.sum(p.tool_ss * e1, axis=1, keepdims=True) * e1
        rn = np.linalg.norm(r, axis=1, keepdims=True)
        e2 = np.where(rn > 1e-12, r / np.where(rn > 1e-12, rn, 1.0), 0.0)
        a1, a2 = np.sum(p.tool_s * e1, axis=1), np.sum(p.tool_s * e2, axis=1)
        b1, b2 = np.sum(p.tool_ss * e1, axis=1), np.sum(p.tool_ss * e2, axis=1)
        phi = 2 * np.pi * np.arange(ACCEL_SIDES) / ACCEL_SIDES
        R = limits.tool_acceleration * np.cos(np.pi / ACCEL_SIDES) * shrink[:, gi : gi + 1]
        cp, sp = np.cos(phi)[None, :], np.sin(phi)[None, :]
        alphas.append((a1[:, None] * cp + a2[:, None] * sp) / R)
        betas.append((b1[:, None] * cp + b2[:, None] * sp) / R)
        gammas.append(np.zeros((n, ACCEL_SIDES)))
        groups.append(np.full(ACCEL_SIDES, gi))
    xmax_by = np.full((n, n_lim), np.inf)
    with np.errstate(divide="ignore"):
        for i in range(3):
            xmax_by[:, 3 + i] = (limits.max_speed[i] * shrink[:, 3 + i] / (d.ratio[i] * np.abs(q1[:, i]))) ** 2
        if limits.tool_speed is not None:
            gi = names.index("tool_speed")
            xmax_by[:, gi] = (limits.tool_speed * shrink[:, gi] / np.linalg.norm(p.tool_s, axis=1)) ** 2
    return Rows(
        np.concatenate(alphas, axis=1),
        np.concatenate(betas, axis=1),
        np.concatenate(gammas, axis=1),
        np.concatenate(groups),
        np.min(xmax_by, axis=1),
        xmax_by,
    )


def toppra_constraint(rows: Rows, interpolate: bool) -> Any:
    """The rows as a toppra LinearConstraint (interpolation or collocation discretization)."""
    tc: Any = require("toppra.constraint", extra="planning")

    class _Constraint(tc.LinearConstraint):  # type: ignore[misc]
        """The rows as toppra's canonical linear constraint: F v <= g with F = I, g = 1."""

        def __init__(self) -> None:
            super().__init__()
            self.identical = True
            self.set_discretization_type(
                tc.DiscretizationType.Interpolation if interpolate else tc.DiscretizationType.Collocation
            )

        def compute_constraint_params(self, path: Any, gridpoints: Any, *args: Any, **kwargs: Any) -> Any:
            m = rows.alpha.shape[1]
            F, g = np.eye(m), np.ones(m)
            xbound = np.column_stack([np.zeros_like(rows.xmax), rows.xmax])
            if interpolate:
                # returns its 6th and 7th arguments in place: (ubound, xbound) as toppra reads them
                return tc.canlinear_colloc_to_interpolate(
                    rows.alpha, rows.beta, rows.gamma, F, g, None, xbound, gridpoints, identical=True
                )
            return rows.alpha, rows.beta, rows.gamma, F, g, None, xbound

    return _Constraint()


def toppra_path(path: SplinePath, scale: float = 1.0) -> Any:
    """The path as toppra's geometric path, in the scaled parameter sigma = s / scale."""
    interpolator: Any = require("toppra.interpolator", extra="planning")

    class _Path(interpolator.AbstractGeometricPath):  # type: ignore[misc]
        def __call__(self, sigma: Any, order: int = 0) -> Any:
            smp = path.evaluate(np.asarray(sigma) * scale)
            return (smp.eta, smp.eta_s * scale, smp.eta_ss * scale**2)[order]

        @property
        def dof(self) -> int:
            return 3

        @property
        def path_interval(self) -> Array:
            return np.array([0.0, path.length / scale])

    return _Path()


def rate_scale(rows: Rows) -> float:
    """A path-parameter unit in which the speed limits allow s_dot ~ 1.

    toppra's seidel LP has absolute bounds and tolerances (x <= 1e4, 1e-8): measured on a tool
    circle whose path parameter was the chord length of eta (radians, x up to ~130), its backward
    pass returns NaN at 101 to 401 grid points, and the same rows solve in a parameter ten times
    smaller. Each solve therefore runs in sigma = s / scale with median(max s_dot) = scale.
    """
    finite = rows.xmax[np.isfinite(rows.xmax) & (rows.xmax > 0)]
    return float(np.sqrt(np.median(finite))) if finite.size else 1.0


def scaled_rows(rows: Rows, scale: float) -> Rows:
    """The rows in sigma = s / scale: u_s = scale u_sigma, x_s = scale^2 x_sigma."""
    return Rows(
        rows.alpha * scale, rows.beta * scale**2, rows.gamma, rows.group, rows.xmax / scale**2, rows.xmax_by
    )


def solve_rate(path: SplinePath, rows: Rows, grid: Array, solver: str, interpolate: bool) -> Array | None:
    """The squared path rate x = s_dot^2 at the grid points (toppra, rest to rest), or None when toppra finds none.

    toppra's backward pass (controllable sets) and forward pass, in the rescaled parameter of
    :func:`rate_scale`. The trajectory is then built from x alone (s_ddot = dx / (2 delta) on each
    segment), so it is consistent whatever margin toppra's forward pass takes (1e-8 on x).
    """
    ta = require("toppra.algorithm", extra="planning")

    scale = rate_scale(rows)
    constraint = toppra_constraint(scaled_rows(rows, scale), interpolate)
    inst = ta.TOPPRA([constraint], toppra_path(path, scale), gridpoints=grid / scale, solver_wrapper=solver)
    _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    x = np.asarray(sd, dtype=float) ** 2 * scale**2
    x[[0, -1]] = 0.0
    return x


def feasible_speed(path: SplinePath, rows: Rows, grid: Array, solver: str = "seidel", scale: float = 1.0) -> Array:
    """Largest s_dot each group of rows allows at each grid point on its own (the limit curves).

    ``scale`` is the parameter unit of the solve (see :func:`rate_scale`).
    """
    ta = require("toppra.algorithm", extra="planning")

    sub = scaled_rows(rows, scale)
    inst = ta.TOPPRA([toppra_constraint(sub, False)], toppra_path(path, scale), gridpoints=grid / scale,
                     solver_wrapper=solver)
    X = inst.compute_feasible_sets()
    return np.sqrt(np.maximum(X[:, 1], 0.0)) * scale

