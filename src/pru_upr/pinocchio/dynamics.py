"""Inverse dynamics of the Pinocchio model: projected RNEA, weld reactions, M_eta, energies.

Functions of a :class:`~pru_upr.pinocchio.model.ClosedLoopModel` ``m`` and arrays its public
methods have already checked (:meth:`~pru_upr.pinocchio.model.ClosedLoopModel.check_motion`,
:meth:`~pru_upr.pinocchio.model.ClosedLoopModel.check_wrench`): batches of N samples, results
with the N axis, read-only.

Inverse dynamics projects RNEA through the structured null space ``v = G eta_dot``:
``J_d^T tau = G^T (rnea(q, v, a) - J_tool^T w_ext)``, with q, v = G eta_dot,
a = G eta_ddot + G_dot eta_dot the exact tree motion (:func:`pru_upr.kinematics.joint_motion`),
J_d = dq/deta and J_tool the LOCAL_WORLD_ALIGNED Jacobian of the tool frame (eqs. 43-47
restated). G spans the velocities that respect the closures, so the unknown weld reactions drop
out; :func:`reactions` recovers their minimum-norm values.

Massless bodies: the U-joint crosses and ``end_i`` carry no inertia, so the tree mass matrix is
singular (rank 8 in the paper set); nothing here needs it to be regular.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pru_upr import kinematics as kin
from pru_upr.pinocchio.closures import RANK_TOLERANCE, constraint_jacobian, weld_rotations
from pru_upr.results import InverseDynamics, Reactions

if TYPE_CHECKING:
    from pru_upr.pinocchio.model import ClosedLoopModel

Array = NDArray[np.float64]


def _readonly(*arrays: Array) -> None:
    for a in arrays:
        a.setflags(write=False)


def tree_forces(m: ClosedLoopModel, q: Array, v: Array, a: Array, w: Array | None) -> Array:
    """rnea(q, v, a) - J_tool^T w per sample (N, nv), Pinocchio order; the only loop over samples."""
    model, d = m.model, m.data
    n = q.shape[0]
    out = np.empty((n, model.nv))
    rnea = pin.rnea
    if w is None:
        for k in range(n):
            out[k] = rnea(model, d, q[k], v[k], a[k])
        return out
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for k in range(n):
        out[k] = rnea(model, d, q[k], v[k], a[k])
        # rows (linear; angular) pair with (force; moment) of the load at o'
        out[k] -= pin.computeFrameJacobian(model, d, q[k], m.tool_frame, lwa).T @ w[k]
    return out


def solve_tau(
    m: ClosedLoopModel, eta: Array, eta_dot: Array, eta_ddot: Array, wrench: Array | None
) -> tuple[Array, Array, Array, Array]:
    """Actuator forces (N, 3) from ``J_d^T tau = G^T f``; returns (tau, f, q, v), f = :func:`tree_forces`.

    Raises:
        SingularityError: J_d is singular at a pose.
    """
    q, v, a = m.tree_motion(eta, eta_dot, eta_ddot)
    G = m.rows_to_pinocchio(kin.tree_jacobian_batch(m.geometry, eta))
    Jd = kin.require_regular(m.geometry, eta)
    f = tree_forces(m, q, v, a, wrench)
    gen = np.einsum("nij,ni->nj", G, f)  # G^T f
    tau = np.linalg.solve(np.swapaxes(Jd, 1, 2), gen[..., None])[..., 0]
    return tau, f, q, v


def inverse_dynamics(
    m: ClosedLoopModel, eta: Array, eta_dot: Array, eta_ddot: Array, wrench: Array | None
) -> InverseDynamics:
    """Actuator forces, tree forces and actuator power of checked (N, 3) arrays."""
    tau, f, _, v = solve_tau(m, eta, eta_dot, eta_ddot, wrench)
    power = np.einsum("ni,ni->n", tau, v[:, m.act_v])
    _readonly(tau, f, power)
    return InverseDynamics(tau, f, power)


def reactions(m: ClosedLoopModel, eta: Array, eta_dot: Array, eta_ddot: Array, wrench: Array | None) -> Reactions:
    """Actuator forces and the minimum-norm weld reactions of checked (N, 3) arrays.

    lambda is the minimum-norm solution of ``J_c^T lambda = rnea - S^T tau - J_tool^T w``
    (J_c has rank 9 of 12: three internal wrench directions are not determined by a rigid
    model, and the minimum-norm choice has no component along them). ``joint_forces`` and
    ``constraint_jacobian`` are returned with the tree joints in TREE_JOINT_NAMES order, as the
    screw solver returns them.
    """
    tau, f, q, _ = solve_tau(m, eta, eta_dot, eta_ddot, wrench)
    n = q.shape[0]
    nw = len(m.constraint_models)
    rhs = f.copy()
    rhs[:, m.act_v] -= tau
    JcT = np.empty((n, m.model.nv, m.nc))
    rot = np.empty((n, nw, 3, 3))
    for k in range(n):
        JcT[k] = constraint_jacobian(m, q[k]).T
        rot[k] = weld_rotations(m)
    lam = np.einsum("nij,nj->ni", np.linalg.pinv(JcT, rcond=RANK_TOLERANCE), rhs)
    res = np.max(np.abs(np.einsum("nij,nj->ni", JcT, lam) - rhs), axis=1)
    wrenches = lam.reshape(n, nw, 6)
    joint_forces = np.ascontiguousarray(f[:, m.idx_v])
    jc_tree = np.ascontiguousarray(np.swapaxes(JcT, 1, 2)[:, :, m.idx_v])
    _readonly(tau, wrenches, rot, res, joint_forces, jc_tree)
    return Reactions(tau, wrenches, rot, res, joint_forces, jc_tree, m.weld_names)


def reduced_inertia(m: ClosedLoopModel, eta: Array) -> Array:
    """M_eta = G^T M_tree G (N, 3, 3) of checked poses (N, 3), via ``pinocchio.crba``."""
    g = m.geometry
    G = m.rows_to_pinocchio(kin.tree_jacobian_batch(g, eta))
    q = m.to_pinocchio(kin.joint_positions_batch(g, eta), m.model.nq)
    n, nv = eta.shape[0], m.model.nv
    M = np.empty((n, nv, nv))
    for k in range(n):
        M[k] = pin.crba(m.model, m.data, q[k])
    M = np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2)  # whatever triangle crba filled
    out = np.einsum("nki,nkl,nlj->nij", G, M, G)
    _readonly(out)
    return out


def tree_energy(m: ClosedLoopModel, q: Array, v: Array) -> tuple[Array, Array]:
    """Kinetic and potential energy (J) of checked tree states (N, nq), (N, nv): ((N,), (N,))."""
    n = q.shape[0]
    T, V = np.empty(n), np.empty(n)
    for k in range(n):
        T[k] = pin.computeKineticEnergy(m.model, m.data, q[k], v[k])
        V[k] = pin.computePotentialEnergy(m.model, m.data, q[k])
    _readonly(T, V)
    return T, V
