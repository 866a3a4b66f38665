"""The closed-loop Pinocchio model of the 2PRU-UPR: kinematic tree plus two 6D welds.

The robot is loaded by :func:`pru_upr.loader.load_pinocchio` as a tree of 12 one-dof joints
(limbs 1 and 2 end in the massless bodies ``end_1`` and ``end_2``; limb 3 carries the
platform) and two ``RigidConstraintModel`` welds, ``end_1 == platform_a1`` and
``end_2 == platform_a2``. :class:`ClosedLoopModel` wraps them and offers:

- the closed-form tree configuration of a platform pose, the closure residual, and the
  constrained forward kinematics from the actuated coordinates (Levenberg-Marquardt);
- consistent tree velocities and accelerations, checked against Pinocchio's constraint
  Jacobian and acceleration drift;
- the mobility count (12 tree dof, 12 constraint rows of rank 9: mobility 3, 3 redundant rows);
- inverse dynamics by projecting RNEA through the structured null space ``v = G eta_dot``:
  ``J_d^T tau = G^T (rnea(q, v, a) - J_tool^T w_ext)``, the minimum-norm weld reactions, the
  reduced inertia ``G^T M G`` and the energies;
- forward dynamics with ``pinocchio.constraintDynamics`` (proximal solver, Baumgarte
  correction) integrated by RK4.

Sign conventions. ``tau`` is conjugate to the actuated coordinates q = (q1, q2, q3): ``tau .
q_dot`` is the power the actuators deliver. An external wrench ``w = (f, m)`` is the load the
environment applies to the platform at the tool point o', force and moment in the fixed frame.
Pinocchio's 6D constraint Jacobian in the LOCAL frame of weld frame 1 is ``J_c = J_1 - Ad J_2``,
so a constraint force ``lambda`` (``M a + h = S^T tau + J_c^T lambda + J_tool^T w``) is the
wrench the platform applies to the end of limb i, at A_i in the axes of ``end_i``.

Limits. Methods that describe a pose (tree configuration, reduced inertia, energies) only
require the pose to be reachable; methods that describe a motion the robot executes
(:meth:`ClosedLoopModel.motion`, :meth:`ClosedLoopModel.inverse_dynamics`,
:meth:`ClosedLoopModel.reactions`, :meth:`ClosedLoopModel.simulate`) also enforce the actuator
and passive-joint limits of the parameter set.

Massless bodies. The U-joint crosses and ``end_i`` carry no inertia, so the tree mass matrix
is singular (rank 8 in the paper set) and ``constraintDynamics`` returns NaN on it. Forward
dynamics therefore runs on a copy of the tree in which a share :data:`END_INERTIA_SHARE` of the
platform's spatial inertia is moved onto each ``end_i``. Because the welds hold ``end_i``
rigidly on the platform, the closed chain has exactly the same inertia and gravity load: the
motion and the actuator forces are unchanged (only the split of the internal weld reactions
would change, and those are computed on the original model). No armature is added.

The methods reuse one ``pinocchio.Data`` per purpose, so a model is not safe to share between
threads.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.errors import ConvergenceError, InputError, ParameterError, WorkspaceError
from pru_upr.loader import load_pinocchio
from pru_upr.parameters import Geometry, Parameters

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Largest closure residual |log6| accepted from the constrained forward kinematics.
CLOSURE_TOLERANCE = 1e-12
#: Largest |J_c v| and |J_c a + gamma| accepted for a motion built from eta.
MOTION_TOLERANCE = 1e-10
#: Singular values of J_c below this fraction of the largest one count as zero.
RANK_TOLERANCE = 1e-9
#: Share of the platform's spatial inertia moved onto each ``end_i`` for forward dynamics.
END_INERTIA_SHARE = 0.1
#: Name of the tool frame (at o') and of the platform frame (at o).
TOOL_FRAME = "tool"
PLATFORM_FRAME = "platform"

#: Most RK4 steps one :meth:`ClosedLoopModel.simulate` call accepts by default (1000 s at 1 ms).
MAX_SIMULATION_STEPS = 1_000_000
#: Bytes kept per RK4 step (tree state, forces, residuals and the derived arrays; measured
#: with tracemalloc: about 660), and seconds per step on the README's machine (about 0.7 ms:
#: four constrained-dynamics solves): the estimate a refused simulation reports.
_BYTES_PER_STEP = 700.0
_SECONDS_PER_STEP = 7e-4


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------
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

    tau: Array
    tree_forces: Array
    power: Array


@dataclass(frozen=True)
class Reactions:
    """Minimum-norm loop-closure reactions of a motion.

    Attributes:
        tau: (N, 3) actuator forces (N).
        wrenches: (N, 2, 6) for welds 1 and 2, the wrench (force (N), moment (N m)) the platform
            applies to ``end_i`` at A_i, in the axes of ``end_i``; the limb applies the opposite.
        rotations: (N, 2, 3, 3) orientation of each weld frame in the fixed frame (columns are
            its axes), to express the wrenches there: ``R @ f``, ``R @ m``.
        residual: (N,) max |J_c^T lambda - (rnea - S^T tau - J_tool^T w)| (N, N m).
        weld_names: Names of the two welds.
    """

    tau: Array
    wrenches: Array
    rotations: Array
    residual: Array
    weld_names: tuple[str, ...]


@dataclass(frozen=True)
class Simulation:
    """Result of :meth:`ClosedLoopModel.simulate`, sampled at every step (K samples).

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


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------
def _readonly(*arrays: NDArray[Any]) -> None:
    for a in arrays:
        a.setflags(write=False)


def _one(a: Array, single: bool) -> Array:
    return a[0] if single else a


def eta_from_platform(R: Array, p: Array) -> Array:
    """Platform coordinates from the platform pose, R = Rx(-alpha) Ry(beta).

    With R = [[cb, 0, sb], [-sa sb, ca, sa cb], [-ca sb, -sa, ca cb]]:
    z = p_z, alpha = atan2(-R[2, 1], R[1, 1]), beta = atan2(R[0, 2], R[0, 0]).

    Args:
        R: (N, 3, 3) or (3, 3) orientation of the platform frame.
        p: (N, 3) or (3,) position of the platform centre o (m).

    Returns:
        (N, 3) or (3,) eta = (z, alpha, beta).
    """
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    return np.stack(
        [p[..., 2], np.arctan2(-R[..., 2, 1], R[..., 1, 1]), np.arctan2(R[..., 0, 2], R[..., 0, 0])], axis=-1
    )


def eta_dot_from_twist(eta: Array, omega: Array, v_o: Array) -> Array:
    """Rates of eta from the platform twist (omega, v_o) in the fixed frame.

    omega = (-alpha_dot, beta_dot ca, -beta_dot sa) and v_o,z = z_dot (conventions, section 1),
    so alpha_dot = -omega_x, beta_dot = omega_y ca - omega_z sa, z_dot = v_o,z.
    """
    a = eta[..., 1]
    ca, sa = np.cos(a), np.sin(a)
    return np.stack([v_o[..., 2], -omega[..., 0], omega[..., 1] * ca - omega[..., 2] * sa], axis=-1)


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------
class ClosedLoopModel:
    """The 2PRU-UPR in Pinocchio: the tree, its two 6D welds and the actuation.

    Args:
        params: The parameter set; :meth:`Parameters.paper` by default.

    Attributes:
        params: The parameter set.
        model: The Pinocchio tree (nq = nv = 12), gravity set from ``params.gravity``.
        constraint_models: The two weld ``RigidConstraintModel`` (6D, LOCAL).
        actuation: The :class:`~pru_upr.loader.Actuation` (q1, q2, q3).
        visual_model: Visual geometry.
        collision_model: Collision geometry.
        idx_q: (12,) configuration index of each joint of :data:`~pru_upr.kinematics.TREE_JOINT_NAMES`.
        idx_v: (12,) velocity index of each of them.

    Example:
        >>> from pru_upr.model import ClosedLoopModel
        >>> from pru_upr.trajectory import paper_helix
        >>> m = ClosedLoopModel()
        >>> h = paper_helix([0.3])
        >>> m.inverse_dynamics(h.eta[0], h.eta_dot[0], h.eta_ddot[0]).tau.round(4)
        array([-206.0428, -180.3019,   65.4383])
    """

    def __init__(self, params: Parameters | None = None) -> None:
        self.params = params if params is not None else Parameters.paper()
        if not isinstance(self.params, Parameters):
            raise ParameterError(
                f"params must be a pru_upr.Parameters, got {type(self.params).__name__}", field="params"
            )
        desc = load_pinocchio(self.params)
        self.model: pin.Model = desc.model
        self.model.gravity = pin.Motion(np.asarray(self.params.gravity, dtype=np.float64), np.zeros(3))
        self.constraint_models = list(desc.constraint_models)
        self.actuation = desc.actuation
        self.visual_model = desc.visual_model
        self.collision_model = desc.collision_model
        names = list(self.model.names)
        iq, iv = [], []
        for name in kin.TREE_JOINT_NAMES:
            if name not in names:
                raise ParameterError(f"the Pinocchio model has no joint {name!r}; joints: {names[1:]}", field=name)
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ParameterError(f"joint {name!r} must have one coordinate", field=name)
            iq.append(joint.idx_q)
            iv.append(joint.idx_v)
        self.idx_q = np.asarray(iq, dtype=np.intp)
        self.idx_v = np.asarray(iv, dtype=np.intp)
        _readonly(self.idx_q, self.idx_v)
        self._act_q = np.asarray(self.actuation.idx_q, dtype=np.intp)
        self._act_v = np.asarray(self.actuation.idx_v, dtype=np.intp)
        self._free_q = self.actuation.free_ids_q
        self._free_v = self.actuation.free_ids_v
        self._tool = self.model.getFrameId(TOOL_FRAME)
        self._platform = self.model.getFrameId(PLATFORM_FRAME)
        self._data = self.model.createData()
        self._cdatas = [cm.createData() for cm in self.constraint_models]
        self.weld_names = tuple(cm.name for cm in self.constraint_models)
        self.nc = sum(cm.residualSize() for cm in self.constraint_models)

    def __repr__(self) -> str:
        return f"ClosedLoopModel(params=<{self.params.name}>, nq={self.model.nq}, welds={self.weld_names})"

    @property
    def geometry(self) -> Geometry:
        """The parameter set's :class:`~pru_upr.parameters.Geometry`."""
        return self.params.geometry

    # Ordering ----------------------------------------------------------------------------------
    def _to_pinocchio(self, tree: Array, width: int) -> Array:
        """(N, 12) arrays in TREE_JOINT_NAMES order -> (N, width) in Pinocchio order."""
        out = np.zeros((tree.shape[0], width))
        out[:, self.idx_q if width == self.model.nq else self.idx_v] = tree
        return out

    def _tree_batch(self, x: ArrayLike, name: str, width: int) -> tuple[Array, bool]:
        return kin.as_batch(x, name, width=width)

    # Kinematics --------------------------------------------------------------------------------
    def tree_configuration(self, eta: ArrayLike) -> Array:
        """Tree configuration (N, nq) of platform poses, closed form (Pinocchio order).

        Args:
            eta: (3,) or (N, 3) poses (z, alpha, beta) in m and rad.

        Raises:
            InputError: Bad shape or non-finite values.
            WorkspaceError: A pose is out of reach.
        """
        e, single = kin.as_batch(eta, "eta")
        q = self._to_pinocchio(kin.joint_positions(self.geometry, e), self.model.nq)
        _readonly(q)
        return _one(q, single)

    def _placements(self, q: Array) -> list[tuple[pin.SE3, pin.SE3]]:
        """(oMc1, oMc2) of each weld after forwardKinematics on self._data."""
        d = self._data
        return [
            (d.oMi[cm.joint1_id] * cm.joint1_placement, d.oMi[cm.joint2_id] * cm.joint2_placement)
            for cm in self.constraint_models
        ]

    def _residual(self, q: Array) -> Array:
        pin.forwardKinematics(self.model, self._data, q)
        return np.concatenate([pin.log6(m1.actInv(m2)).vector for m1, m2 in self._placements(q)])

    def closure_residual(self, q_tree: ArrayLike) -> Array:
        """Closure residual (N, 12): log6(oMc1^-1 oMc2) of each weld, (linear, angular) per weld.

        Args:
            q_tree: (nq,) or (N, nq) tree configurations (Pinocchio order).

        Returns:
            (12,) or (N, 12): weld 1 rows 0-5, weld 2 rows 6-11 (m and rad); zero when closed.
        """
        q, single = self._tree_batch(q_tree, "q_tree", self.model.nq)
        r = np.empty((q.shape[0], self.nc))
        for k in range(q.shape[0]):
            r[k] = self._residual(q[k])
        _readonly(r)
        return _one(r, single)

    def _residual_and_jacobian(self, q: Array) -> tuple[Array, Array]:
        """Closure residual (12,) and its exact Jacobian d r / d q (12, nv).

        d log6(X)/dt = Jlog6(X) xi with X = c1Mc2 and xi = J_2 v - Ad(X^-1) J_1 v the twist of
        frame 2 relative to frame 1 in frame 2 (J_i the LOCAL Jacobians of the weld frames).
        """
        m, d = self.model, self._data
        pin.computeJointJacobians(m, d, q)
        r = np.empty(self.nc)
        jac = np.empty((self.nc, m.nv))
        row = 0
        for cm in self.constraint_models:
            c1 = d.oMi[cm.joint1_id] * cm.joint1_placement
            c2 = d.oMi[cm.joint2_id] * cm.joint2_placement
            X = c1.actInv(c2)
            J1 = cm.joint1_placement.toActionMatrixInverse() @ pin.getJointJacobian(
                m, d, cm.joint1_id, pin.ReferenceFrame.LOCAL
            )
            J2 = cm.joint2_placement.toActionMatrixInverse() @ pin.getJointJacobian(
                m, d, cm.joint2_id, pin.ReferenceFrame.LOCAL
            )
            r[row : row + 6] = pin.log6(X).vector
            jac[row : row + 6] = pin.Jlog6(X) @ (J2 - X.toActionMatrixInverse() @ J1)
            row += 6
        return r, jac

    def closure_jacobian(self, q_tree: ArrayLike) -> Array:
        """Exact Jacobian of :meth:`closure_residual`, (N, 12, nv) (frame Jacobians and Jlog6)."""
        q, single = self._tree_batch(q_tree, "q_tree", self.model.nq)
        out = np.empty((q.shape[0], self.nc, self.model.nv))
        for k in range(q.shape[0]):
            out[k] = self._residual_and_jacobian(q[k])[1]
        _readonly(out)
        return _one(out, single)

    def _default_guess(self, q_act: Array) -> Array:
        """Tree guesses (N, nq) from forward kinematics; the home pose where that fails."""
        try:
            eta = kin.forward_kinematics(self.geometry, q_act)
            return self._to_pinocchio(kin.joint_positions(self.geometry, eta), self.model.nq)
        except (ConvergenceError, WorkspaceError):
            pass
        guesses = np.empty((q_act.shape[0], self.model.nq))
        home = self.tree_configuration(self.home_pose())
        for k in range(q_act.shape[0]):
            try:
                guesses[k] = self.tree_configuration(kin.forward_kinematics(self.geometry, q_act[k]))
            except (ConvergenceError, WorkspaceError):
                guesses[k] = home
        return guesses

    def configuration_from_actuators(
        self,
        q_act: ArrayLike,
        guess: ArrayLike | None = None,
        *,
        tol: float = CLOSURE_TOLERANCE,
        max_iter: int = 100,
    ) -> Array:
        """Constrained forward kinematics: the tree configuration that closes both welds.

        Levenberg-Marquardt on the 12 closure residuals (log6 of each weld) over the 9 passive
        joints, with the exact Jacobian (:meth:`closure_jacobian`) and the actuated joints held
        at ``q_act``. The damping falls tenfold after a step that lowers |r| and rises tenfold
        after one that does not.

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
        qa, single = kin.as_batch(q_act, "q_act")
        n = qa.shape[0]
        if guess is None:
            q0 = self._default_guess(qa)
        else:
            q0, _ = self._tree_batch(guess, "guess", self.model.nq)
            if q0.shape[0] == 1 and n > 1:
                q0 = np.broadcast_to(q0, (n, self.model.nq))
            if q0.shape[0] != n:
                raise InputError(f"guess has {q0.shape[0]} samples but q_act has {n}", name="guess", shape=q0.shape)
        out = np.empty((n, self.model.nq))
        for k in range(n):
            out[k] = self._close(q0[k], qa[k], tol, max_iter, k if not single else None)
        _readonly(out)
        return _one(out, single)

    def _close(self, q0: Array, q_act: Array, tol: float, max_iter: int, index: int | None) -> Array:
        q = np.array(q0, dtype=np.float64)
        q[self._act_q] = q_act
        free = self._free_v
        r, jac = self._residual_and_jacobian(q)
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
            trial[self._free_q] += step
            r_t, jac_t = self._residual_and_jacobian(trial)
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

    # Velocity and acceleration -----------------------------------------------------------------
    def _constraint_jacobian(self, q: Array) -> Array:
        """Pinocchio's stacked constraint Jacobian (12, nv) at q (LOCAL, J_1 - Ad J_2)."""
        m, d = self.model, self._data
        pin.computeJointJacobians(m, d, q)
        for cm, cd in zip(self.constraint_models, self._cdatas, strict=True):
            cm.calc(m, d, cd)  # Pinocchio 4.1: getConstraintsJacobian no longer does this
        return pin.getConstraintsJacobian(m, d, self.constraint_models, self._cdatas)

    def _drift(self, q: Array, v: Array) -> Array:
        """Constraint acceleration drift gamma (12,): J_c a + gamma = d/dt (J_c v).

        With X = c1Mc2, nu_i and alpha_i the LOCAL twist and spatial acceleration (a = 0) of
        weld frame i, and xi = nu_2 - Ad(X^-1) nu_1: gamma = alpha_1 - Ad(X) (alpha_2 + xi x nu_2).
        On the closed manifold (xi = 0) this is the classical relative acceleration.
        """
        m, d = self.model, self._data
        pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
        out = np.empty(self.nc)
        row = 0
        for cm in self.constraint_models:
            p1, p2 = cm.joint1_placement, cm.joint2_placement
            X = (d.oMi[cm.joint1_id] * p1).actInv(d.oMi[cm.joint2_id] * p2)
            nu1, nu2 = p1.actInv(d.v[cm.joint1_id]), p2.actInv(d.v[cm.joint2_id])
            a1, a2 = p1.actInv(d.a[cm.joint1_id]), p2.actInv(d.a[cm.joint2_id])
            xi = nu2 - X.actInv(nu1)
            out[row : row + 6] = (a1 - X.act(a2 + xi.cross(nu2))).vector
            row += 6
        return out

    def constraint_jacobian(self, q_tree: ArrayLike) -> Array:
        """Pinocchio's constraint Jacobian J_c (N, 12, nv): weld velocity errors J_c v."""
        q, single = self._tree_batch(q_tree, "q_tree", self.model.nq)
        out = np.empty((q.shape[0], self.nc, self.model.nv))
        for k in range(q.shape[0]):
            out[k] = self._constraint_jacobian(q[k])
        _readonly(out)
        return _one(out, single)

    def constraint_drift(self, q_tree: ArrayLike, v_tree: ArrayLike) -> Array:
        """Constraint acceleration drift gamma (N, 12) with ``J_c a + gamma = d/dt (J_c v)``."""
        q, single = self._tree_batch(q_tree, "q_tree", self.model.nq)
        v, _ = self._tree_batch(v_tree, "v_tree", self.model.nv)
        if v.shape[0] != q.shape[0]:
            raise InputError(f"v_tree has {v.shape[0]} samples, q_tree {q.shape[0]}", name="v_tree", shape=v.shape)
        out = np.empty((q.shape[0], self.nc))
        for k in range(q.shape[0]):
            out[k] = self._drift(q[k], v[k])
        _readonly(out)
        return _one(out, single)

    def _pinocchio_motion(
        self, eta: Array, eta_dot: ArrayLike, eta_ddot: ArrayLike, limits: bool
    ) -> tuple[Array, Array, Array]:
        m = kin.joint_motion(self.geometry, eta, eta_dot, eta_ddot, self.params.limits if limits else None)
        nq, nv = self.model.nq, self.model.nv
        return self._to_pinocchio(m.q, nq), self._to_pinocchio(m.v, nv), self._to_pinocchio(m.a, nv)

    def motion(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike) -> TreeMotion:
        """Tree motion of a platform motion, checked against Pinocchio's closure kinematics.

        v = G eta_dot and a = G eta_ddot + G_dot eta_dot (exact, from
        :func:`pru_upr.kinematics.joint_motion`); the check evaluates |J_c v| and
        |J_c a + gamma| with Pinocchio's constraint Jacobian and the drift gamma of
        :meth:`constraint_drift`. Residuals above :data:`MOTION_TOLERANCE` are logged.

        Args:
            eta: (3,) or (N, 3) poses (m, rad).
            eta_dot: Rates, same shape (or (3,), broadcast).
            eta_ddot: Accelerations, same shape (or (3,), broadcast).

        Raises:
            InputError: Bad shapes.
            WorkspaceError: A pose is out of reach or outside the limits.
        """
        e, single = kin.as_batch(eta, "eta")
        q, v, a = self._pinocchio_motion(e, eta_dot, eta_ddot, limits=True)
        n = e.shape[0]
        rv, ra = np.empty(n), np.empty(n)
        for k in range(n):
            gamma = self._drift(q[k], v[k])
            Jc = self._constraint_jacobian(q[k])
            rv[k] = np.max(np.abs(Jc @ v[k]))
            ra[k] = np.max(np.abs(Jc @ a[k] + gamma))
        worst = max(float(rv.max()), float(ra.max()))
        if worst > MOTION_TOLERANCE:
            logger.warning("tree motion violates the closures by %.3g (tolerance %.1g)", worst, MOTION_TOLERANCE)
        _readonly(q, v, a, rv, ra)
        return TreeMotion(_one(q, single), _one(v, single), _one(a, single), _one(rv, single), _one(ra, single))

    # Mobility ----------------------------------------------------------------------------------
    def home_pose(self) -> Array:
        """A regular reference pose: alpha = beta = 0, z = half the shorter link length (3,)."""
        return np.array([0.5 * min(self.geometry.l1, self.geometry.l2), 0.0, 0.0])

    def mobility(self, eta: ArrayLike | None = None) -> Mobility:
        """Mobility count at one pose from the rank of Pinocchio's constraint Jacobian.

        The rank is the number of singular values of J_c above ``RANK_TOLERANCE`` times the
        largest; at a regular pose of the 2PRU-UPR it reads 12 dof / 12 rows / rank 9 /
        mobility 3 / 3 redundant rows.

        Args:
            eta: (3,) pose; :meth:`home_pose` by default.

        Raises:
            InputError: eta is not a single pose.
            WorkspaceError: The pose is out of reach.
        """
        e, single = kin.as_batch(self.home_pose() if eta is None else eta, "eta")
        if not single:
            raise InputError("mobility takes one pose of shape (3,)", name="eta", shape=e.shape)
        Jc = self._constraint_jacobian(np.ascontiguousarray(self.tree_configuration(e[0])))
        U, s, Vt = np.linalg.svd(Jc)
        threshold = RANK_TOLERANCE * float(s[0])
        rank = int(np.sum(s > threshold))
        rows, dof = Jc.shape
        basis = Vt[rank:].T.copy()
        wrenches = U[:, rank:].T.copy()
        _readonly(s, basis, wrenches)
        return Mobility(
            eta=np.array(e[0]),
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

    # Dynamics ----------------------------------------------------------------------------------
    def _wrench(self, wrench: ArrayLike | None, n: int) -> Array | None:
        if wrench is None:
            return None
        w, _ = kin.as_batch(wrench, "wrench", width=6)
        if w.shape[0] == 1 and n > 1:
            w = np.broadcast_to(w, (n, 6))
        if w.shape[0] != n:
            raise InputError(f"wrench has {w.shape[0]} samples but eta has {n}", name="wrench", shape=w.shape)
        return w

    def _tree_forces(self, q: Array, v: Array, a: Array, w: Array | None) -> Array:
        """rnea(q, v, a) - J_tool^T w per sample (N, nv); the only Python loop over samples."""
        m, d = self.model, self._data
        n = q.shape[0]
        out = np.empty((n, m.nv))
        rnea = pin.rnea
        if w is None:
            for k in range(n):
                out[k] = rnea(m, d, q[k], v[k], a[k])
            return out
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for k in range(n):
            out[k] = rnea(m, d, q[k], v[k], a[k])
            # rows (linear; angular) pair with (force; moment) of the load at o'
            out[k] -= pin.computeFrameJacobian(m, d, q[k], self._tool, lwa).T @ w[k]
        return out

    def _solve_tau(
        self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, wrench: ArrayLike | None
    ) -> tuple[Array, Array, Array, Array, Array, Array, bool]:
        e, single = kin.as_batch(eta, "eta")
        nq, nv = self.model.nq, self.model.nv
        fast = kin.compiled_tree_motion(self.geometry, self.params.limits, e, eta_dot, eta_ddot)
        if fast is not None:  # the compiled closed form: a few us a sample instead of ~1 ms a call
            qt, vt, at, Gt, Jd_inv = fast
            q, v, a = self._to_pinocchio(qt, nq), self._to_pinocchio(vt, nv), self._to_pinocchio(at, nv)
            G = self._to_pinocchio_rows(Gt)
        else:  # numpy, which raises at the first bad sample
            with np.errstate(over="ignore", invalid="ignore"):
                q, v, a = self._pinocchio_motion(e, eta_dot, eta_ddot, limits=True)
            G = self._to_pinocchio_rows(kin.tree_jacobian(self.geometry, e))
            Jd = kin.require_regular(self.geometry, e, self.params.limits.actuator_condition)
            Jd_inv = kin.inverse_and_condition(Jd)[0]
        w = self._wrench(wrench, e.shape[0])
        with np.errstate(over="ignore", invalid="ignore"):
            f = self._tree_forces(q, v, a, w)
            gen = np.einsum("nij,ni->nj", G, f)  # G^T f
            tau = np.einsum("nji,nj->ni", Jd_inv, gen)  # J_d^-T G^T f
        if not np.isfinite(tau).all():
            inputs = {"eta_dot": kin.as_batch(eta_dot, "eta_dot")[0], "eta_ddot": kin.as_batch(eta_ddot, "eta_ddot")[0]}
            if w is not None:
                inputs["wrench"] = w
            kin.require_finite(tau, "actuator forces", inputs)
        return tau, f, q, v, a, G, single

    def _to_pinocchio_rows(self, G: Array) -> Array:
        out = np.zeros((G.shape[0], self.model.nv, G.shape[2]))
        out[:, self.idx_v, :] = G
        return out

    def inverse_dynamics(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        wrench: ArrayLike | None = None,
    ) -> InverseDynamics:
        """Actuator forces of a platform motion: RNEA projected through G (eqs. 43-47 restated).

        ``J_d^T tau = G^T (rnea(q, v, a) - J_tool^T w)`` with q, v = G eta_dot,
        a = G eta_ddot + G_dot eta_dot the exact tree motion, J_d = dq/deta and J_tool the
        LOCAL_WORLD_ALIGNED Jacobian of the tool frame. G spans the velocities that respect
        the closures, so the unknown weld reactions drop out.

        Args:
            eta: (3,) or (N, 3) poses (m, rad).
            eta_dot: Rates, same shape (or (3,) broadcast).
            eta_ddot: Accelerations, same shape.
            wrench: Optional load (force (N), moment (N m)) that the environment applies to the
                platform at the tool point o', in the fixed frame; (6,) or (N, 6).

        Returns:
            :class:`InverseDynamics` with ``tau`` of shape (3,) or (N, 3).

        Raises:
            InputError: Bad shapes or non-finite values.
            WorkspaceError: A pose is out of reach or outside the limits.
            SingularityError: J_d is singular at a pose.
        """
        tau, f, _, v, _, _, single = self._solve_tau(eta, eta_dot, eta_ddot, wrench)
        power = np.einsum("ni,ni->n", tau, v[:, self._act_v])
        _readonly(tau, f, power)
        return InverseDynamics(_one(tau, single), _one(f, single), _one(power, single))

    def reactions(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        wrench: ArrayLike | None = None,
    ) -> Reactions:
        """Actuator forces and the minimum-norm weld reactions of a motion.

        lambda is the minimum-norm solution of ``J_c^T lambda = rnea - S^T tau - J_tool^T w``
        (J_c has rank 9 of 12: three internal wrench directions are not determined by a
        rigid model, and the minimum-norm choice has no component along them; see
        :meth:`mobility`). Arguments and errors as :meth:`inverse_dynamics`.
        """
        tau, f, q, _, _, _, single = self._solve_tau(eta, eta_dot, eta_ddot, wrench)
        n = q.shape[0]
        rhs = f.copy()
        rhs[:, self._act_v] -= tau
        JcT = np.empty((n, self.model.nv, self.nc))
        rot = np.empty((n, len(self.constraint_models), 3, 3))
        for k in range(n):
            JcT[k] = self._constraint_jacobian(q[k]).T
            for i, cd in enumerate(self._cdatas):
                rot[k, i] = cd.oMc1.rotation
        lam = np.einsum("nij,nj->ni", np.linalg.pinv(JcT, rcond=RANK_TOLERANCE), rhs)
        res = np.max(np.abs(np.einsum("nij,nj->ni", JcT, lam) - rhs), axis=1)
        wrenches = lam.reshape(n, len(self.constraint_models), 6)
        _readonly(tau, wrenches, rot, res)
        return Reactions(
            _one(tau, single), _one(wrenches, single), _one(rot, single), _one(res, single), self.weld_names
        )

    def reduced_inertia(self, eta: ArrayLike) -> Array:
        """Reduced inertia in eta, M_eta = G^T M_tree G (N, 3, 3), via ``pinocchio.crba``.

        The closed chain's kinetic energy is ``eta_dot . M_eta eta_dot / 2`` (section 6).

        Raises:
            WorkspaceError: A pose is out of reach.
        """
        e, single = kin.as_batch(eta, "eta")
        G = self._to_pinocchio_rows(kin.tree_jacobian(self.geometry, e))
        q = self._to_pinocchio(kin.joint_positions(self.geometry, e), self.model.nq)
        M = np.empty((e.shape[0], self.model.nv, self.model.nv))
        for k in range(e.shape[0]):
            M[k] = pin.crba(self.model, self._data, q[k])
        M = np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2)  # whatever triangle crba filled
        out = np.einsum("nki,nkl,nlj->nij", G, M, G)
        _readonly(out)
        return _one(out, single)

    def tree_energy(self, q_tree: ArrayLike, v_tree: ArrayLike) -> tuple[Array, Array]:
        """Kinetic and potential energy (J) of tree states: ((N,), (N,)).

        The potential energy is ``-sum m_i g . c_i`` (zero at the base origin).
        """
        q, single = self._tree_batch(q_tree, "q_tree", self.model.nq)
        v, _ = self._tree_batch(v_tree, "v_tree", self.model.nv)
        if v.shape[0] != q.shape[0]:
            raise InputError(f"v_tree has {v.shape[0]} samples, q_tree {q.shape[0]}", name="v_tree", shape=v.shape)
        T, V = np.empty(q.shape[0]), np.empty(q.shape[0])
        for k in range(q.shape[0]):
            T[k] = pin.computeKineticEnergy(self.model, self._data, q[k], v[k])
            V[k] = pin.computePotentialEnergy(self.model, self._data, q[k])
        _readonly(T, V)
        return _one(T, single), _one(V, single)

    def kinetic_energy(self, eta: ArrayLike, eta_dot: ArrayLike) -> Array:
        """Kinetic energy (J) of the closed chain moving at eta_dot, (N,) or ()."""
        e, single = kin.as_batch(eta, "eta")
        q, v, _ = self._pinocchio_motion(e, eta_dot, np.zeros(3), limits=False)
        return _one(self.tree_energy(q, v)[0], single)

    def potential_energy(self, eta: ArrayLike) -> Array:
        """Potential energy (J) in the parameter set's gravity, (N,) or ()."""
        e, single = kin.as_batch(eta, "eta")
        q = self.tree_configuration(e)
        return _one(self.tree_energy(q, np.zeros_like(q))[1], single)

    # Forward dynamics --------------------------------------------------------------------------
    def simulation_model(self) -> pin.Model:
        """The tree used for forward dynamics: the platform's inertia shared onto ``end_i``.

        A share :data:`END_INERTIA_SHARE` of the platform body's spatial inertia is moved onto
        the parent joint of each weld's frame 1 (``end_1``, ``end_2``), expressed there through
        the weld placement; the platform keeps the rest. Mass, centroid and rotational
        inertia of the rigid platform-plus-ends are unchanged whenever the welds hold, so the
        closed chain's dynamics are exactly those of :attr:`model`; the tree mass matrix
        becomes positive definite.

        Raises:
            ParameterError: The platform is massless, so there is nothing to share and the
                tree mass matrix stays singular.
        """
        m = self.model.copy()
        j2 = {cm.joint2_id for cm in self.constraint_models}
        if len(j2) != 1:
            raise ParameterError("the welds must all close onto one body (the platform)", field="welds")
        jp = j2.pop()
        Ip = self.model.inertias[jp]
        if Ip.mass <= 0.0:
            raise ParameterError(
                "the platform is massless: the tree mass matrix is singular and constraintDynamics "
                "cannot run; give the platform a mass",
                field="bodies.platform.mass",
                value=Ip.mass,
            )
        f = END_INERTIA_SHARE
        share = pin.Inertia(f * Ip.mass, Ip.lever, f * Ip.inertia)
        for cm in self.constraint_models:
            X = cm.joint1_placement * cm.joint2_placement.inverse()  # joint2 frame seen from joint1
            m.inertias[cm.joint1_id] = m.inertias[cm.joint1_id] + X.act(share)
        keep = 1.0 - f * len(self.constraint_models)
        m.inertias[jp] = pin.Inertia(keep * Ip.mass, Ip.lever, keep * Ip.inertia)
        return m

    def simulate(
        self,
        eta0: ArrayLike,
        eta_dot0: ArrayLike | None = None,
        *,
        duration: float,
        dt: float = 1e-3,
        tau: Callable[[float], ArrayLike] | ArrayLike | None = None,
        controller: Callable[[float, Array, Array], ArrayLike] | None = None,
        mu: float = 1e-5,
        iterations: int = 20,
        baumgarte: tuple[float, float] = (400.0, 40.0),
        stop_at_limits: bool = True,
        max_steps: int = MAX_SIMULATION_STEPS,
    ) -> Simulation:
        """Forward dynamics of the closed chain, ``pinocchio.constraintDynamics`` and RK4.

        Each RK4 stage solves the proximal KKT system of the tree with both welds (mu, a fixed
        number of iterations; the three redundant rows make mu = 0 fail) and a Baumgarte
        correction ``J_c a + gamma = -Kp e - Kd e_dot`` that only acts on drift. The tree is
        :meth:`simulation_model` (exactly equivalent, positive-definite mass matrix).

        Args:
            eta0: (3,) initial pose (m, rad).
            eta_dot0: (3,) initial rates; zero by default. The tree starts exactly closed.
            duration: Simulated time (s).
            dt: RK4 step (s), at most 1e-3.
            tau: Actuator forces (N): a function ``tau(t) -> (3,)`` evaluated at every stage
                time, or a constant (3,) array; zero by default.
            controller: Instead of ``tau``, a feedback law ``controller(t, eta, eta_dot) ->
                (3,)`` evaluated at every stage on the state recovered from the platform pose.
            mu: Proximal parameter of the KKT solve (1e-6 .. 1e-3).
            iterations: Proximal iterations per solve (10 .. 20).
            baumgarte: (Kp, Kd) gains of the closure correction (1/s^2, 1/s).
            stop_at_limits: Stop when the pose leaves the workspace or the limits.
            max_steps: Most RK4 steps (``duration / dt``) accepted; more are refused up front
                with an estimate of the memory and time they would take.

        Ctrl-C (KeyboardInterrupt) during the integration ends it: the samples computed so far
        are returned, with ``stop_reason`` saying so.

        Returns:
            A :class:`Simulation`.

        Raises:
            InputError: Bad shapes, both ``tau`` and ``controller``, or settings out of range.
            WorkspaceError: The initial pose is out of reach or outside the limits.
            ParameterError: The tree mass matrix cannot be made positive definite.
        """
        e0, single = kin.as_batch(eta0, "eta0")
        if not single:
            raise InputError("simulate takes one initial pose of shape (3,)", name="eta0", shape=e0.shape)
        ed0 = np.zeros(3)
        if eta_dot0 is not None:
            ed, one = kin.as_batch(eta_dot0, "eta_dot0")
            if not one:
                raise InputError("eta_dot0 must have shape (3,)", name="eta_dot0", shape=ed.shape)
            ed0 = ed[0]
        self._check_settings(duration, dt, mu, iterations, baumgarte)
        _check_budget(duration, dt, max_steps, self.model.nq + self.model.nv)
        if tau is not None and controller is not None:
            raise InputError("give either tau or controller, not both", name="controller")
        force = self._forcing(tau, controller)
        q0, v0, _ = self._pinocchio_motion(e0, ed0, np.zeros(3), limits=stop_at_limits)
        return _Integrator(self, force, controller is not None, mu, iterations, baumgarte).run(
            q0[0], v0[0], duration, dt, stop_at_limits
        )

    @staticmethod
    def _check_settings(duration: float, dt: float, mu: float, iterations: int, baumgarte: tuple[float, float]) -> None:
        for name, value in (("duration", duration), ("dt", dt), ("mu", mu), ("iterations", iterations)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
                raise InputError(f"{name} must be a number, got {value!r}", name=name)
        try:
            kp, kd = (float(x) for x in baumgarte)
        except (TypeError, ValueError) as exc:
            raise InputError(f"baumgarte must be two gains (Kp, Kd), got {baumgarte!r}", name="baumgarte") from exc
        if not math.isfinite(duration):
            raise InputError(f"duration must be a finite time in s, got {duration}", name="duration")
        if not duration > 0:
            raise InputError(f"duration must be > 0 s, got {duration}", name="duration")
        if not (0 < dt <= 1e-3):
            raise InputError(f"dt must be in (0, 1e-3] s, got {dt}", name="dt")
        if not (1e-9 <= mu <= 1e-1):
            raise InputError(f"mu must be in [1e-9, 1e-1] (1e-6 .. 1e-3 advised), got {mu}", name="mu")
        if not (1 <= int(iterations) <= 1000):
            raise InputError(f"iterations must be in [1, 1000], got {iterations}", name="iterations")
        if not (kp >= 0 and kd >= 0 and math.isfinite(kp) and math.isfinite(kd)):
            raise InputError(f"baumgarte gains must be finite and >= 0, got {baumgarte}", name="baumgarte")

    @staticmethod
    def _forcing(
        tau: Callable[[float], ArrayLike] | ArrayLike | None,
        controller: Callable[[float, Array, Array], ArrayLike] | None,
    ) -> Callable[..., Array]:
        def checked(value: ArrayLike, t: float) -> Array:
            try:
                out = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InputError(
                    f"actuator forces at t = {t:.6g} s must be 3 finite numbers, got {value!r:.80}", name="tau"
                ) from exc
            if out.shape != (3,) or not np.isfinite(out).all():
                raise InputError(
                    f"actuator forces at t = {t:.6g} s must be 3 finite numbers, got {value!r}",
                    name="tau",
                    shape=out.shape,
                )
            return out

        if controller is not None:
            if not callable(controller):
                raise InputError("controller must be callable(t, eta, eta_dot) -> (3,)", name="controller")
            return lambda t, eta, eta_dot: checked(controller(t, eta, eta_dot), t)
        if tau is None:
            zero = np.zeros(3)
            return lambda t, *_: zero
        if callable(tau):
            return lambda t, *_: checked(tau(t), t)
        const = checked(tau, 0.0)
        return lambda t, *_: const


def _check_budget(duration: float, dt: float, max_steps: int, width: int) -> int:
    """Number of RK4 steps, or InputError (with the estimate) when above ``max_steps``."""
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise InputError(f"max_steps must be a whole number >= 1, got {max_steps!r}", name="max_steps")
    steps = duration / dt
    if steps > max_steps:
        mem = steps * _BYTES_PER_STEP
        secs = steps * _SECONDS_PER_STEP
        raise InputError(
            f"simulate(duration={duration:g} s, dt={dt:g} s) needs {steps:.3g} RK4 steps, above the budget "
            f"max_steps = {max_steps:,}: about {_human_bytes(mem)} of memory and {_human_seconds(secs)} "
            "at ~0.7 ms a step; simulate a shorter span (open-loop runs diverge within ~0.5 s anyway), "
            "or raise max_steps",
            name="duration",
        )
    return math.ceil(steps - 1e-9)


def _human_bytes(x: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if x < 1000 or unit == "PB":
            return f"{x:.3g} {unit}"
        x /= 1000
    return f"{x:.3g} PB"  # pragma: no cover


def _human_seconds(x: float) -> str:
    for unit, size in (("years", 3.15576e7), ("days", 86400.0), ("hours", 3600.0), ("min", 60.0)):
        if x >= size:
            return f"{x / size:.3g} {unit}"
    return f"{x:.3g} s"


class _Integrator:
    """RK4 on the tree state (q, v) with constraintDynamics accelerations (one per simulate call)."""

    def __init__(
        self,
        owner: ClosedLoopModel,
        force: Callable[..., Array],
        feedback: bool,
        mu: float,
        iterations: int,
        baumgarte: tuple[float, float],
    ) -> None:
        self.owner = owner
        self.force = force
        self.feedback = feedback
        self.model = owner.simulation_model()
        # Fresh constraint models and datas: changing the corrector of shared ones and reusing
        # datas across constraint sets corrupts Pinocchio's memory.
        self.cms = pin.StdVec_RigidConstraintModel()
        for cm in owner.constraint_models:
            new = pin.RigidConstraintModel(
                cm.type,
                self.model,
                cm.joint1_id,
                cm.joint1_placement,
                cm.joint2_id,
                cm.joint2_placement,
                cm.reference_frame,
            )
            new.name = cm.name
            new.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(*map(float, baumgarte)))
            self.cms.append(new)
        self.cds = pin.StdVec_RigidConstraintData([cm.createData() for cm in self.cms])
        self.data = self.model.createData()  # used only by constraintDynamics
        self.kin_data = self.model.createData()  # platform pose for feedback
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-14, mu, int(iterations))
        self.tau_tree = np.zeros(self.model.nv)
        self._check_mass(owner.tree_configuration(owner.home_pose()))

    def _check_mass(self, q: Array) -> None:
        M = pin.crba(self.model, self.model.createData(), q)
        M = np.triu(M) + np.triu(M, 1).T
        lo = float(np.linalg.eigvalsh(M)[0])
        if not lo > 0.0:
            raise ParameterError(
                f"the tree mass matrix of the simulation model is not positive definite (smallest "
                f"eigenvalue {lo:.3g}); some joint moves no mass",
                field="bodies",
                value=lo,
            )

    def state_eta(self, q: Array, v: Array) -> tuple[Array, Array]:
        m, d = self.model, self.kin_data
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacement(m, d, self.owner._platform)
        oMp = d.oMf[self.owner._platform]
        eta = eta_from_platform(oMp.rotation, oMp.translation)
        tw = pin.getFrameVelocity(m, d, self.owner._platform, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return eta, eta_dot_from_twist(eta, tw.angular, tw.linear)

    def tau_at(self, t: float, q: Array, v: Array) -> Array:
        if self.feedback:
            eta, eta_dot = self.state_eta(q, v)
            return self.force(t, eta, eta_dot)
        return self.force(t)

    def accel(self, t: float, q: Array, v: Array) -> tuple[Array, Array]:
        tau = self.tau_at(t, q, v)
        self.tau_tree[self.owner._act_v] = tau
        a = pin.constraintDynamics(self.model, self.data, q, v, self.tau_tree, self.cms, self.cds, self.prox)
        return np.array(a), tau

    def run(self, q0: Array, v0: Array, duration: float, dt: float, stop_at_limits: bool) -> Simulation:
        steps = math.ceil(duration / dt - 1e-9)
        nq, nv = self.model.nq, self.model.nv
        Q = np.empty((steps + 1, nq))
        V = np.empty((steps + 1, nv))
        TAU = np.empty((steps + 1, 3))
        ACC = np.empty(steps)
        T: Array = dt * np.arange(steps + 1, dtype=np.float64)
        q, v = np.array(q0), np.array(v0)
        Q[0], V[0] = q, v
        reason = ""
        last = 0  # index of the last valid sample
        for k in range(steps):
            try:
                q, v, reason = self._step(k, T, q, v, dt, Q, V, TAU, ACC, stop_at_limits)
            except KeyboardInterrupt:
                reason = f"interrupted (KeyboardInterrupt) at t = {T[k]:.6g} s"
            if reason:
                break
            last = k + 1
        if reason:
            logger.warning("simulation stopped early after %d of %d steps: %s", last, steps, reason)
        return self._finish(Q, V, T, TAU, ACC, last, reason, dt)

    def _step(
        self, k: int, T: Array, q: Array, v: Array, dt: float, Q: Array, V: Array, TAU: Array, ACC: Array,
        stop_at_limits: bool,
    ) -> tuple[Array, Array, str]:
        """One RK4 step from sample k; stores sample k + 1 and returns (q, v, stop reason or "")."""
        owner = self.owner
        t = T[k]
        a1, tau1 = self.accel(t, q, v)
        TAU[k] = tau1
        Jc = owner._constraint_jacobian(q)
        ACC[k] = np.max(np.abs(Jc @ a1 + owner._drift(q, v)))
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2, _ = self.accel(t + 0.5 * dt, q2, v2)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3, _ = self.accel(t + 0.5 * dt, q3, v3)
        q4, v4 = q + dt * v3, v + dt * a3
        a4, _ = self.accel(t + dt, q4, v4)
        q = q + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return q, v, f"non-finite state at t = {T[k + 1]:.6g} s (the KKT solve failed)"
        if stop_at_limits:
            eta, _ = self.state_eta(q, v)
            err = kin.first_violation(owner.geometry, eta[None, :], owner.params.limits)
            if err is not None:
                return q, v, f"stopped before t = {T[k + 1]:.6g} s: {err}"
        Q[k + 1], V[k + 1] = q, v
        return q, v, ""

    def _finish(
        self, Q: Array, V: Array, T: Array, TAU: Array, ACC: Array, last: int, reason: str, dt: float
    ) -> Simulation:
        """The :class:`Simulation` of samples 0 .. last."""
        owner = self.owner
        K = last + 1
        Q, V, T, ACC = Q[:K], V[:K], T[:K], ACC[:last]
        TAU[last] = self.tau_at(float(T[last]), Q[last], V[last])  # the integrator never needed these
        TAU = TAU[:K]
        eta = np.empty((K, 3))
        eta_dot = np.empty((K, 3))
        tool = np.empty((K, 3))
        cpos, cvel = np.empty(K), np.empty(K)
        for i in range(K):
            eta[i], eta_dot[i] = self.state_eta(Q[i], V[i])
            pin.updateFramePlacement(self.model, self.kin_data, owner._tool)
            tool[i] = self.kin_data.oMf[owner._tool].translation
            cpos[i] = np.max(np.abs(owner._residual(Q[i])))
            cvel[i] = np.max(np.abs(owner._constraint_jacobian(Q[i]) @ V[i]))
        c = np.ascontiguousarray
        sim = Simulation(
            t=c(T), eta=c(eta), eta_dot=c(eta_dot), q=c(Q[:, owner._act_q]), q_dot=c(V[:, owner._act_v]), tau=c(TAU),
            tool=c(tool), q_tree=c(Q), v_tree=c(V), closure_position=c(cpos), closure_velocity=c(cvel),
            constraint_acceleration=c(ACC), stop_reason=reason, dt=dt,
        )  # fmt: skip
        _readonly(sim.t, sim.eta, sim.eta_dot, sim.q, sim.q_dot, sim.tau, sim.tool, sim.q_tree, sim.v_tree,
                  sim.closure_position, sim.closure_velocity, sim.constraint_acceleration)  # fmt: skip
        return sim
