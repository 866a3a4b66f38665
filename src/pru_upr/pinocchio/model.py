"""The closed-loop Pinocchio model of the 2PRU-UPR: kinematic tree, two 6D welds, index maps.

The robot is loaded by :func:`pru_upr.pinocchio.loader.load_pinocchio` as a tree of 12 one-dof
joints (limbs 1 and 2 end in the massless bodies ``end_1`` and ``end_2``; limb 3 carries the
platform) and two ``RigidConstraintModel`` welds, ``end_1 == platform_a1`` and
``end_2 == platform_a2`` (:mod:`pru_upr.topology`). :class:`ClosedLoopModel` holds them, maps the
package's tree order (:data:`~pru_upr.topology.TREE_JOINT_NAMES`) to Pinocchio's, checks the
inputs of its public methods once, and hands checked arrays to the modules that do the work:

- :mod:`pru_upr.pinocchio.closures`: closure residual and Jacobians, the constrained forward
  kinematics from the actuated coordinates, constraint Jacobian and drift, tree motion, mobility;
- :mod:`pru_upr.pinocchio.dynamics`: inverse dynamics by RNEA projected through the closures,
  the minimum-norm weld reactions, the reduced inertia and the energies;
- :mod:`pru_upr.pinocchio.simulate`: forward dynamics (``constraintDynamics`` and RK4).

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

The methods reuse one ``pinocchio.Data`` (:attr:`ClosedLoopModel.data`), so a model is not safe
to share between threads.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr import topology as T
from pru_upr.errors import InputError, ParameterError
from pru_upr.parameters import Geometry, Parameters
from pru_upr.pinocchio import closures, dynamics, simulate
from pru_upr.pinocchio.loader import load_pinocchio
from pru_upr.pinocchio.model_closures import ClosureMethods
from pru_upr.pinocchio.model_closures import one as _one
from pru_upr.pinocchio.model_closures import readonly as _readonly
from pru_upr.results import MOTION_TOLERANCE, InverseDynamics, Mobility, Reactions, Simulation, TreeMotion

Array = NDArray[np.float64]

#: Name of the tool frame (at o') and of the platform frame (at o).
TOOL_FRAME = T.TOOL_FRAME
PLATFORM_FRAME = T.PLATFORM_FRAME
CLOSURE_TOLERANCE = closures.CLOSURE_TOLERANCE
RANK_TOLERANCE = closures.RANK_TOLERANCE
END_INERTIA_SHARE = simulate.END_INERTIA_SHARE

__all__ = [
    "CLOSURE_TOLERANCE",
    "END_INERTIA_SHARE",
    "MOTION_TOLERANCE",
    "PLATFORM_FRAME",
    "RANK_TOLERANCE",
    "TOOL_FRAME",
    "ClosedLoopModel",
    "InverseDynamics",
    "Mobility",
    "Reactions",
    "Simulation",
    "TreeMotion",
]


class ClosedLoopModel(ClosureMethods):
    """The 2PRU-UPR in Pinocchio: the tree, its two 6D welds and the actuation.

    Args:
        params: The parameter set; :meth:`Parameters.paper` by default.

    Attributes:
        params: The parameter set.
        model: The Pinocchio tree (nq = nv = 12), gravity set from ``params.gravity``.
        data: The ``pinocchio.Data`` the computations reuse (not thread-safe).
        constraint_models: The two weld ``RigidConstraintModel`` (6D, LOCAL).
        constraint_datas: Their datas.
        actuation: The :class:`~pru_upr.pinocchio.loader.Actuation` (q1, q2, q3).
        visual_model: Visual geometry.
        collision_model: Collision geometry.
        idx_q: (12,) configuration index of each joint of :data:`~pru_upr.topology.TREE_JOINT_NAMES`.
        idx_v: (12,) velocity index of each of them.
        act_q, act_v: (3,) configuration and velocity indices of q1, q2, q3.
        free_q, free_v: Those of the passive joints.
        tool_frame, platform_frame: Frame ids of the tool point o' and of the platform centre o.
        weld_names: Names of the welds (:data:`~pru_upr.topology.WELD_NAMES` for the packaged robot).
        nc: Rows of the stacked closure constraints (12).

    Example:
        >>> from pru_upr.pinocchio import ClosedLoopModel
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
        self.idx_q, self.idx_v = self._joint_indices(T.TREE_JOINT_NAMES)
        self.act_q = np.asarray(self.actuation.idx_q, dtype=np.intp)
        self.act_v = np.asarray(self.actuation.idx_v, dtype=np.intp)
        self.free_q = self.actuation.free_ids_q
        self.free_v = self.actuation.free_ids_v
        _readonly(self.idx_q, self.idx_v, self.act_q, self.act_v, self.free_q, self.free_v)
        self.tool_frame = self.model.getFrameId(T.TOOL_FRAME)
        self.platform_frame = self.model.getFrameId(T.PLATFORM_FRAME)
        self.data = self.model.createData()
        self.constraint_datas = [cm.createData() for cm in self.constraint_models]
        self.weld_names = tuple(cm.name for cm in self.constraint_models)
        self.nc = sum(cm.residualSize() for cm in self.constraint_models)

    def _joint_indices(self, names: tuple[str, ...]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Configuration and velocity indices of one-dof joints matched by name."""
        known = list(self.model.names)
        iq, iv = [], []
        for name in names:
            if name not in known:
                raise ParameterError(f"the Pinocchio model has no joint {name!r}; joints: {known[1:]}", field=name)
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ParameterError(f"joint {name!r} must have one coordinate", field=name)
            iq.append(joint.idx_q)
            iv.append(joint.idx_v)
        return np.asarray(iq, dtype=np.intp), np.asarray(iv, dtype=np.intp)

    def __repr__(self) -> str:
        return f"ClosedLoopModel(params=<{self.params.name}>, nq={self.model.nq}, welds={self.weld_names})"

    @property
    def geometry(self) -> Geometry:
        """The parameter set's :class:`~pru_upr.parameters.Geometry`."""
        return self.params.geometry

    # Conversions --------------------------------------------------------------------------------
    def to_pinocchio(self, tree: Array, width: int) -> Array:
        """(N, 12) arrays in TREE_JOINT_NAMES order -> (N, width) in Pinocchio order (q if width == nq, else v)."""
        out = np.zeros((tree.shape[0], width))
        out[:, self.idx_q if width == self.model.nq else self.idx_v] = tree
        return out

    def rows_to_pinocchio(self, G: Array) -> Array:
        """(N, 12, k) arrays with rows in TREE_JOINT_NAMES order -> (N, nv, k) in Pinocchio's velocity order."""
        out = np.zeros((G.shape[0], self.model.nv, G.shape[2]))
        out[:, self.idx_v, :] = G
        return out

    def tree_motion(self, eta: Array, eta_dot: Array, eta_ddot: Array) -> tuple[Array, Array, Array]:
        """Tree (q, v, a) in Pinocchio order of checked (N, 3) arrays (:func:`pru_upr.kinematics.check_batch`)."""
        m = kin.joint_motion_batch(self.geometry, eta, eta_dot, eta_ddot)
        nq, nv = self.model.nq, self.model.nv
        return self.to_pinocchio(m.q, nq), self.to_pinocchio(m.v, nv), self.to_pinocchio(m.a, nv)

    def check_motion(
        self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, *, limits: bool = True
    ) -> tuple[Array, Array, Array, bool]:
        """The boundary check of a motion: poses (within the limits when ``limits``), rates, accelerations.

        Returns:
            Read-only (N, 3) eta, eta_dot, eta_ddot, and whether a single pose was given.
        """
        e, single = kin.check_batch(self.geometry, eta, self.params.limits if limits else None)
        return e, kin.matching(eta_dot, e, "eta_dot"), kin.matching(eta_ddot, e, "eta_ddot"), single

    def check_wrench(self, wrench: ArrayLike | None, n: int) -> Array | None:
        """The boundary check of an external load: None, or (N, 6) (one row is broadcast)."""
        if wrench is None:
            return None
        w, _ = kin.as_batch(wrench, "wrench", width=6)
        if w.shape[0] == 1 and n > 1:
            w = np.broadcast_to(w, (n, 6))
        if w.shape[0] != n:
            raise InputError(f"wrench has {w.shape[0]} samples but eta has {n}", name="wrench", shape=w.shape)
        return w

    def check_tree(self, x: ArrayLike, name: str, width: int) -> tuple[Array, bool]:
        """Tree configurations or velocities (width,) or (N, width), Pinocchio order."""
        return kin.as_batch(x, name, width=width)

    def _tree_pair(self, q_tree: ArrayLike, v_tree: ArrayLike) -> tuple[Array, Array, bool]:
        q, single = self.check_tree(q_tree, "q_tree", self.model.nq)
        v, _ = self.check_tree(v_tree, "v_tree", self.model.nv)
        if v.shape[0] != q.shape[0]:
            raise InputError(f"v_tree has {v.shape[0]} samples, q_tree {q.shape[0]}", name="v_tree", shape=v.shape)
        return q, v, single

    # Kinematics ---------------------------------------------------------------------------------
    def home_pose(self) -> Array:
        """A regular reference pose: alpha = beta = 0, z = half the shorter link length (3,)."""
        return np.array([0.5 * min(self.geometry.l1, self.geometry.l2), 0.0, 0.0])

    def tree_configuration(self, eta: ArrayLike) -> Array:
        """Tree configuration (N, nq) of platform poses, closed form (Pinocchio order).

        Args:
            eta: (3,) or (N, 3) poses (z, alpha, beta) in m and rad.

        Raises:
            InputError: Bad shape or non-finite values.
            WorkspaceError: A pose is out of reach.
        """
        e, single = kin.check_batch(self.geometry, eta)
        q = self.to_pinocchio(kin.joint_positions_batch(self.geometry, e), self.model.nq)
        _readonly(q)
        return _one(q, single)

    # Dynamics -----------------------------------------------------------------------------------
    def inverse_dynamics(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        wrench: ArrayLike | None = None,
    ) -> InverseDynamics:
        """Actuator forces of a platform motion: RNEA projected through G (eqs. 43-47 restated).

        ``J_d^T tau = G^T (rnea(q, v, a) - J_tool^T w)`` (:func:`pru_upr.pinocchio.dynamics.solve_tau`).

        Args:
            eta: (3,) or (N, 3) poses (m, rad).
            eta_dot: Rates, same shape (or (3,) broadcast).
            eta_ddot: Accelerations, same shape.
            wrench: Optional load (force (N), moment (N m)) that the environment applies to the
                platform at the tool point o', in the fixed frame; (6,) or (N, 6).

        Returns:
            :class:`~pru_upr.results.InverseDynamics` with ``tau`` of shape (3,) or (N, 3).

        Raises:
            InputError: Bad shapes or non-finite values.
            WorkspaceError: A pose is out of reach or outside the limits.
            SingularityError: J_d is singular at a pose.
        """
        fast = self._compiled_motion(eta, eta_dot, eta_ddot)
        if fast is not None:  # the kernel checked what check_motion checks: skip the numpy pass
            e, single, motion = fast
            r = dynamics.inverse_dynamics(self, e, eta_dot, eta_ddot, self.check_wrench(wrench, e.shape[0]), motion)
        else:
            e, ed, edd, single = self.check_motion(eta, eta_dot, eta_ddot)
            r = dynamics.inverse_dynamics(self, e, ed, edd, self.check_wrench(wrench, e.shape[0]))
        return InverseDynamics(_one(r.tau, single), _one(r.tree_forces, single), _one(r.power, single))

    def _compiled_motion(
        self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike
    ) -> tuple[Array, bool, dynamics.CompiledMotion] | None:
        """(eta (N, 3), single, the compiled tree motion) when the compiled kernel accepts every sample.

        The kernel evaluates every condition of :meth:`check_motion` (workspace, actuator and
        passive limits) plus the singularity check, each with a small band; None sends the
        caller to :meth:`check_motion` and the numpy path, which raise the usual errors in the
        usual order.
        """
        try:
            e, single = kin.as_batch(eta, "eta")
            motion = kin.compiled_tree_motion(self.geometry, self.params.limits, e, eta_dot, eta_ddot)
        except InputError:
            return None
        return None if motion is None else (e, single, motion)

    def reactions(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        wrench: ArrayLike | None = None,
    ) -> Reactions:
        """Actuator forces and the minimum-norm weld reactions of a motion.

        lambda is the minimum-norm solution of ``J_c^T lambda = rnea - S^T tau - J_tool^T w``
        (:func:`pru_upr.pinocchio.dynamics.reactions`). Arguments and errors as
        :meth:`inverse_dynamics`.
        """
        e, ed, edd, single = self.check_motion(eta, eta_dot, eta_ddot)
        r = dynamics.reactions(self, e, ed, edd, self.check_wrench(wrench, e.shape[0]))
        return Reactions(
            tau=_one(r.tau, single),
            wrenches=_one(r.wrenches, single),
            rotations=_one(r.rotations, single),
            residual=_one(r.residual, single),
            joint_forces=_one(r.joint_forces, single),
            constraint_jacobian=_one(r.constraint_jacobian, single),
            weld_names=r.weld_names,
        )

    def reduced_inertia(self, eta: ArrayLike) -> Array:
        """Reduced inertia in eta, M_eta = G^T M_tree G (N, 3, 3), via ``pinocchio.crba``.

        The closed chain's kinetic energy is ``eta_dot . M_eta eta_dot / 2`` (section 6).

        Raises:
            WorkspaceError: A pose is out of reach.
        """
        e, single = kin.check_batch(self.geometry, eta)
        return _one(dynamics.reduced_inertia(self, e), single)

    def tree_energy(self, q_tree: ArrayLike, v_tree: ArrayLike) -> tuple[Array, Array]:
        """Kinetic and potential energy (J) of tree states: ((N,), (N,)).

        The potential energy is ``-sum m_i g . c_i`` (zero at the base origin).
        """
        q, v, single = self._tree_pair(q_tree, v_tree)
        T_, V = dynamics.tree_energy(self, q, v)
        return _one(T_, single), _one(V, single)

    def kinetic_energy(self, eta: ArrayLike, eta_dot: ArrayLike) -> Array:
        """Kinetic energy (J) of the closed chain moving at eta_dot, (N,) or ()."""
        e, ed, edd, single = self.check_motion(eta, eta_dot, np.zeros(3), limits=False)
        q, v, _ = self.tree_motion(e, ed, edd)
        return _one(dynamics.tree_energy(self, q, v)[0], single)

    def potential_energy(self, eta: ArrayLike) -> Array:
        """Potential energy (J) in the parameter set's gravity, (N,) or ()."""
        e, single = kin.check_batch(self.geometry, eta)
        q = self.to_pinocchio(kin.joint_positions_batch(self.geometry, e), self.model.nq)
        return _one(dynamics.tree_energy(self, q, np.zeros_like(q))[1], single)

    # Forward dynamics ---------------------------------------------------------------------------
    def simulation_model(self) -> pin.Model:
        """The tree used for forward dynamics: the platform's inertia shared onto ``end_i``.

        See :func:`pru_upr.pinocchio.simulate.simulation_model`.

        Raises:
            ParameterError: The platform is massless.
        """
        return simulate.simulation_model(self)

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
        max_steps: int = simulate.MAX_SIMULATION_STEPS,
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
        are returned, ``stop_reason`` says so, and a warning is logged (as for any early stop).

        Returns:
            A :class:`~pru_upr.results.Simulation`.

        Raises:
            InputError: Bad shapes, both ``tau`` and ``controller``, or settings out of range.
            WorkspaceError: The initial pose is out of reach or outside the limits.
            ParameterError: The tree mass matrix cannot be made positive definite.
        """
        e0, ed0 = kin.initial_state(eta0, eta_dot0)
        simulate.check_settings(duration, dt, mu, iterations, baumgarte)
        simulate.check_budget(duration, dt, max_steps)
        if tau is not None and controller is not None:
            raise InputError("give either tau or controller, not both", name="controller")
        force = simulate.forcing(tau, controller)
        e, ed_, edd, _ = self.check_motion(e0, ed0, np.zeros(3), limits=stop_at_limits)
        q0, v0, _ = self.tree_motion(e, ed_, edd)
        integrator = simulate.Integrator(self, force, controller is not None, mu, iterations, baumgarte)
        return integrator.run(q0[0], v0[0], duration, dt, stop_at_limits)
