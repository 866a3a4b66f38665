"""The Pinocchio regressor: ``computeJointTorqueRegressor`` on the tree, projected through the closures.

The tree's joint torques are ``rnea(q, v, a) = Y_tree(q, v, a) pi_tree``, ten columns per joint
for the inertia Pinocchio attaches to that joint, in the joint's frame. Each body of the
parameter layout is a URDF link whose frame sits on a joint at a fixed placement ``jMf``
(the identity for all but the platform, which is welded at o to the hinge at A3), so its
columns are ``Y_joint X(jMf)`` with X the ten-vector change of frame
(:func:`~pru_upr.inertial_parameters.transform_matrix`). The closed chain's forces follow as
in :func:`pru_upr.pinocchio.dynamics.solve_tau`: ``J_d^T tau = G^T rnea`` with
``v = G eta_dot``, so ``Y = J_d^-T G^T Y_tree``. The drive columns are those of
:func:`pru_upr.inertial_parameters.drive_columns`, on the actuator motion of
:func:`pru_upr.kinematics.actuator_motion`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.inertial_parameters import N_BODY_PARAMETERS, N_PARAMETERS, PER_BODY, drive_columns, transform_matrix
from pru_upr.parameters import BODY_NAMES

if TYPE_CHECKING:
    from pru_upr.pinocchio.model import ClosedLoopModel

Array = NDArray[np.float64]


def body_columns(model: pin.Model) -> list[tuple[int, Array]]:
    """Per body of :data:`~pru_upr.parameters.BODY_NAMES`: its Pinocchio joint id and (10, 10) X.

    ``pi_joint = X pi_body``: X maps the body's ten parameters (in its own frame, about its
    origin) to the frame of the joint that carries it.
    """
    out = []
    for name in BODY_NAMES:
        frame = model.frames[model.getFrameId(name)]
        M = frame.placement
        out.append((int(frame.parentJoint), transform_matrix(M.rotation, M.translation)))
    return out


def pinocchio_regressor(model: ClosedLoopModel, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike) -> Array:
    """Regressor Y (N, 3, 79) or (3, 79) with ``tau + drive_force = Y pi``, from Pinocchio.

    Same layout and meaning as :func:`pru_upr.identification.regressor.regressor`.

    Args:
        model: The closed-loop model (its geometry, limits and tree).
        eta: (3,) or (N, 3) poses (m, rad).
        eta_dot: Their rates, same shape.
        eta_ddot: Their accelerations, same shape.

    Raises:
        InputError: Bad shapes or non-finite values.
        WorkspaceError: A pose is out of reach or outside the limits.
        SingularityError: J_d is singular at a sample.
    """
    e, ed, edd, single = model.check_motion(eta, eta_dot, eta_ddot)
    q, v, a = model.tree_motion(e, ed, edd)
    geo = model.geometry
    G = model.rows_to_pinocchio(kin.tree_jacobian_batch(geo, e))  # (N, nv, 3)
    Jd = kin.require_regular(geo, e)
    m, d = model.model, model.model.createData()
    cols = body_columns(m)
    n = e.shape[0]
    Yb = np.empty((n, m.nv, N_BODY_PARAMETERS))
    for k in range(n):
        Yt = pin.computeJointTorqueRegressor(m, d, q[k], v[k], a[k])
        for b, (joint, X) in enumerate(cols):
            Yb[k, :, PER_BODY * b : PER_BODY * (b + 1)] = Yt[:, PER_BODY * (joint - 1) : PER_BODY * joint] @ X
    gen = np.einsum("nvj,nvp->njp", G, Yb)  # G^T Y_tree
    Y = np.zeros((n, 3, N_PARAMETERS))
    Y[:, :, :N_BODY_PARAMETERS] = np.linalg.solve(np.swapaxes(Jd, 1, 2), gen)
    _, qd, qdd = kin.actuator_motion(geo, e, ed, edd)
    drive_columns(Y, qd, qdd)
    return Y[0] if single else Y
