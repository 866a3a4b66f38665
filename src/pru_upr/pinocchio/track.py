"""The Pinocchio plant of :func:`pru_upr.control.track` (``solver="pinocchio"``): the independent check.

The same sampled loop as the compiled screw path, on the twelve-joint tree closed by its two welds:
RK4 on the tree state (q, v) with ``pinocchio.constraintDynamics`` accelerations (proximal KKT
solve and Baumgarte correction, as :meth:`pru_upr.pinocchio.ClosedLoopModel.simulate`), on
:meth:`~pru_upr.pinocchio.ClosedLoopModel.simulation_model` with the drives added the way Pinocchio
models them: the armature m_a on the actuated joints (``model.armature``, added to the mass
matrix by the CRBA) and the friction subtracted from the joint force. The armature on the tree's
actuated joint carries the whole actuator acceleration, so the ``m_a J_d_dot eta_dot`` term of
the screw path comes out by itself.

The loop keeps only what a step needs: four KKT solves, no closure or workspace check per stage.
After the run the samples are checked in one batch (workspace and limits of the recovered eta;
the run is cut at the first bad one, with the reason) and the closure drift is measured.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pru_upr import kinematics as K
from pru_upr.drives import DriveArrays, friction_force
from pru_upr.kinematics import eta_dot_from_twist, eta_from_platform
from pru_upr.parameters import Parameters
from pru_upr.pinocchio.model import ClosedLoopModel

if TYPE_CHECKING:
    from collections.abc import Callable
    from types import ModuleType

    from pru_upr.control import _Setup

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Proximal KKT settings and Baumgarte gains. mu and the gains are ClosedLoopModel.simulate's
#: defaults; 5 proximal iterations reach its 20-iteration accelerations to 1e-13 (measured on the
#: helix: 1.7e-2, 4.6e-6, 1.3e-9 after 1, 2, 3 iterations) at a third less cost per solve.
MU = 1e-5
ITERATIONS = 5
BAUMGARTE = (400.0, 40.0)


class _Plant:
    """The simulation tree with drives, its fresh constraint models and datas."""

    def __init__(self, owner: ClosedLoopModel, armature: Array) -> None:
        self.owner = owner
        self.model = owner.simulation_model()
        arm = np.array(self.model.armature)
        arm[owner.act_v] += armature
        self.model.armature = arm
        # fresh constraint models and datas (changing shared ones corrupts Pinocchio's memory)
        self.cms = pin.StdVec_RigidConstraintModel()
        for cm in owner.constraint_models:
            new = pin.RigidConstraintModel(
                cm.type, self.model, cm.joint1_id, cm.joint1_placement, cm.joint2_id, cm.joint2_placement,
                cm.reference_frame,
            )  # fmt: skip
            new.name = cm.name
            new.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(*BAUMGARTE))
            self.cms.append(new)
        self.cds = pin.StdVec_RigidConstraintData([cm.createData() for cm in self.cms])
        self.data = self.model.createData()
        self.kin_data = self.model.createData()
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-14, MU, ITERATIONS)

    def samples(self, Q: Array, V: Array) -> tuple[Array, Array]:
        """(K, 6) eta, eta_dot from the platform's pose and twist, and (K,) the closure error.

        The closure error of a sample is the largest, over the two welds, of the distance
        between the welded frames (m) and the angle between them (rad).
        """
        m, d, o = self.model, self.kin_data, self.owner
        k = Q.shape[0]
        R, p, w, vo = np.empty((k, 3, 3)), np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
        welds = [(c.joint1_id, c.joint1_placement.homogeneous, c.joint2_id, c.joint2_placement.homogeneous)
                 for c in self.cms]  # fmt: skip
        T = np.empty((len(welds), 2, k, 4, 4))
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i in range(k):
            pin.forwardKinematics(m, d, Q[i], V[i])
            oMp = pin.updateFramePlacement(m, d, o.platform_frame)
            R[i], p[i] = oMp.rotation, oMp.translation
            tw = pin.getFrameVelocity(m, d, o.platform_frame, lwa)
            w[i], vo[i] = tw.angular, tw.linear
            for j, (j1, _, j2, _) in enumerate(welds):
                T[j, 0, i], T[j, 1, i] = d.oMi[j1].homogeneous, d.oMi[j2].homogeneous
        closure = np.zeros(k)
        for j, (_, P1, _, P2) in enumerate(welds):
            A, B = T[j, 0] @ P1, T[j, 1] @ P2
            dist = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1)
            Rr = np.einsum("nji,njk->nik", A[:, :3, :3], B[:, :3, :3])  # R1^T R2
            axis = np.stack([Rr[:, 2, 1] - Rr[:, 1, 2], Rr[:, 0, 2] - Rr[:, 2, 0], Rr[:, 1, 0] - Rr[:, 0, 1]], axis=1)
            angle = np.arctan2(0.5 * np.linalg.norm(axis, axis=1), 0.5 * (np.trace(Rr, axis1=1, axis2=2) - 1.0))
            closure = np.maximum(closure, np.maximum(dist, angle))
        eta = eta_from_platform(R, p)
        return np.hstack([eta, eta_dot_from_twist(eta, w, vo)]), closure


def _computed_torque(model: Parameters) -> tuple[ModuleType, Any]:
    from pru_upr.screw import _forward
    from pru_upr.screw import forward as F

    return _forward, F.plant_tuple(model, drives=True, enforce_limits=False)


def track_pinocchio(
    plant: Parameters,
    model: Parameters,
    s: _Setup,
    owner: ClosedLoopModel | None,
    checked_force: Callable[[Any, float], Array],
) -> tuple[Any, ...]:
    """Run the loop of :func:`pru_upr.control.track` on the Pinocchio plant; arrays as the screw path's.

    ``checked_force(value, t)`` turns a Python controller's output into a (3,) array or raises.
    """
    from pru_upr import _rk4 as rk4
    from pru_upr.screw import _forward as FW

    owner = ClosedLoopModel(plant) if owner is None else owner
    d = DriveArrays.of(plant.drives)
    P = _Plant(owner, d.armature)
    n = s.ref.t.size - 1
    dt, sub, rate = s.dt, s.sub, s.rate
    aq, av = owner.act_q, owner.act_v
    q0, v0, _ = owner.tree_motion(s.x0[None, :3], s.x0[None, 3:], np.zeros((1, 3)))
    q, v = np.array(q0[0]), np.array(v0[0])
    Q = np.empty((n + 1, q.size))
    V = np.empty((n + 1, v.size))
    QM = np.empty((n + 1, 6))
    UC, UA = np.zeros((n, 3)), np.zeros((n, 3))
    SAT = np.zeros((n, 3), dtype=np.uint8)
    QDD = np.zeros((n, 3))
    tau_tree = np.zeros(owner.model.nv)
    model_, data, cms, cds, prox = P.model, P.data, P.cms, P.cds, P.prox
    lo, hi = np.asarray(plant.limits.actuator_lower), np.asarray(plant.limits.actuator_upper)
    gains, qref, ff, lim = s.gains, s.qref, s.ff, s.lim
    ct = _computed_torque(model) if s.mode == FW.COMPUTED_TORQUE else None
    est = s.x0.copy()
    ref9 = np.ascontiguousarray(np.hstack([s.ref.eta, s.ref.eta_dot, s.ref.eta_ddot]))
    ct_out = np.zeros(3)
    reason = ""
    k = 0

    friction = bool(np.any(d.coulomb) or np.any(d.viscous))
    exact = not (s.differencing or s.noise.any())
    nz = s.quantum > 0
    q_unit = np.where(nz, s.quantum, 1.0)

    def accel(q: Array, v: Array, u: Array) -> Array:
        if friction:
            tau_tree[av] = u - friction_force(d, v[av])
        return pin.constraintDynamics(model_, data, q, v, tau_tree, cms, cds, prox)

    nq = q.size
    x = np.concatenate([q, v])
    x2, x3, x4 = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    a1, a2, a3 = np.empty(nq), np.empty(nq), np.empty(nq)
    h2 = 0.5 * dt
    q, v = x[:nq], x[nq:]
    for k in range(n + 1):
        Q[k], V[k] = q, v
        qa, qda = q[aq], v[av]
        if exact:
            qm, qdm = qa, qda
        else:
            qm = qa + s.noise[k, :3]
            if s.differencing:
                qm = np.where(nz, np.floor(qm / q_unit + 0.5) * q_unit, qm)
            qdm = (qm - QM[k - 1, :3]) * rate if (s.differencing and k > 0) else qda + s.noise[k, 3:]
        QM[k, :3], QM[k, 3:] = qm, qdm
        if not (np.isfinite(qa).all() and np.isfinite(qda).all()):
            reason = f"non-finite state at t = {s.ref.t[k]:.6g} s (the KKT solve failed)"
            k -= 1
            break
        if (qa <= lo).any() or (qa >= hi).any():
            break  # the batch check below names the limit
        if k == n:
            break
        if s.callback is not None:
            u = checked_force(s.callback(float(s.ref.t[k]), qm.copy(), qdm.copy()), float(s.ref.t[k]))
        elif ct is not None:
            mod, Pm = ct
            flag = mod.ct_force(np.concatenate([qm, qdm]), est, ref9, k, gains, Pm, ct_out)
            if flag != 0:
                reason = f"the computed-torque estimate failed at t = {s.ref.t[k]:.6g} s (flag {flag})"
                break
            u = ct_out.copy()
            est[:3] += est[3:] / rate
        else:
            u = gains[0] * (qref[k, :3] - qm) + gains[1] * (qref[k, 3:] - qdm) + ff[k]
        UC[k] = u
        rk4.saturate(u, qda, lim, UA[k], SAT[k])
        u = UA[k]
        tau_tree[av] = u
        for step in range(sub):
            # RK4 on x = (q, v): k_i = (v_i, a_i); one buffer per stage
            np.copyto(a1, accel(x[:nq], x[nq:], u))
            if step == 0:
                QDD[k] = a1[av]
            rk4.stage(x, x[nq:], a1, h2, x2)
            np.copyto(a2, accel(x2[:nq], x2[nq:], u))
            rk4.stage(x, x2[nq:], a2, h2, x3)
            np.copyto(a3, accel(x3[:nq], x3[nq:], u))
            rk4.stage(x, x3[nq:], a3, dt, x4)
            rk4.finish(x, x2, x3, x4, a1, a2, a3, accel(x4[:nq], x4[nq:], u), dt)
        q, v = x[:nq], x[nq:]
    last = k
    X, closure = P.samples(Q[: last + 1], V[: last + 1])
    err = K.first_violation(plant.geometry, X[:, :3], plant.limits)
    if err is not None:
        bad = int(err.index or 0)
        where = f"eta = {np.array2string(X[bad, :3], precision=6)}"
        reason = f"stopped before t = {s.ref.t[bad]:.6g} s: {where} is outside the workspace ({err})"
        last = bad - 1
        X, closure = X[: last + 1], closure[: last + 1]
    QQ = np.hstack([Q[: last + 1][:, aq], V[: last + 1][:, av]])
    return X, QQ, QM[: last + 1], UC, UA, SAT, QDD, closure, last, reason
