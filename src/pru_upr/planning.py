"""Time-optimal motion along a path within the drives' limits (TOPP, with toppra).

A tool path fixes the platform motion (``tool_to_eta`` is closed form), so only the timing
s(t) along the path is free. Along a path eta(s), with eta' = d eta/ds and eta'' = d^2 eta/ds^2,

    eta_dot = eta' s_dot,        eta_ddot = eta' s_ddot + eta'' s_dot^2,

and, since the rigid actuator forces are linear in eta_ddot and quadratic in eta_dot, they are
exactly ``tau = a(s) s_ddot + b(s) s_dot^2 + c(s)`` with (three screw-solver calls per grid point)

    c = tau(eta, 0, 0),   a = tau(eta, 0, eta') - c,   b = tau(eta, eta', eta'') - c.

The motor torque of drive i (``pru_upr.drives.motor_torque``) is
``T = gain (tau + coulomb sign(q_dot) + viscous q_dot) + J r q_ddot``, with ``q_dot = q' s_dot``,
``q_ddot = q' s_ddot + q'' s_dot^2`` and ``gain = 1/(efficiency r)`` when the motor drives the load,
``back_efficiency / r`` when the load drives it. How each term enters the linear constraints that
toppra wants (``docs/planning.md``):

- Efficiency branch: s_dot >= 0, so the branch depends on the sign of the force F against the
  sign of q'. For q' > 0 the torque is the convex function ``max(F/(e r), e_b F/r) + A``, so its
  upper bound is exactly the two linear rows of both branches, and its lower bound is kept
  (conservatively) with the back-driven row alone, which is exact whenever F < 0, i.e. whenever
  the lower bound can bind through the force. For q' < 0 the same holds mirrored; at q' = 0
  both rows of the motoring branch are kept. At the two ends of the path the motor is at rest and
  ``motor_torque`` takes the motoring branch whatever the force's sign, without coulomb force:
  two more rows per drive hold that there.
- Coulomb friction is a constant ``coulomb sign(q')`` in c.
- Viscous friction ``viscous q' s_dot`` is not of toppra's form: where it adds to a row it is
  over-estimated by the tangent ``s_dot <= (s_dot^2 + x0) / (2 sqrt(x0))`` at the previous
  round's x0 = s_dot^2 (exact there, conservative elsewhere); where it helps it is dropped.
- Motor speeds and the tool speed bound s_dot^2 directly; the tool acceleration, whose vector
  lies in the plane of (p', p''), is held inside a 32-gon inscribed in its disc (at most 0.5 %
  conservative).

toppra solves on the grid with the interpolation discretization (each row also at the next grid
point, with x + 2 delta u), the trajectory is built exactly as toppra's model has it (constant
s_ddot per segment), and then checked on a grid ten times denser with the package's own
inverse dynamics and motor formula. Where a limit is crossed there by more than ``tolerance``,
the limits of the neighbouring grid points are tightened and the problem solved again.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _jets as J
from pru_upr import kinematics as kin
from pru_upr import options
from pru_upr.drives import DriveArrays, motor_speed, motor_torque
from pru_upr.errors import ConvergenceError, InputError, SingularityError, WorkspaceError
from pru_upr.parameters import Geometry
from pru_upr.trajectory import Trajectory

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

    from pru_upr.robot import Robot

Array = NDArray[np.float64]

logger = logging.getLogger(__name__)

#: Path kinds: waypoints are tool points o' (m, fixed frame) or platform coordinates eta.
KINDS = ("tool", "eta")

#: toppra's solver wrappers this module accepts (those installed here: seidel and cvxpy).
TOPPRA_SOLVERS = ("seidel", "cvxpy", "hotqpoases", "qpoases", "ecos")

#: Sides of the polygon that holds the tool acceleration inside its disc (cos(pi/32) = 0.9952).
ACCEL_SIDES = 32

#: Two consecutive waypoints closer than this (m, or the eta units) are "repeated".
MIN_CHORD = 1e-9

#: Default number of grid points and the factor of the denser check grid.
DEFAULT_GRID = 1000
CHECK_FACTOR = 10


# ---------------------------------------------------------------------------------------------
# The geometric path
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PathSample:
    """A path and its first two derivatives in s at some path positions.

    Attributes:
        s: (N,) path positions (chord length of the waypoints, m for tool paths).
        eta, eta_s, eta_ss: (N, 3) eta(s), d eta/ds, d^2 eta/ds^2.
        tool, tool_s, tool_ss: (N, 3) the tool point o'(s) and its derivatives (m, m/m, 1/m).
    """

    s: Array
    eta: Array
    eta_s: Array
    eta_ss: Array
    tool: Array
    tool_s: Array
    tool_ss: Array


@dataclass(frozen=True)
class SplinePath:
    """A C2 path through waypoints: a cubic spline in their chord length.

    The spline is scipy's ``CubicSpline`` with not-a-knot ends, parameterised by the cumulative
    chord length of the waypoints: C2 everywhere, exact for cubic data, and for waypoints sampled
    from a smooth curve its error is O(h^4) up to the ends (natural ends would force zero
    curvature there; clamped ends need end tangents a list of points does not have). With two
    waypoints it is the straight segment, with three the parabola.

    Attributes:
        kind: ``"tool"`` (the spline is in the tool point, eta follows in closed form) or
            ``"eta"`` (the spline is in eta, the tool point follows).
        waypoints: (M, 3) the points it passes through, read-only.
        knots: (M,) their path positions.
    """

    kind: str
    waypoints: Array
    knots: Array
    H: float
    spline: CubicSpline = field(repr=False, compare=False)
    geometry: Geometry | None = field(default=None, repr=False, compare=False)  # a built robot's (else None)

    @property
    def length(self) -> float:
        """Path length in s (the waypoints' chord length)."""
        return float(self.knots[-1])

    def segment(self, s: ArrayLike) -> NDArray[np.intp]:
        """Index k of the waypoint interval [k, k+1] that holds each path position."""
        return np.clip(np.searchsorted(self.knots, np.asarray(s), side="right") - 1, 0, len(self.knots) - 2)

    def evaluate(self, s: ArrayLike) -> PathSample:
        """The path and its s-derivatives at path positions s (N,)."""
        ss = np.atleast_1d(np.asarray(s, dtype=float))
        P = self.spline(ss)
        P1 = self.spline(ss, 1)
        P2 = self.spline(ss, 2)
        jets = [J.Jet(P[:, k], P1[:, k], P1[:, k], P2[:, k]) for k in range(3)]
        if self.kind == "tool":
            if self.geometry is not None and not self.geometry.is_ideal:
                return PathSample(ss, *kin.eta_of_tool_motion(self.geometry, P, P1, P2), P, P1, P2)
            other = _eta_from_tool(jets, self.H)
            return PathSample(ss, *_parts(other, ss.size), P, P1, P2)
        other = _tool_from_eta(jets, self.H) if self.geometry is None else kin.tool_jets(self.geometry, *jets)
        return PathSample(ss, P, P1, P2, *_parts(other, ss.size))

    def timed(self, s: Array, s_dot: Array, s_ddot: Array, t: Array) -> Trajectory:
        """The platform trajectory of a timing s(t) along this path."""
        p = self.evaluate(s)
        eta_ddot = p.eta_s * s_ddot[:, None] + p.eta_ss * (s_dot**2)[:, None]
        return Trajectory(t, p.eta, p.eta_s * s_dot[:, None], eta_ddot)

    def rest_to_rest(self, duration: float, samples: int = 1001) -> Trajectory:
        """The path timed by the quintic s = L (10 x^3 - 15 x^4 + 6 x^5), x = t / duration.

        A rest-to-rest baseline for :func:`uniform_time_scaling`.
        """
        t = np.linspace(0.0, duration, samples)
        x = t / duration
        L = self.length
        s = L * (10 * x**3 - 15 * x**4 + 6 * x**5)
        sd = L * (30 * x**2 - 60 * x**3 + 30 * x**4) / duration
        sdd = L * (60 * x - 180 * x**2 + 120 * x**3) / duration**2
        return self.timed(s, sd, sdd, t)


def _parts(jets: list[Any], n: int) -> tuple[Array, Array, Array]:
    out = [np.stack([np.broadcast_to(getattr(j, part), (n,)) for j in jets], axis=-1) for part in ("x", "da", "dab")]
    return out[0], out[1], out[2]


def _eta_from_tool(tool: list[Any], H: float) -> list[Any]:
    """Platform coordinates eta of the tool point (closed form, as kinematics.tool_to_eta), on jets."""
    x, y, z = tool
    a = J.arctan(y / z)
    b = J.arcsin(x / H)
    return [z - H * J.cos(a) * J.cos(b), a, b]


def _tool_from_eta(eta: list[Any], H: float) -> list[Any]:
    """Tool point o' = p + H w of eta (eq. 7), on jets."""
    z, a, b = eta
    ca, sa, cb, sb = J.cos(a), J.sin(a), J.cos(b), J.sin(b)
    return [H * sb, z * sa / ca + H * sa * cb, z + H * ca * cb]


def fit_path(robot: Robot, waypoints: ArrayLike, kind: str = "tool", check_samples: int | None = None) -> SplinePath:
    """Fit the C2 path of :class:`SplinePath` through waypoints and check it lies in the workspace.

    Args:
        robot: The robot (geometry and limits).
        waypoints: (M, 3), M >= 2: tool points o' (m, fixed frame) or eta (m, rad).
        kind: ``"tool"`` or ``"eta"``.
        check_samples: Samples of the workspace check (default: 20 per waypoint interval, at
            least 2001).

    Raises:
        InputError: Fewer than two waypoints, wrong shape, non-finite values, an unknown kind,
            or two consecutive waypoints that coincide.
        WorkspaceError: A waypoint, or the path between two waypoints, leaves the workspace or
            the actuator limits; the message names the first bad point.
        SingularityError: The path crosses (or touches) an actuator singularity.
    """
    from scipy.interpolate import CubicSpline

    if kind not in KINDS:
        raise InputError(f"kind must be 'tool' or 'eta', got {kind!r}", name="kind")
    try:
        W = np.array(waypoints, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"waypoints must be an (N, 3) array of numbers, got {waypoints!r:.80}", name="waypoints"
        ) from exc
    if W.ndim != 2 or W.shape[1] != 3:
        raise InputError(f"waypoints must have shape (N, 3), got {W.shape}", name="waypoints", shape=W.shape)
    if W.shape[0] < 2:
        raise InputError(
            f"a path needs at least two waypoints, got {W.shape[0]}", name="waypoints", shape=W.shape
        )
    bad = ~np.isfinite(W)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InputError(
            f"waypoints[{i}, {j}] is {W[i, j]}; every entry must be finite", name="waypoints", shape=W.shape
        )
    chord = np.linalg.norm(np.diff(W, axis=0), axis=1)
    if (chord <= MIN_CHORD).any():
        i = int(np.argmax(chord <= MIN_CHORD))
        raise InputError(
            f"waypoints {i} and {i + 1} repeat the same point {np.array2string(W[i], precision=6)} "
            f"(distance {chord[i]:.3g} <= {MIN_CHORD:g}); drop the duplicate",
            name="waypoints",
            shape=W.shape,
        )
    geometry, limits = robot.geometry, robot.params.limits
    err: WorkspaceError | None = None
    if kind == "tool":
        try:
            eta_w = kin.tool_to_eta(geometry, W)
        except WorkspaceError as exc:
            err, eta_w = exc, W
    else:
        eta_w = W
    if err is None:
        err = kin.first_violation(geometry, eta_w, limits)
    if err is not None:
        i = int(err.index or 0)
        raise err.restated(
            f"waypoint {i} ({kind} {np.array2string(W[i], precision=6)}) is outside the workspace: {err}", i
        )
    knots = np.concatenate([[0.0], np.cumsum(chord)])
    W.setflags(write=False)
    knots.setflags(write=False)
    path = SplinePath(
        kind, W, knots, float(geometry.H), CubicSpline(knots, W, bc_type="not-a-knot"),
        None if geometry.is_ideal else geometry,
    )  # fmt: skip
    n = check_samples if check_samples is not None else max(2001, 20 * (W.shape[0] - 1) + 1)
    with np.errstate(invalid="ignore"):  # eta is NaN where the tool leaves |x'| < H: checked first
        sample = path.evaluate(np.linspace(0.0, path.length, n))
    _check_path(robot, path, sample)
    return path


def _where(path: SplinePath, sample: PathSample, i: int) -> str:
    k = int(path.segment(sample.s[i]))
    return (
        f"at s = {sample.s[i]:.6g} of {path.length:.6g} (between waypoints {k} and {k + 1}), tool point "
        f"{np.array2string(sample.tool[i], precision=6)} m, eta {np.array2string(sample.eta[i], precision=6)}"
    )


def _check_path(robot: Robot, path: SplinePath, sample: PathSample) -> None:
    """Workspace, limits and singularity on a dense sample of the path."""
    geometry, limits = robot.geometry, robot.params.limits
    if path.kind == "tool":
        x, z = sample.tool[:, 0], sample.tool[:, 2]
        bad = (np.abs(x) >= geometry.H) | (z <= 0.0)
        if bad.any():
            i = int(np.argmax(bad))
            raise WorkspaceError(
                f"the path leaves the workspace {_where(path, sample, i)}: need |x'| < H = {geometry.H} m and z' > 0",
                condition="tool_x" if abs(x[i]) >= geometry.H else "tool_z",
                value=float(x[i] if abs(x[i]) >= geometry.H else z[i]),
                limit=float(geometry.H if abs(x[i]) >= geometry.H else 0.0),
                index=i,
            )
    err = kin.first_violation(geometry, sample.eta, limits)
    if err is not None:
        i = int(err.index or 0)
        raise err.restated(f"the path leaves the workspace {_where(path, sample, i)}: {err}", i)
    Jd = kin.actuator_jacobian(geometry, sample.eta)
    cond = np.linalg.cond(Jd)
    det = np.linalg.det(Jd)
    flips = np.flatnonzero(np.sign(det[1:]) != np.sign(det[:-1]))
    bad = ~(cond <= kin.SINGULAR_CONDITION)
    if bad.any() or flips.size:
        i = int(np.argmax(bad)) if bad.any() else int(flips[0])
        if flips.size and bad.any():
            i = min(i, int(flips[0]))
        raise SingularityError(
            f"the path crosses an actuator singularity (det J_d changes sign or cond J_d > "
            f"{kin.SINGULAR_CONDITION:.0e}) {_where(path, sample, i)}; the actuators cannot hold the platform there",
            kind="actuator",
            condition_number=float(cond[i]) if np.isfinite(cond[i]) else float("inf"),
            limit=kin.SINGULAR_CONDITION,
            index=i,
        )


# ---------------------------------------------------------------------------------------------
# Limits
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlanLimits:
    """The limits a plan respects.

    Attributes:
        peak_torque: (3,) motor torque bound per drive (N m).
        max_speed: (3,) motor speed bound per drive (rad/s).
        tool_speed: Bound on |d o'/dt| (m/s), or None.
        tool_acceleration: Bound on |d^2 o'/dt^2| (m/s^2), or None.
    """

    peak_torque: Array
    max_speed: Array
    tool_speed: float | None = None
    tool_acceleration: float | None = None

    @classmethod
    def of(
        cls,
        drives: DriveArrays,
        peak_torque: ArrayLike | None = None,
        max_speed: ArrayLike | None = None,
        tool_speed: float | None = None,
        tool_acceleration: float | None = None,
    ) -> PlanLimits:
        """The drives' peak torque and maximum speed unless given, each checked > 0 and finite.

        Raises:
            InputError: A limit that is zero, negative, not finite or of the wrong shape.
        """
        arrays = []
        for name, value, default in (
            ("peak_torque", peak_torque, drives.peak_torque),
            ("max_speed", max_speed, drives.max_speed),
        ):
            try:
                a = np.array(default if value is None else value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(
                    f"{name} must be a number or 3 numbers (one per drive), got {value!r}", name=name
                ) from exc
            a = np.broadcast_to(a, (3,)).copy() if a.ndim == 0 else a
            if a.shape != (3,):
                raise InputError(
                    f"{name} must be a number or 3 numbers (one per drive), got shape {a.shape}", name=name
                )
            for i in range(3):
                if not (math.isfinite(a[i]) and a[i] > 0):
                    raise InputError(f"{name}[{i}] = {a[i]} must be a positive finite limit", name=name)
            a.setflags(write=False)
            arrays.append(a)
        scalars: list[float | None] = []
        for name, v in (("tool_speed", tool_speed), ("tool_acceleration", tool_acceleration)):
            if v is None:
                scalars.append(None)
                continue
            try:
                x = float(v)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{name} must be a number, got {v!r}", name=name) from exc
            if not (math.isfinite(x) and x > 0):
                raise InputError(f"{name} = {x} must be a positive finite limit (or None for none)", name=name)
            scalars.append(x)
        return cls(arrays[0], arrays[1], scalars[0], scalars[1])

    def names(self) -> list[str]:
        """Names of the limits, as in :attr:`TimeOptimal.max_use`."""
        out = [f"torque[{i}]" for i in range(3)] + [f"speed[{i}]" for i in range(3)]
        if self.tool_speed is not None:
            out.append("tool_speed")
        if self.tool_acceleration is not None:
            out.append("tool_acceleration")
        return out


def _tool_motion(eta: Array, eta_dot: Array, eta_ddot: Array, geometry: Geometry) -> tuple[Array, Array, Array]:
    jets = [J.Jet(eta[:, k], eta_dot[:, k], eta_dot[:, k], eta_ddot[:, k]) for k in range(3)]
    return _parts(kin.tool_jets(geometry, *jets), eta.shape[0])


def limit_use(
    robot: Robot, trajectory: Trajectory, limits: PlanLimits, solver: options.Solver = "screw"
) -> tuple[dict[str, Array], Array, Array]:
    """Use of each limit at each sample of a trajectory (1.0 = at the limit).

    The forces come from :meth:`Robot.inverse_dynamics` (rigid mechanism) and the motor torque
    from :func:`pru_upr.drives.motor_torque`, which adds friction, armature and efficiency.

    Returns:
        ``use`` by limit name ((N,) each), the motor torques (N, 3) (N m) and speeds (N, 3) (rad/s).
    """
    drives = robot.drive_arrays
    tau = robot.inverse_dynamics(trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot, solver=solver)
    _, qd, qdd = robot.actuator_motion(trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot)
    T = motor_torque(drives, tau, qd, qdd)
    w = motor_speed(drives, qd)
    use: dict[str, Array] = {}
    for i in range(3):
        use[f"torque[{i}]"] = np.abs(T[:, i]) / limits.peak_torque[i]
    for i in range(3):
        use[f"speed[{i}]"] = np.abs(w[:, i]) / limits.max_speed[i]
    if limits.tool_speed is not None or limits.tool_acceleration is not None:
        _, pd, pdd = _tool_motion(trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot, robot.geometry)
        if limits.tool_speed is not None:
            use["tool_speed"] = np.linalg.norm(pd, axis=1) / limits.tool_speed
        if limits.tool_acceleration is not None:
            use["tool_acceleration"] = np.linalg.norm(pdd, axis=1) / limits.tool_acceleration
    return use, T, w


# ---------------------------------------------------------------------------------------------
# The constraint rows
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Rows:
    """Rows ``alpha u + beta x + gamma <= 1`` per grid point, and the bound x <= xmax."""

    alpha: Array  # (n, m)
    beta: Array
    gamma: Array
    group: NDArray[np.intp]  # (m,) index of the limit each row belongs to
    xmax: Array  # (n,)
    xmax_by: Array  # (n, n_limits): the x bound each speed-type limit alone gives


def _dynamics_coefficients(robot: Robot, p: PathSample, backend: options.Backend) -> tuple[Array, Array, Array]:
    """a, b, c (n, 3) of tau = a s_ddot + b s_dot^2 + c, exact, from three screw-solver calls."""
    n = p.s.size
    zeros = np.zeros_like(p.eta)
    tau = robot.inverse_dynamics(
        np.concatenate([p.eta, p.eta, p.eta]),
        np.concatenate([zeros, zeros, p.eta_s]),
        np.concatenate([zeros, p.eta_s, p.eta_ss]),
        solver="screw",
        backend=backend,
    )
    c = tau[:n]
    return tau[n : 2 * n] - c, tau[2 * n :] - c, c


def _rows(
    robot: Robot,
    p: PathSample,
    limits: PlanLimits,
    abc: tuple[Array, Array, Array],
    shrink: Array,
    x0: Array,
) -> _Rows:
    d = robot.drive_arrays
    a, b, c = abc
    _, q1, q2 = robot.actuator_motion(p.eta, p.eta_s, p.eta_ss)  # q' and q'' along s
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
    return _Rows(
        np.concatenate(alphas, axis=1),
        np.concatenate(betas, axis=1),
        np.concatenate(gammas, axis=1),
        np.concatenate(groups),
        np.min(xmax_by, axis=1),
        xmax_by,
    )


def _toppra_constraint(rows: _Rows, interpolate: bool) -> Any:
    import toppra.constraint as tc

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


def _toppra_path(path: SplinePath, scale: float = 1.0) -> Any:
    """The path as toppra's geometric path, in the scaled parameter sigma = s / scale."""
    from toppra.interpolator import AbstractGeometricPath

    class _Path(AbstractGeometricPath):  # type: ignore[misc]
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


def _rate_scale(rows: _Rows) -> float:
    """A path-parameter unit in which the speed limits allow s_dot ~ 1.

    toppra's seidel LP has absolute bounds and tolerances (x <= 1e4, 1e-8): measured on a tool
    circle whose path parameter was the chord length of eta (radians, x up to ~130), its backward
    pass returns NaN at 101 to 401 grid points, and the same rows solve in a parameter ten times
    smaller. Each solve therefore runs in sigma = s / scale with median(max s_dot) = scale.
    """
    finite = rows.xmax[np.isfinite(rows.xmax) & (rows.xmax > 0)]
    return float(np.sqrt(np.median(finite))) if finite.size else 1.0


def _scaled(rows: _Rows, scale: float) -> _Rows:
    """The rows in sigma = s / scale: u_s = scale u_sigma, x_s = scale^2 x_sigma."""
    return _Rows(
        rows.alpha * scale, rows.beta * scale**2, rows.gamma, rows.group, rows.xmax / scale**2, rows.xmax_by
    )


def _solve(path: SplinePath, rows: _Rows, grid: Array, solver: str, interpolate: bool) -> Array | None:
    """The squared path rate x = s_dot^2 at the grid points (toppra, rest to rest), or None when toppra finds none.

    toppra's backward pass (controllable sets) and forward pass, in the rescaled parameter of
    :func:`_rate_scale`. The trajectory is then built from x alone (s_ddot = dx / (2 delta) on each
    segment), so it is consistent whatever margin toppra's forward pass takes (1e-8 on x).
    """
    import toppra.algorithm as ta

    scale = _rate_scale(rows)
    constraint = _toppra_constraint(_scaled(rows, scale), interpolate)
    inst = ta.TOPPRA([constraint], _toppra_path(path, scale), gridpoints=grid / scale, solver_wrapper=solver)
    _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    x = np.asarray(sd, dtype=float) ** 2 * scale**2
    x[[0, -1]] = 0.0
    return x


def feasible_speed(path: SplinePath, rows: _Rows, grid: Array, solver: str = "seidel", scale: float = 1.0) -> Array:
    """Largest s_dot each group of rows allows at each grid point on its own (the limit curves).

    ``scale`` is the parameter unit of the solve (see :func:`_rate_scale`).
    """
    import toppra.algorithm as ta

    sub = _scaled(rows, scale)
    inst = ta.TOPPRA([_toppra_constraint(sub, False)], _toppra_path(path, scale), gridpoints=grid / scale,
                     solver_wrapper=solver)
    X = inst.compute_feasible_sets()
    return np.sqrt(np.maximum(X[:, 1], 0.0)) * scale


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
        use: Per limit name (``"torque[i]"``, ``"speed[i]"``, ``"tool_speed"``,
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
    robot: Robot,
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
) -> TimeOptimal:
    """The fastest rest-to-rest motion along a path through waypoints, within the drives' limits.

    See the module docstring for the method. The limits are the drives' peak motor torque and
    maximum motor speed (``Parameters.drives``, or ``peak_torque`` and ``max_speed`` given here),
    the actuator position limits (``Parameters.limits``: a path that leaves them is refused), and
    optionally the tool point's speed and acceleration (machining feeds).

    Args:
        robot: The robot.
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

    Returns:
        The :class:`TimeOptimal` trajectory (a :class:`Trajectory`).

    Raises:
        InputError: Bad waypoints (see :func:`fit_path`), limits zero, negative or not finite,
            bad grid, solver or tolerance.
        WorkspaceError: The path leaves the workspace or the actuator limits (first bad point named).
        SingularityError: The path crosses an actuator singularity.
        ConvergenceError: The drives cannot hold the path at rest (gravity alone over a peak
            torque, the point and drive named); toppra finds no parameterization; or the check
            still overshoots after ``max_rounds``.
    """
    t_start = time.perf_counter()
    if solver not in TOPPRA_SOLVERS:
        raise InputError(f"solver must be one of toppra's {TOPPRA_SOLVERS}, got {solver!r}", name="solver")
    check_solver = options.check_solver(check_solver)
    backend = options.check_backend(backend)
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or grid < 10:
        raise InputError(f"grid must be a whole number of grid points >= 10, got {grid!r}", name="grid")
    if not (isinstance(tolerance, int | float) and 0 < tolerance < 1):
        raise InputError(f"tolerance must be in (0, 1), got {tolerance!r}", name="tolerance")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int) or max_rounds < 1:
        raise InputError(f"max_rounds must be a whole number >= 1, got {max_rounds!r}", name="max_rounds")
    lim = PlanLimits.of(robot.drive_arrays, peak_torque, max_speed, tool_speed, tool_acceleration)
    path = fit_path(robot, waypoints, kind, check_samples=(int(grid) - 1) * CHECK_FACTOR + 1)
    s_grid = np.linspace(0.0, path.length, int(grid))
    dense = np.linspace(0.0, path.length, (int(grid) - 1) * CHECK_FACTOR + 1)
    p = path.evaluate(s_grid)
    abc = _dynamics_coefficients(robot, p, backend)
    _check_static(robot, path, p, abc[2], lim)

    names = lim.names()
    shrink = np.ones((s_grid.size, len(names)))
    x0 = np.zeros(s_grid.size)
    rows = _rows(robot, p, lim, abc, shrink, x0)
    x0 = rows.xmax.copy()
    pd = path.evaluate(dense)
    for rnd in range(1, max_rounds + 1):
        rows = _rows(robot, p, lim, abc, shrink, x0)
        x = _solve(path, rows, s_grid, solver, interpolate=True)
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
        use, T, w = limit_use(robot, traj, lim, solver=check_solver)
        worst = {k: float(np.max(v)) for k, v in use.items()}
        logger.debug("round %d: duration %.6f s, max use %s", rnd, t[-1], worst)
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
            sub = _Rows(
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
                limit_curves[gname] = feasible_speed(path, sub, s_grid, solver, _rate_scale(rows))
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


def _check_static(robot: Robot, path: SplinePath, p: PathSample, c: Array, lim: PlanLimits) -> None:
    """The drives must hold every grid point at rest: |motor torque of gravity| <= peak."""
    zeros = np.zeros_like(c)
    T = motor_torque(robot.drive_arrays, c, zeros, zeros)
    use = np.abs(T) / lim.peak_torque
    if (use > 1.0).any():
        i, j = np.unravel_index(int(np.argmax(use > 1.0)), use.shape)
        raise ConvergenceError(
            f"the drives cannot hold the path even at rest: drive {j} needs {abs(T[i, j]):.4g} N m against "
            f"gravity, over its peak {lim.peak_torque[j]:.4g} N m, {_where(path, p, int(i))}",
            residual=float(use[i, j] - 1.0),
            tolerance=0.0,
        )


# ---------------------------------------------------------------------------------------------
# The best uniform time scaling, for comparison
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class UniformScaling:
    """The fastest uniform time scaling of a trajectory within the limits.

    Attributes:
        factor: k: the trajectory played k times faster (t -> t / k) just meets the limits.
        duration: Its duration (s): the original duration / k.
        max_use: Per limit, the largest use at that factor.
        binding: The limit that stops a larger k.
    """

    factor: float
    duration: float
    max_use: Mapping[str, float]
    binding: str


def uniform_time_scaling(
    robot: Robot,
    trajectory: Trajectory,
    *,
    tool_speed: float | None = None,
    tool_acceleration: float | None = None,
    peak_torque: ArrayLike | None = None,
    max_speed: ArrayLike | None = None,
    solver: options.Solver = "screw",
) -> UniformScaling:
    """The largest k such that ``trajectory`` run k times faster stays within the limits (its samples).

    Played k times faster, rates scale by k and accelerations by k^2, so the rigid force is
    exactly ``g + k^2 (tau - g)`` with g the gravity force: two inverse-dynamics calls, then the
    motor formula (friction, armature, efficiency) for each k. The largest k is found by a scan
    of 4,000 factors and a bisection between the last one that passes and the next.

    Raises:
        InputError: Limits as in :func:`time_optimal`.
        ConvergenceError: The drives cannot hold the trajectory even at rest.
    """
    lim = PlanLimits.of(robot.drive_arrays, peak_torque, max_speed, tool_speed, tool_acceleration)
    d = robot.drive_arrays
    e, ed, edd = trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot
    grav = robot.inverse_dynamics(e, np.zeros_like(e), np.zeros_like(e), solver=solver)
    dyn = robot.inverse_dynamics(e, ed, edd, solver=solver) - grav
    _, qd, qdd = robot.actuator_motion(e, ed, edd)
    if lim.tool_speed is not None or lim.tool_acceleration is not None:
        _, pd, pdd = _tool_motion(e, ed, edd, robot.geometry)
        vt, at = np.linalg.norm(pd, axis=1), np.linalg.norm(pdd, axis=1)

    def uses(k: Array) -> Array:
        """(K, n_limits) largest use over the samples of each limit at factors k (K,)."""
        kk = k[:, None, None]
        T = motor_torque(d, grav[None] + kk**2 * dyn[None], kk * qd[None], kk**2 * qdd[None])
        speed = k[:, None] * np.max(np.abs(motor_speed(d, qd)), axis=0) / lim.max_speed
        cols = [np.max(np.abs(T) / lim.peak_torque, axis=1), speed]
        if lim.tool_speed is not None:
            cols.append(k[:, None] * np.max(vt) / lim.tool_speed)
        if lim.tool_acceleration is not None:
            cols.append(k[:, None] ** 2 * np.max(at) / lim.tool_acceleration)
        return np.concatenate(cols, axis=1)

    at_rest = uses(np.zeros(1))[0]
    if at_rest.max() > 1.0:
        raise ConvergenceError(f"the drives cannot hold this trajectory at rest (use {at_rest.max():.3f})")
    speed_max = np.max(np.abs(motor_speed(d, qd)) / lim.max_speed)
    k_hi = 1.0 / speed_max if speed_max > 0 else 1e3
    ks = np.linspace(0.0, k_hi, 4001)
    ok = np.empty(ks.size, dtype=bool)
    for start in range(0, ks.size, 500):
        ok[start : start + 500] = uses(ks[start : start + 500]).max(axis=1) <= 1.0
    j = int(np.flatnonzero(ok)[-1])
    lo = float(ks[j])
    if j < ks.size - 1:
        hi = float(ks[j + 1])
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if uses(np.array([mid]))[0].max() <= 1.0:
                lo = mid
            else:
                hi = mid
    names = lim.names()
    u_lo = uses(np.array([lo]))[0]
    u_next = uses(np.array([lo * (1 + 1e-6)]))[0]
    return UniformScaling(
        factor=lo,
        duration=trajectory.duration / lo,
        max_use=dict(zip(names, (float(v) for v in u_lo), strict=True)),
        binding=names[int(np.argmax(u_next))],
    )


def paper_waypoints(robot: Robot, samples: int = 121) -> Array:
    """Tool points of the paper's helix (eq. 48) for this robot's H: (samples, 3) waypoints (m)."""
    from pru_upr.trajectory import paper_helix

    return robot.tool_point(paper_helix(samples=samples, H=robot.geometry.H).eta)


# ---------------------------------------------------------------------------------------------
# Waypoint files
# ---------------------------------------------------------------------------------------------
def read_waypoints(path: str | Path) -> Array:
    """Waypoints (M, 3) from a CSV file: three numbers a line, an optional header line first.

    Raises:
        InputError: Missing or unreadable file, a row that is not three finite numbers.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read waypoint file {p}: {exc}", name="waypoints") from exc
    rows: list[list[float]] = []
    for k, line in enumerate(text.splitlines(), start=1):
        fields = [f.strip() for f in line.replace(";", ",").split(",")] if line.strip() else []
        if not fields or line.lstrip().startswith("#"):
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError as exc:
            if not rows and k == 1:
                continue  # a header line
            raise InputError(f"{p}: line {k}: not a number ({exc})", name="waypoints") from exc
        if len(values) != 3:
            raise InputError(f"{p}: line {k}: {len(values)} fields, a waypoint has 3", name="waypoints")
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{p}: line {k}: {line.strip()!r} is not finite", name="waypoints")
        rows.append(values)
    if not rows:
        raise InputError(f"{p}: no waypoints (three numbers a line)", name="waypoints")
    return np.array(rows)
