"""Closed-form kinematics: the formulas, poses, inverse kinematics, the workspace and exact rates.

The formulas are written once and evaluated on arrays and on hyper-dual numbers
(:mod:`pru_upr._jets`); a geometry with build errors goes through :mod:`pru_upr._built`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _built as B
from pru_upr import _jets as J
from pru_upr import topology as T
from pru_upr.errors import ConvergenceError, WorkspaceError
from pru_upr.kinematics.checks import WorkspaceCheck, as_batch, matching, squeeze
from pru_upr.parameters import Geometry, Limits
from pru_upr.topology import ACTUATED_INDICES, JOINT_LIMB, TREE_JOINT_NAMES

Array = NDArray[np.float64]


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


def split_eta(eta: Array) -> tuple[Array, Array, Array]:
    """The columns z, alpha, beta of a batch (N, 3)."""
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
    z, a, b = split_eta(e)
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
    return squeeze(p, single), squeeze(R, single)


def anchors(geometry: Geometry, eta: ArrayLike) -> Array:
    """Platform anchors A1, A2, A3 as rows, shape (N, 3, 3), fixed frame (m)."""
    e, single = as_batch(eta, "eta")
    if not geometry.is_ideal:
        with np.errstate(invalid="ignore"):
            A = B.terms(geometry, *split_eta(e))["A"]
        return squeeze(np.stack([np.stack(np.broadcast_arrays(*row), axis=-1) for row in A], axis=1), single)
    p, R = platform_pose(e)
    u, v = R[..., 0], R[..., 1]
    A = np.stack([p + geometry.a1 * v, p - geometry.a2 * v, p + geometry.a3 * u], axis=1)
    return squeeze(A, single)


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
        return squeeze(Bp, single)
    Bp[:, 0, 1] = qq[:, 0]
    Bp[:, 1, 1] = -qq[:, 1]
    Bp[:, 2, 0] = geometry.b3
    return squeeze(Bp, single)


def tool_point(geometry: Geometry, eta: ArrayLike) -> Array:
    """Tool point o' = p + H w (N, 3) (built: p + R t, t the tool point on the platform)."""
    e, single = as_batch(eta, "eta")
    if not geometry.is_ideal:
        with np.errstate(invalid="ignore"):
            o = B.tool_point(geometry, B.terms(geometry, *split_eta(e)))
        return squeeze(np.stack(np.broadcast_arrays(*o), axis=-1), single)
    p, R = platform_pose(e)
    return squeeze(p + geometry.H * R[..., 2], single)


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
    return squeeze(eta, single)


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
    zj, aj, bj = seed_jacobian(eta)
    jac = stack_part(tool_jets(geometry, zj, aj, bj), "da", n, 3)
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
        zj, aj, bj = seed_jacobian(eta)
        with np.errstate(invalid="ignore"):
            o = B.tool_point(geometry, B.terms(geometry, zj, aj, bj))
        val = np.stack([np.broadcast_to(J.value(c), (eta.shape[0], 1))[:, 0] for c in o], axis=-1)
        jac = stack_part(o, "da", eta.shape[0], 3)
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
    z, a, b = split_eta(eta)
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


def workspace_violations(geometry: Geometry, eta: Array, limits: Limits | None) -> tuple[Array, list[WorkspaceCheck]]:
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
    checks.append((~(r.limb3_height > 0.0), T.LIMB3_DIRECTION, 3, r.limb3_height, 0.0, "limb 3 must point upward"))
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
    return squeeze(r.q, single)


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
    return squeeze(r.tree, single)


def joint_positions_batch(geometry: Geometry, eta: Array) -> Array:
    """:func:`joint_positions` of a checked batch (N, 3) (:func:`check_batch`), no validation."""
    tree = reach(geometry, eta).tree
    assert tree is not None  # reach() fills the tree values by default
    return tree


# --------------------------------------------------------------------------------------------
# Rates: jets
# --------------------------------------------------------------------------------------------
_E = np.eye(3)


def seed_jacobian(e: Array) -> tuple[J.Jet, J.Jet, J.Jet]:
    """Jets whose da parts are the unit directions e_z, e_alpha, e_beta (N, 3)."""
    z, alpha, beta = (J.Jet(e[:, k : k + 1], _E[k][None, :], 0.0, 0.0) for k in range(3))
    return z, alpha, beta


def seed_jacobian_dot(e: Array, ed: Array) -> tuple[J.Jet, J.Jet, J.Jet]:
    """Jets (eta, eta_dot, e_k, 0): their dab parts are the time derivatives of Jacobian columns."""
    z, alpha, beta = (J.Jet(e[:, k : k + 1], ed[:, k : k + 1], _E[k][None, :], 0.0) for k in range(3))
    return z, alpha, beta


def stack_part(jets: list[Any], part: str, n: int, width: int) -> Array:
    """One part (``"da"``, ``"dab"``) of a list of jets as an (n, len(jets), width) array."""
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


def actuator_jacobian(geometry: Geometry, eta: ArrayLike) -> Array:
    """J_d = dq/deta (N, 3, 3): row i is dq_i/d(z, alpha, beta).

    Raises:
        WorkspaceError: A pose is out of reach.
    """
    e, single = check_batch(geometry, eta, None)
    z, a, b = seed_jacobian(e)
    qj = _q_of(geometry, z, a, b)
    return squeeze(stack_part(qj, "da", e.shape[0], 3), single)


def actuator_jacobian_dot(geometry: Geometry, eta: ArrayLike, eta_dot: ArrayLike) -> Array:
    """Time derivative of J_d along eta_dot (N, 3, 3)."""
    e, single = check_batch(geometry, eta, None)
    ed = matching(eta_dot, e, "eta_dot")
    z, a, b = seed_jacobian_dot(e, ed)
    qj = _q_of(geometry, z, a, b)
    return squeeze(stack_part(qj, "dab", e.shape[0], 3), single)


@dataclass(frozen=True)
class BuiltPose:
    """One evaluation of a built robot's closed form on jets (:func:`built_pose`).

    Attributes:
        tree: (N, 12) tree joint values.
        p: (N, 3) platform centre o (m).
        anchors: (N, 3, 3) A1, A2, A3 as rows (m).
        dp: (N, 3, 3) d p / d eta: the translation rows of J_e.
    """

    tree: Array
    p: Array
    anchors: Array
    dp: Array


def built_pose(geometry: Geometry, eta: Array, limits: Limits | None) -> BuiltPose:
    """Tree values, platform centre, anchors and dp/deta of a checked batch (N, 3), in one jets pass.

    For the screw solver on a robot with build errors: the values of :func:`joint_positions`,
    :func:`platform_pose` and :func:`anchors` and the rows of :func:`twist_jacobian`, from one
    evaluation instead of four.

    Raises:
        WorkspaceError: A pose is out of reach (or outside ``limits``).
    """
    n = eta.shape[0]
    zj, aj, bj = seed_jacobian(eta)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = B.terms(geometry, zj, aj, bj)
        tree = B.tree(t, aj, bj)

    def val(x: Any) -> Array:
        return np.broadcast_to(J.value(x), (n, 1))[:, 0]

    r = Reach(
        q=np.stack([val(x) for x in t["q"]], axis=-1),
        radicands=np.stack([val(x) for x in t["radicands"]], axis=-1),
        anchor_heights=np.stack([val(x) for x in t["heights"]], axis=-1),
        limb3_height=val(t["limb3_height"]),
        tree=np.stack([val(x) for x in tree], axis=-1),
    )
    err = first_violation(geometry, eta, limits, r)
    if err is not None:
        raise err
    assert r.tree is not None  # filled above
    p = np.stack([val(x) for x in t["p"]], axis=-1)
    A = np.stack([np.stack([val(x) for x in row], axis=-1) for row in t["A"]], axis=1)
    return BuiltPose(tree=r.tree, p=p, anchors=A, dp=stack_part(list(t["p"]), "da", n, 3))


def tree_jacobian(geometry: Geometry, eta: ArrayLike) -> Array:
    """G = d(tree q)/d(eta) (N, 12, 3): tree velocities are v = G eta_dot."""
    e, single = check_batch(geometry, eta, None)
    return squeeze(tree_jacobian_batch(geometry, e), single)


def tree_jacobian_batch(geometry: Geometry, eta: Array) -> Array:
    """:func:`tree_jacobian` of a checked batch (N, 3) (:func:`check_batch`), no validation."""
    z, a, b = seed_jacobian(eta)
    tree = _tree_of(geometry, z, a, b)
    return stack_part(tree, "da", eta.shape[0], 3)


def tree_jacobian_dot(geometry: Geometry, eta: ArrayLike, eta_dot: ArrayLike) -> Array:
    """Time derivative of G along eta_dot (N, 12, 3): a = G eta_ddot + G_dot eta_dot."""
    e, single = check_batch(geometry, eta, None)
    ed = matching(eta_dot, e, "eta_dot")
    z, a, b = seed_jacobian_dot(e, ed)
    tree = _tree_of(geometry, z, a, b)
    return squeeze(stack_part(tree, "dab", e.shape[0], 3), single)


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
    m = joint_motion_batch(geometry, e, matching(eta_dot, e, "eta_dot"), matching(eta_ddot, e, "eta_ddot"))
    return JointMotion(squeeze(m.q, single), squeeze(m.v, single), squeeze(m.a, single))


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
    ed = matching(eta_dot, e, "eta_dot")
    edd = matching(eta_ddot, e, "eta_ddot")
    # da and db one object: the jets then skip db's arithmetic, which would repeat da's
    z, a, b = (J.Jet(e[:, k], v, v, edd[:, k]) for k, v in ((k, ed[:, k]) for k in range(3)))
    qs = _q_of(geometry, z, a, b)
    n = e.shape[0]
    parts = [np.stack([np.broadcast_to(getattr(j, part), (n,)) for j in qs], axis=-1) for part in ("x", "da", "dab")]
    return squeeze(parts[0], single), squeeze(parts[1], single), squeeze(parts[2], single)
