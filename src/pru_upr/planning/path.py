"""The geometric path of a plan: a C2 spline through waypoints, its derivatives in s, its workspace check."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _jets as J
from pru_upr import kinematics as kin
from pru_upr.errors import InputError, SingularityError, WorkspaceError
from pru_upr.mechanism import Mechanism
from pru_upr.parameters import Geometry, Parameters
from pru_upr.summary import summary_repr
from pru_upr.trajectory import Trajectory

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline


Array = NDArray[np.float64]

#: Path kinds: waypoints are tool points o' (m, fixed frame) or platform coordinates eta.
KINDS = ("tool", "eta")

#: Two consecutive waypoints closer than this (m, or the eta units) are "repeated".
MIN_CHORD = 1e-9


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

    __repr__ = summary_repr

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

    __repr__ = summary_repr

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
            other = eta_from_tool(jets, self.H)
            return PathSample(ss, *jet_parts(other, ss.size), P, P1, P2)
        other = tool_from_eta(jets, self.H) if self.geometry is None else kin.tool_jets(self.geometry, *jets)
        return PathSample(ss, P, P1, P2, *jet_parts(other, ss.size))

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


def jet_parts(jets: list[Any], n: int) -> tuple[Array, Array, Array]:
    """Stack the value, first and second derivative of three jets: three (n, 3) arrays."""
    out = [np.stack([np.broadcast_to(getattr(j, part), (n,)) for j in jets], axis=-1) for part in ("x", "da", "dab")]
    return out[0], out[1], out[2]


def eta_from_tool(tool: list[Any], H: float) -> list[Any]:
    """Platform coordinates eta of the tool point (closed form, as kinematics.tool_to_eta), on jets."""
    x, y, z = tool
    a = J.arctan(y / z)
    b = J.arcsin(x / H)
    return [z - H * J.cos(a) * J.cos(b), a, b]


def tool_from_eta(eta: list[Any], H: float) -> list[Any]:
    """Tool point o' = p + H w of eta (eq. 7), on jets."""
    z, a, b = eta
    ca, sa, cb, sb = J.cos(a), J.sin(a), J.cos(b), J.sin(b)
    return [H * sb, z * sa / ca + H * sa * cb, z + H * ca * cb]


def fit_path(
    mech: Mechanism | Parameters, waypoints: ArrayLike, kind: str = "tool", check_samples: int | None = None
) -> SplinePath:
    """Fit the C2 path of :class:`SplinePath` through waypoints and check it lies in the workspace.

    Args:
        mech: The mechanism or parameter set (geometry and limits).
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
    mech = Mechanism.of(mech)
    from scipy.interpolate import CubicSpline

    if kind not in KINDS:
        raise InputError(f"kind must be 'tool' or 'eta', got {kind!r}", name="kind")
    W = kin.real_array(waypoints, "waypoints")  # booleans, complex numbers, strings refused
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
    geometry, limits = mech.geometry, mech.limits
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
    _check_path(mech, path, sample)
    return path


def describe_point(path: SplinePath, sample: PathSample, i: int) -> str:
    """Where sample i of a path lies: s, the waypoint interval, the tool point and eta (for messages)."""
    k = int(path.segment(sample.s[i]))
    return (
        f"at s = {sample.s[i]:.6g} of {path.length:.6g} (between waypoints {k} and {k + 1}), tool point "
        f"{np.array2string(sample.tool[i], precision=6)} m, eta {np.array2string(sample.eta[i], precision=6)}"
    )


def _check_path(mech: Mechanism, path: SplinePath, sample: PathSample) -> None:
    """Workspace, limits and singularity on a dense sample of the path."""
    geometry, limits = mech.geometry, mech.limits
    if path.kind == "tool":
        x, z = sample.tool[:, 0], sample.tool[:, 2]
        bad = (np.abs(x) >= geometry.H) | (z <= 0.0)
        if bad.any():
            i = int(np.argmax(bad))
            raise WorkspaceError(
                f"the path leaves the workspace {describe_point(path, sample, i)}: "
                f"need |x'| < H = {geometry.H} m and z' > 0",
                condition="tool_x" if abs(x[i]) >= geometry.H else "tool_z",
                value=float(x[i] if abs(x[i]) >= geometry.H else z[i]),
                limit=float(geometry.H if abs(x[i]) >= geometry.H else 0.0),
                index=i,
            )
    err = kin.first_violation(geometry, sample.eta, limits)
    if err is not None:
        i = int(err.index or 0)
        raise err.restated(f"the path leaves the workspace {describe_point(path, sample, i)}: {err}", i)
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
            f"{kin.SINGULAR_CONDITION:.0e}) {describe_point(path, sample, i)}; "
            "the actuators cannot hold the platform there",
            kind="actuator",
            condition_number=float(cond[i]) if np.isfinite(cond[i]) else float("inf"),
            limit=kin.SINGULAR_CONDITION,
            index=i,
        )



def paper_waypoints(mech: Mechanism | Parameters, samples: int = 121) -> Array:
    """Tool points of the paper's helix (eq. 48) for this robot's H: (samples, 3) waypoints (m)."""
    mech = Mechanism.of(mech)
    from pru_upr.trajectory import paper_helix

    return mech.tool_point(paper_helix(samples=samples, H=mech.geometry.H).eta)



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
