"""The mechanism of one parameter set, by either solver: what the analysis modules compute with.

:class:`Mechanism` holds a validated :class:`~pru_upr.parameters.Parameters` and dispatches the
dynamics to the screw solver (no Pinocchio) or to the closed-loop Pinocchio model, which it
builds on first use and keeps (one model per parameter set). It is the "small model object" of
the layers (``docs/architecture.md``): the analysis modules (planning, sizing, control, ...) take
a ``Mechanism`` or a ``Parameters``, never the :class:`~pru_upr.robot.Robot` facade, which holds
one ``Mechanism`` and forwards to it.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.drives import DriveArrays, drive_force
from pru_upr.errors import InputError
from pru_upr.options import DEFAULT_SOLVER, Backend, Solver, check_backend, check_solver
from pru_upr.parameters import Geometry, Limits, Parameters

if TYPE_CHECKING:
    # Types only: importing these modules at run time would import Pinocchio.
    from pru_upr.pinocchio.model import ClosedLoopModel
    from pru_upr.results import Reactions
    from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]


class Mechanism:
    """A parameter set with its solvers: inverse dynamics, reactions and inertia by either solver.

    Args:
        params: The parameter set.
        model: A closed-loop Pinocchio model of ``params`` built already (else built on first use).

    Raises:
        InputError: ``params`` is not a :class:`~pru_upr.parameters.Parameters`.
    """

    def __init__(self, params: Parameters, model: ClosedLoopModel | None = None) -> None:
        if not isinstance(params, Parameters):
            raise InputError(
                f"params must be a pru_upr.Parameters (e.g. Parameters.paper()), got {type(params).__name__}",
                name="params",
            )
        self.params = params
        if model is not None:
            self.__dict__["pinocchio"] = model

    @classmethod
    def of(cls, value: Mechanism | Parameters) -> Mechanism:
        """``value`` itself if a Mechanism, else the Mechanism of the parameter set ``value``.

        Raises:
            InputError: ``value`` is neither (a :class:`~pru_upr.robot.Robot` gives its own as
                ``robot.mechanism``).
        """
        if isinstance(value, Mechanism):
            return value
        if isinstance(value, Parameters):
            return cls(value)
        raise InputError(
            f"expected a pru_upr.Parameters or a pru_upr.mechanism.Mechanism (robot.mechanism), "
            f"got {type(value).__name__}",
            name="mechanism",
        )

    def __repr__(self) -> str:
        built = "built" if "pinocchio" in self.__dict__ else "not built"
        return f"Mechanism(params=<{self.params.name}>, pinocchio model {built})"

    @property
    def geometry(self) -> Geometry:
        """The parameter set's :class:`~pru_upr.parameters.Geometry`."""
        return self.params.geometry

    @property
    def limits(self) -> Limits:
        """The parameter set's :class:`~pru_upr.parameters.Limits`."""
        return self.params.limits

    @cached_property
    def drive_arrays(self) -> DriveArrays:
        """The three drives as (3,) arrays (:class:`pru_upr.drives.DriveArrays`)."""
        return DriveArrays.of(self.params.drives)

    @cached_property
    def pinocchio(self) -> ClosedLoopModel:
        """The closed-loop Pinocchio model (:class:`pru_upr.pinocchio.ClosedLoopModel`), built on first use."""
        from pru_upr.pinocchio.model import ClosedLoopModel

        return ClosedLoopModel(self.params)

    def model_if(self, solver: Solver) -> ClosedLoopModel | None:
        """The Pinocchio model when ``solver`` is ``"pinocchio"`` (built then), else None."""
        return self.pinocchio if check_solver(solver) == "pinocchio" else None

    # Kinematics the analyses need -----------------------------------------------------------
    def inverse_kinematics(self, eta: ArrayLike) -> Array:
        """Actuated coordinates q (m) from eta, inside the actuator limits (raises WorkspaceError)."""
        return kin.inverse_kinematics(self.geometry, eta, self.params.limits)

    def check_trajectory(self, trajectory: Trajectory) -> None:
        """Raise at the first sample the solvers would refuse; see :meth:`pru_upr.Robot.check_trajectory`."""
        eta = np.asarray(trajectory.eta)
        err = kin.first_violation(self.geometry, eta, self.params.limits)
        if err is not None:
            raise err
        sing = kin.first_singularity(self.geometry, eta, self.params.limits.actuator_condition)
        if sing is not None:
            raise sing

    def actuator_motion(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike) -> tuple[Array, Array, Array]:
        """Actuator positions, rates and accelerations (q, q_dot, q_ddot), each (N, 3), inside the limits."""
        return kin.actuator_motion(self.geometry, eta, eta_dot, eta_ddot, self.params.limits)

    def actuator_jacobian(self, eta: ArrayLike) -> Array:
        """J_d = dq/deta (N, 3, 3)."""
        return kin.actuator_jacobian(self.geometry, eta)

    def tool_point(self, eta: ArrayLike) -> Array:
        """Tool point o' (m) of each pose."""
        return kin.tool_point(self.geometry, eta)

    # Dynamics --------------------------------------------------------------------------------
    def drive_force(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike) -> Array:
        """The drive trains' own force on the linear side (armature and friction), (N, 3) N."""
        _, qd, qdd = self.actuator_motion(eta, eta_dot, eta_ddot)
        return drive_force(self.drive_arrays, qd, qdd)

    def inverse_dynamics(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        *,
        solver: Solver = DEFAULT_SOLVER,
        wrench: ArrayLike | None = None,
        backend: Backend = "auto",
        drives: bool = False,
    ) -> Array:
        """Actuator forces tau (N), (3,) or (N, 3) like eta; see :meth:`pru_upr.Robot.inverse_dynamics`."""
        if check_solver(solver) == "screw":
            from pru_upr.screw import inverse_dynamics

            tau = inverse_dynamics(self.params, eta, eta_dot, eta_ddot, wrench, backend=check_backend(backend))
        else:
            check_backend(backend)
            tau = self.pinocchio.inverse_dynamics(eta, eta_dot, eta_ddot, wrench).tau
        if drives:
            tau = tau + self.drive_force(eta, eta_dot, eta_ddot)
        return tau

    def reactions(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        *,
        solver: Solver = DEFAULT_SOLVER,
        wrench: ArrayLike | None = None,
    ) -> Reactions:
        """Actuator forces and minimum-norm closure reactions; see :meth:`pru_upr.Robot.reactions`."""
        if check_solver(solver) == "screw":
            from pru_upr.screw import reactions

            return reactions(self.params, eta, eta_dot, eta_ddot, wrench)
        return self.pinocchio.reactions(eta, eta_dot, eta_ddot, wrench)

    def reduced_inertia(
        self, eta: ArrayLike, *, solver: Solver = DEFAULT_SOLVER, backend: Backend = "auto", drives: bool = False
    ) -> Array:
        """M_eta (N, 3, 3), with the drives' reflected armature J_d^T diag(m_a) J_d if ``drives``."""
        if check_solver(solver) == "screw":
            from pru_upr.screw import reduced_inertia

            M = reduced_inertia(self.params, eta, backend=check_backend(backend))
        else:
            check_backend(backend)
            M = self.pinocchio.reduced_inertia(eta)
        if drives:
            Jd = self.actuator_jacobian(eta)
            M = M + np.einsum("...ki,k,...kj->...ij", Jd, self.drive_arrays.armature, Jd)
        return M
