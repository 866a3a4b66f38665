"""The closure methods of :class:`~pru_upr.pinocchio.model.ClosedLoopModel` (a mix-in).

The closure residual and its Jacobian, the constrained forward kinematics from the actuated
coordinates, Pinocchio's constraint Jacobian and drift, the checked tree motion and the mobility
count: each checks its inputs once and hands checked arrays to :mod:`pru_upr.pinocchio.closures`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.errors import InputError
from pru_upr.pinocchio import closures
from pru_upr.results import Mobility, TreeMotion

if TYPE_CHECKING:
    from pru_upr.pinocchio.model import ClosedLoopModel

Array = NDArray[np.float64]

CLOSURE_TOLERANCE = closures.CLOSURE_TOLERANCE


def readonly(*arrays: NDArray[Any]) -> None:
    """Mark arrays read-only (results are never written to)."""
    for a in arrays:
        a.setflags(write=False)


def one(a: Array, single: bool) -> Array:
    """The first sample of a batch when the input was one sample, else the batch."""
    return a[0] if single else a


class ClosureMethods:
    """Closures, constrained forward kinematics and mobility of the closed-loop model."""

    def closure_residual(self, q_tree: ArrayLike) -> Array:
        """Closure residual (N, 12): log6(oMc1^-1 oMc2) of each weld, (linear, angular) per weld.

        Args:
            q_tree: (nq,) or (N, nq) tree configurations (Pinocchio order).

        Returns:
            (12,) or (N, 12): weld 1 rows 0-5, weld 2 rows 6-11 (m and rad); zero when closed.
        """
        m = cast("ClosedLoopModel", self)
        q, single = m.check_tree(q_tree, "q_tree", m.model.nq)
        r = np.stack([closures.residual(m, qk) for qk in q])
        readonly(r)
        return one(r, single)

    def closure_jacobian(self, q_tree: ArrayLike) -> Array:
        """Exact Jacobian of :meth:`closure_residual`, (N, 12, nv) (frame Jacobians and Jlog6)."""
        m = cast("ClosedLoopModel", self)
        q, single = m.check_tree(q_tree, "q_tree", m.model.nq)
        out = np.stack([closures.residual_and_jacobian(m, qk)[1] for qk in q])
        readonly(out)
        return one(out, single)

    def configuration_from_actuators(
        self,
        q_act: ArrayLike,
        guess: ArrayLike | None = None,
        *,
        tol: float = CLOSURE_TOLERANCE,
        max_iter: int = 100,
    ) -> Array:
        """Constrained forward kinematics: the tree configuration that closes both welds.

        Levenberg-Marquardt on the 12 closure residuals over the 9 passive joints
        (:func:`pru_upr.pinocchio.closures.close`).

        Args:
            q_act: (3,) or (N, 3) actuated coordinates (q1, q2, q3) (m).
            guess: (nq,) or (N, nq) starting tree configurations; by default the closed form at
                the pose from :func:`pru_upr.kinematics.forward_kinematics`.
            tol: Largest |closure residual| accepted (m, rad).
            max_iter: Iterations at most per sample.

        Returns:
            (nq,) or (N, nq) tree configurations (Pinocchio order), closed to ``tol``.

        Raises:
            InputError: Bad shapes or non-finite values.
            ConvergenceError: A sample cannot be closed; ``residual`` is its closure residual.
        """
        m = cast("ClosedLoopModel", self)
        qa, single = kin.as_batch(q_act, "q_act")
        n = qa.shape[0]
        if guess is None:
            q0 = closures.default_guess(m, qa)
        else:
            q0, _ = m.check_tree(guess, "guess", m.model.nq)
            if q0.shape[0] == 1 and n > 1:
                q0 = np.broadcast_to(q0, (n, m.model.nq))
            if q0.shape[0] != n:
                raise InputError(f"guess has {q0.shape[0]} samples but q_act has {n}", name="guess", shape=q0.shape)
        out = np.empty((n, m.model.nq))
        for k in range(n):
            out[k] = closures.close(m, q0[k], qa[k], tol, max_iter, k if not single else None)
        readonly(out)
        return one(out, single)

    def constraint_jacobian(self, q_tree: ArrayLike) -> Array:
        """Pinocchio's constraint Jacobian J_c (N, 12, nv): weld velocity errors J_c v."""
        m = cast("ClosedLoopModel", self)
        q, single = m.check_tree(q_tree, "q_tree", m.model.nq)
        out = np.stack([closures.constraint_jacobian(m, qk) for qk in q])
        readonly(out)
        return one(out, single)

    def constraint_drift(self, q_tree: ArrayLike, v_tree: ArrayLike) -> Array:
        """Constraint acceleration drift gamma (N, 12) with ``J_c a + gamma = d/dt (J_c v)``."""
        m = cast("ClosedLoopModel", self)
        q, v, single = m._tree_pair(q_tree, v_tree)
        out = np.stack([closures.drift(m, qk, vk) for qk, vk in zip(q, v, strict=True)])
        readonly(out)
        return one(out, single)

    def motion(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike) -> TreeMotion:
        """Tree motion of a platform motion, checked against Pinocchio's closure kinematics.

        v = G eta_dot and a = G eta_ddot + G_dot eta_dot (exact, from
        :func:`pru_upr.kinematics.joint_motion`); the check evaluates |J_c v| and
        |J_c a + gamma| with Pinocchio's constraint Jacobian and the drift gamma of
        :meth:`constraint_drift`. Residuals above :data:`MOTION_TOLERANCE` are logged.

        Raises:
            InputError: Bad shapes.
            WorkspaceError: A pose is out of reach or outside the limits.
        """
        m = cast("ClosedLoopModel", self)
        e, ed, edd, single = m.check_motion(eta, eta_dot, eta_ddot)
        tm = closures.motion(m, e, ed, edd)
        return TreeMotion(
            one(tm.q, single),
            one(tm.v, single),
            one(tm.a, single),
            one(tm.velocity_residual, single),
            one(tm.acceleration_residual, single),
        )

    def mobility(self, eta: ArrayLike | None = None) -> Mobility:
        """Mobility count at one pose from the rank of Pinocchio's constraint Jacobian.

        At a regular pose of the 2PRU-UPR it reads 12 dof / 12 rows / rank 9 / mobility 3 /
        3 redundant rows (:func:`pru_upr.pinocchio.closures.mobility`).

        Args:
            eta: (3,) pose; :meth:`home_pose` by default.

        Raises:
            InputError: eta is not a single pose.
            WorkspaceError: The pose is out of reach.
        """
        m = cast("ClosedLoopModel", self)
        e, single = kin.check_batch(m.geometry, m.home_pose() if eta is None else eta)
        if not single:
            raise InputError("mobility takes one pose of shape (3,)", name="eta", shape=e.shape)
        return closures.mobility(m, e[0])
