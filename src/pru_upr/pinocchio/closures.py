"""Loop closures of the Pinocchio model: residual, Jacobians, constrained FK, drift, mobility.

Functions of a :class:`~pru_upr.pinocchio.model.ClosedLoopModel` ``m`` and arrays its public
methods have already checked: one sample at a time (``q`` (nq,), ``v`` (nv,)) or a checked
(N, 3) batch of poses. They use ``m.data`` and ``m.constraint_datas`` as work space.

- :func:`residual`, :func:`residual_and_jacobian`: ``log6`` of each weld and its exact
  Jacobian (frame Jacobians and ``Jlog6``);
- :func:`close`: the constrained forward kinematics from the actuated coordinates
  (Levenberg-Marquardt over the passive joints);
- :func:`constraint_jacobian`, :func:`drift`: Pinocchio's constraint Jacobian J_c and the
  acceleration drift gamma, ``J_c a + gamma = d/dt (J_c v)``;
- :func:`motion`: the tree motion of a platform motion, checked against them;
- :func:`mobility`: the mobility count (12 tree dof, 12 constraint rows of rank 9: mobility 3,
  3 redundant rows).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pru_upr import kinematics as kin
from pru_upr.errors import ConvergenceError, WorkspaceError
from pru_upr.results import MOTION_TOLERANCE, Mobility, TreeMotion

if TYPE_CHECKING:
    from pru_upr.pinocchio.model import ClosedLoopModel

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Largest closure residual |log6| accepted from the constrained forward kinematics.
CLOSURE_TOLERANCE = 1e-12
#: Singular values of J_c below this fraction of the largest one count as zero.
RANK_TOLERANCE = 1e-9


def residual(m: ClosedLoopModel, q: Array) -> Array:
    """Closure residual (12,) at one tree configuration: log6(oMc1^-1 oMc2) of each weld."""
    d = m.data
    pin.forwardKinematics(m.model, d, q)
    out = []
    for cm in m.constraint_models:
        m1 = d.oMi[cm.joint1_id] * cm.joint1_placement
        m2 = d.oMi[cm.joint2_id] * cm.joint2_placement
        out.append(pin.log6(m1.actInv(m2)).vector)
    return np.concatenate(out)


def residual_and_jacobian(m: ClosedLoopModel, q: Array) -> tuple[Array, Array]:
    """Closure residual (12,) and its exact Jacobian d r / d q (12, nv) at one configuration.

    d log6(X)/dt = Jlog6(X) xi with X = c1Mc2 and xi = J_2 v - Ad(X^-1) J_1 v the twist of
    frame 2 relative to frame 1 in frame 2 (J_i the LOCAL Jacobians of the weld frames).
    """
    model, d = m.model, m.data
    pin.computeJointJacobians(model, d, q)
    r = np.empty(m.nc)
    jac = np.empty((m.nc, model.nv))
    row = 0
    local = pin.ReferenceFrame.LOCAL
    for cm in m.constraint_models:
        c1 = d.oMi[cm.joint1_id] * cm.joint1_placement
        c2 = d.oMi[cm.joint2_id] * cm.joint2_placement
        X = c1.actInv(c2)
        J1 = cm.joint1_placement.toActionMatrixInverse() @ pin.getJointJacobian(model, d, cm.joint1_id, local)
        J2 = cm.joint2_placement.toActionMatrixInverse() @ pin.getJointJacobian(model, d, cm.joint2_id, local)
        r[row : row + 6] = pin.log6(X).vector
        jac[row : row + 6] = pin.Jlog6(X) @ (J2 - X.toActionMatrixInverse() @ J1)
        row += 6
    return r, jac


def default_guess(m: ClosedLoopModel, q_act: Array) -> Array:
    """Tree guesses (N, nq) for :func:`close` from forward kinematics; the home pose where that fails."""
    g = m.geometry
    try:
        eta = kin.forward_kinematics(g, q_act)
        return m.to_pinocchio(kin.joint_positions(g, eta), m.model.nq)
    except (ConvergenceError, WorkspaceError):
        pass
    guesses = np.empty((q_act.shape[0], m.model.nq))
    home = m.tree_configuration(m.home_pose())
    for k in range(q_act.shape[0]):
        try:
            guesses[k] = m.tree_configuration(kin.forward_kinematics(g, q_act[k]))
        except (ConvergenceError, WorkspaceError):
            guesses[k] = home
    return guesses


def close(m: ClosedLoopModel, q0: Array, q_act: Array, tol: float, max_iter: int, index: int | None) -> Array:
    """Close both welds from the tree guess q0 (nq,) with the actuated joints held at q_act (3,).

    Levenberg-Marquardt on the 12 closure residuals over the 9 passive joints, with the exact
    Jacobian (:func:`residual_and_jacobian`). The damping falls tenfold after a step that lowers
    |r| and rises tenfold after one that does not; two Gauss-Newton steps polish the result.

    Raises:
        ConvergenceError: The sample cannot be closed to ``tol`` (``index`` names it).
    """
    q = np.array(q0, dtype=np.float64)
    q[m.act_q] = q_act
    free = m.free_v
    r, jac = residual_and_jacobian(m, q)
    cost = float(r @ r)
    lam = 1e-6
    it = 0
    polish = 2  # Gauss-Newton steps taken after reaching tol, while they still lower |r|
    for it in range(1, max_iter + 1):
        if np.max(np.abs(r)) <= tol:
            if polish == 0:
                return q
            polish -= 1
            lam = 0.0
        Jp = jac[:, free]
        A = Jp.T @ Jp
        step = -np.linalg.solve(A + lam * (np.trace(A) / A.shape[0] + 1e-30) * np.eye(A.shape[0]), Jp.T @ r)
        trial = q.copy()
        trial[m.free_q] += step
        r_t, jac_t = residual_and_jacobian(m, trial)
        cost_t = float(r_t @ r_t)
        if np.isfinite(cost_t) and cost_t < cost:
            q, r, jac, cost = trial, r_t, jac_t, cost_t
            lam = lam * 0.1 if lam > 1e-15 else 0.0
        elif np.max(np.abs(r)) <= tol:
            return q
        else:
            lam *= 10.0
            if lam > 1e10:
                break
    res = float(np.max(np.abs(r)))
    if res <= tol:
        return q
    where = f" (sample {index})" if index is not None else ""
    raise ConvergenceError(
        f"loop closure: q = {np.array2string(q_act, precision=6)}{where} cannot be closed; closure "
        f"residual {res:.3g} after {it} iterations (tolerance {tol:.1g}). The actuator vector is "
        "probably outside the workspace, or the guess is on another assembly mode",
        residual=res,
        tolerance=tol,
        iterations=it,
    )


def constraint_jacobian(m: ClosedLoopModel, q: Array) -> Array:
    """Pinocchio's stacked constraint Jacobian (12, nv) at one configuration (LOCAL, J_1 - Ad J_2)."""
    model, d = m.model, m.data
    pin.computeJointJacobians(model, d, q)
    for cm, cd in zip(m.constraint_models, m.constraint_datas, strict=True):
        cm.calc(model, d, cd)  # Pinocchio 4.1: getConstraintsJacobian no longer does this
    return pin.getConstraintsJacobian(model, d, m.constraint_models, m.constraint_datas)


def weld_rotations(m: ClosedLoopModel) -> Array:
    """(n_welds, 3, 3) orientations of weld frame 1 after :func:`constraint_jacobian` (columns its axes)."""
    return np.stack([cd.oMc1.rotation for cd in m.constraint_datas])


def drift(m: ClosedLoopModel, q: Array, v: Array) -> Array:
    """Constraint acceleration drift gamma (12,): J_c a + gamma = d/dt (J_c v).

    With X = c1Mc2, nu_i and alpha_i the LOCAL twist and spatial acceleration (a = 0) of
    weld frame i, and xi = nu_2 - Ad(X^-1) nu_1: gamma = alpha_1 - Ad(X) (alpha_2 + xi x nu_2).
    On the closed manifold (xi = 0) this is the classical relative acceleration.
    """
    model, d = m.model, m.data
    pin.forwardKinematics(model, d, q, v, np.zeros(model.nv))
    out = np.empty(m.nc)
    row = 0
    for cm in m.constraint_models:
        p1, p2 = cm.joint1_placement, cm.joint2_placement
        X = (d.oMi[cm.joint1_id] * p1).actInv(d.oMi[cm.joint2_id] * p2)
        nu1, nu2 = p1.actInv(d.v[cm.joint1_id]), p2.actInv(d.v[cm.joint2_id])
        a1, a2 = p1.actInv(d.a[cm.joint1_id]), p2.actInv(d.a[cm.joint2_id])
        xi = nu2 - X.actInv(nu1)
        out[row : row + 6] = (a1 - X.act(a2 + xi.cross(nu2))).vector
        row += 6
    return out


def motion(m: ClosedLoopModel, eta: Array, eta_dot: Array, eta_ddot: Array) -> TreeMotion:
    """Tree motion (N samples) of checked arrays, with its closure residuals |J_c v|, |J_c a + gamma|."""
    q, v, a = m.tree_motion(eta, eta_dot, eta_ddot)
    n = eta.shape[0]
    rv, ra = np.empty(n), np.empty(n)
    for k in range(n):
        gamma = drift(m, q[k], v[k])
        Jc = constraint_jacobian(m, q[k])
        rv[k] = np.max(np.abs(Jc @ v[k]))
        ra[k] = np.max(np.abs(Jc @ a[k] + gamma))
    worst = max(float(rv.max()), float(ra.max()))
    if worst > MOTION_TOLERANCE:
        logger.warning("tree motion violates the closures by %.3g (tolerance %.1g)", worst, MOTION_TOLERANCE)
    for x in (q, v, a, rv, ra):
        x.setflags(write=False)
    return TreeMotion(q, v, a, rv, ra)


def mobility(m: ClosedLoopModel, eta: Array) -> Mobility:
    """Mobility count at one checked pose (3,) from the rank of Pinocchio's constraint Jacobian.

    The rank is the number of singular values of J_c above :data:`RANK_TOLERANCE` times the
    largest.
    """
    q = m.to_pinocchio(kin.joint_positions_batch(m.geometry, eta[None, :]), m.model.nq)[0]
    Jc = constraint_jacobian(m, q)
    U, s, Vt = np.linalg.svd(Jc)
    threshold = RANK_TOLERANCE * float(s[0])
    rank = int(np.sum(s > threshold))
    rows, dof = Jc.shape
    basis = Vt[rank:].T.copy()
    wrenches = U[:, rank:].T.copy()
    for x in (s, basis, wrenches):
        x.setflags(write=False)
    return Mobility(
        eta=np.array(eta),
        tree_dof=dof,
        constraint_rows=rows,
        rank=rank,
        mobility=dof - rank,
        redundant=rows - rank,
        singular_values=s,
        threshold=threshold,
        motion_basis=basis,
        redundant_wrenches=wrenches,
    )
