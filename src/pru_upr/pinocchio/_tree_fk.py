"""Compiled (numba) forward kinematics of a Pinocchio tree of axis-aligned one-dof joints, over a batch.

:meth:`pru_upr.pinocchio.track._Plant.samples` needs, at every sample of a run, the platform
frame's pose and twist and the two frames of each weld: about ten Pinocchio calls from Python
per sample, which cost more than the run's constraint solves on a long run. This module does
the same for all samples in one compiled call, from the model's own tables (parents, joint
placements, joint types and the frames' placements), so it stays Pinocchio's tree kinematics,
not a copy of the closed form in :mod:`pru_upr.kinematics`. :func:`tables` refuses a model with
any joint but ``JointModel{R,P}{X,Y,Z}`` (the caller then keeps the per-sample Pinocchio loop),
and a test checks the results against ``pinocchio.forwardKinematics`` and
``pinocchio.getFrameVelocity``.

Placements are 4x4 homogeneous matrices. A frame's twist is Pinocchio's
``LOCAL_WORLD_ALIGNED`` one: the angular velocity and the velocity of the frame's origin, both
in the world axes, summed over the joints of its chain (a revolute joint adds ``a q_dot`` and
``a x (p - o_j) q_dot``, a prismatic one ``a q_dot`` to the linear part, ``a`` the joint axis in
the world and ``o_j`` the joint origin).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

_JIT: dict[str, Any] = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}

#: Joint kinds of :func:`tables`.
REVOLUTE, PRISMATIC = 0, 1
_KINDS = (("R", REVOLUTE), ("P", PRISMATIC))
_SHORT = {f"JointModel{letter}{a}": (kind, i) for letter, kind in _KINDS for i, a in enumerate("XYZ")}


def tables(model: pin.Model) -> tuple[NDArray[Any], ...] | None:
    """(parents, kind, axis, idx_q, placements (njoints, 4, 4)) of the model, or None if a joint is not axis-aligned."""
    nj = model.njoints
    parents = np.zeros(nj, dtype=np.intp)
    kind = np.zeros(nj, dtype=np.intp)
    axis = np.zeros(nj, dtype=np.intp)
    idx = np.zeros(nj, dtype=np.intp)
    X = np.zeros((nj, 4, 4))
    X[0] = np.eye(4)
    for j in range(1, nj):
        jm = model.joints[j]
        found = _SHORT.get(jm.shortname())
        if found is None or jm.nq != 1 or jm.nv != 1 or jm.idx_q != jm.idx_v:
            return None
        kind[j], axis[j] = found
        parents[j] = model.parents[j]
        idx[j] = jm.idx_q
        X[j] = model.jointPlacements[j].homogeneous
    return parents, kind, axis, idx, X


@njit(**_JIT)
def _joint_poses(q, parents, kind, axis, idx, X, oR, op):  # pragma: no cover - compiled
    """World rotation ``oR[j]`` and origin ``op[j]`` of every joint frame at the configuration ``q``."""
    for a in range(3):
        for b in range(3):
            oR[0, a, b] = 1.0 if a == b else 0.0
        op[0, a] = 0.0
    for j in range(1, parents.shape[0]):
        par = parents[j]
        # oMi[par] * jointPlacement[j]
        for a in range(3):
            op[j, a] = op[par, a] + oR[par, a, 0] * X[j, 0, 3] + oR[par, a, 1] * X[j, 1, 3] + oR[par, a, 2] * X[j, 2, 3]
            for b in range(3):
                oR[j, a, b] = oR[par, a, 0] * X[j, 0, b] + oR[par, a, 1] * X[j, 1, b] + oR[par, a, 2] * X[j, 2, b]
        qj = q[idx[j]]
        ax = axis[j]
        if kind[j] == PRISMATIC:
            for a in range(3):
                op[j, a] += oR[j, a, ax] * qj
        else:  # R <- R Rot_ax(qj): the two columns other than ax turn
            c, s = np.cos(qj), np.sin(qj)
            i1, i2 = (ax + 1) % 3, (ax + 2) % 3
            for a in range(3):
                r1, r2 = oR[j, a, i1], oR[j, a, i2]
                oR[j, a, i1] = c * r1 + s * r2
                oR[j, a, i2] = -s * r1 + c * r2


@njit(**_JIT)
def _place(oR, op, j, P, R_out, p_out):  # pragma: no cover - compiled
    """``oMi[j] * P`` into ``R_out`` (3, 3), ``p_out`` (3,)."""
    for a in range(3):
        p_out[a] = op[j, a] + oR[j, a, 0] * P[0, 3] + oR[j, a, 1] * P[1, 3] + oR[j, a, 2] * P[2, 3]
        for b in range(3):
            R_out[a, b] = oR[j, a, 0] * P[0, b] + oR[j, a, 1] * P[1, b] + oR[j, a, 2] * P[2, b]


@njit(**_JIT)
def frames(Q, V, parents, kind, axis, idx, X, fj, fP, wj, wP, R, p, w, vo, WR, Wp):  # pragma: no cover - compiled
    """Frame kinematics of K tree states ``Q``, ``V`` (K, nq).

    ``fj`` and ``fP`` (4, 4) are the parent joint and placement of the frame whose pose goes to
    ``R`` (K, 3, 3), ``p`` (K, 3) and its ``LOCAL_WORLD_ALIGNED`` twist to ``w``, ``vo`` (K, 3);
    ``wj`` (F,) and ``wP`` (F, 4, 4) those of F more frames (the welds' frames), whose poses go
    to ``WR`` (F, K, 3, 3) and ``Wp`` (F, K, 3).
    """
    nj = parents.shape[0]
    oR = np.zeros((nj, 3, 3))
    op = np.zeros((nj, 3))
    for s in range(Q.shape[0]):
        _joint_poses(Q[s], parents, kind, axis, idx, X, oR, op)
        _place(oR, op, fj, fP, R[s], p[s])
        for i in range(wj.shape[0]):
            _place(oR, op, wj[i], wP[i], WR[i, s], Wp[i, s])
        for a in range(3):
            w[s, a] = 0.0
            vo[s, a] = 0.0
        j = fj
        while j > 0:
            qd = V[s, idx[j]]
            ax = axis[j]
            e0, e1, e2 = oR[j, 0, ax], oR[j, 1, ax], oR[j, 2, ax]
            if kind[j] == PRISMATIC:
                vo[s, 0] += e0 * qd
                vo[s, 1] += e1 * qd
                vo[s, 2] += e2 * qd
            else:
                r0, r1, r2 = p[s, 0] - op[j, 0], p[s, 1] - op[j, 1], p[s, 2] - op[j, 2]
                w[s, 0] += e0 * qd
                w[s, 1] += e1 * qd
                w[s, 2] += e2 * qd
                vo[s, 0] += (e1 * r2 - e2 * r1) * qd
                vo[s, 1] += (e2 * r0 - e0 * r2) * qd
                vo[s, 2] += (e0 * r1 - e1 * r0) * qd
            j = parents[j]
