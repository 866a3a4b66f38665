"""Kinematics of the 2PRU-UPR robot in the package's conventions (``docs/conventions.md``).

Independent coordinates ``eta = (z, alpha, beta)``; actuated coordinates ``q = (q1, q2, q3)``.
Every function takes one pose of shape (3,) or a batch of shape (N, 3) and returns arrays with
the same leading shape (no axis for a single pose). Nothing here loops over samples.

The passive joint angles of the URDF tree are closed-form functions of eta. They are written
once and evaluated on hyper-dual numbers (:mod:`pru_upr._jets`), which gives their rates, the
tree Jacobian ``G = d(tree q)/d(eta)`` and its time derivative exactly, with no finite
differences.

Where the paper and the conventions differ: the paper's eq. (11) for the platform twist is
inconsistent with its eqs. (7), (8), (13) and (48); :func:`twist_jacobian` uses the twist of the
conventions instead (the orientation is ``R = Rx(-alpha) Ry(beta)``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _built as B
from pru_upr import _jets as J
from pru_upr import topology as T
from pru_upr.errors import ConvergenceError, InputError, SingularityError, WorkspaceError
from pru_upr.parameters import ACTUATOR_CONDITION_LIMIT, Geometry, Limits
from pru_upr.topology import ACTUATED_INDICES, JOINT_LIMB, TREE_JOINT_NAMES

Array = NDArray[np.float64]
#: One workspace condition over a batch: ``(bad_mask, condition, limb, values, limit, description)``.
WorkspaceCheck = tuple[NDArray[np.bool_], str, int | None, Array, float | tuple[float, float], str]

#: Condition number (2-norm) of the 6x6 wrench matrix beyond which a pose is called a parallel
#: singularity. J_d has its own limit, :attr:`pru_upr.Limits.actuator_condition`, in the
#: Frobenius norm (:func:`actuator_condition`).
SINGULAR_CONDITION = 1e8

#: Arrays up to this many entries are checked for finiteness entry by entry in Python.
_SMALL = 24

#: dtype kinds accepted as numbers: signed and unsigned integers, floats. Booleans, complex
#: numbers, strings and objects are refused rather than converted.
_NUMERIC_KINDS = frozenset("iuf")


def as_batch(x: ArrayLike, name: str, width: int = 3) -> tuple[Array, bool]:
    """Validate an array of shape (width,) or (N, width); return it as (N, width) and a flag.

    The result is read-only. A read-only float64 array is used as it is (no copy: nothing here
    writes to it); anything else is copied.

    Raises:
        InputError: Wrong shape, empty, non-finite entries, or entries that are not real
            numbers (booleans, complex numbers, strings, objects).
    """
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        if x.flags.writeable:
            a = x.copy()  # one call: the dtype needs no check
            a.setflags(write=False)
        else:
            a = x
    else:
        a = real_array(x, name)
        a.setflags(write=False)
    single = a.ndim == 1
    if single:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width or a.shape[0] == 0:
        raise InputError(
            f"{name} must have shape ({width},) or (N, {width}) with N >= 1, got {np.shape(x)}",
            name=name,
            shape=tuple(np.shape(x)),
        )
    # a few entries (one sample, the per-tick case) are checked faster in Python than by two numpy calls
    finite = all(map(math.isfinite, a.flat)) if a.size <= _SMALL else bool(np.isfinite(a).all())
    if not finite:
        i, j = np.argwhere(~np.isfinite(a))[0]
        where = f"{name}[{j}]" if single else f"{name}[{i}, {j}]"
        raise InputError(f"{where} is {a[i, j]}; every entry must be finite", name=name, shape=a.shape)
    return a, single


def real_array(x: ArrayLike, name: str) -> Array:
    """A float64 copy of ``x``, refusing what numpy would silently convert.

    Booleans (True would become 1.0), complex numbers (the imaginary part would be dropped),
    strings and Python objects are refused; ints and floats of any width are converted.

    Raises:
        InputError: ``x`` holds anything but real numbers, or is ragged.
    """
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an array of real numbers, got {x!r:.80}", name=name) from exc
    if raw.dtype.kind not in _NUMERIC_KINDS:
        what = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes", "O": "Python objects"}
        kind = what.get(raw.dtype.kind, f"dtype {raw.dtype}")
        raise InputError(
            f"{name} must hold real numbers (int or float), got {kind}: {x!r:.80}",
            name=name,
            shape=tuple(raw.shape),
        )
    return np.array(raw, dtype=np.float64, copy=True)


def require_finite(result: Array, what: str, inputs: dict[str, Array]) -> None:
    """Raise InputError when a computed (N, ...) result has a non-finite entry.

    Finite inputs can still overflow (rates of 1e200 rad/s); the error names the first such
    sample and the largest magnitude of each input there.

    Args:
        result: (N, ...) values computed from the inputs.
        what: What the result is ("actuator forces").
        inputs: The (N, k) inputs by name, for the message.
    """
    bad = ~np.isfinite(result.reshape(result.shape[0], -1)).all(axis=1)
    if not bad.any():
        return
    i = int(np.argmax(bad))
    sizes = ", ".join(
        f"max |{k}| = {float(np.max(np.abs(v[i if v.shape[0] > 1 else 0]))):.3g}" for k, v in inputs.items()
    )
    raise InputError(
        f"sample {i}: the {what} are not finite in float64 ({sizes}); the motion is too fast or the "
        "load too large to compute",
        name=next(iter(inputs)),
        shape=tuple(result.shape),
    )


def initial_state(eta0: ArrayLike, eta_dot0: ArrayLike | None) -> tuple[Array, Array]:
    """One initial pose and rate of a simulation, (3,) each (a rate of None is zero).

    Raises:
        InputError: Not one pose of shape (3,), or not finite.
    """
    e0, single = as_batch(eta0, "eta0")
    if not single:
        raise InputError("simulate takes one initial pose of shape (3,)", name="eta0", shape=e0.shape)
    if eta_dot0 is None:
        return e0[0], np.zeros(3)
    ed, one = as_batch(eta_dot0, "eta_dot0")
    if not one:
        raise InputError("eta_dot0 must have shape (3,)", name="eta_dot0", shape=ed.shape)
    return e0[0], ed[0]


def _out(a: Array, single: bool) -> Array:
    return a[0] if single else a


def _matching(x: ArrayLike, ref: Array, name: str) -> Array:
    a, _ = as_batch(x, name)
    if a.shape[0] == 1 and ref.shape[0] > 1:
        a = np.broadcast_to(a, ref.shape)
    if a.shape != ref.shape:
        raise InputError(f"{name} has {a.shape[0]} samples but eta has {ref.shape[0]}", name=name, shape=a.shape)
    return a


# --------------------------------------------------------------------------------------------
# The formulas, written once for arrays and jets
# --------------------------------------------------------------------------------------------
def _terms(g: Geometry, z: Any, a: Any, b: Any) -> dict[str, Any]:
    """Every scalar the tree needs, as functions of (z, alpha, beta)."""
    ca, sa, cb, sb = J.cos(a), J.sin(a), J.cos(b), J.sin(b)
    ta = J.tan(a)
    y = z * ta
    ya1, za1 = y + g.a1 * ca, z - g.a1 * sa
    ya2, za2 = y - g.a2 * ca, z + g.a2 * sa
    r1 = g.l1 * g.l1 - za1 * za1
    r2 = g.l2 * g.l2 - za2 * za2
    x3 = g.a3 * cb - g.b3
    z3 = z / ca - g.a3 * sb
    return {
        "ca": ca, "sa": sa, "cb": cb, "sb": sb, "y": y,
        "ya1": ya1, "za1": za1, "ya2": ya2, "za2": za2,
        "r1": r1, "r2": r2, "x3": x3, "z3": z3,
    }  # fmt: skip


def _q_from_terms(t: dict[str, Any]) -> list[Any]:
    """Actuated coordinates (eq. 8, general form: slider outboard of A_i)."""
    q1 = t["ya1"] + J.sqrt(t["r1"])
    q2 = -t["ya2"] + J.sqrt(t["r2"])
    q3 = J.sqrt(t["x3"] * t["x3"] + t["z3"] * t["z3"])
    return [q1, q2, q3]


def _tree_from_terms(t: dict[str, Any], a: Any, b: Any) -> list[Any]:
    """The 12 tree joint values in :data:`TREE_JOINT_NAMES` order."""
    q1, q2, q3 = _q_from_terms(t)
    th1 = J.arctan2(J.sqrt(t["r1"]), t["za1"])
    th2 = J.arctan2(J.sqrt(t["r2"]), t["za2"])
    psi3 = J.arctan2(t["x3"], t["z3"])
    return [q1, th1, -a - th1, b, q2, th2, a - th2, -b, -a, psi3, q3, b - psi3]


def _q_of(g: Geometry, z: Any, a: Any, b: Any) -> list[Any]:
    """q1, q2, q3 (arrays or jets): eq. 8 on the ideal robot, :mod:`pru_upr._built` on a built one."""
    if g.is_ideal:
        return _q_from_terms(_terms(g, z, a, b))
    return list(B.terms(g, z, a, b)["q"])


def _tree_of(g: Geometry, z: Any, a: Any, b: Any) -> list[Any]:
    """The 12 tree joint values (arrays or jets), ideal or built."""
    if g.is_ideal:
        return _tree_from_terms(_terms(g, z, a, b), a, b)
    return B.tree(B.terms(g, z, a, b), a, b)


def built_constants(geometry: Geometry) -> B.Frame:
    """The joint points and axes of a (built or ideal) geometry, as floats (:class:`pru_upr._built.Frame`)."""
    return B.frame(geometry)


def _split(eta: Array) -> tuple[Array, Array, Array]:
    return eta[:, 0], eta[:, 1], eta[:, 2]


# --------------------------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------------------------
def platform_pose(eta: ArrayLike, geometry: Geometry | None = None) -> tuple[Array, Array]:
    """Platform centre p (N, 3) and orientation R (N, 3, 3), columns u, v, w.

    On the ideal robot (``geometry`` None or without build errors) p follows eq. 7,
    p = (0, z tan(alpha), z); on a built one p = (x, y, z) carries the parasitic x and y
    (``docs/conventions.md``, "The robot as built"). R = Rx(-alpha) Ry(beta) on both.
    """
    e, single = as_batch(eta, "eta")
    z, a, b = _split(e)
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    if geometry is None or geometry.is_ideal:
        p = np.stack([np.zeros_like(z), z * np.tan(a), z], axis=-1)
    else:
        with np.errstate(invalid="ignore"):
            p = np.stack(np.broadcast_arrays(*B.terms(geometry, z, a, b)["p"]), axis=-1)
    u = np.stack([cb, -sa * sb, -ca * sb], axis=-1)
    v = np.stack([np.zeros_like(a), ca, -sa], axis=-1)
    w = np.stack([sb, sa * cb, ca * cb], axis=-1)
    R = np.stack([u, v, w], axis=-1)
    return _out(p, single), _out(R, single)


def anchors(geometry: Geometry, eta: ArrayLike) -> Array:
    """Platform anchors A1, A2, A3 as rows, shape (N, 3, 3), fixed frame (m)."""
    e, single = as_batch(eta, "eta")
    if not geometry.is_ideal:
        with np.errstate(invalid="ignore"):
            A = B.terms(geometry, *_split(e))["A"]
        return _out(np.stack([np.stack(np.broadcast_arrays(*row), axis=-1) for row in A], axis=1), single)
    p, R = platform_pose(e)
    u, v = R[..., 0], R[..., 1]
    A = np.stack([p + geometry.a1 * v, p - geometry.a2 * v, p + geometry.a3 * u], axis=1)
    return _out(A, single)


def base_points(geometry: Geometry, q: ArrayLike) -> Array:
    """Base-side joint centres as rows (N, 3, 3): the revolute points B1, B2 and the U centre B3.

    Ideal robot: B1 = (0, q1, 0), B2 = (0, -q2, 0), B3 = (b3, 0, 0). Built: B_i = S_i + R_i
    (P_i + q_i s_i) with slider_i's origin S_i, frame R_i, revolute point P_i and axis s_i.
    """
    qq, single = as_batch(q, "q")
    Bp = np.zeros((qq.shape[0], 3, 3))
    if not geometry.is_ideal:
        f = B.frame(geometry)
        for i in range(2):
            local = np.asarray(f.P[i]) + qq[:, i, None] * np.asarray(f.s[i])
            flip = np.array([f.sign[i], f.sign[i], 1.0])
            Bp[:, i] = np.asarray(f.S[i]) + flip * local
        Bp[:, 2] = f.B3
        return _out(Bp, single)
    Bp[:, 0, 1] = qq[:, 0]
    Bp[:, 1, 1] = -qq[:, 1]
    Bp[:, 2, 0] = geometry.b3
    return _out(Bp, single)


def tool_point(geometry: Geometry, eta: ArrayLike) -> Array:
    """Tool point o' = p + H w (N, 3) (built: p + R t, t the tool point on the platform)."""
    e, single = as_batch(eta, "eta")
    if not geometry.is_ideal:
        with np.errstate(invalid="ignore"):
            o = B.tool_point(geometry, B.terms(geometry, *_split(e)))
        return _out(np.stack(np.broadcast_arrays(*o), axis=-1), single)
    p, R = platform_pose(e)
    return _out(p + geometry.H * R[..., 2], single)


def tool_to_eta(geometry: Geometry, tool: ArrayLike) -> Array:
    """Independent coordinates from the tool point (x', y', z') in closed form.

    alpha = atan(y'/z'), beta = asin(x'/H), z = z' - H cos(alpha) cos(beta). The x and y
    coordinates of o' are free only as far as eq. (7) allows: any (x', y', z') with
    |x'| <= H and z' > 0 has exactly one pose.

    Raises:
        WorkspaceError: |x'| > H or z' <= 0.
    """
    o, single = as_batch(tool, "tool point")
    x, y, z = o[:, 0], o[:, 1], o[:, 2]
    H = geometry.H
    bad = np.abs(x) > H
    if bad.any():
        i = int(np.argmax(bad))
        raise WorkspaceError(
            f"tool point sample {i}: |x'| = {abs(x[i]):.6g} m exceeds H = {H:.6g} m; the platform "
            "cannot tilt the tool that far",
            condition="tool_x",
            value=float(x[i]),
            limit=H,
            index=i,
        )
    if (z <= 0).any():
        i = int(np.argmax(z <= 0))
        raise WorkspaceError(
            f"tool point sample {i}: z' = {z[i]:.6g} m must be above the base (> 0)",
            condition="tool_z",
            value=float(z[i]),
            limit=0.0,
            index=i,
        )
    a = np.arctan(y / z)
    b = np.arcsin(x / H)
    eta = np.stack([z - H * np.cos(a) * np.cos(b), a, b], axis=-1)
    if not geometry.is_ideal:
        eta = _built_tool_to_eta(geometry, o, eta)
    return _out(eta, single)


def tool_jets(geometry: Geometry, z: Any, a: Any, b: Any) -> list[Any]:
    """The tool point o' (x', y', z') of eta on arrays or jets, ideal (p + H w, eq. 7) or built."""
    if not geometry.is_ideal:
        return B.tool_point(geometry, B.terms(geometry, z, a, b))
    ca, sa, cb, sb = J.cos(a), J.sin(a), J.cos(b), J.sin(b)
    H = geometry.H
    return [H * sb, z * sa / ca + H * sa * cb, z + H * ca * cb]


def eta_of_tool_motion(geometry: Geometry, tool: Array, tool_1: Array, tool_2: Array) -> tuple[Array, Array, Array]:
    """Eta and its first two derivatives (N, 3) each along a tool-point motion (N, 3) and its derivatives.

    The pose is :func:`tool_to_eta`; the derivatives follow exactly from the Jacobian T = d o'/d eta
    (jets): eta' = T^-1 o'', eta'' = T^-1 (o'' - D^2 o'[eta', eta']). The derivatives may be with
    respect to time or to any path parameter.

    Raises:
        WorkspaceError, ConvergenceError: As :func:`tool_to_eta`.
    """
    eta = np.asarray(tool_to_eta(geometry, tool), dtype=np.float64).reshape(-1, 3)
    n = eta.shape[0]
    zj, aj, bj = _seed_jacobian(eta)
    jac = _stack_part(tool_jets(geometry, zj, aj, bj), "da", n, 3)
    e1 = np.linalg.solve(jac, np.asarray(tool_1, dtype=np.float64).reshape(n, 3, 1))[..., 0]
    z2, a2, b2 = (J.Jet(eta[:, k], e1[:, k], e1[:, k], 0.0) for k in range(3))
    curv = np.stack([np.broadcast_to(j.dab, (n,)) for j in tool_jets(geometry, z2, a2, b2)], axis=-1)
    rhs = np.asarray(tool_2, dtype=np.float64).reshape(n, 3) - curv
    e2 = np.linalg.solve(jac, rhs[..., None])[..., 0]
    return eta, np.asarray(e1, dtype=np.float64), np.asarray(e2, dtype=np.float64)


def _built_tool_to_eta(geometry: Geometry, tool: Array, guess: Array, tol: float = 1e-13) -> Array:
    """Newton's method on tool_point(eta) = tool from the ideal closed form (exact Jacobian, jets).

    Raises:
        ConvergenceError: A sample does not converge to ``tol`` (m) in 30 steps.
    """
    eta = guess.copy()
    res = np.full(tool.shape[0], np.inf)
    for _ in range(30):
        zj, aj, bj = _seed_jacobian(eta)
        with np.errstate(invalid="ignore"):
            o = B.tool_point(geometry, B.terms(geometry, zj, aj, bj))
        val = np.stack([np.broadcast_to(J.value(c), (eta.shape[0], 1))[:, 0] for c in o], axis=-1)
        jac = _stack_part(o, "da", eta.shape[0], 3)
        r = val - tool
        res = np.max(np.abs(r), axis=1)
        if not np.isfinite(res).all() or bool(np.all(res <= tol)):
            break
        eta = eta - np.linalg.solve(jac, r[..., None])[..., 0]
    if not bool(np.all(res <= tol)):
        i = int(np.argmax(~(res <= tol)))
        raise ConvergenceError(
            f"tool point sample {i}: no pose of the built robot puts o' at {np.array2string(tool[i], precision=6)} "
            f"(residual {res[i]:.3g} m, tolerance {tol:.1g} m)",
            residual=float(res[i]),
            tolerance=tol,
        )
    return eta


# --------------------------------------------------------------------------------------------
# Inverse kinematics and the workspace
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Reach:
    """Raw reachability quantities of a batch of poses (see :func:`reach`).

    Attributes:
        q: Actuated coordinates (N, 3), NaN where a square root is not real.
        radicands: (N, 2) values of l_i^2 - z_Ai^2 for limbs 1 and 2 (must be > 0); on a built
            robot (N, 3): the discriminants of limbs 1, 2 and 3 (``pru_upr._built``).
        anchor_heights: (N, 3) heights of A1, A2, A3 (must be > 0).
        limb3_height: (N,) component of A3 - B3 along the limb-3 plane normal (must be > 0).
        tree: (N, 12) tree joint values (NaN where unreachable), or None when not asked for.
    """

    q: Array
    radicands: Array
    anchor_heights: Array
    limb3_height: Array
    tree: Array | None


def reach(geometry: Geometry, eta: Array, tree: bool = True) -> Reach:
    """Evaluate the closed-form inverse kinematics without raising (internal building block).

    With ``tree=False`` the passive joint values are not computed (``Reach.tree`` is None).
    """
    z, a, b = _split(eta)
    if not geometry.is_ideal:
        with np.errstate(invalid="ignore", divide="ignore"):
            bt = B.terms(geometry, z, a, b)
            values = np.stack(np.broadcast_arrays(*B.tree(bt, a, b)), axis=-1) if tree else None
            q = np.stack(bt["q"], axis=-1)
        return Reach(
            q=q,
            radicands=np.stack(bt["radicands"], axis=-1),
            anchor_heights=np.stack(bt["heights"], axis=-1),
            limb3_height=bt["limb3_height"],
            tree=values,
        )
    t = _terms(geometry, z, a, b)
    with np.errstate(invalid="ignore"):
        if tree:
            values = np.stack(_tree_from_terms(t, a, b), axis=-1)
            q = values[:, list(ACTUATED_INDICES)]
        else:
            values = None
            q = np.stack(_q_from_terms(t), axis=-1)
    za3 = z - geometry.a3 * t["ca"] * t["sb"]
    return Reach(
        q=q,
        radicands=np.stack([t["r1"], t["r2"]], axis=-1),
        anchor_heights=np.stack([t["za1"], t["za2"], za3], axis=-1),
        limb3_height=t["z3"],
        tree=values,
    )


def workspace_violations(
    geometry: Geometry, eta: Array, limits: Limits | None
) -> tuple[Array, list[WorkspaceCheck]]:
    """Masks of every workspace condition for a batch (N, 3) of poses.

    Returns:
        The :class:`Reach` tree values (N, 12) and a list of
        ``(bad_mask, condition, limb, values, limit, description)``.
    """
    r = reach(geometry, eta)
    assert r.tree is not None  # reach() fills the tree values by default
    checks: list[WorkspaceCheck] = []
    half_pi = np.pi / 2
    checks.append((np.abs(eta[:, 1]) >= half_pi, T.ALPHA_RANGE, None, eta[:, 1], half_pi, "|alpha| < pi/2"))
    checks.append((np.abs(eta[:, 2]) >= half_pi, T.BETA_RANGE, None, eta[:, 2], half_pi, "|beta| < pi/2"))
    for i, (l_i, name) in enumerate(((geometry.l1, "l1"), (geometry.l2, "l2"))):
        checks.append(
            (
                ~(r.radicands[:, i] > 0.0),
                T.REACH,
                i + 1,
                np.abs(r.anchor_heights[:, i]),
                l_i,
                f"link {i + 1} must reach its anchor: |z_A{i + 1}| < {name}",
            )
        )
    for i in range(3):
        checks.append(
            (
                ~(r.anchor_heights[:, i] > 0.0),
                T.ANCHOR_BELOW_BASE,
                i + 1,
                r.anchor_heights[:, i],
                0.0,
                f"anchor A{i + 1} must be above the base (z > 0)",
            )
        )
    if r.radicands.shape[1] == 3:  # a built robot: limb 3's length equation must have a real root
        checks.append(
            (
                ~(r.radicands[:, 2] > 0.0),
                T.REACH,
                3,
                r.radicands[:, 2],
                0.0,
                "limb 3 must reach A3 (its length equation's discriminant > 0)",
            )
        )
    checks.append(
        (~(r.limb3_height > 0.0), T.LIMB3_DIRECTION, 3, r.limb3_height, 0.0, "limb 3 must point upward")
    )
    if limits is not None:
        lo, hi = np.asarray(limits.actuator_lower), np.asarray(limits.actuator_upper)
        for i in range(3):
            qi = r.q[:, i]
            bad = (qi < lo[i]) | (qi > hi[i])
            checks.append(
                (bad, T.ACTUATOR_LIMIT, i + 1, qi, (float(lo[i]), float(hi[i])), f"q{i + 1} within its actuator limits")
            )
        for name, (plo, phi) in limits.passive.items():
            k = TREE_JOINT_NAMES.index(name)
            val = r.tree[:, k]
            checks.append(
                (
                    (val < plo) | (val > phi),
                    T.PASSIVE_LIMIT,
                    JOINT_LIMB[k],
                    val,
                    (plo, phi),
                    f"{name} within its limits",
                )
            )
    return r.tree, checks


def _all_inside(geometry: Geometry, eta: Array, limits: Limits | None, r: Reach) -> bool:
    """Fast path: True when every sample meets every condition (a few array operations)."""
    margins = np.concatenate(
        [
            np.pi / 2 - np.abs(eta[:, 1:3]),
            r.radicands,
            r.anchor_heights,
            r.limb3_height[:, None],
        ],
        axis=1,
    )
    if not bool(np.all(margins > 0.0)):
        return False
    if limits is None:
        return True
    if not bool(np.all((r.q >= limits.actuator_lower) & (r.q <= limits.actuator_upper))):
        return False
    if limits.passive:
        tree = r.tree if r.tree is not None else reach(geometry, eta).tree
        assert tree is not None  # reach() fills the tree values by default
        for name, (plo, phi) in limits.passive.items():
            val = tree[:, TREE_JOINT_NAMES.index(name)]
            if not bool(np.all((val >= plo) & (val <= phi))):
                return False
    return True


def first_violation(
    geometry: Geometry, eta: Array, limits: Limits | None, r: Reach | None = None
) -> WorkspaceError | None:
    """The error for the first bad sample of a batch, or None when every pose is reachable.

    Args:
        geometry: The robot's lengths.
        eta: (N, 3) poses.
        limits: Limits to enforce, or None for reachability alone.
        r: The :func:`reach` of eta, when the caller has it already.
    """
    if _all_inside(geometry, eta, limits, r if r is not None else reach(geometry, eta, tree=False)):
        return None
    _, checks = workspace_violations(geometry, eta, limits)
    bad_any = np.zeros(eta.shape[0], dtype=bool)
    for mask, *_ in checks:
        bad_any |= mask
    i = int(np.argmax(bad_any))
    for mask, cond, limb, values, limit, desc in checks:
        if mask[i]:
            where = f"sample {i}" if eta.shape[0] > 1 else "pose"
            limb_txt = f"limb {limb}: " if limb is not None else ""
            return WorkspaceError(
                f"{where} eta = {np.array2string(eta[i], precision=6)} is outside the workspace: "
                f"{limb_txt}{desc} fails (value {values[i]:.6g}, limit {limit})",
                limb=limb,
                condition=cond,
                value=float(values[i]),
                limit=limit,
                index=i,
            )
    raise AssertionError("unreachable")  # pragma: no cover


def inverse_kinematics(geometry: Geometry, eta: ArrayLike, limits: Limits | None = None) -> Array:
    """Actuated coordinates q from eta (eq. 8, general form), shape (N, 3) or (3,) (m).

    q1 = y_A1 + sqrt(l1^2 - z_A1^2), q2 = -y_A2 + sqrt(l2^2 - z_A2^2), q3 = |A3 - B3|.

    Args:
        geometry: The robot's lengths.
        eta: (z, alpha, beta) in m and rad, shape (3,) or (N, 3).
        limits: When given, actuator and passive-joint limits are enforced too.

    Raises:
        InputError: Bad shape or non-finite values.
        WorkspaceError: A pose is out of reach; the error names the first bad sample, the limb
            and the condition.
    """
    e, single = as_batch(eta, "eta")
    r = reach(geometry, e, tree=False)
    err = first_violation(geometry, e, limits, r)
    if err is not None:
        raise err
    return _out(r.q, single)


def joint_positions(geometry: Geometry, eta: ArrayLike, limits: Limits | None = None) -> Array:
    """All 12 tree joint values (N, 12) in :data:`TREE_JOINT_NAMES` order (m and rad).

    Raises:
        WorkspaceError: A pose is out of reach.
    """
    e, single = as_batch(eta, "eta")
    r = reach(geometry, e)
    assert r.tree is not None  # reach() fills the tree values by default
    err = first_violation(geometry, e, limits, r)
    if err is not None:
        raise err
    return _out(r.tree, single)


def joint_positions_batch(geometry: Geometry, eta: Array) -> Array:
    """:func:`joint_positions` of a checked batch (N, 3) (:func:`check_batch`), no validation."""
    tree = reach(geometry, eta).tree
    assert tree is not None  # reach() fills the tree values by default
    return tree


# --------------------------------------------------------------------------------------------
# Rates: jets
# --------------------------------------------------------------------------------------------
_E = np.eye(3)


def _seed_jacobian(e: Array) -> tuple[J.Jet, J.Jet, J.Jet]:
    """Jets whose da parts are the unit directions e_z, e_alpha, e_beta (N, 3)."""
    z, alpha, beta = (J.Jet(e[:, k : k + 1], _E[k][None, :], 0.0, 0.0) for k in range(3))
    return z, alpha, beta


def _seed_jacobian_dot(e: Array, ed: Array) -> tuple[J.Jet, J.Jet, J.Jet]:
    z, alpha, beta = (J.Jet(e[:, k : k + 1], ed[:, k : k + 1], _E[k][None, :], 0.0) for k in range(3))
    return z, alpha, beta


def _stack_part(jets: list[Any], part: str, n: int, width: int) -> Array:
    return np.stack([np.broadcast_to(getattr(j, part), (n, width)) for j in jets], axis=1)


def check_batch(
    geometry: Geometry, eta: ArrayLike, limits: Limits | None = None, name: str = "eta"
) -> tuple[Array, bool]:
    """The boundary check of poses: :func:`as_batch`, then every workspace condition.

    The functions named ``*_batch`` take the checked (N, 3) array this returns and validate
    nothing again, so that a caller checks its inputs once.

    Args:
        geometry: The robot's lengths.
        eta: (3,) or (N, 3) poses.
        limits: Limits to enforce, or None for reachability alone.
        name: Name of the argument in error messages.

    Returns:
        The read-only (N, 3) poses and whether a single pose was given.

    Raises:
        InputError: Bad shape or non-finite values.
        WorkspaceError: The first pose out of reach (or outside ``limits``).
    """
    e, single = as_batch(eta, name)
    err = first_violation(geometry, e, limits)
    if err is not None:
        raise err
    return e, single


def matching(x: ArrayLike, ref: Array, name: str) -> Array:
    """Rates or accelerations (3,) or (N, 3) checked against the checked poses ``ref`` (N, 3).

    One row is broadcast to N. Raises :class:`~pru_upr.errors.InputError` on a bad shape, a
    non-finite value or a different number of samples.
    """
    return _matching(x, ref, name)



def actuator_jacobian(geometry: Geometry, eta: ArrayLike) -> Array:
    """J_d = dq/deta (N, 3, 3): row i is dq_i/d(z, alpha, beta).

    Raises:
        WorkspaceError: A pose is out of reach.
    """
    e, single = check_batch(geometry, eta, None)
    z, a, b = _seed_jacobian(e)
    qj = _q_of(geometry, z, a, b)
    return _out(_stack_part(qj, "da", e.shape[0], 3), single)


def actuator_jacobian_dot(geometry: Geometry, eta: ArrayLike, eta_dot: ArrayLike) -> Array:
    """Time derivative of J_d along eta_dot (N, 3, 3)."""
    e, single = check_batch(geometry, eta, None)
    ed = _matching(eta_dot, e, "eta_dot")
    z, a, b = _seed_jacobian_dot(e, ed)
    qj = _q_of(geometry, z, a, b)
    return _out(_stack_part(qj, "dab", e.shape[0], 3), single)


def tree_jacobian(geometry: Geometry, eta: ArrayLike) -> Array:
    """G = d(tree q)/d(eta) (N, 12, 3): tree velocities are v = G eta_dot."""
    e, single = check_batch(geometry, eta, None)
    return _out(tree_jacobian_batch(geometry, e), single)


def tree_jacobian_batch(geometry: Geometry, eta: Array) -> Array:
    """:func:`tree_jacobian` of a checked batch (N, 3) (:func:`check_batch`), no validation."""
    z, a, b = _seed_jacobian(eta)
    tree = _tree_of(geometry, z, a, b)
    return _stack_part(tree, "da", eta.shape[0], 3)


def tree_jacobian_dot(geometry: Geometry, eta: ArrayLike, eta_dot: ArrayLike) -> Array:
    """Time derivative of G along eta_dot (N, 12, 3): a = G eta_ddot + G_dot eta_dot."""
    e, single = check_batch(geometry, eta, None)
    ed = _matching(eta_dot, e, "eta_dot")
    z, a, b = _seed_jacobian_dot(e, ed)
    tree = _tree_of(geometry, z, a, b)
    return _out(_stack_part(tree, "dab", e.shape[0], 3), single)


@dataclass(frozen=True)
class JointMotion:
    """Tree joint positions, velocities and accelerations consistent with the loop closures.

    Attributes:
        q: (N, 12) positions (m, rad), :data:`TREE_JOINT_NAMES` order.
        v: (N, 12) velocities.
        a: (N, 12) accelerations.
    """

    q: Array
    v: Array
    a: Array

    def __iter__(self) -> Iterator[Array]:
        return iter((self.q, self.v, self.a))


def joint_motion(
    geometry: Geometry,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    limits: Limits | None = None,
) -> JointMotion:
    """Exact tree motion from a platform motion: q(eta), v = G eta_dot, a = G eta_ddot + G_dot eta_dot."""
    e, single = check_batch(geometry, eta, limits)
    m = joint_motion_batch(geometry, e, _matching(eta_dot, e, "eta_dot"), _matching(eta_ddot, e, "eta_ddot"))
    return JointMotion(_out(m.q, single), _out(m.v, single), _out(m.a, single))


def joint_motion_batch(geometry: Geometry, eta: Array, eta_dot: Array, eta_ddot: Array) -> JointMotion:
    """:func:`joint_motion` of checked (N, 3) arrays (:func:`check_batch`, :func:`matching`), no validation."""
    # da and db one object: the jets then skip db's arithmetic, which would repeat da's
    z, a, b = (J.Jet(eta[:, k], v, v, eta_ddot[:, k]) for k, v in ((k, eta_dot[:, k]) for k in range(3)))
    tree = _tree_of(geometry, z, a, b)
    n = eta.shape[0]
    qt = np.stack([np.broadcast_to(j.x, (n,)) for j in tree], axis=-1)
    vt = np.stack([np.broadcast_to(j.da, (n,)) for j in tree], axis=-1)
    at = np.stack([np.broadcast_to(j.dab, (n,)) for j in tree], axis=-1)
    return JointMotion(qt, vt, at)


def actuator_motion(
    geometry: Geometry,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    limits: Limits | None = None,
    *,
    check: bool = True,
) -> tuple[Array, Array, Array]:
    """Exact actuator motion (q, q_dot, q_ddot) of a platform motion, each shaped like eta.

    q_dot = J_d eta_dot and q_ddot = J_d eta_ddot + J_d_dot eta_dot (eq. 8 on hyper-dual numbers).
    ``check=False`` skips the workspace check, for callers that have just made it (the inverse
    dynamics does); eta must then be reachable.
    """
    e, single = check_batch(geometry, eta, limits) if check else as_batch(eta, "eta")
    ed = _matching(eta_dot, e, "eta_dot")
    edd = _matching(eta_ddot, e, "eta_ddot")
    # da and db one object: the jets then skip db's arithmetic, which would repeat da's
    z, a, b = (J.Jet(e[:, k], v, v, edd[:, k]) for k, v in ((k, ed[:, k]) for k in range(3)))
    qs = _q_of(geometry, z, a, b)
    n = e.shape[0]
    parts = [np.stack([np.broadcast_to(getattr(j, part), (n,)) for j in qs], axis=-1) for part in ("x", "da", "dab")]
    return _out(parts[0], single), _out(parts[1], single), _out(parts[2], single)


# --------------------------------------------------------------------------------------------
# The platform twist (conventions, section 1; replaces the paper's eq. 11)
# --------------------------------------------------------------------------------------------
def twist_jacobian(eta: ArrayLike, geometry: Geometry | None = None) -> Array:
    """J_e (N, 6, 3): platform twist (omega; v_o) = J_e eta_dot, v_o the velocity of o.

    omega = (-alpha_dot, beta_dot cos(alpha), -beta_dot sin(alpha)),
    v_o = (0, z_dot tan(alpha) + z alpha_dot / cos^2(alpha), z_dot) on the ideal robot. On a
    built one (``geometry`` with build errors) v_o = d p / dt carries the parasitic x and y
    (exact, on jets).
    """
    e, single = as_batch(eta, "eta")
    z, a, _ = _split(e)
    ca, sa, ta = np.cos(a), np.sin(a), np.tan(a)
    Je = np.zeros((e.shape[0], 6, 3))
    Je[:, 0, 1] = -1.0
    Je[:, 1, 2] = ca
    Je[:, 2, 2] = -sa
    if geometry is not None and not geometry.is_ideal:
        zj, aj, bj = _seed_jacobian(e)
        p = B.terms(geometry, zj, aj, bj)["p"]
        Je[:, 3:6, :] = _stack_part(list(p), "da", e.shape[0], 3)
        return _out(Je, single)
    Je[:, 4, 0] = ta
    Je[:, 4, 1] = z / ca**2
    Je[:, 5, 0] = 1.0
    return _out(Je, single)


def twist_jacobian_dot(eta: ArrayLike, eta_dot: ArrayLike, geometry: Geometry | None = None) -> Array:
    """Time derivative of J_e along eta_dot (N, 6, 3) (``geometry`` as in :func:`twist_jacobian`)."""
    e, single = as_batch(eta, "eta")
    ed = _matching(eta_dot, e, "eta_dot")
    z, a, _ = _split(e)
    zd, ad = ed[:, 0], ed[:, 1]
    ca, sa, ta = np.cos(a), np.sin(a), np.tan(a)
    sec2 = 1.0 / ca**2
    Jd = np.zeros((e.shape[0], 6, 3))
    Jd[:, 1, 2] = -sa * ad
    Jd[:, 2, 2] = -ca * ad
    if geometry is not None and not geometry.is_ideal:
        zj, aj, bj = _seed_jacobian_dot(e, ed)
        p = B.terms(geometry, zj, aj, bj)["p"]
        Jd[:, 3:6, :] = _stack_part(list(p), "dab", e.shape[0], 3)
        return _out(Jd, single)
    Jd[:, 4, 0] = sec2 * ad
    Jd[:, 4, 1] = zd * sec2 + 2.0 * z * ta * sec2 * ad
    return _out(Jd, single)


def platform_twist(eta: ArrayLike, eta_dot: ArrayLike, geometry: Geometry | None = None) -> Array:
    """Platform twist (omega; v_o) (N, 6), v_o the velocity of the centre o (rad/s, m/s)."""
    e, single = as_batch(eta, "eta")
    ed = _matching(eta_dot, e, "eta_dot")
    return _out(np.einsum("nij,nj->ni", twist_jacobian(e, geometry), ed), single)


def platform_acceleration(
    eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, geometry: Geometry | None = None
) -> Array:
    """(omega_dot; a_o) (N, 6): angular acceleration and acceleration of the point o."""
    e, single = as_batch(eta, "eta")
    ed = _matching(eta_dot, e, "eta_dot")
    edd = _matching(eta_ddot, e, "eta_ddot")
    acc = np.einsum("nij,nj->ni", twist_jacobian(e, geometry), edd)
    acc += np.einsum("nij,nj->ni", twist_jacobian_dot(e, ed, geometry), ed)
    return _out(acc, single)


# --------------------------------------------------------------------------------------------
# Singularities
# --------------------------------------------------------------------------------------------
def eta_from_platform(R: Array, p: Array) -> Array:
    """Platform coordinates from the platform pose, R = Rx(-alpha) Ry(beta).

    With R = [[cb, 0, sb], [-sa sb, ca, sa cb], [-ca sb, -sa, ca cb]]:
    z = p_z, alpha = atan2(-R[2, 1], R[1, 1]), beta = atan2(R[0, 2], R[0, 0]).

    Args:
        R: (N, 3, 3) or (3, 3) orientation of the platform frame.
        p: (N, 3) or (3,) position of the platform centre o (m).

    Returns:
        (N, 3) or (3,) eta = (z, alpha, beta).
    """
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    return np.stack(
        [p[..., 2], np.arctan2(-R[..., 2, 1], R[..., 1, 1]), np.arctan2(R[..., 0, 2], R[..., 0, 0])], axis=-1
    )


def eta_dot_from_twist(eta: Array, omega: Array, v_o: Array) -> Array:
    """Rates of eta from the platform twist (omega, v_o) in the fixed frame.

    omega = (-alpha_dot, beta_dot ca, -beta_dot sa) and v_o,z = z_dot (conventions, section 1),
    so alpha_dot = -omega_x, beta_dot = omega_y ca - omega_z sa, z_dot = v_o,z.
    """
    a = eta[..., 1]
    ca, sa = np.cos(a), np.sin(a)
    return np.stack([v_o[..., 2], -omega[..., 0], omega[..., 1] * ca - omega[..., 2] * sa], axis=-1)


def wrench_matrix(geometry: Geometry, eta: ArrayLike) -> Array:
    """Unit actuation and constraint wrenches (N, 6, 6), rows (f; m/L), L = l1.

    Rows 0-2: actuation wrenches, zero-pitch forces along each limb (B1A1, B2A2, B3A3),
    reciprocal to every passive joint of their limb (eq. 20). Rows 3-5: a basis of the
    constraint wrenches: a force along x through the midpoint of A1 A2, a couple along
    x cross v, and a force along v through B3. The platform gains a freedom (parallel
    singularity) exactly when this matrix loses rank.
    """
    e, single = as_batch(eta, "eta")
    A = anchors(geometry, e)
    q = reach(geometry, e, tree=False).q
    B = base_points(geometry, q)
    _, R = platform_pose(e)
    v = R[..., 1]
    L = geometry.l1
    rows = []
    for i in range(3):
        d = A[:, i] - B[:, i]
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        rows.append(np.concatenate([d, np.cross(A[:, i], d) / L], axis=-1))
    x = np.broadcast_to(np.array([1.0, 0.0, 0.0]), v.shape)
    mid = 0.5 * (A[:, 0] + A[:, 1])
    rows.append(np.concatenate([x, np.cross(mid, x) / L], axis=-1))
    c = np.cross(x, v)
    rows.append(np.concatenate([np.zeros_like(c), c], axis=-1))
    rows.append(np.concatenate([v, np.cross(B[:, 2], v) / L], axis=-1))
    return _out(np.stack(rows, axis=1), single)


def inverse_and_condition(Jd: Array) -> tuple[Array, Array, Array]:
    """Inverse, determinant and condition number of 3x3 matrices (N, 3, 3), by the adjugate.

    The condition number is the Frobenius one, ``|J|_F |J^-1|_F``: the one definition both
    solvers (numpy and compiled) use to call J_d singular (:attr:`pru_upr.Limits.actuator_condition`).
    It needs no SVD, so the compiled kernel computes the same number; for 3x3 matrices it lies
    between the 2-norm condition number and 3 times it.

    Returns:
        ``(inv (N, 3, 3), det (N,), cond (N,))``; where det = 0 the inverse is inf or NaN and
        the condition number inf or NaN (both count as singular).
    """
    r0, r1, r2 = Jd[:, 0], Jd[:, 1], Jd[:, 2]
    C = np.stack([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)], axis=-1)  # columns of adj(J)
    det = np.einsum("ni,ni->n", r0, C[:, :, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = C / det[:, None, None]
        cond = np.sqrt(np.einsum("nij,nij->n", Jd, Jd) * np.einsum("nij,nij->n", inv, inv))
    return inv, det, cond


def actuator_condition(Jd: Array) -> Array:
    """Frobenius condition number ``|J_d|_F |J_d^-1|_F`` (N,) of J_d (N, 3, 3); inf where singular."""
    c = inverse_and_condition(Jd)[2]
    return np.where(np.isnan(c), np.inf, c)


@dataclass(frozen=True)
class PoseReport:
    """What :meth:`pru_upr.Robot.check` says of one pose or a batch.

    Attributes:
        reachable: (N,) bool, every workspace condition holds.
        reason: (N,) str, the first failed condition ("" when reachable).
        q: (N, 3) actuated coordinates (NaN where unreachable).
        actuator_condition: (N,) Frobenius condition number of J_d (:func:`actuator_condition`;
            inf where unreachable).
        parallel_condition: (N,) 2-norm condition number of the 6x6 wrench matrix.
        singular: (N,) bool, cond(J_d) above ``limit`` or the wrench matrix's above
            ``parallel_limit``.
        limit: The J_d condition number taken as singular (:attr:`pru_upr.Limits.actuator_condition`).
        assembly_mode: (N,) sign of det J_d; ``paper_mode`` is the paper's (see
            :func:`assembly_mode`); NaN where unreachable.
        paper_mode: The sign of the paper's assembly mode for this geometry.
        parallel_limit: The wrench-matrix condition number taken as singular.
    """

    reachable: NDArray[np.bool_]
    reason: NDArray[np.object_]
    q: Array
    actuator_condition: Array
    parallel_condition: Array
    singular: NDArray[np.bool_]
    limit: float
    assembly_mode: Array
    paper_mode: float
    parallel_limit: float = SINGULAR_CONDITION

    @property
    def on_paper_mode(self) -> NDArray[np.bool_]:
        """(N,) bool: reachable and on the paper's assembly mode (the only one the solvers accept)."""
        return np.asarray(self.reachable) & (np.asarray(self.assembly_mode) == self.paper_mode)

    @property
    def ok(self) -> bool:
        """True when every pose is reachable, regular and on the paper's assembly mode."""
        return bool(np.all(self.reachable) and not np.any(self.singular) and np.all(self.on_paper_mode))

    def __str__(self) -> str:
        if np.ndim(self.reachable) > 0:
            n = int(np.size(self.reachable))
            other = int(np.sum(np.asarray(self.reachable) & ~self.on_paper_mode))
            return (
                f"{n} poses: {int(np.sum(self.reachable))} reachable, {int(np.sum(self.singular))} singular "
                f"(cond(J_d) above {self.limit:.4g}), {other} not on the paper's assembly mode"
            )
        if not self.reachable:
            return f"unreachable: {self.reason}"
        q = ", ".join(f"{x:.6f}" for x in self.q)
        mode = "the paper's" if self.assembly_mode == self.paper_mode else "NOT the paper's"
        return (
            f"reachable, q = ({q}) m; cond(J_d) = {self.actuator_condition:.4g} (limit {self.limit:.4g}), "
            f"cond(actuation + constraint wrenches) = {self.parallel_condition:.4g}"
            f"{' (SINGULAR)' if self.singular else ''}; assembly mode: {mode} (sign of det J_d "
            f"{self.assembly_mode:+.0f}, the paper's {self.paper_mode:+.0f})"
        )


def _condition_limit(limits: Limits | None, limit: float | None) -> float:
    if limit is not None:
        return float(limit)
    return limits.actuator_condition if limits is not None else ACTUATOR_CONDITION_LIMIT


def check(
    geometry: Geometry, eta: ArrayLike, limits: Limits | None = None, limit: float | None = None
) -> PoseReport:
    """Workspace and singularity report (never raises on an unreachable pose).

    Args:
        geometry: The robot's lengths.
        eta: (3,) or (N, 3) poses.
        limits: Limits to enforce (and whose ``actuator_condition`` is the J_d limit).
        limit: J_d condition-number limit overriding ``limits.actuator_condition``.
    """
    e, single = as_batch(eta, "eta")
    n = e.shape[0]
    limit = _condition_limit(limits, limit)
    _, checks = workspace_violations(geometry, e, limits)
    reason = np.full(n, "", dtype=object)
    bad = np.zeros(n, dtype=bool)
    for mask, cond, limb, *_ in checks:
        new = mask & ~bad
        reason[new] = f"{cond}" + (f" (limb {limb})" if limb is not None else "")
        bad |= mask
    ok = ~bad
    q = np.full((n, 3), np.nan)
    cj = np.full(n, np.inf)
    cw = np.full(n, np.inf)
    mode = np.full(n, np.nan)
    if ok.any():
        eo = e[ok]
        q[ok] = reach(geometry, eo, tree=False).q
        _, det, c = inverse_and_condition(actuator_jacobian(geometry, eo))
        cj[ok] = np.where(np.isnan(c), np.inf, c)
        mode[ok] = np.sign(det)
        cw[ok] = np.linalg.cond(wrench_matrix(geometry, eo))
    singular = ok & ((cj > limit) | (cw > SINGULAR_CONDITION))
    rep = PoseReport(
        reachable=ok if not single else ok[0],
        reason=reason if not single else reason[0],
        q=_out(q, single),
        actuator_condition=cj if not single else cj[0],
        parallel_condition=cw if not single else cw[0],
        singular=singular if not single else singular[0],
        limit=limit,
        assembly_mode=mode if not single else mode[0],
        paper_mode=paper_assembly_mode(geometry),
    )
    return rep


def actuator_singularity(
    eta: Array,
    cond: Array,
    limit: float = ACTUATOR_CONDITION_LIMIT,
    det: Array | None = None,
    mode: float | None = None,
    *,
    offset: int = 0,
    previous_ok: bool = False,
) -> SingularityError | None:
    """The error for the first refused sample of a batch, or None.

    A sample is refused when its J_d condition number (N,) exceeds ``limit`` (a NaN estimate,
    an exactly singular J_d, counts as infinite), or, when ``det`` (N,) and ``mode`` are given,
    when the sign of det J_d is not ``mode`` (the sample is on the other assembly mode). When
    the sample before it is accepted, det J_d changed sign between the two: the message says
    that a trajectory through them crosses the actuator singularity, however coarse the
    sampling.

    ``offset`` is added to the reported sample index (for a chunk of a longer batch), and
    ``previous_ok`` says whether the sample before the chunk was accepted.
    """
    bad = ~(cond <= limit)
    wrong_mode = np.zeros_like(bad) if det is None or mode is None else (np.sign(det) != mode)
    bad |= wrong_mode
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    where = f"sample {i + offset} eta = {np.array2string(eta[i], precision=6)}"
    c = float(cond[i]) if np.isfinite(cond[i]) else float("inf")
    if not (cond[i] <= limit):
        return SingularityError(
            f"{where}: J_d has condition number {c:.4g} > {limit:.4g} (limits.actuator_condition); "
            "the actuators cannot hold the platform there",
            kind="actuator",
            condition_number=c,
            limit=limit,
            index=i + offset,
        )
    assert det is not None and mode is not None  # wrong_mode is only set when both are given
    crossing = (i > 0 and not bad[i - 1]) or (i == 0 and previous_ok)
    j = i + offset
    text = (
        f"; det J_d changes sign between samples {j - 1} and {j}: the motion crosses the actuator "
        "singularity det J_d = 0"
        if crossing
        else ""
    )
    return SingularityError(
        f"{where} is not on the paper's assembly mode (sign of det J_d {np.sign(det[i]):+.0f}, the paper's "
        f"{mode:+.0f}){text}; the package models only the paper's mode",
        kind="crossing" if crossing else "assembly_mode",
        condition_number=c,
        limit=limit,
        index=j,
    )


#: Samples per chunk of :func:`first_singularity`.
SINGULARITY_CHUNK = 32_768


def first_singularity(
    geometry: Geometry, eta: Array, limit: float = ACTUATOR_CONDITION_LIMIT
) -> SingularityError | None:
    """The error for the first sample (N, 3) with cond(J_d) above ``limit`` or off the paper's mode, or None.

    The poses must be reachable (see :func:`first_violation`). Long batches are checked in
    chunks of :data:`SINGULARITY_CHUNK` samples, so that the memory stays bounded (a million
    samples at once needed about a gigabyte of temporaries).
    """
    mode = paper_assembly_mode(geometry)
    n = eta.shape[0]
    previous_ok = False
    for start in range(0, n, SINGULARITY_CHUNK):
        e = eta[start : start + SINGULARITY_CHUNK]
        _, det, cond = inverse_and_condition(actuator_jacobian(geometry, e))
        err = actuator_singularity(e, cond, limit, det, mode, offset=start, previous_ok=previous_ok)
        if err is not None:
            return err
        previous_ok = True
    return None


def require_regular(geometry: Geometry, eta: Array, limit: float = ACTUATOR_CONDITION_LIMIT) -> Array:
    """Return J_d (N, 3, 3), raising SingularityError at the first refused sample.

    Refused: cond(J_d) above ``limit``, or det J_d of the other assembly mode (see
    :func:`actuator_singularity`).
    """
    Jd = actuator_jacobian(geometry, eta)
    _, det, cond = inverse_and_condition(Jd)
    err = actuator_singularity(eta, cond, limit, det, paper_assembly_mode(geometry))
    if err is not None:
        raise err
    return Jd


# --------------------------------------------------------------------------------------------
# The compiled tree motion (pru_upr._tree_kernel, numba), loaded on first use
# --------------------------------------------------------------------------------------------
_TREE_TABLES: dict[tuple[int, int], tuple[Geometry, Limits, tuple[Array, Array, Array, bool]]] = {}


@functools.lru_cache(maxsize=1)
def _tree_kernel() -> Any:
    try:
        from pru_upr import _tree_kernel as kernel
    except (ImportError, OSError):  # numba missing, or its LLVM cannot load
        return None
    return kernel


def _tree_tables(geometry: Geometry, limits: Limits) -> tuple[Array, Array, Array, bool]:
    """Constants, lower and upper tree limits, has_passive for the compiled kernel (cached by identity)."""
    key = (id(geometry), id(limits))
    hit = _TREE_TABLES.get(key)
    if hit is not None and hit[0] is geometry and hit[1] is limits:
        return hit[2]
    g = geometry
    k = np.array([g.l1, g.l2, g.a1, g.a2, g.a3, g.b3, limits.actuator_condition, paper_assembly_mode(g)])
    lo, hi = np.full(12, -np.inf), np.full(12, np.inf)
    lo[list(ACTUATED_INDICES)], hi[list(ACTUATED_INDICES)] = limits.actuator_lower, limits.actuator_upper
    for name, (a, b) in limits.passive.items():
        j = TREE_JOINT_NAMES.index(name)
        lo[j], hi[j] = a, b
    for arr in (k, lo, hi):
        arr.setflags(write=False)
    tables = (k, lo, hi, bool(limits.passive))
    if len(_TREE_TABLES) >= 16:
        _TREE_TABLES.clear()
    _TREE_TABLES[key] = (geometry, limits, tables)
    return tables


def compiled_tree_motion(
    geometry: Geometry, limits: Limits, eta: Array, eta_dot: ArrayLike, eta_ddot: ArrayLike
) -> tuple[Array, Array, Array, Array, Array] | None:
    """Tree q, v, a (N, 12), G (N, 12, 3) and J_d^-1 (N, 3, 3) from the compiled kernel, or None.

    The same closed form as :func:`joint_motion`, :func:`tree_jacobian` and
    :func:`require_regular`, compiled (:mod:`pru_upr._tree_kernel`; agrees to about 1e-16).
    None means the numpy functions must decide: numba is missing, the geometry has build
    errors (the kernel holds the ideal robot's closed form only), or some sample is on or
    near a workspace edge, a limit, the condition-number limit or the other assembly mode, or
    gave a non-finite value; they then raise the errors they always raise.

    Args:
        geometry: The robot's lengths.
        limits: Limits to enforce (actuator, passive, ``actuator_condition``).
        eta: (N, 3) poses from :func:`as_batch`.
        eta_dot: (3,), (1, 3) or (N, 3) rates.
        eta_ddot: (3,), (1, 3) or (N, 3) accelerations.

    Raises:
        InputError: Bad eta_dot or eta_ddot.
    """
    n = eta.shape[0]
    rows = []
    for x, name in ((eta, "eta"), (eta_dot, "eta_dot"), (eta_ddot, "eta_ddot")):
        a, _ = as_batch(x, name)
        if a.shape[0] not in (1, n):
            raise InputError(f"{name} has {a.shape[0]} samples but eta has {n}", name=name, shape=a.shape)
        if not a.flags.c_contiguous:  # one compiled signature: C-contiguous, read-only
            broadcast_row = name != "eta" and a.strides[0] == 0
            a = a[:1] if broadcast_row else np.ascontiguousarray(a)  # the kernel broadcasts one row itself
            a.setflags(write=False)
        rows.append(a)
    kernel = _tree_kernel()
    if kernel is None or not geometry.is_ideal:  # the compiled closed form is the ideal robot's (eq. 8)
        return None
    k, lo, hi, has_passive = _tree_tables(geometry, limits)
    q, v, a, G, Jinv, flags = kernel.motion_batch(rows[0], rows[1], rows[2], k, lo, hi, has_passive)
    if flags.any():
        return None
    return q, v, a, G, Jinv


# --------------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------------
def assembly_mode(geometry: Geometry, eta: ArrayLike) -> Array:
    """Sign of det J_d (N,): +1 or -1 on either side of the actuator singularity, 0 on it.

    Poses with the same q but opposite signs are different assembly modes of the forward
    kinematics; the surface det J_d = 0 (for example limb 3 unable to resist a beta rotation,
    near tan(beta) = z / b3 at alpha = 0) separates them.
    """
    e, single = as_batch(eta, "eta")
    return _out(np.sign(np.linalg.det(actuator_jacobian(geometry, e))), single)


@functools.lru_cache(maxsize=64)
def paper_assembly_mode(geometry: Geometry) -> float:
    """The sign of det J_d of the paper's assembly mode: that of the level pose at half height."""
    h = 0.5 * min(geometry.l1, geometry.l2)
    return float(assembly_mode(geometry, np.array([h, 0.0, 0.0])))


def _initial_guess(geometry: Geometry, q: Array) -> Array:
    """Starting poses on the paper's assembly mode for Newton's method.

    Level and tilted poses on a coarse grid (z from 20 % to 95 % of the link length, alpha
    from -0.6 to 0.6 rad, beta = 0, all on the paper's side of the actuator singularity) are
    tried for every sample at once, and the one whose q is nearest is kept.
    """
    g = geometry
    lm = min(g.l1, g.l2)
    zs = lm * np.linspace(0.2, 0.95, 8)
    alphas = np.linspace(-0.6, 0.6, 7)
    grid = np.stack(np.meshgrid(zs, alphas, [0.0], indexing="ij"), axis=-1).reshape(-1, 3)
    r = reach(g, grid, tree=False)
    valid = (r.radicands > 0).all(axis=1) & (r.anchor_heights > 0).all(axis=1) & (r.limb3_height > 0)
    valid[valid] &= assembly_mode(g, grid[valid]) == paper_assembly_mode(g)
    grid, gq = grid[valid], r.q[valid]
    if grid.shape[0] == 0:
        return np.tile(np.array([0.5 * lm, 0.0, 0.0]), (q.shape[0], 1))
    dist = np.abs(q[:, None, :] - gq[None, :, :]).max(axis=-1)
    return grid[np.argmin(dist, axis=1)]


def forward_kinematics(
    geometry: Geometry,
    q: ArrayLike,
    limits: Limits | None = None,
    eta_guess: ArrayLike | None = None,
    tol: float = 1e-12,
    max_iter: int = 60,
) -> Array:
    """Platform coordinates eta from actuated coordinates q by damped Newton (eq. 8 inverted).

    Newton's method on ``ik(eta) = q`` with the analytic J_d, with step halving whenever a
    step would leave the workspace, cross the actuator singularity det J_d = 0, or not reduce
    the residual. The iterates stay on the paper's assembly mode (see :func:`assembly_mode`):
    the same q can also be reached by a pose beyond that singularity, which this function
    never returns. Converges to ``max |ik(eta) - q| <= tol``.

    Args:
        geometry: The robot's lengths.
        q: (3,) or (N, 3) actuated coordinates (m).
        limits: When given, q must lie within the actuator limits.
        eta_guess: Optional starting pose(s); by default one is built from q.
        tol: Residual tolerance on q (m).
        max_iter: Newton iterations at most.

    Raises:
        WorkspaceError: q outside the actuator limits.
        ConvergenceError: No pose reproduces q (the error gives the sample and residual).
    """
    qq, single = as_batch(q, "q")
    if limits is not None:
        lo, hi = np.asarray(limits.actuator_lower), np.asarray(limits.actuator_upper)
        bad = (qq < lo) | (qq > hi)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise WorkspaceError(
                f"q{j + 1} = {qq[i, j]:.6g} m (sample {i}) is outside its actuator limits "
                f"[{lo[j]:.6g}, {hi[j]:.6g}] m",
                limb=int(j) + 1,
                condition=T.ACTUATOR_LIMIT,
                value=float(qq[i, j]),
                limit=(float(lo[j]), float(hi[j])),
                index=int(i),
            )
    if eta_guess is None:
        eta = _initial_guess(geometry, qq)
    else:
        eta = np.array(_matching(eta_guess, qq, "eta_guess"))

    mode = paper_assembly_mode(geometry)

    def residual(e: Array, target: Array) -> tuple[Array, Array]:
        r = reach(geometry, e, tree=False)
        ok = (r.radicands > 0).all(axis=1) & (r.anchor_heights > 0).all(axis=1) & (r.limb3_height > 0)
        ok &= (np.abs(e[:, 1]) < 1.5) & (np.abs(e[:, 2]) < 1.5)
        if ok.any():  # never cross the actuator singularity into another assembly mode
            ok[ok] &= assembly_mode(geometry, e[ok]) == mode
        res = np.where(ok[:, None], r.q - target, np.inf)
        return res, np.max(np.abs(res), axis=1)

    res, norm = residual(eta, qq)
    if not np.isfinite(norm).all():
        raise ConvergenceError(
            f"forward kinematics: no valid starting pose for sample {int(np.argmax(~np.isfinite(norm)))}; "
            "pass an eta_guess that is reachable and on the paper's assembly mode",
            residual=float("inf"),
            tolerance=tol,
        )
    it = 0
    for it in range(1, max_iter + 1):
        active = norm > tol
        if not active.any():
            break
        ea = eta[active]
        Jd = actuator_jacobian(geometry, ea)
        try:
            step = -np.linalg.solve(Jd, res[active][..., None])[..., 0]
        except np.linalg.LinAlgError:  # an exactly singular J_d somewhere: least squares, sample by sample
            step = -np.einsum("nij,nj->ni", np.linalg.pinv(Jd), res[active])
        scale = np.ones(ea.shape[0])
        best_e, best_res, best_norm = ea.copy(), res[active], norm[active]
        pending = np.ones(ea.shape[0], dtype=bool)
        for _ in range(30):
            trial = ea + scale[:, None] * step
            r_t, n_t = residual(trial, qq[active])
            improved = pending & (n_t < best_norm)
            best_e[improved], best_res[improved], best_norm[improved] = trial[improved], r_t[improved], n_t[improved]
            pending &= ~improved
            if not pending.any():
                break
            scale[pending] *= 0.5
        eta[active], res[active], norm[active] = best_e, best_res, best_norm
        if pending.all():
            break
    if (norm > tol).any():
        i = int(np.argmax(norm > tol))
        raise ConvergenceError(
            f"forward kinematics: q = {np.array2string(qq[i], precision=6)} (sample {i}) cannot be "
            f"reached; residual {norm[i]:.3g} m after {it} iterations (tolerance {tol:.1g} m)",
            residual=float(norm[i]),
            tolerance=tol,
            iterations=it,
        )
    eta.setflags(write=False)
    return _out(eta, single)
