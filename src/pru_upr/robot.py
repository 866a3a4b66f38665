"""The :class:`Robot` facade: one parameter set, every computation the package offers.

``Robot`` holds a validated :class:`~pru_upr.parameters.Parameters` and its
:class:`~pru_upr.mechanism.Mechanism` (the parameter set with both solvers and the one
Pinocchio model, built on first use: :attr:`Robot.pinocchio`), and forwards to the modules that
do the work. Every method that can use either solver takes keyword-only ``solver=`` (default
``"screw"``, :data:`pru_upr.options.DEFAULT_SOLVER`, which imports no Pinocchio) and, where a
load applies, ``wrench=``. The kinematics and dynamics are here; the analyses built on them
(sizing, simulation, control, manipulability, planning) are in :class:`~pru_upr.robot_analyses.Analyses`.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.drives import DriveArrays
from pru_upr.errors import InputError
from pru_upr.mechanism import Mechanism
from pru_upr.options import DEFAULT_SOLVER, Backend, Solver, check_solver
from pru_upr.parameters import Geometry, Parameters
from pru_upr.results import Mobility, Reactions
from pru_upr.robot_analyses import Analyses

if TYPE_CHECKING:
    # Types only: importing these modules at run time would import Pinocchio.
    from pru_upr.calibration import Calibration, CalibrationPlan
    from pru_upr.identification.base import BaseParameters
    from pru_upr.identification.estimate import PayloadRun
    from pru_upr.identification.result import Identification
    from pru_upr.pinocchio import ClosedLoopModel
    from pru_upr.pinocchio.collision import Clearance, SelfCollision
    from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]


class Robot(Analyses):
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
            raise InputError(
                f"params must be a pru_upr.Parameters (e.g. Parameters.paper() or Parameters.from_toml(path)), "
                f"got {type(self.params).__name__}",
                name="params",
            )
        self.mechanism = Mechanism(self.params)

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
        """Platform coordinates that put the tool point at ``tool`` (closed form).

        Raises:
            WorkspaceError: The pose that would put the tool there is out of reach or outside
                the limits (naming the first bad sample).
        """
        eta = kin.tool_to_eta(self.geometry, tool)
        err = kin.first_violation(self.geometry, np.atleast_2d(eta), self.params.limits)
        if err is not None:
            raise err
        return eta

    def joint_positions(self, eta: ArrayLike) -> Array:
        """The 12 tree joint values in :data:`~pru_upr.kinematics.TREE_JOINT_NAMES` order."""
        return kin.joint_positions(self.geometry, eta, self.params.limits)

    def actuator_jacobian(self, eta: ArrayLike) -> Array:
        """J_d = dq/deta (N, 3, 3)."""
        return kin.actuator_jacobian(self.geometry, eta)

    def twist_jacobian(self, eta: ArrayLike) -> Array:
        """J_e (N, 6, 3): the platform twist (omega; v_o) per eta_dot."""
        return kin.twist_jacobian(eta, self.geometry)

    def check(self, eta: ArrayLike) -> kin.PoseReport:
        """Workspace and singularity report of one pose or a batch (never raises on a bad pose)."""
        return kin.check(self.geometry, eta, self.params.limits)

    def check_trajectory(self, trajectory: Trajectory) -> None:
        """Raise at the first sample the solvers would refuse, naming it.

        Raises:
            WorkspaceError: A sample is out of the workspace or outside the limits.
            SingularityError: A sample has cond(J_d) above ``limits.actuator_condition``
                (``kind="actuator"``), or is not on the paper's assembly mode: det J_d changed
                sign since the previous sample (``kind="crossing"``), or the motion starts on
                the other mode (``kind="assembly_mode"``). Comparing every sample's mode with
                the paper's catches a crossing however coarse the sampling, including a jump
                over the singular surface and back.
        """
        self.mechanism.check_trajectory(trajectory)

    # Description and models -------------------------------------------------------------------
    @property
    def pinocchio(self) -> ClosedLoopModel:
        """The closed-loop Pinocchio model (:class:`pru_upr.pinocchio.ClosedLoopModel`), built on first use.

        The one model of this parameter set: every Pinocchio computation of the robot uses it.
        """
        return self.mechanism.pinocchio

    @cached_property
    def collisions(self) -> SelfCollision:
        """Self-collision checker (:class:`pru_upr.pinocchio.collision.SelfCollision`, Coal), built on first use."""
        from pru_upr.pinocchio.collision import SelfCollision

        return SelfCollision(self.pinocchio)

    def min_distance(self, trajectory: Trajectory | ArrayLike) -> Clearance:
        """Smallest self-collision distance and the closest pair at each sample (Coal)."""
        return self.collisions.min_distance(trajectory)

    def in_collision(self, eta: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether any checked pair of bodies is closer than ``margin`` (m), pose by pose."""
        return self.collisions.in_collision(eta, margin)

    # Dynamics ---------------------------------------------------------------------------------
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
        """Actuator forces tau (N) of a platform motion, shape (3,) or (N, 3) like eta.

        Args:
            eta: Poses (z, alpha, beta) in m and rad, (3,) or (N, 3).
            eta_dot: Their rates, same shape.
            eta_ddot: Their accelerations, same shape.
            solver: ``"screw"`` (the paper's screw theory and virtual work, no Pinocchio; the
                default) or ``"pinocchio"`` (RNEA on the URDF tree, projected through the
                closures). They agree to about 1e-12 N.
            wrench: Optional load (fx, fy, fz, mx, my, mz) that the environment applies to the
                platform at the tool point o', in the fixed frame (N, N m); (6,) or (N, 6).
            backend: For the screw solver: ``"compiled"`` (numba), ``"numpy"``, or ``"auto"``
                (compiled when numba imports). Both give the same forces to ~1e-13 N.
            drives: Add the force the drive trains themselves need on the linear side, the
                armature m_a q_ddot and the friction (:func:`pru_upr.drives.drive_force`), so the
                result is what the motor side must supply (efficiency aside). False (the default)
                gives the rigid mechanism's forces, the paper's.

        Returns:
            tau, conjugate to q: ``tau . q_dot`` is the power the actuators deliver.

        Raises:
            InputError: Bad shapes, non-finite values or an unknown solver or backend.
            WorkspaceError: A pose is out of reach or outside the limits.
            SingularityError: J_d is singular at a pose.
        """
        return self.mechanism.inverse_dynamics(
            eta, eta_dot, eta_ddot, solver=solver, wrench=wrench, backend=backend, drives=drives
        )

    @property
    def drive_arrays(self) -> DriveArrays:
        """The three drives of the parameter set as (3,) arrays (:class:`pru_upr.drives.DriveArrays`)."""
        return self.mechanism.drive_arrays

    def actuator_motion(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike) -> tuple[Array, Array, Array]:
        """Actuator positions, rates and accelerations (q, q_dot, q_ddot) of a platform motion."""
        return self.mechanism.actuator_motion(eta, eta_dot, eta_ddot)

    def reactions(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        eta_ddot: ArrayLike,
        *,
        solver: Solver = DEFAULT_SOLVER,
        wrench: ArrayLike | None = None,
    ) -> Reactions:
        """Actuator forces and the minimum-norm loop-closure reactions (:class:`~pru_upr.results.Reactions`).

        ``solver="screw"``: :func:`pru_upr.screw.reactions` (joint screws and body wrenches, no
        Pinocchio); ``solver="pinocchio"``: :meth:`pru_upr.pinocchio.ClosedLoopModel.reactions`.
        Both return tau, ``wrenches`` (N, 2, 6): the wrench (force, moment) the platform applies
        to end_i at A_i, in the axes of end_i, the weld ``rotations``, the ``residual`` of the
        solve, the tree ``joint_forces`` and the ``constraint_jacobian``; they agree to about
        1e-12 N. The three internal wrenches a rigid model leaves undetermined (see
        :meth:`mobility`) are the minimum-norm ones.
        """
        return self.mechanism.reactions(eta, eta_dot, eta_ddot, solver=solver, wrench=wrench)

    def reduced_inertia(
        self, eta: ArrayLike, *, solver: Solver = DEFAULT_SOLVER, backend: Backend = "auto", drives: bool = False
    ) -> Array:
        """M_eta (N, 3, 3): the inertia matrix in eta, from either solver (``backend`` as above).

        With ``drives=True`` it gains the drives' reflected armature, J_d^T diag(m_a) J_d.
        """
        return self.mechanism.reduced_inertia(eta, solver=solver, backend=backend, drives=drives)

    def mobility(self, eta: ArrayLike | None = None) -> Mobility:
        """Tree dof, constraint rows, rank, mobility and redundant directions of the closures (Pinocchio)."""
        return self.pinocchio.mobility(eta)

    def forward_dynamics(
        self,
        eta: ArrayLike,
        eta_dot: ArrayLike,
        tau: ArrayLike,
        *,
        wrench: ArrayLike | None = None,
        drives: bool = False,
        backend: Backend = "auto",
    ) -> Array:
        """Platform accelerations under actuator forces (screw path; :func:`pru_upr.screw.forward.forward_dynamics`).

        With ``drives=True``, tau is the force the drives deliver, as ``inverse_dynamics(drives=True)`` returns.
        """
        from pru_upr.screw.forward import forward_dynamics

        return forward_dynamics(self.params, eta, eta_dot, tau, wrench, drives=drives, backend=backend)

    # Identification (issue 14) -----------------------------------------------------------------
    def regressor(
        self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, *, solver: Solver = DEFAULT_SOLVER
    ) -> Array:
        """Regressor Y (N, 3, 79): ``inverse_dynamics(..., drives=True) = Y pi`` (standard parameters).

        Columns :data:`pru_upr.identification.PARAMETER_NAMES`; ``solver="screw"`` (no
        Pinocchio) or ``"pinocchio"`` (``computeJointTorqueRegressor`` projected through the
        closures). They agree to ~1e-14 relative.
        """
        check_solver(solver)
        if solver == "screw":
            from pru_upr.identification.regressor import regressor

            return regressor(self.params, eta, eta_dot, eta_ddot)
        from pru_upr.pinocchio.regressor import pinocchio_regressor

        return pinocchio_regressor(self.pinocchio, eta, eta_dot, eta_ddot)

    def excitation(
        self,
        duration: float = 10.0,
        harmonics: int = 5,
        *,
        periods: int = 10,
        rate: float = 1000.0,
        centre: ArrayLike = (0.15, 0.0, 0.0),
        seed: int = 0,
        starts: int = 8,
        iterations: int = 60,
        usable_condition: float = 1e4,
        max_samples: int = 1_000_000,
    ) -> Trajectory:
        """A rest-to-rest Fourier excitation minimising the condition number of the base regressor.

        See :func:`pru_upr.identification.excitation.excitation` for the arguments and the
        constraints (workspace box, limits, cond(J_d), motor torque and speed).
        """
        from pru_upr.identification.excitation import excitation

        ex = excitation(
            self.params, duration, harmonics, periods=periods, rate=rate, centre=centre, seed=seed, starts=starts,
            iterations=iterations, usable_condition=usable_condition, max_samples=max_samples,
        )  # fmt: skip
        return ex.trajectory

    def identify(
        self,
        t: ArrayLike,
        q: ArrayLike,
        tau: ArrayLike,
        *,
        payload: PayloadRun | None = None,
        known: Mapping[str, float] | None = None,
        cutoff: float | None = None,
        trim: float | None = None,
        filter_forces: bool = False,
        min_speed: float = 0.005,
        base: BaseParameters | None = None,
        solver: str = "CLARABEL",
    ) -> Identification:
        """Identify the dynamic parameters and the drives' efficiencies from t (N,), q (N, 3), tau (N, 3).

        See :func:`pru_upr.identification.estimate.identify`; this robot's parameter set is
        the nominal one (geometry, limits, drive ratios, the prior, and the scale unless
        ``payload`` or ``known`` fixes it).
        """
        from pru_upr.identification.estimate import identify

        return identify(
            self.params, t, q, tau, payload=payload, known=known, cutoff=cutoff, trim=trim,
            filter_forces=filter_forces, min_speed=min_speed, base=base, solver=solver,
        )  # fmt: skip

    # Calibration (issue 22) --------------------------------------------------------------------
    def calibration_poses(
        self, n: int, measure: str = "position", *, candidates: int = 1000, seed: int = 0,
        max_candidates: int = 100_000,
    ) -> CalibrationPlan:
        """Poses for a laser-tracker campaign, chosen for observability.

        See :func:`pru_upr.calibration.calibration_poses`. The plan's ``eta`` (n, 3) lies inside
        the workspace, away from singularities; its ``q`` are the readings to command; ``o1``
        and ``sigma_min`` are its observability indices, ``random_o1`` and
        ``random_sigma_min`` those of random poses. More than ``max_candidates`` candidates are
        refused up front with the estimate (``BudgetError``).
        """
        from pru_upr.calibration import calibration_poses

        return calibration_poses(
            self.params, n, measure, candidates=candidates, seed=seed, max_candidates=max_candidates
        )

    def calibrate(
        self,
        q: ArrayLike,
        measured: ArrayLike,
        measure: str = "position",
        *,
        sigma: float = 1e-5,
        reflector: ArrayLike | None = None,
        max_evaluations: int = 100,
    ) -> Calibration:
        """Identify the build errors, tracker frame and reflector from a tracker campaign.

        See :func:`pru_upr.calibration.calibrate`; this robot's parameter set is the nominal
        one. ``q`` (N, 3): encoder readings; ``measured`` (N, 3): the reflector positions the
        tracker gave, in its frame (m); ``sigma``: the tracker's noise per axis (m). The
        result's ``params`` is the calibrated parameter set.
        """
        from pru_upr.calibration import calibrate

        return calibrate(
            self.params, q, measured, measure, sigma=sigma, reflector=reflector, max_evaluations=max_evaluations
        )


# The mixed-in analysis methods are Robot's own: errors and help() name them Robot.<method>
# (a missing argument of robot.simulate reads "Robot.simulate() missing ...").
for _name, _member in vars(Analyses).items():
    if callable(_member) and not _name.startswith("_"):
        _member.__qualname__ = f"Robot.{_name}"
