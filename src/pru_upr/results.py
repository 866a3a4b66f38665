"""Result types shared by the solvers: frozen dataclasses of read-only arrays, no Pinocchio.

Both solvers return these: :class:`Reactions` comes from :func:`pru_upr.screw.reactions` and
from :meth:`pru_upr.pinocchio.ClosedLoopModel.reactions`; :class:`InverseDynamics`,
:class:`TreeMotion`, :class:`Mobility` and :class:`Simulation` from the Pinocchio model.
Importing this module imports numpy and nothing else outside the standard library.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pru_upr.summary import summary_repr
from pru_upr.topology import WELD_NAMES

Array = NDArray[np.float64]

#: Largest |J_c v| and |J_c a + gamma| accepted for a motion built from eta.
MOTION_TOLERANCE = 1e-10


@dataclass(frozen=True)
class TreeMotion:
    """Tree positions, velocities and accelerations of a platform motion, in Pinocchio order.

    Attributes:
        q: (N, nq) configuration (m, rad).
        v: (N, nv) velocity, ``v = G eta_dot``.
        a: (N, nv) acceleration, ``a = G eta_ddot + G_dot eta_dot``.
        velocity_residual: (N,) max |J_c v| (m/s, rad/s), from Pinocchio's constraint Jacobian.
        acceleration_residual: (N,) max |J_c a + gamma| (m/s^2, rad/s^2), gamma the
            constraint acceleration drift from ``forwardKinematics(q, v, 0)``.
        tolerance: The tolerance of :attr:`ok` (:data:`MOTION_TOLERANCE`).
    """

    __repr__ = summary_repr

    q: Array
    v: Array
    a: Array
    velocity_residual: Array
    acceleration_residual: Array
    tolerance: float = MOTION_TOLERANCE

    @property
    def ok(self) -> bool:
        """True when every residual is within :attr:`tolerance`."""
        return bool(
            np.all(self.velocity_residual <= self.tolerance) and np.all(self.acceleration_residual <= self.tolerance)
        )


@dataclass(frozen=True)
class Mobility:
    """Mobility count of the closed chain at one pose (Grübler by rank).

    Attributes:
        eta: The pose (3,).
        tree_dof: Number of tree velocity coordinates (nv = 12).
        constraint_rows: Rows of the stacked constraint Jacobian J_c (2 welds x 6 = 12).
        rank: Numerical rank of J_c.
        mobility: tree_dof - rank (3 at a regular pose).
        redundant: constraint_rows - rank, the number of redundant constraint rows (3).
        singular_values: (min(rows, dof),) singular values of J_c, descending.
        threshold: Singular values at or below it count as zero (RANK_TOLERANCE x largest).
        motion_basis: (tree_dof, mobility) orthonormal basis of the null space of J_c: the
            tree velocities that respect the closures.
        redundant_wrenches: (redundant, constraint_rows) orthonormal basis of the left null
            space of J_c: constraint force directions that do no work and produce no
            generalized force (the internal wrenches the rigid model cannot resolve).
    """

    __repr__ = summary_repr

    eta: Array
    tree_dof: int
    constraint_rows: int
    rank: int
    mobility: int
    redundant: int
    singular_values: Array
    threshold: float
    motion_basis: Array
    redundant_wrenches: Array

    def __str__(self) -> str:
        e = ", ".join(f"{x:.6g}" for x in self.eta)
        gap = self.singular_values[self.rank - 1] if self.rank > 0 else float("nan")
        nxt = self.singular_values[self.rank] if self.rank < self.singular_values.size else 0.0
        return (
            f"Mobility at eta = ({e}):\n"
            f"  tree dof               {self.tree_dof:3d}\n"
            f"  constraint rows        {self.constraint_rows:3d}\n"
            f"  rank of J_c            {self.rank:3d}   (singular values > {self.threshold:.2g}; "
            f"smallest kept {gap:.3g}, largest dropped {nxt:.3g})\n"
            f"  mobility               {self.mobility:3d}   (= {self.tree_dof} - {self.rank})\n"
            f"  redundant constraints  {self.redundant:3d}   (= {self.constraint_rows} - {self.rank})"
            + "".join(
                f"\n    redundant direction {k + 1}: {self._wrench_text(w)}"
                for k, w in enumerate(self.redundant_wrenches)
            )
        )

    @staticmethod
    def _wrench_text(w: Array) -> str:
        """One left-null vector of J_c as per-weld (force; moment), in each weld's frame (unit norm overall)."""

        def vec(x: Array) -> str:
            return "(" + ", ".join(f"{v:+.3f}" for v in x) + ")"

        welds = (w[6 * i : 6 * i + 6] for i in range(w.size // 6))
        return "; ".join(f"weld {i + 1} f {vec(x[:3])} m {vec(x[3:])}" for i, x in enumerate(welds))


@dataclass(frozen=True)
class InverseDynamics:
    """Actuator forces of a motion (shapes (3,) / (nv,) / () for a single pose).

    Attributes:
        tau: (N, 3) actuator forces (N), conjugate to q: ``tau . q_dot`` is actuator power.
        tree_forces: (N, nv) ``rnea(q, v, a) - J_tool^T w_ext``, the generalized forces the
            tree needs (Pinocchio order), before the closures take their share.
        power: (N,) actuator power ``tau . q_dot`` (W).
    """

    __repr__ = summary_repr

    tau: Array
    tree_forces: Array
    power: Array


@dataclass(frozen=True)
class Reactions:
    """Actuator forces and the minimum-norm loop-closure reactions of a motion, from either solver.

    :func:`pru_upr.screw.reactions` (screw theory) and
    :meth:`pru_upr.pinocchio.ClosedLoopModel.reactions` (Pinocchio) both return one; their
    fields agree to about 1e-12 N. A single pose (3,) gives every array without the N axis.

    Attributes:
        tau: (N, 3) actuator forces (N), conjugate to q (eq. 47).
        wrenches: (N, 2, 6) for welds 1 and 2, the wrench (force (N), moment (N m)) the platform
            applies to ``end_i`` at A_i, in the axes of ``end_i``; the limb applies the
            opposite. The components along the three internal directions a rigid model does not
            determine (``J_c`` has rank 9 of 12) are the minimum-norm ones.
        rotations: (N, 2, 3, 3) orientation of each weld frame (the axes of ``end_1``,
            ``end_2``) in the fixed frame (columns), to express the wrenches there: ``R @ f``.
        residual: (N,) max |J_c^T lambda - (f - S_act^T tau)| over the 12 tree joints (N, N m).
        joint_forces: (N, 12) generalized forces f of the tree joints, in
            :data:`pru_upr.topology.TREE_JOINT_NAMES` order (N or N m): ``rnea(q, v, a) -
            J_tool^T w``, what the joints must supply to move the open tree as the closed robot
            moves.
        constraint_jacobian: (N, 12, 12) J_c, rows (linear; angular) of weld 1 then weld 2 in
            the LOCAL frames of ``end_i``, columns the tree joints in TREE_JOINT_NAMES order
            (Pinocchio's constraint Jacobian with its columns in that order).
        weld_names: Names of the two welds (:data:`pru_upr.topology.WELD_NAMES`).
    """

    __repr__ = summary_repr

    tau: Array
    wrenches: Array
    rotations: Array
    residual: Array
    joint_forces: Array
    constraint_jacobian: Array
    weld_names: tuple[str, ...] = WELD_NAMES


@dataclass(frozen=True)
class Simulation:
    """Result of :meth:`pru_upr.pinocchio.ClosedLoopModel.simulate`, sampled at every step (K samples).

    Attributes:
        t: (K,) times (s).
        eta: (K, 3) platform coordinates recovered from the simulated platform pose.
        eta_dot: (K, 3) their rates, from the platform twist.
        q: (K, 3) actuated coordinates (m).
        q_dot: (K, 3) actuator rates (m/s).
        tau: (K, 3) actuator forces applied at the sample times (N).
        tool: (K, 3) tool point o' of the simulated platform (m).
        q_tree: (K, nq) tree configuration.
        v_tree: (K, nv) tree velocity.
        closure_position: (K,) max |log6| of the two welds (m, rad).
        closure_velocity: (K,) max |J_c v| (m/s, rad/s).
        constraint_acceleration: (K-1,) max |J_c a + gamma| of the acceleration computed at
            the start of each step (Baumgarte target included; it is tiny while drift is).
        stop_reason: Empty when the full duration was simulated, otherwise why it stopped
            early (a workspace or limit violation, a non-finite state, an interruption by
            Ctrl-C); the samples up to the stop are kept, and a warning is logged.
        dt: The step (s).
    """

    __repr__ = summary_repr

    t: Array
    eta: Array
    eta_dot: Array
    q: Array
    q_dot: Array
    tau: Array
    tool: Array
    q_tree: Array
    v_tree: Array
    closure_position: Array
    closure_velocity: Array
    constraint_acceleration: Array
    stop_reason: str
    dt: float


__all__ = ["MOTION_TOLERANCE", "InverseDynamics", "Mobility", "Reactions", "Simulation", "TreeMotion"]
