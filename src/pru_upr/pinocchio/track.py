"""The Pinocchio plant of :func:`pru_upr.control.track` (``solver="pinocchio"``): the independent check.

The same sampled loop as the compiled screw path, on the twelve-joint tree closed by its two welds:
RK4 on the tree state (q, v) with ``pinocchio.constraintDynamics`` accelerations (proximal KKT
solve and Baumgarte correction, as :meth:`pru_upr.pinocchio.ClosedLoopModel.simulate`), on
:meth:`~pru_upr.pinocchio.ClosedLoopModel.simulation_model` with the drives added the way Pinocchio
models them: the armature m_a on the actuated joints (``model.armature``, added to the mass
matrix by the CRBA) and the friction subtracted from the joint force. The armature on the tree's
actuated joint carries the whole actuator acceleration, so the ``m_a J_d_dot eta_dot`` term of
the screw path comes out by itself.

The loop keeps only what a step needs: four KKT solves, no closure or workspace check per stage,
and the arithmetic between them in small compiled calls (:mod:`pru_upr._rk4`: on this machine
a numpy operation on a short vector costs 1-3 us, a KKT solve 15-20 us). After the run the
samples are checked in one batch (workspace and limits of the recovered eta; the run is cut at
the first bad one, with the reason) and the closure drift is measured, from one compiled pass
of the tree's forward kinematics (:mod:`pru_upr.pinocchio._tree_fk`).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pru_upr import kinematics as K
from pru_upr.drives import DriveArrays
from pru_upr.errors import SingularityError, WorkspaceError, single_state_message
from pru_upr.kinematics import eta_dot_from_twist, eta_from_platform
from pru_upr.parameters import Parameters
from pru_upr.pinocchio import _tree_fk
from pru_upr.pinocchio.model import ClosedLoopModel

if TYPE_CHECKING:
    from collections.abc import Callable
    from types import ModuleType

    from pru_upr.sampled import LoopSetup

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Proximal KKT settings and Baumgarte gains (the gains are ClosedLoopModel.simulate's). The
#: proximal iterations converge faster the smaller mu is: on 11 helix states with random forces
#: (accelerations up to 277), against 100 iterations at mu = 1e-5, two iterations at mu = 1e-9
#: differ by 4e-13 (five at mu = 1e-5, simulate's default: 2.6e-13), and cost about a fifth less
#: per solve. mu = 0 is refused by the three redundant closure rows (NaN).
MU = 1e-9
ITERATIONS = 2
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

    def samples(self, Q: Array, V: Array, *, compiled: bool = True) -> tuple[Array, Array]:
        """(K, 6) eta, eta_dot from the platform's pose and twist, and (K,) the closure error.

        The closure error of a sample is the largest, over the two welds, of the distance
        between the welded frames (m) and the angle between them (rad). The frames come from
        one compiled call over the samples (:mod:`pru_upr.pinocchio._tree_fk`, on this
        model's tables) or, with ``compiled=False`` or a model with other joint types, from
        ``pinocchio.forwardKinematics`` sample by sample.
        """
        k = Q.shape[0]
        nw = len(self.cms)
        R, p, w, vo = np.empty((k, 3, 3)), np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
        WR, Wp = np.empty((2 * nw, k, 3, 3)), np.empty((2 * nw, k, 3))
        tables = _tree_fk.tables(self.model) if compiled else None
        if tables is not None:
            wj = np.array([j for c in self.cms for j in (c.joint1_id, c.joint2_id)], dtype=np.intp)
            wP = np.array([P.homogeneous for c in self.cms for P in (c.joint1_placement, c.joint2_placement)])
            frame = self.model.frames[self.owner.platform_frame]
            _tree_fk.frames(np.ascontiguousarray(Q), np.ascontiguousarray(V), *tables, int(frame.parentJoint),
                            frame.placement.homogeneous, wj, wP, R, p, w, vo, WR, Wp)  # fmt: skip
        else:
            self._samples_pinocchio(Q, V, R, p, w, vo, WR, Wp)
        closure = np.zeros(k)
        for j in range(nw):
            R1, p1, R2, p2 = WR[2 * j], Wp[2 * j], WR[2 * j + 1], Wp[2 * j + 1]
            dist = np.linalg.norm(p1 - p2, axis=1)
            Rr = np.einsum("nji,njk->nik", R1, R2)  # R1^T R2
            axis = np.stack([Rr[:, 2, 1] - Rr[:, 1, 2], Rr[:, 0, 2] - Rr[:, 2, 0], Rr[:, 1, 0] - Rr[:, 0, 1]], axis=1)
            angle = np.arctan2(0.5 * np.linalg.norm(axis, axis=1), 0.5 * (np.trace(Rr, axis1=1, axis2=2) - 1.0))
            closure = np.maximum(closure, np.maximum(dist, angle))
        eta = eta_from_platform(R, p)
        return np.hstack([eta, eta_dot_from_twist(eta, w, vo)]), closure

    def _samples_pinocchio(
        self, Q: Array, V: Array, R: Array, p: Array, w: Array, vo: Array, WR: Array, Wp: Array
    ) -> None:
        """The frames of :meth:`samples` from ``pinocchio.forwardKinematics``, one sample at a time."""
        m, d, o = self.model, self.kin_data, self.owner
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        welds = [(j, P) for c in self.cms for j, P in ((c.joint1_id, c.joint1_placement),
                                                        (c.joint2_id, c.joint2_placement))]  # fmt: skip
        for i in range(Q.shape[0]):
            pin.forwardKinematics(m, d, Q[i], V[i])
            oMp = pin.updateFramePlacement(m, d, o.platform_frame)
            R[i], p[i] = oMp.rotation, oMp.translation
            tw = pin.getFrameVelocity(m, d, o.platform_frame, lwa)
            w[i], vo[i] = tw.angular, tw.linear
            for f, (j, P) in enumerate(welds):
                M = d.oMi[j] * P
                WR[f, i], Wp[f, i] = M.rotation, M.translation


def _computed_torque(model: Parameters) -> tuple[ModuleType, Any]:
    from pru_upr.screw import _forward
    from pru_upr.screw import forward as F

    return _forward, F.plant_tuple(model, drives=True, enforce_limits=False)


def track_pinocchio(
    plant: Parameters,
    model: Parameters,
    s: LoopSetup,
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
    reason = ""
    k = 0

    act = np.ascontiguousarray(av, dtype=np.intp)
    coulomb, viscous = np.ascontiguousarray(d.coulomb, dtype=float), np.ascontiguousarray(d.viscous, dtype=float)
    noise, quantum, differencing = s.noise, s.quantum, bool(s.differencing)
    mode_pd = ct is None and s.callback is None
    cd = pin.constraintDynamics

    # RK4 on x = (q; v), k_i = (v_i; a_i), one buffer per stage; the views stay valid because the
    # buffers are updated in place. Each stage is one compiled call (stage state and the drive
    # force at its rates) and one KKT solve.
    nq = q.size
    x = np.concatenate([q, v])
    x2, x3, x4 = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    xq, xv, x2q, x2v, x3q, x3v, x4q, x4v = x[:nq], x[nq:], x2[:nq], x2[nq:], x3[:nq], x3[nq:], x4[:nq], x4[nq:]
    u = np.zeros(3)
    h2 = 0.5 * dt
    t = s.ref.t
    for k in range(n + 1):
        if mode_pd:
            status = rk4.sample_pd(k, x, act, noise, quantum, differencing, rate, lo, hi, Q, V, QM, gains, qref, ff,
                                   lim, coulomb, viscous, UC, UA, SAT, tau_tree, u)  # fmt: skip
        else:
            status = rk4.measure(k, x, act, noise, quantum, differencing, rate, lo, hi, Q, V, QM)
        if status == 1:
            reason = f"non-finite state at t = {t[k]:.6g} s (the KKT solve failed)"
            k -= 1
            break
        if status == 2 or k == n:
            break  # at a limit: the batch check below names it
        if not mode_pd:
            if s.callback is not None:
                u = checked_force(s.callback(float(t[k]), QM[k, :3].copy(), QM[k, 3:].copy()), float(t[k]))
            elif ct is not None:
                mod, Pm = ct
                flag = mod.ct_force(QM[k], est, ref9, k, gains, Pm, rate, u)  # est: the next Newton start
                if flag != 0:
                    reason = f"the computed-torque estimate failed at t = {t[k]:.6g} s (flag {flag})"
                    break
            rk4.apply(k, u, x, act, lim, coulomb, viscous, UC, UA, SAT, tau_tree)
        ua = UA[k]
        for step in range(sub):
            if step > 0:
                rk4.drive_force(ua, x, act, coulomb, viscous, tau_tree)
            a1 = cd(model_, data, xq, xv, tau_tree, cms, cds, prox)
            if step == 0:
                QDD[k] = a1[av]
            rk4.stage_force(x, xv, a1, h2, x2, ua, act, coulomb, viscous, tau_tree)
            a2 = cd(model_, data, x2q, x2v, tau_tree, cms, cds, prox)
            rk4.stage_force(x, x2v, a2, h2, x3, ua, act, coulomb, viscous, tau_tree)
            a3 = cd(model_, data, x3q, x3v, tau_tree, cms, cds, prox)
            rk4.stage_force(x, x3v, a3, dt, x4, ua, act, coulomb, viscous, tau_tree)
            rk4.finish(x, x2, x3, x4, a1, a2, a3, cd(model_, data, x4q, x4v, tau_tree, cms, cds, prox), dt)
    last = k
    X, closure = P.samples(Q[: last + 1], V[: last + 1])
    # the screw plant's refusals, on the samples: a workspace margin or limit, then cond(J_d)
    outside = K.first_violation(plant.geometry, X[:, :3], plant.limits)
    reachable = X.shape[0] if outside is None else int(outside.index or 0)
    limit = plant.limits.actuator_condition
    singular = K.first_singularity(plant.geometry, X[:reachable, :3], limit) if reachable > 0 else None
    err: WorkspaceError | SingularityError | None = singular if singular is not None else outside
    if err is not None:
        bad = int(err.index or 0)
        reason = f"stopped before t = {s.ref.t[bad]:.6g} s: {single_state_message(err)}"
        last = bad - 1
        X, closure = X[: last + 1], closure[: last + 1]
    QQ = np.hstack([Q[: last + 1][:, aq], V[: last + 1][:, av]])
    return X, QQ, QM[: last + 1], UC, UA, SAT, QDD, closure, last, reason
