"""Inverse dynamics of the 2PRU-UPR robot by screw theory and virtual work (paper sections IV-V).

The data flow is parameters -> :mod:`pru_upr.kinematics` (platform pose, q, platform twist and
acceleration) -> this module. Nothing here imports Pinocchio.

Steps (equation numbers are the paper's):

1. Twist systems of the three limbs in the fixed frame at the current pose (eq. 13 for limb 1;
   limbs 2 and 3 the same way), in the joint order and axis signs of the URDF tree
   (:data:`pru_upr.kinematics.TREE_JOINT_NAMES`):

   - limb 1 (P R U): ``(0; e_y)``, ``e_x`` through B1, ``e_x`` through A1, ``v`` through A1;
   - limb 2 (P R U): ``(0; -e_y)``, ``-e_x`` through B2, ``-e_x`` through A2, ``-v`` through A2
     (the slider_2 frame is turned by pi about z);
   - limb 3 (U P R): ``e_x`` through B3, ``v`` through B3, ``(0; d3)`` with d3 the unit vector
     B3 -> A3, ``v`` through A3.

   Each gives a 6x4 limb Jacobian ``J_i`` (eqs. 17-18) with ``J_i theta_dot_i = V_p``, the
   platform twist referred to O.
2. Passive and active joint rates (eq. 19). ``J_i`` is 6x4 and the system is consistent, so it
   is solved exactly through the 4x4 normal equations (the paper writes an inverse of a 6x4
   matrix). The same pseudo-inverse gives the joint rates per unit ``eta_dot``,
   ``H_i = J_i^+ J_e``.
3. Actuation by reciprocal screws (eqs. 20-22): the unit force along limb i through A_i is
   reciprocal to every non-actuated joint screw of that limb, so
   ``q_dot_i = $_i Delta V_p / ($_i Delta S_i^q)`` and ``J_d = diag(1/($_i Delta S_i^q)) J_s^T Delta J_e``
   (the paper's eq. 22 writes ``J_s^T Delta J_i J_w^i``, which is the same product once
   ``J_i J_w^i = V_p``). The paper's eq. (23), ``J_w^i = (J_s^T Delta J_i)^-1 q_dot``, inverts a
   3x4 matrix; what is meant, and what is computed, is ``theta_dot_i = J_i^+ J_e J_d^-1 q_dot``,
   whose matrix is the influence coefficients G of eqs. (24)-(25).
4. Centroid partial screws (eqs. 26-28): the twist of each body per unit actuator rate. The
   transport in eq. (28), ``D(S) + theta(S) x r``, is the correct one (unlike eq. 5).
5. Accelerations (eqs. 29-36): body accelerations are time derivatives of twists referred to O,
   ``(omega_dot; a_O - omega x v_O)``; a joint screw's derivative is ``[V_{k-1}, S_k]`` (eq. 6),
   the sum of those terms along a limb is ``S_L`` (eq. 31), and the passive joint accelerations
   follow from ``J_i theta_ddot_i = A_p - S_L^i`` (eq. 32), again solved exactly.
6. Wrenches (eqs. 38-41) on slider_1, link_1, slider_2, link_2, cylinder_3, piston_3 and the
   platform, and the actuator forces by virtual work (eqs. 45-47):
   ``tau_j = -sum_b F_b . S_b^j``. The crosses of the U joints are massless and omitted.

Where the paper is ambiguous, :doc:`the conventions <conventions>` decide: the platform twist of
eq. (11) is replaced by that of :func:`pru_upr.kinematics.twist_jacobian`; the paper's "link 3"
is ``cylinder_3`` (frame at B3, z along B3 -> A3, y along v) and the sliding block at A3 is
``piston_3`` (massless in the paper set, but supported).

Conventions of the results: ``tau`` is conjugate to ``q`` (``tau . q_dot`` is the actuator
power); ``tau1 > 0`` pushes slider 1 toward +y, ``tau2 > 0`` pushes slider 2 toward -y, ``tau3 > 0``
extends limb 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as K
from pru_upr.errors import InputError, SingularityError
from pru_upr.parameters import BODY_NAMES, Parameters
from pru_upr.screw.algebra import cross, twist_bracket
from pru_upr.screw.dynamics import body_wrenches, generalized_forces

Array = NDArray[np.float64]

#: Bodies that carry inertia, in the order of every (N, 7, ...) body array of this module.
BODIES: tuple[str, ...] = BODY_NAMES

#: Condition number (Frobenius estimate) of J_d beyond which a pose is called singular.
ACTUATOR_CONDITION_LIMIT: float = K.SINGULAR_CONDITION
#: Condition number (Frobenius estimate) of a limb's normal matrix J_i^T W J_i beyond which
#: its joint rates are not determined to working precision (about cond(J_i)^2).
LIMB_CONDITION_LIMIT: float = 1e12

# --- the joint layout, TREE_JOINT_NAMES order -------------------------------------------------
_EX, _EY = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
# axis_k = _AXIS_CONST[k] + _AXIS_V[k] v + _AXIS_D3[k] d3
_AXIS_CONST = np.array([_EY, _EX, _EX, 0 * _EX, -_EY, -_EX, -_EX, 0 * _EX, _EX, 0 * _EX, 0 * _EX, 0 * _EX])
_AXIS_V = np.array([0, 0, 0, 1, 0, 0, 0, -1, 0, 1, 0, 1], dtype=float)[:, None]
_AXIS_D3 = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0], dtype=float)[:, None]
# point of joint k: row of the (N, 6, 3) array [B1, B2, B3, A1, A2, A3]
_POINT = np.array([0, 0, 3, 3, 1, 1, 4, 4, 2, 2, 5, 5])
_PRISMATIC = np.array([1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0], dtype=float)[:, None]
_REVOLUTE = 1.0 - _PRISMATIC
#: Index of the actuated joint in each limb's 4 joints (q1, q2, q3).
_ACTUATED_IN_LIMB = np.array([0, 0, 2])
#: Tree joint whose child is each body (slider_1 ... piston_3); the platform is handled apart.
_BODY_JOINT = np.array([0, 1, 4, 5, 9, 10])
# body frames: x axis = _X_CONST + coefficients; origins: rows of [B1, B2, B3, A1, A2, A3, p]
_BODY_ORIGIN = np.array([0, 0, 1, 1, 2, 5, 6])


def _weights(length: float) -> Array:
    """Row weights of the limb normal equations: angular rows 1, linear rows 1/L^2."""
    return np.array([1.0, 1.0, 1.0, length**-2, length**-2, length**-2])


@dataclass(frozen=True)
class ScrewSolution:
    """Everything the screw-theory solver computes for a batch of N samples.

    Shapes are given for a batch; a single pose (3,) gives the same arrays without the N axis.
    Body arrays follow :data:`BODIES`; tree-joint arrays follow
    :data:`pru_upr.kinematics.TREE_JOINT_NAMES`. Twists, wrenches and screws are referred to
    the fixed-frame origin O unless said otherwise.

    Attributes:
        tau: (N, 3) actuator forces (N), conjugate to q (eq. 47).
        tau_eta: (N, 3) generalized forces conjugate to eta (N, N m, N m): ``J_d^T tau``.
        q: (N, 3) actuated coordinates (m).
        q_dot: (N, 3) actuator rates from the limb solves (m/s).
        q_ddot: (N, 3) actuator accelerations from the limb solves (m/s^2).
        actuator_jacobian: (N, 3, 3) J_d = dq/deta from reciprocal screws (eqs. 20-22).
        twist_jacobian: (N, 6, 3) J_e referred to O: platform twist at O per unit eta_dot.
        limb_jacobians: (N, 3, 6, 4) J_i, columns the joint screws of limb i (eqs. 17-18).
        actuation_wrenches: (N, 3, 6) unit wrenches $_i along each limb through A_i (eq. 20).
        joint_rates: (N, 12) tree joint rates (eq. 19).
        joint_accelerations: (N, 12) tree joint accelerations (eq. 32).
        influence: (N, 3, 4, 3) G: limb-i joint rates per unit q_dot (eqs. 24-25).
        body_twists: (N, 7, 6) twists of the bodies.
        body_accelerations: (N, 7, 6) accelerations ``(omega_dot; a_O - omega x v_O)`` (eq. 29).
        centroids: (N, 7, 3) centroid positions (m).
        centroid_partial_screws: (N, 7, 6, 3) body twist per unit q_dot_j referred to the
            body's centroid (eq. 28): columns ``(omega^j; v_c^j)``.
        body_wrenches: (N, 7, 6) total wrench on each body, eq. (41), referred to O.
    """

    tau: Array
    tau_eta: Array
    q: Array
    q_dot: Array
    q_ddot: Array
    actuator_jacobian: Array
    twist_jacobian: Array
    limb_jacobians: Array
    actuation_wrenches: Array
    joint_rates: Array
    joint_accelerations: Array
    influence: Array
    body_twists: Array
    body_accelerations: Array
    centroids: Array
    centroid_partial_screws: Array
    body_wrenches: Array


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------
def _matching(x: ArrayLike, n: int, name: str, width: int = 3) -> Array:
    a, _ = K.as_batch(x, name, width)
    if a.shape[0] == 1 and n > 1:
        return np.broadcast_to(a, (n, width))
    if a.shape[0] != n:
        raise InputError(f"{name} has {a.shape[0]} samples but eta has {n}", name=name, shape=a.shape)
    return a


def _out(a: Array, single: bool) -> Array:
    return a[0] if single else a


# ---------------------------------------------------------------------------------------------
# Geometry and screws
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Pose:
    p: Array  # (N, 3) platform centre
    R: Array  # (N, 3, 3) platform axes u, v, w as columns
    q: Array  # (N, 3)
    points: Array  # (N, 7, 3) rows B1, B2, B3, A1, A2, A3, p
    d: Array  # (N, 3, 3) unit limb directions B_i -> A_i as rows


def _pose(params: Parameters, eta: Array, enforce_limits: bool) -> _Pose:
    """Platform pose, q and the joint centres, from :mod:`pru_upr.kinematics` (eqs. 7-8)."""
    g = params.geometry
    q = K.inverse_kinematics(g, eta, params.limits if enforce_limits else None)
    p, R = K.platform_pose(eta)
    u, v = R[..., 0], R[..., 1]
    n = eta.shape[0]
    points = np.empty((n, 7, 3))
    points[:, :3] = K.base_points(g, q)
    points[:, 3] = p + g.a1 * v
    points[:, 4] = p - g.a2 * v
    points[:, 5] = p + g.a3 * u
    points[:, 6] = p
    diff = points[:, 3:6] - points[:, :3]
    d = diff / np.array([g.l1, g.l2, 1.0])[:, None]
    d[:, 2] /= q[:, 2:3]
    return _Pose(p=p, R=R, q=q, points=points, d=d)


def _joint_screws(pose: _Pose) -> Array:
    """The 12 tree joint screws in the fixed frame (eq. 13 and its analogues), (N, 12, 6)."""
    v = pose.R[:, None, :, 1]
    axes = _AXIS_CONST + _AXIS_V * v + _AXIS_D3 * pose.d[:, None, 2]
    pts = pose.points[:, _POINT]
    return np.concatenate([axes * _REVOLUTE, cross(pts, axes) * _REVOLUTE + axes * _PRISMATIC], axis=-1)


def _body_frames(pose: _Pose, params: Parameters) -> tuple[Array, Array]:
    """Body orientations (N, 7, 3, 3) and centroids (N, 7, 3) (conventions, section 3)."""
    n = pose.p.shape[0]
    u, v, w = pose.R[..., 0], pose.R[..., 1], pose.R[..., 2]
    d1, d2, d3 = pose.d[:, 0], pose.d[:, 1], pose.d[:, 2]
    x3 = cross(v, d3)
    X = np.empty((n, 7, 3))
    Z = np.empty((n, 7, 3))
    X[:, 0:2] = _EX
    X[:, 2:4] = -_EX
    X[:, 4] = x3
    X[:, 5] = x3
    X[:, 6] = u
    Z[:, 0] = Z[:, 2] = (0.0, 0.0, 1.0)
    Z[:, 1] = d1
    Z[:, 3] = d2
    Z[:, 4] = d3
    Z[:, 5] = d3
    Z[:, 6] = w
    Rb = np.stack([X, cross(Z, X), Z], axis=-1)
    com = _inertia_table(params)[1]
    c = pose.points[:, _BODY_ORIGIN] + np.einsum("nbij,bj->nbi", Rb, com)
    return Rb, c


def _inertia_table(params: Parameters) -> tuple[Array, Array, Array]:
    """Masses (7,), centroids in the body frames (7, 3) and principal moments (7, 3)."""
    bodies = params.bodies.items()
    mass = np.array([b.mass for _, b in bodies])
    com = np.array([b.com for _, b in bodies])
    moments = np.array([b.moments for _, b in bodies])
    return mass, com, moments


def _platform_screws(pose: _Pose, eta: Array) -> Array:
    """J_e referred to O, as 3 twists per unit (z_dot, alpha_dot, beta_dot): (N, 3, 6)."""
    Je = np.swapaxes(K.twist_jacobian(eta), 1, 2)
    # v_O = v_o + omega x (O - p) (eq. 5, corrected)
    return np.concatenate([Je[..., :3], Je[..., 3:] + cross(pose.p[:, None, :], Je[..., :3])], axis=-1)


def _limb_pinv(S4: Array, length: float) -> Array:
    """Pseudo-inverses (N, 3, 4, 6) of the limb Jacobians, weighted normal equations (eq. 19).

    ``J_i^+ = (J_i^T W J_i)^-1 J_i^T W``. The limb systems are consistent (the platform twist
    lies in each limb's twist space), so any positive weight W gives the exact solution; W
    only balances the angular rows (1) against the linear ones (1/L^2) for conditioning.

    Raises:
        SingularityError: A limb Jacobian loses rank (the limb is at a serial singularity).
    """
    Wt = _weights(length)
    SW = S4 * Wt
    Nm = SW @ np.swapaxes(S4, -1, -2)
    try:
        Ninv = np.linalg.inv(Nm)
    except np.linalg.LinAlgError:
        Ninv = np.full_like(Nm, np.inf)
    cond = np.sqrt(np.einsum("nlij,nlij->nl", Nm, Nm) * np.einsum("nlij,nlij->nl", Ninv, Ninv))
    bad = ~(cond <= LIMB_CONDITION_LIMIT)
    if bad.any():
        i, limb = (int(x) for x in np.argwhere(bad)[0])
        raise SingularityError(
            f"sample {i}: the Jacobian of limb {limb + 1} has lost rank (normal-matrix condition "
            f"{cond[i, limb]:.3g} > {LIMB_CONDITION_LIMIT:.3g}); its joint rates are not determined",
            kind="actuator",
            condition_number=float(cond[i, limb]),
            limit=LIMB_CONDITION_LIMIT,
            index=i,
        )
    return Ninv @ SW


def _actuation(pose: _Pose, S: Array, Je_O: Array) -> tuple[Array, Array, Array]:
    """Unit actuation wrenches, J_d from reciprocal screws (eqs. 20-22), and J_d^-1.

    Returns:
        ``(W, Jd, Jd_inv)``: (N, 3, 6), (N, 3, 3), (N, 3, 3).

    Raises:
        SingularityError: J_d is (numerically) singular.
    """
    d = pose.d
    W = np.concatenate([d, cross(pose.points[:, 3:6], d)], axis=-1)
    # $_i Delta S_i^q: the actuated screws are (0; e_y), (0; -e_y), (0; d3)
    den = np.stack([d[:, 0, 1], -d[:, 1, 1], np.ones(d.shape[0])], axis=-1)
    Jd = (np.einsum("nri,nji->nrj", W[..., :3], Je_O[..., 3:])
          + np.einsum("nri,nji->nrj", W[..., 3:], Je_O[..., :3])) / den[..., None]  # fmt: skip
    try:
        Jd_inv = np.linalg.inv(Jd)
    except np.linalg.LinAlgError:
        Jd_inv = np.full_like(Jd, np.inf)
    cond = np.sqrt(np.einsum("nij,nij->n", Jd, Jd) * np.einsum("nij,nij->n", Jd_inv, Jd_inv))
    bad = ~(cond <= ACTUATOR_CONDITION_LIMIT)
    if bad.any():
        i = int(np.argmax(bad))
        raise SingularityError(
            f"sample {i}: J_d has condition number about {cond[i]:.3g} > {ACTUATOR_CONDITION_LIMIT:.3g}; "
            "the actuators cannot hold the platform there",
            kind="actuator",
            condition_number=float(cond[i]),
            limit=ACTUATOR_CONDITION_LIMIT,
            index=i,
        )
    return W, Jd, Jd_inv


# ---------------------------------------------------------------------------------------------
# The solver
# ---------------------------------------------------------------------------------------------
def _solve(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None,
    full: bool,
    enforce_limits: bool,
) -> tuple[dict[str, Any], bool]:
    e, single = K.as_batch(eta, "eta")
    n = e.shape[0]
    ed = _matching(eta_dot, n, "eta_dot")
    edd = _matching(eta_ddot, n, "eta_ddot")
    pose = _pose(params, e, enforce_limits)
    g = params.geometry

    # 1-2. screws, limb Jacobians, joint rates (eqs. 13, 17-19)
    S = _joint_screws(pose)
    S4 = S.reshape(n, 3, 4, 6)
    Jp = _limb_pinv(S4, g.l1)  # (N, 3, 4, 6)
    Je_O = _platform_screws(pose, e)  # (N, 3, 6)
    H = np.einsum("nlki,nji->nlkj", Jp, Je_O)  # joint rates per unit eta_dot (N, 3, 4, 3)
    rates = np.einsum("nlkj,nj->nlk", H, ed)

    # platform twist and acceleration referred to O (eqs. 16, 29)
    Je = K.twist_jacobian(e)
    Vo = np.einsum("nij,nj->ni", Je, ed)  # (omega; v_o)
    Ao = np.einsum("nij,nj->ni", Je, edd) + np.einsum("nij,nj->ni", K.twist_jacobian_dot(e, ed), ed)
    pw = cross(pose.p[:, None, :], np.stack([Vo[:, :3], Ao[:, :3]], axis=1))
    V_O = np.concatenate([Vo[:, :3], Vo[:, 3:] + pw[:, 0]], axis=-1)
    A_O = np.concatenate([Ao[:, :3], Ao[:, 3:] + pw[:, 1] - cross(Vo[:, :3], Vo[:, 3:])], axis=-1)

    # 5. accelerations: Lie-bracket terms along each limb (eqs. 29-32)
    Sr = S4 * rates[..., None]
    Vl = np.cumsum(Sr, axis=2)
    Bk = np.zeros_like(Sr)
    Bk[:, :, 1:] = twist_bracket(Vl[:, :, :-1], Sr[:, :, 1:])  # [V_{k-1}, S_k theta_dot_k]
    S_L = Bk.sum(axis=2)
    accs = np.einsum("nlki,nli->nlk", Jp, A_O[:, None, :] - S_L)
    Al = np.cumsum(S4 * accs[..., None] + Bk, axis=2)

    # bodies: twists, accelerations, partial screws per unit eta_dot (eqs. 26-28), all at O
    Vb = np.concatenate([Vl.reshape(n, 12, 6)[:, _BODY_JOINT], V_O[:, None]], axis=1)
    Ab = np.concatenate([Al.reshape(n, 12, 6)[:, _BODY_JOINT], A_O[:, None]], axis=1)
    Pl = np.cumsum(H[..., None] * S4[..., None, :], axis=2).reshape(n, 12, 3, 6)
    Pb = np.concatenate([Pl[:, _BODY_JOINT], Je_O[:, None]], axis=1)  # (N, 7, 3, 6)

    # 6. wrenches (eqs. 38-41) and virtual work (eqs. 45-47)
    mass, _, moments = _inertia_table(params)
    Rb, c = _body_frames(pose, params)
    inertia = np.einsum("nbij,bj,nbkj->nbik", Rb, moments, Rb)
    F = body_wrenches(mass, inertia, Vb, Ab, c, params.gravity)
    if wrench is not None:
        Fe = _matching(wrench, n, "wrench", width=6)
        tool = pose.p + g.H * pose.R[..., 2]
        F[:, 6, :3] += Fe[:, :3]
        F[:, 6, 3:] += Fe[:, 3:] + cross(tool, Fe[:, :3])
    tau_eta = generalized_forces(F, np.swapaxes(Pb, -1, -2))

    W, Jd, Jd_inv = _actuation(pose, S, Je_O)
    tau = np.einsum("nji,nj->ni", Jd_inv, tau_eta)  # tau = J_d^-T tau_eta (eq. 47 in q)
    out: dict[str, Any] = {"tau": tau}
    if full:
        G = np.einsum("nlkj,nji->nlki", H, Jd_inv)  # eq. 25
        Pq = np.einsum("nbji,njk->nbki", Pb, Jd_inv)  # per unit q_dot, at O (N, 7, 3, 6)
        Pc = np.concatenate([Pq[..., :3], Pq[..., 3:] + cross(Pq[..., :3], c[:, :, None, :])], axis=-1)
        out.update(
            tau_eta=tau_eta,
            q=pose.q,
            q_dot=rates[:, np.arange(3), _ACTUATED_IN_LIMB],
            q_ddot=accs[:, np.arange(3), _ACTUATED_IN_LIMB],
            actuator_jacobian=Jd,
            twist_jacobian=np.swapaxes(Je_O, 1, 2),
            limb_jacobians=np.swapaxes(S4, -1, -2),
            actuation_wrenches=W,
            joint_rates=rates.reshape(n, 12),
            joint_accelerations=accs.reshape(n, 12),
            influence=G,
            body_twists=Vb,
            body_accelerations=Ab,
            centroids=c,
            centroid_partial_screws=np.swapaxes(Pc, -1, -2),
            body_wrenches=F,
        )
    return out, single


def solve(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    enforce_limits: bool = True,
) -> ScrewSolution:
    """Inverse dynamics with every intermediate result (see :class:`ScrewSolution`).

    Args:
        params: The robot's parameter set.
        eta: (3,) or (N, 3) poses (z, alpha, beta) in m, rad.
        eta_dot: Rates, same shape (or (3,) broadcast to N).
        eta_ddot: Accelerations, same shape.
        wrench: Optional (6,) or (N, 6) load the environment applies to the platform at the
            tool point o': force f (N) then moment m (N m), both in the fixed frame.
        enforce_limits: Check the actuator (and passive) limits of ``params.limits``.

    Raises:
        InputError: Bad shapes or non-finite values.
        WorkspaceError: A pose is out of reach (or outside the limits).
        SingularityError: J_d or a limb Jacobian is singular at some sample.
    """
    out, single = _solve(params, eta, eta_dot, eta_ddot, wrench, True, enforce_limits)
    return ScrewSolution(**{k: _out(v, single) for k, v in out.items()})


def inverse_dynamics(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    enforce_limits: bool = True,
) -> Array:
    """Actuator forces tau (N, 3) or (3,) by screw theory and virtual work (eq. 47).

    ``tau . q_dot`` is the power the actuators deliver. Arguments and errors as :func:`solve`.
    """
    out, single = _solve(params, eta, eta_dot, eta_ddot, wrench, False, enforce_limits)
    return _out(out["tau"], single)


def _partial_screws_eta(params: Parameters, e: Array, enforce_limits: bool) -> tuple[_Pose, Array]:
    """Body partial screws per unit eta_dot referred to O, (N, 7, 3, 6)."""
    n = e.shape[0]
    pose = _pose(params, e, enforce_limits)
    S4 = _joint_screws(pose).reshape(n, 3, 4, 6)
    Jp = _limb_pinv(S4, params.geometry.l1)
    Je_O = _platform_screws(pose, e)
    H = np.einsum("nlki,nji->nlkj", Jp, Je_O)
    Pl = np.cumsum(H[..., None] * S4[..., None, :], axis=2).reshape(n, 12, 3, 6)
    return pose, np.concatenate([Pl[:, _BODY_JOINT], Je_O[:, None]], axis=1)


def reduced_inertia(params: Parameters, eta: ArrayLike, *, enforce_limits: bool = True) -> Array:
    """Reduced inertia matrix M_eta (N, 3, 3) or (3, 3): ``tau_eta = M_eta eta_ddot + ...``.

    ``M_eta = sum_b m_b V_b^T V_b + Omega_b^T I_b Omega_b``, with ``Omega_b`` (3x3) and ``V_b``
    (3x3) the angular and centroid-velocity parts of body b's partial screws per unit eta_dot
    (eqs. 26-28). It equals the generalized force of unit accelerations at zero rates and no
    gravity. Units: kg, kg m, kg m^2 by block. Raises as :func:`solve`.
    """
    e, single = K.as_batch(eta, "eta")
    pose, Pb = _partial_screws_eta(params, e, enforce_limits)
    mass, _, moments = _inertia_table(params)
    Rb, c = _body_frames(pose, params)
    inertia = np.einsum("nbij,bj,nbkj->nbik", Rb, moments, Rb)
    Om = Pb[..., :3]  # (N, 7, 3 eta, 3)
    Vc = Pb[..., 3:] + cross(Om, c[:, :, None, :])
    M = np.einsum("b,nbji,nbki->njk", mass, Vc, Vc) + np.einsum("nbji,nbil,nbkl->njk", Om, inertia, Om)
    return _out(M, single)


def actuator_jacobian(params: Parameters, eta: ArrayLike, *, enforce_limits: bool = False) -> Array:
    """J_d = dq/deta (N, 3, 3) from the reciprocal actuation screws (eqs. 20-22).

    Row i is ``$_i^T Delta J_e / ($_i^T Delta S_i^q)``, ``$_i`` the unit force along limb i
    through A_i, ``S_i^q`` the screw of its actuated prismatic joint.
    """
    e, single = K.as_batch(eta, "eta")
    pose = _pose(params, e, enforce_limits)
    _, Jd, _ = _actuation(pose, _joint_screws(pose), _platform_screws(pose, e))
    return _out(Jd, single)


def body_poses(params: Parameters, eta: ArrayLike, *, enforce_limits: bool = False) -> tuple[Array, Array]:
    """Body orientations (N, 7, 3, 3) and centroids (N, 7, 3) in the fixed frame (:data:`BODIES`)."""
    e, single = K.as_batch(eta, "eta")
    Rb, c = _body_frames(_pose(params, e, enforce_limits), params)
    return _out(Rb, single), _out(c, single)


def mechanical_energy(
    params: Parameters, eta: ArrayLike, eta_dot: ArrayLike, *, enforce_limits: bool = False
) -> tuple[Array, Array]:
    """Kinetic and potential energy of each body (N, 7) each (J), from the body twists.

    ``T_b = 1/2 m |v_c|^2 + 1/2 omega . I omega`` and ``U_b = -m g . c``.
    """
    e, single = K.as_batch(eta, "eta")
    ed = _matching(eta_dot, e.shape[0], "eta_dot")
    pose, Pb = _partial_screws_eta(params, e, enforce_limits)
    V = np.einsum("nbji,nj->nbi", Pb, ed)
    mass, _, moments = _inertia_table(params)
    Rb, c = _body_frames(pose, params)
    inertia = np.einsum("nbij,bj,nbkj->nbik", Rb, moments, Rb)
    w = V[..., :3]
    vc = V[..., 3:] + cross(w, c)
    T = 0.5 * (mass * np.einsum("nbi,nbi->nb", vc, vc) + np.einsum("nbi,nbij,nbj->nb", w, inertia, w))
    U = -mass * np.einsum("nbi,i->nb", c, np.asarray(params.gravity))
    return _out(T, single), _out(U, single)
