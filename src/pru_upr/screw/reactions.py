"""Minimum-norm loop-closure reactions of the 2PRU-UPR by screw theory, with no Pinocchio.

Virtual work (eqs. 45-47) eliminates the constraint forces. They follow from the same screw
machinery when the robot is cut open into the kinematic tree of :data:`pru_upr.kinematics.TREE_JOINT_NAMES`
(limbs 1 and 2 end in the massless bodies ``end_1`` and ``end_2``; the platform hangs at the
end of limb 3) and closed again by two 6D welds, ``end_1 == platform_a1`` at A1 and
``end_2 == platform_a2`` at A2, the same model and the same coordinates as
:meth:`pru_upr.pinocchio.ClosedLoopModel.reactions`. Equation numbers are the paper's.

1. **Tree joint forces.** With ``F_b`` the wrench of gravity and inertia on body b (eqs.
   38-41, referred to O; the platform's includes the external load at the tool point), tree
   joint j must supply the opposite of the wrenches of the bodies downstream of it. Its
   generalized force is the reciprocal product (eq. 21) ``f_j = -S_j . sum_{b > j} F_b``, with
   ``S_j`` the joint screw in the fixed frame (eq. 13 and its analogues). The crosses and the
   ``end_i`` are massless. ``f`` equals Pinocchio's ``rnea(q, v, a) - J_tool^T w``.
2. **Weld constraint Jacobian.** The constraint velocity of weld i is the twist of ``end_i``
   relative to the platform, expressed as Pinocchio's LOCAL 6D constraint: in the axes
   ``R_i`` of ``end_i`` (``R_1 = (u, v, w)``, ``R_2 = (-u, -v, w)``), at the point A_i, ordered
   (linear; angular). A screw ``S = (s; s_O)`` referred to O becomes
   ``T_i S = (R_i^T (s_O + s x A_i); R_i^T s)`` (eq. 5, corrected), so
   ``J_c v = [T_1 (V_1 - V_3); T_2 (V_2 - V_3)]`` with ``V_l = sum_{j in limb l} S_j v_j``.
3. **Reactions.** ``lambda = (lambda_1, lambda_2)`` is the minimum-norm solution of
   ``J_c^T lambda = f - S_act^T tau``, ``tau`` the actuator forces of eq. (47) placed on
   slider_1, slider_2 and piston_3. ``lambda_i = (force; moment)`` is the wrench the platform
   applies to ``end_i`` at A_i, in the axes of ``end_i`` (the limb applies the opposite).

The minimum-norm choice is solved in closed form. Write ``Phi_i`` for ``lambda_i`` as a wrench
``(f_i; m_i)`` at O in the fixed frame. The rows of ``J_c^T lambda = r`` read
``S_j . Phi_1 = r_j`` (limb 1), ``S_j . Phi_2 = r_j`` (limb 2) and
``S_j . (Phi_1 + Phi_2) = -r_j`` (limb 3). The wrench rows of the limb left inverses (eq. 19)
form a dual basis of each limb's twist system (``Y_k . S_m = delta_km``), so
``Phi_i = sum_{k in limb i} r_k Y_k`` meets the rows of limb i, up to the two-dimensional
constraint wrench system of a PRU limb: a force along x through A_i and a couple along
``k = x cross v``. Those are not seen by the joints of their own limb. Limb 3 sees only the
total force along x, ``s`` (one scalar, fitted to its four rows by least squares; the rows
are consistent because ``r`` lies in the range of ``J_c^T``). Couples along k do no work on
any limb-3 joint either.

The rigid model therefore leaves three internal wrenches undetermined (``J_c`` has rank 9 of
12). They span the null space of ``J_c^T``: a couple along ``x cross v`` applied through weld 1
alone, the same through weld 2 alone, and equal and opposite forces along x at A1 and A2, which
make a couple along ``x cross v`` as well. In each case limb 3 takes up the couple, and no
joint moves. Real joint clearances and elasticity decide these components. This module reports
the minimum-norm ones: ``lambda`` orthogonal to the null space, i.e. no moment along k at
A_1 or at A_2, and equal x-forces ``f_1 . x = f_2 . x``. Those three conditions fix the free
components.

Everything is vectorised over the samples; no matrix is inverted beyond what :func:`solve`
does.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as K
from pru_upr import topology as T
from pru_upr.parameters import Parameters
from pru_upr.results import Reactions
from pru_upr.screw.algebra import DELTA_INDEX, cross
from pru_upr.screw.pru_upr import solve

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: The two welds as (frame on the limb, frame on the platform), and their names (from
#: :mod:`pru_upr.topology`, as the Pinocchio loader names them).
WELDS: tuple[tuple[str, str], ...] = T.WELDS
WELD_NAMES: tuple[str, ...] = T.WELD_NAMES
#: Residual max |J_c^T lambda - r| (N, N m) beyond which a warning is logged.
RESIDUAL_WARNING = 1e-8

#: _DOWNSTREAM[j, b] = 1 when body b of :data:`pru_upr.topology.BODY_NAMES` (slider_1, link_1,
#: slider_2, link_2, cylinder_3, piston_3, platform) lies downstream of tree joint j.
_DOWNSTREAM = np.zeros((len(T.TREE_JOINT_NAMES), len(T.BODY_NAMES)))
for _j, _bodies in enumerate(T.DOWNSTREAM):
    _DOWNSTREAM[_j, list(_bodies)] = 1.0
_DOWNSTREAM.setflags(write=False)
_ACTUATED = np.array(T.ACTUATED_INDICES)
_SWAP = np.array(DELTA_INDEX)  # x[..., _SWAP] = Delta x
#: end_2's axes are the platform's turned by pi about w: columns (-u, -v, w).
_END_2_TURN = np.array([-1.0, -1.0, 1.0])


#: The screw solver returns the shared :class:`pru_upr.results.Reactions`; this name is kept.
ScrewReactions = Reactions


def _dot(a: Array, b: Array) -> Array:
    return np.einsum("...i,...i->...", a, b)


def _reciprocal(a: Array, b: Array) -> Array:
    """Reciprocal product (eq. 21) of 6-vectors on the last axis."""
    return _dot(a[..., :3], b[..., 3:]) + _dot(a[..., 3:], b[..., :3])


def _local(screws: Array, R: Array, A: Array) -> Array:
    """Screws (N, m, 6) at O -> (linear; angular) at A (N, 3) in the axes R (N, 3, 3): ``T S`` (step 2)."""
    s, s_o = screws[..., :3], screws[..., 3:]
    lin = s_o + cross(s, A[:, None, :])
    out = np.empty_like(screws)
    out[..., :3] = np.einsum("nij,nmi->nmj", R, lin)
    out[..., 3:] = np.einsum("nij,nmi->nmj", R, s)
    return out


def reactions(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    enforce_limits: bool = True,
) -> Reactions:
    """Actuator forces and the minimum-norm weld reactions of a motion, by screw theory.

    Steps 1-3 of the module docstring: tree joint forces ``f_j = -S_j . sum_{b > j} F_b``
    (eqs. 21, 38-41), the weld constraint Jacobian J_c from the joint screws (eqs. 5, 13), and
    the minimum-norm solution of ``J_c^T lambda = f - S_act^T tau`` (tau from eq. 47), in
    closed form. It is the same problem, in the same coordinates, as
    :meth:`pru_upr.pinocchio.ClosedLoopModel.reactions`. The internal wrenches along the three
    redundant directions (couples along ``x cross v``, one of them made by opposite x-forces at
    A1 and A2) are not determined by a rigid model; the minimum-norm ones are reported.

    Args:
        params: The robot's parameter set.
        eta: (3,) or (N, 3) poses (z, alpha, beta) in m, rad.
        eta_dot: Rates, same shape (or (3,) broadcast to N).
        eta_ddot: Accelerations, same shape.
        wrench: Optional (6,) or (N, 6) load the environment applies to the platform at the
            tool point o': force f (N) then moment m (N m), both in the fixed frame.
        enforce_limits: Check the actuator (and passive) limits of ``params.limits``.

    Returns:
        :class:`pru_upr.results.Reactions`.

    Raises:
        InputError: Bad shapes or non-finite values.
        WorkspaceError: A pose is out of reach (or outside the limits).
        SingularityError: J_d is singular at some sample.
    """
    sol = solve(params, eta, eta_dot, eta_ddot, wrench, enforce_limits=enforce_limits)
    single = sol.tau.ndim == 1
    e, _ = K.as_batch(eta, "eta")
    n = e.shape[0]

    def batch(x: Array) -> Array:
        return x[None] if single else x

    tau = batch(sol.tau)
    S = batch(sol.limb_jacobians).transpose(0, 1, 3, 2).reshape(n, 12, 6)  # joint screws at O
    Y = batch(sol.limb_left_inverses).reshape(n, 12, 6)[..., _SWAP]  # dual wrenches: Y_k . S_m = delta_km
    F = batch(sol.body_wrenches)

    # 1. tree joint forces f_j = -S_j . sum of the downstream body wrenches, and r = f - S_act^T tau
    f = -_reciprocal(S, np.einsum("jb,nbi->nji", _DOWNSTREAM, F))
    r = f.copy()
    r[:, _ACTUATED] -= tau

    # 2. weld frames and J_c in Pinocchio's LOCAL 6D coordinates
    _, R = K.platform_pose(e)
    A = K.anchors(params.geometry, e)
    rot = np.empty((n, 2, 3, 3))
    rot[:, 0] = R
    rot[:, 1] = R * _END_2_TURN
    Jc = np.zeros((n, 12, 12))
    for i in range(2):  # the two welds, not the samples: +T_i S_j on limb i, -T_i S_j on limb 3
        rows = slice(6 * i, 6 * i + 6)
        Jc[:, rows, 4 * i : 4 * i + 4] = _local(S[:, 4 * i : 4 * i + 4], rot[:, i], A[:, i]).transpose(0, 2, 1)
        Jc[:, rows, 8:] = -_local(S[:, 8:], rot[:, i], A[:, i]).transpose(0, 2, 1)

    # 3. particular wrenches at O from the dual bases of limbs 1 and 2
    Phi = np.einsum("nlk,nlki->nli", r[:, :8].reshape(n, 2, 4), Y[:, :8].reshape(n, 2, 4, 6))
    force = Phi[..., :3].copy()
    moment = Phi[..., 3:] - cross(A[:, :2], force)  # moments at A_i
    # free couples along k = x cross v: none at A_i (minimum norm). The dual basis of solve()
    # (forces through A_i, couples along x and v) already has none; removed here all the same,
    # so that the result does not hang on that choice of basis.
    v = R[..., 1]
    k = cross(np.broadcast_to(np.eye(3)[0], v.shape), v)
    k /= np.linalg.norm(k, axis=-1, keepdims=True)
    moment -= _dot(moment, k[:, None])[..., None] * k[:, None]
    # free forces along x through A_i: limb 3 fixes their sum s, minimum norm splits f_1x = f_2x
    Fx1 = np.zeros((n, 6))
    Fx1[:, 0] = 1.0
    Fx1[:, 3:] = cross(A[:, 0], Fx1[:, :3])
    g = _reciprocal(S[:, 8:], Fx1[:, None])
    h = -r[:, 8:] - _reciprocal(S[:, 8:], Phi.sum(axis=1)[:, None])
    s = _dot(g, h) / _dot(g, g)
    fx = force[..., 0].copy()
    force[:, 0, 0] += 0.5 * (s + fx[:, 1] - fx[:, 0])
    force[:, 1, 0] += 0.5 * (s - fx[:, 1] + fx[:, 0])

    lam = np.empty((n, 2, 6))
    lam[..., :3] = np.einsum("nkij,nki->nkj", rot, force)
    lam[..., 3:] = np.einsum("nkij,nki->nkj", rot, moment)
    res = np.max(np.abs(np.einsum("nij,ni->nj", Jc, lam.reshape(n, 12)) - r), axis=1)
    worst = float(res.max())
    if not worst <= RESIDUAL_WARNING:
        logger.warning("screw reactions: residual %.3g N exceeds %.1g", worst, RESIDUAL_WARNING)

    def out(x: Array) -> Array:
        x = x[0] if single else x
        x.setflags(write=False)
        return x

    return Reactions(
        tau=out(tau),
        wrenches=out(lam),
        rotations=out(rot),
        residual=out(res),
        joint_forces=out(f),
        constraint_jacobian=out(Jc),
    )
