"""The time-optimal plan: :func:`time_optimal` and its result :class:`TimeOptimal`."""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import budget, options
from pru_upr._extras import require
from pru_upr.drives import motor_torque
from pru_upr.errors import ConvergenceError, InputError
from pru_upr.mechanism import Mechanism
from pru_upr.parameters import Parameters
from pru_upr.planning.limits import PlanLimits, limit_use
from pru_upr.planning.path import PathSample, SplinePath, describe_point, fit_path
from pru_upr.planning.rows import (
    TOPPRA_SOLVERS,
    Rows,
    build_rows,
    dynamics_coefficients,
    feasible_speed,
    rate_scale,
    solve_rate,
)
from pru_upr.summary import summary_repr
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]

logger = logging.getLogger(__name__)

#: Default number of grid points and the factor of the denser check grid.
DEFAULT_GRID = 1000
CHECK_FACTOR = 10
#: Most planning grid points one call accepts by default (``max_grid`` raises it).
MAX_GRID = 100_000
#: Cost of one planning grid point (its ten check samples included), curves on: measured with
#: ``bench/budgets.py --job plan`` (marginal cost between 1,000 and 5,000 points: 183 us and
#: 13.3 kB on a loaded machine), rounded up.
GRID_COST = budget.Cost("grid point", bytes_per_item=14e3, seconds_per_item=200e-6)


# ---------------------------------------------------------------------------------------------
# The result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TimeOptimal(Trajectory):
    """A time-optimal trajectory: a :class:`~pru_upr.trajectory.Trajectory` with its timing and limit use.

    It is a ``Trajectory`` (t, eta, eta_dot, eta_ddot; ``to_csv`` and every command take it);
    it starts and ends at rest. Samples lie on the dense check grid (``CHECK_FACTOR`` times the
    planning grid); s_ddot is constant between planning grid points, as toppra's model has it.

    Attributes:
        s, s_dot, s_ddot: (N,) path position, rate and acceleration at each sample.
        tool: (N, 3) tool point o' (m).
        motor_torque: (N, 3) motor torques (N m), from the package's inverse dynamics and motor formula.
        motor_speed: (N, 3) motor speeds (rad/s).
        use: Per limit name (``"torque_q1"`` .. ``"torque_q3"``, ``"speed_q1"`` .. ``"speed_q3"``, ``"tool_speed"``,
            ``"tool_acceleration"``), the (N,) use at each sample: 1.0 is at the limit.
        limits: The limits respected.
        grid: (n,) the planning grid (path positions).
        limit_curves: Per limit family (``"torque"``, ``"speed"``, ``"tool_speed"``,
            ``"tool_acceleration"``), the largest s_dot (n,) that family alone allows on the
            grid: the curves s_dot(s) runs under.
        rounds: Solves run (1 + the tightenings).
        solver: toppra's solver wrapper used.
        path: The fitted path.
        elapsed: Wall time of the plan, fit and check included (s).
    """

    __repr__ = summary_repr

    s: Array = field(default_factory=lambda: np.zeros(0))
    s_dot: Array = field(default_factory=lambda: np.zeros(0))
    s_ddot: Array = field(default_factory=lambda: np.zeros(0))
    tool: Array = field(default_factory=lambda: np.zeros((0, 3)))
    motor_torque: Array = field(default_factory=lambda: np.zeros((0, 3)))
    motor_speed: Array = field(default_factory=lambda: np.zeros((0, 3)))
    use: Mapping[str, Array] = field(default_factory=dict)
    limits: PlanLimits | None = None
    grid: Array = field(default_factory=lambda: np.zeros(0))
    limit_curves: Mapping[str, Array] = field(default_factory=dict)
    rounds: int = 0
    solver: str = ""
    path: SplinePath | None = field(default=None, repr=False, compare=False)
    elapsed: float = 0.0

    @property
    def max_use(self) -> dict[str, float]:
        """Largest use of each limit over the samples (1.0 = at the limit)."""
        return {k: float(np.max(v)) for k, v in self.use.items()}

    def binding(self) -> NDArray[np.str_]:
        """Name of the most used limit at each sample (N,): which limit sets the speed where."""
        names = list(self.use)
        return np.array(names)[np.argmax(np.stack([self.use[k] for k in names], axis=1), axis=1)]

    def binding_share(self, threshold: float = 0.98) -> dict[str, float]:
        """Fraction of the duration during which each limit is within ``threshold`` of its bound."""
        dt = np.gradient(self.t)
        total = float(np.sum(dt))
        return {k: float(np.sum(dt[v >= threshold]) / total) for k, v in self.use.items()}

    def resample(self, t: ArrayLike) -> Trajectory:
        """The planned motion at any times t (s) in [0, duration], exactly as planned.

        Between samples s_ddot is constant, so s(t) is quadratic there: no interpolation error
        (e.g. to feed a controller at its own rate).

        Raises:
            InputError: t is not 1-D, not finite, or outside [0, duration].
            TrajectoryError: t is not strictly increasing.
        """
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1 or not np.isfinite(tt).all():
            raise InputError("t must be a 1-D array of finite times (s)", name="t", shape=tt.shape)
        if tt.size and (tt.min() < self.t[0] or tt.max() > self.t[-1]):
            raise InputError(
                f"t must lie in [0, {self.duration:.6g}] s, got [{tt.min():.6g}, {tt.max():.6g}]", name="t"
            )
        assert self.path is not None
        k = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, self.t.size - 2)
        tau = tt - self.t[k]
        sdd = self.s_ddot[k]
        s = np.minimum(self.s[k] + self.s_dot[k] * tau + 0.5 * sdd * tau**2, self.path.length)
        sd = np.maximum(self.s_dot[k] + sdd * tau, 0.0)
        return self.path.timed(s, sd, sdd, tt)

    def trajectory(self) -> Trajectory:
        """The plain :class:`Trajectory` (t, eta, eta_dot, eta_ddot)."""
        return Trajectory(self.t, self.eta, self.eta_dot, self.eta_ddot)


def _timing(grid: Array, x: Array, dense: Array, factor: int) -> tuple[Array, Array, Array, Array]:
    """s_dot, s_ddot and t on the dense samples of constant-s_ddot segments through (grid, x)."""
    delta = np.diff(grid)
    u = np.diff(x) / (2 * delta)
    sd_grid = np.sqrt(x)
    with np.errstate(divide="ignore"):
        t_grid = np.concatenate([[0.0], np.cumsum(2 * delta / (sd_grid[1:] + sd_grid[:-1]))])
    k = np.minimum(np.arange(dense.size) // factor, grid.size - 2)
    ds = dense - grid[k]
    xd = np.maximum(x[k] + 2 * ds * u[k], 0.0)
    sd = np.sqrt(xd)
    den = sd_grid[k] + sd
    with np.errstate(invalid="ignore", divide="ignore"):
        step = np.where(ds > 0, 2 * ds / den, 0.0)
    return sd, u[k], t_grid[k] + step, t_grid


def time_optimal(
    mech: Mechanism | Parameters,
    waypoints: ArrayLike,
    kind: str = "tool",
    *,
    tool_speed: float | None = None,
    tool_acceleration: float | None = None,
    peak_torque: ArrayLike | None = None,
    max_speed: ArrayLike | None = None,
    grid: int = DEFAULT_GRID,
    solver: str = "seidel",
    tolerance: float = 0.005,
    max_rounds: int = 8,
    check_solver: options.Solver = "screw",
    backend: options.Backend = "auto",
    curves: bool = True,
    max_grid: int = MAX_GRID,
) -> TimeOptimal:
    """The fastest rest-to-rest motion along a path through waypoints, within the drives' limits.

    See the module docstring for the method. The limits are the drives' peak motor torque and
    maximum motor speed (``Parameters.drives``, or ``peak_torque`` and ``max_speed`` given here),
    the actuator position limits (``Parameters.limits``: a path that leaves them is refused), and
    optionally the tool point's speed and acceleration (machining feeds).

    Args:
        mech: The mechanism (:class:`pru_upr.mechanism.Mechanism`, e.g. ``robot.mechanism``) or a parameter set.
        waypoints: (M, 3), M >= 2: tool points o' (m, fixed frame) or eta, see ``kind``.
        kind: ``"tool"`` or ``"eta"``.
        tool_speed: Bound on the tool point's speed (m/s), or None.
        tool_acceleration: Bound on its acceleration (m/s^2), or None.
        peak_torque: (3,) or scalar motor torque bound (N m); the drives' peak torque by default.
        max_speed: (3,) or scalar motor speed bound (rad/s); the drives' maximum speed by default.
        grid: Planning grid points (>= 10); the check grid has ``CHECK_FACTOR`` times more intervals.
        solver: toppra's solver wrapper, ``"seidel"`` (default) or ``"cvxpy"`` (others if installed).
        tolerance: Largest accepted overshoot of any limit on the check grid (0.005 = 0.5 %).
        max_rounds: Most solves (each tightens where the previous one overshot).
        check_solver: Inverse dynamics of the check, ``"screw"`` or ``"pinocchio"``.
        backend: Screw solver backend (``"auto"``, ``"compiled"``, ``"numpy"``).
        curves: Also compute the limit curves of :attr:`TimeOptimal.limit_curves`.
        max_grid: The budget: most grid points accepted (:data:`MAX_GRID` by default); a larger
            grid is refused before anything is computed, with its estimate of memory and time.

    Returns:
        The :class:`TimeOptimal` trajectory (a :class:`Trajectory`).

    Raises:
        InputError: Bad waypoints (see :func:`fit_path`), limits zero, negative or not finite,
            bad grid, solver or tolerance.
        BudgetError: ``grid > max_grid`` (the message holds the estimate).
        WorkspaceError: The path leaves the workspace or the actuator limits (first bad point named).
        SingularityError: The path crosses an actuator singularity.
        ConvergenceError: The drives cannot hold the path at rest (gravity alone over a peak
            torque, the point and drive named); toppra finds no parameterization; or the check
            still overshoots after ``max_rounds``.
    """
    mech = Mechanism.of(mech)
    require("toppra", extra="planning")  # up front, before the path is fitted
    t_start = time.perf_counter()
    if solver not in TOPPRA_SOLVERS:
        raise InputError(f"solver must be one of toppra's {TOPPRA_SOLVERS}, got {solver!r}", name="solver")
    check_solver = options.check_solver(check_solver)
    backend = options.check_backend(backend)
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or grid < 10:
        raise InputError(f"grid must be a whole number of grid points >= 10, got {grid!r}", name="grid")
    job = budget.check(
        f"time_optimal(grid={grid})", int(grid), GRID_COST, max_grid, "max_grid",
        "plan on a coarser grid (1,000 points check 9,991 samples)", name="grid",
    )  # fmt: skip
    if job.seconds > 5.0:
        logger.info("planning on %d grid points: %s", grid, job)
    if not (isinstance(tolerance, int | float) and 0 < tolerance < 1):
        raise InputError(f"tolerance must be in (0, 1), got {tolerance!r}", name="tolerance")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int) or max_rounds < 1:
        raise InputError(f"max_rounds must be a whole number >= 1, got {max_rounds!r}", name="max_rounds")
    lim = PlanLimits.of(mech.drive_arrays, peak_torque, max_speed, tool_speed, tool_acceleration)
    path = fit_path(mech, waypoints, kind, check_samples=(int(grid) - 1) * CHECK_FACTOR + 1)
    s_grid = np.linspace(0.0, path.length, int(grid))
    dense = np.linspace(0.0, path.length, (int(grid) - 1) * CHECK_FACTOR + 1)
    p = path.evaluate(s_grid)
    abc = dynamics_coefficients(mech, p, backend)
    _check_static(mech, path, p, abc[2], lim)

    names = lim.names()
    shrink = np.ones((s_grid.size, len(names)))
    x0 = np.zeros(s_grid.size)
    rows = build_rows(mech, p, lim, abc, shrink, x0)
    x0 = rows.xmax.copy()
    pd = path.evaluate(dense)
    for rnd in range(1, max_rounds + 1):
        rows = build_rows(mech, p, lim, abc, shrink, x0)
        x = solve_rate(path, rows, s_grid, solver, interpolate=True)
        if x is None:
            raise ConvergenceError(
                f"toppra ({solver}) found no rest-to-rest parameterization of the path on {grid} grid points "
                "although the drives hold it at rest; try another grid or solver",
                iterations=rnd,
            )
        sd, sdd, t, _ = _timing(s_grid, x, dense, CHECK_FACTOR)
        if not np.isfinite(t[-1]):
            raise ConvergenceError(
                f"toppra ({solver}) stops the path between grid points (s_dot = 0 at two neighbouring points); "
                "the limits leave no speed there",
                iterations=rnd,
            )
        eta_dot = pd.eta_s * sd[:, None]
        eta_ddot = pd.eta_s * sdd[:, None] + pd.eta_ss * (sd**2)[:, None]
        traj = Trajectory(t, pd.eta, eta_dot, eta_ddot)
        use, T, w = limit_use(mech, traj, lim, solver=check_solver)
        worst = {k: float(np.max(v)) for k, v in use.items()}
        logger.info(
            "planning round %d of at most %d: duration %.6f s, largest limit use %.4f",
            rnd, max_rounds, t[-1], max(worst.values()),
        )  # fmt: skip
        if max(worst.values()) <= 1.0 + tolerance:
            break
        if rnd == max_rounds:
            name = max(worst, key=lambda k: worst[k])
            raise ConvergenceError(
                f"after {max_rounds} rounds the plan still crosses {name} by {100 * (worst[name] - 1):.2f} % "
                f"(> {100 * tolerance:g} %) between grid points; use a finer grid",
                residual=worst[name] - 1.0,
                tolerance=tolerance,
                iterations=max_rounds,
            )
        seg = np.minimum(np.arange(dense.size) // CHECK_FACTOR, s_grid.size - 2)
        for j, name in enumerate(names):
            over = np.zeros(s_grid.size - 1)
            np.maximum.at(over, seg, use[name])
            f = np.where(over > 1.0, 1.0 / over, 1.0) * np.where(over > 1.0, 1.0 - 0.5 * tolerance, 1.0)
            shrink[:-1, j] *= f
            shrink[1:, j] *= f
        x0 = np.maximum(x, 1e-12)

    limit_curves: dict[str, Array] = {}
    if curves:
        groups = {"torque": [0, 1, 2], "speed": [3, 4, 5]}
        for gname in ("tool_speed", "tool_acceleration"):
            if gname in names:
                groups[gname] = [names.index(gname)]
        for gname, members in groups.items():
            keep = np.isin(rows.group, members)
            xm = np.min(rows.xmax_by[:, members], axis=1) if gname in ("speed", "tool_speed") else None
            sub = Rows(
                rows.alpha[:, keep],
                rows.beta[:, keep],
                rows.gamma[:, keep],
                rows.group[keep],
                np.minimum(xm, 1e6) if xm is not None else np.full(s_grid.size, 1e6),
                rows.xmax_by,
            )
            if gname in ("speed", "tool_speed"):
                limit_curves[gname] = np.sqrt(sub.xmax)
            else:
                limit_curves[gname] = feasible_speed(path, sub, s_grid, solver, rate_scale(rows))
    s_grid.setflags(write=False)
    for a in (sd, sdd, dense, T, w, pd.tool, *limit_curves.values()):
        a.setflags(write=False)
    for v in use.values():
        v.setflags(write=False)
    return TimeOptimal(
        t,
        pd.eta,
        eta_dot,
        eta_ddot,
        s=dense,
        s_dot=sd,
        s_ddot=sdd,
        tool=pd.tool,
        motor_torque=T,
        motor_speed=w,
        use=use,
        limits=lim,
        grid=s_grid,
        limit_curves=limit_curves,
        rounds=rnd,
        solver=solver,
        path=path,
        elapsed=time.perf_counter() - t_start,
    )


def _check_static(mech: Mechanism, path: SplinePath, p: PathSample, c: Array, lim: PlanLimits) -> None:
    """The drives must hold every grid point at rest: |motor torque of gravity| <= peak."""
    zeros = np.zeros_like(c)
    T = motor_torque(mech.drive_arrays, c, zeros, zeros)
    use = np.abs(T) / lim.peak_torque
    if (use > 1.0).any():
        i, j = np.unravel_index(int(np.argmax(use > 1.0)), use.shape)
        raise ConvergenceError(
            f"the drives cannot hold the path even at rest: drive {j} needs {abs(T[i, j]):.4g} N m against "
            f"gravity, over its peak {lim.peak_torque[j]:.4g} N m, {describe_point(path, p, int(i))}",
            residual=float(use[i, j] - 1.0),
            tolerance=0.0,
        )

