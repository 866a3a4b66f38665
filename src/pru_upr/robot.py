"""The :class:`Robot` facade: one parameter set, every computation the package offers.

``Robot`` holds a validated :class:`~pru_upr.parameters.Parameters` and forwards to the
modules that do the work (kinematics, the screw solver, the Pinocchio model, manipulability).
The Pinocchio model is built on first use, so kinematics-only users never import Pinocchio.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.parameters import Geometry, Parameters

if TYPE_CHECKING:
    from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]


class Robot:
    """A 2PRU-UPR robot with one parameter set.

    Args:
        params: The parameter set; :meth:`Parameters.paper` by default.

    Example:
        >>> import pru_upr
        >>> robot = pru_upr.Robot(pru_upr.Parameters.paper())
        >>> q = robot.inverse_kinematics([0.13, 0.05, 0.1])
    """

    def __init__(self, params: Parameters | None = None) -> None:
        self.params = params if params is not None else Parameters.paper()
        if not isinstance(self.params, Parameters):
            raise TypeError(f"params must be a pru_upr.Parameters, got {type(self.params).__name__}")

    def __repr__(self) -> str:
        return f"Robot(params=<{self.params.name}>)"

    @property
    def geometry(self) -> Geometry:
        """The robot's :class:`~pru_upr.parameters.Geometry`."""
        return self.params.geometry

    # Kinematics ------------------------------------------------------------------------------
    def inverse_kinematics(self, eta: ArrayLike) -> Array:
        """Actuated coordinates q (m) from eta = (z, alpha, beta), inside the actuator limits.

        Raises:
            WorkspaceError: Naming the first bad sample, the limb and the condition.
        """
        return kin.inverse_kinematics(self.geometry, eta, self.params.limits)

    def forward_kinematics(self, q: ArrayLike, eta_guess: ArrayLike | None = None) -> Array:
        """Platform coordinates eta from q by Newton's method (tolerance 1e-12 m on q).

        Raises:
            WorkspaceError: q outside the actuator limits.
            ConvergenceError: No pose reproduces q.
        """
        eta = kin.forward_kinematics(self.geometry, q, self.params.limits, eta_guess=eta_guess)
        err = kin.first_violation(self.geometry, np.atleast_2d(eta), self.params.limits)
        if err is not None:
            raise err
        return eta

    def tool_point(self, eta: ArrayLike) -> Array:
        """Tool point o' (m) of each pose."""
        return kin.tool_point(self.geometry, eta)

    def tool_to_eta(self, tool: ArrayLike) -> Array:
        """Platform coordinates that put the tool point at ``tool`` (closed form)."""
        return kin.tool_to_eta(self.geometry, tool)

    def joint_positions(self, eta: ArrayLike) -> Array:
        """The 12 tree joint values in :data:`~pru_upr.kinematics.TREE_JOINT_NAMES` order."""
        return kin.joint_positions(self.geometry, eta, self.params.limits)

    def actuator_jacobian(self, eta: ArrayLike) -> Array:
        """J_d = dq/deta (N, 3, 3)."""
        return kin.actuator_jacobian(self.geometry, eta)

    def twist_jacobian(self, eta: ArrayLike) -> Array:
        """J_e (N, 6, 3): the platform twist (omega; v_o) per eta_dot."""
        return kin.twist_jacobian(eta)

    def check(self, eta: ArrayLike) -> kin.PoseReport:
        """Workspace and singularity report of one pose or a batch (never raises on a bad pose)."""
        return kin.check(self.geometry, eta, self.params.limits)

    def check_trajectory(self, trajectory: Trajectory) -> None:
        """Raise :class:`~pru_upr.errors.WorkspaceError` at the first sample out of the workspace."""
        err = kin.first_violation(self.geometry, np.asarray(trajectory.eta), self.params.limits)
        if err is not None:
            raise err

    # Description and models -------------------------------------------------------------------
    @cached_property
    def pinocchio(self) -> Any:
        """The closed-loop Pinocchio model of this parameter set (built on first use)."""
        from pru_upr.model import ClosedLoopModel

        return ClosedLoopModel(self.params)
