"""The analyses :class:`~pru_upr.robot.Robot` offers: sizing, simulation, control, manipulability, planning.

:class:`Analyses` is the half of the facade that forwards to the analysis modules; every method
is a thin wrapper with an explicit keyword signature that passes the robot's
:class:`~pru_upr.mechanism.Mechanism` (or its parameter set) on. The Robot class mixes it in.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError
from pru_upr.mechanism import Mechanism
from pru_upr.options import DEFAULT_SOLVER, Backend, Solver, check_solver
from pru_upr.parameters import Parameters

if TYPE_CHECKING:
    from pru_upr.control import Controller, Sensors, TrackResult
    from pru_upr.manipulability import DmeMap, Manipulability
    from pru_upr.planning import TimeOptimal
    from pru_upr.results import Simulation
    from pru_upr.screw.forward import ScrewSimulation
    from pru_upr.sizing import DriveSizing, MotorLoads
    from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]

#: Settings of the Pinocchio simulation's KKT solve, which the screw path does not take.
PINOCCHIO_SIMULATION_SETTINGS = ("mu", "iterations", "baumgarte")


class Analyses:
    """The analysis methods of :class:`~pru_upr.robot.Robot` (a mix-in: it needs ``params`` and ``mechanism``)."""

    params: Parameters
    mechanism: Mechanism

    # Drives -----------------------------------------------------------------------------------
    def motor_loads(
        self,
        trajectory: Trajectory,
        *,
        solver: Solver = DEFAULT_SOLVER,
        wrench: ArrayLike | None = None,
        backend: Backend = "auto",
    ) -> MotorLoads:
        """Motor-side loads per sample and actuator: F, F_total, torque, speed, power.

        See :func:`pru_upr.sizing.motor_loads`; both solvers give the same loads.
        """
        from pru_upr.sizing import motor_loads

        return motor_loads(self.mechanism, trajectory, solver=solver, wrench=wrench, backend=backend)

    def size_drives(
        self,
        trajectory: Trajectory,
        *,
        solver: Solver = DEFAULT_SOLVER,
        wrench: ArrayLike | None = None,
        inertia_ratio_limit: float = 10.0,
        backend: Backend = "auto",
    ) -> DriveSizing:
        """Servo sizing report: peak/RMS torque, speed, inertia ratio, margins, largest speed-up.

        See :func:`pru_upr.sizing.size_drives`.
        """
        from pru_upr.sizing import size_drives

        return size_drives(
            self.mechanism,
            trajectory,
            solver=solver,
            wrench=wrench,
            inertia_ratio_limit=inertia_ratio_limit,
            backend=backend,
        )

    # Simulation and control -------------------------------------------------------------------
    def simulate(
        self,
        eta0: ArrayLike,
        eta_dot0: ArrayLike | None = None,
        *,
        duration: float,
        dt: float = 1e-3,
        tau: Callable[[float], ArrayLike] | ArrayLike | None = None,
        controller: Callable[[float, Array, Array], ArrayLike] | None = None,
        stop_at_limits: bool = True,
        solver: Solver = DEFAULT_SOLVER,
        wrench: ArrayLike | None = None,
        drives: bool = False,
        backend: Backend = "auto",
        mu: float | None = None,
        iterations: int | None = None,
        baumgarte: tuple[float, float] | None = None,
        max_steps: int | None = None,
    ) -> Simulation | ScrewSimulation:
        """Forward dynamics from a pose: RK4 on either solver's model.

        Args:
            eta0: (3,) initial pose (m, rad).
            eta_dot0: (3,) initial rates; zero by default.
            duration: Simulated time (s).
            dt: RK4 step (s), at most 1e-3.
            tau: Actuator forces (N): a function ``tau(t) -> (3,)`` or a constant (3,); zero by default.
            controller: Instead of ``tau``, a feedback law ``controller(t, eta, eta_dot) -> (3,)``.
            stop_at_limits: Stop when the pose leaves the workspace or the limits.
            solver: ``"screw"`` (the default: the ODE in eta, :func:`pru_upr.screw.forward.simulate`,
                compiled, no drift) or ``"pinocchio"`` (constrained dynamics of the tree,
                :meth:`pru_upr.pinocchio.ClosedLoopModel.simulate`, reports the closure drift).
            wrench: Screw path only: a constant (6,) load at o' (fixed frame; N, N m).
            drives: Screw path only: include the drives (armature, friction).
            backend: Screw path only: ``"auto"``, ``"compiled"`` or ``"numpy"``.
            mu: Pinocchio path only: the KKT solve's proximal parameter (None: that path's default).
            iterations: Pinocchio path only: proximal iterations per solve.
            baumgarte: Pinocchio path only: (Kp, Kd) gains of the closure correction.
            max_steps: Most RK4 steps accepted, refused up front beyond (default: 1,000,000 on
                either path).

        Returns:
            A :class:`~pru_upr.screw.forward.ScrewSimulation` or a :class:`~pru_upr.results.Simulation`.

        Raises:
            InputError: A setting of the other solver's path, or as the chosen path raises.
            BudgetError: More than ``max_steps`` steps, refused before anything is allocated (the
                message holds the estimate of memory and time).
        """
        if check_solver(solver) == "screw":
            given = {"mu": mu, "iterations": iterations, "baumgarte": baumgarte}
            other = sorted(k for k, v in given.items() if v is not None)
            if other:
                raise InputError(
                    f"{', '.join(other)}: settings of the Pinocchio path (solver='pinocchio'); "
                    "solver='screw' solves no constraint",
                    name=other[0],
                )
            from pru_upr.screw.forward import MAX_SIMULATION_STEPS, simulate

            return simulate(
                self.params, eta0, eta_dot0, duration=duration, dt=dt, tau=tau, controller=controller,
                wrench=wrench, drives=drives, stop_at_limits=stop_at_limits, backend=backend,
                max_steps=MAX_SIMULATION_STEPS if max_steps is None else max_steps,
            )  # fmt: skip
        screw_only = [k for k, v in (("wrench", wrench), ("drives", drives or None)) if v is not None]
        if backend != "auto":
            screw_only.append("backend")
        if screw_only:
            raise InputError(
                f"{', '.join(screw_only)}: settings of the screw path (solver='screw'); the Pinocchio "
                "simulation takes forces tau or a controller only",
                name=screw_only[0],
            )
        settings: dict[str, Any] = {
            k: v for k, v in (("mu", mu), ("iterations", iterations), ("baumgarte", baumgarte),
                              ("max_steps", max_steps)) if v is not None
        }  # fmt: skip
        return self.mechanism.pinocchio.simulate(
            eta0, eta_dot0, duration=duration, dt=dt, tau=tau, controller=controller,
            stop_at_limits=stop_at_limits, **settings,
        )  # fmt: skip

    def track(
        self,
        reference: Trajectory,
        controller: Controller | str,
        rate: float = 1000.0,
        *,
        model: Parameters | None = None,
        dt: float | None = None,
        sensors: Sensors | None = None,
        saturation: bool = True,
        eta0: ArrayLike | None = None,
        eta_dot0: ArrayLike | None = None,
        solver: Solver = DEFAULT_SOLVER,
        backend: Backend = "auto",
        max_samples: int = 1_000_000,
    ) -> TrackResult:
        """Track a reference with a sampled controller on this robot and its drives (:func:`pru_upr.control.track`).

        Args:
            reference: The platform motion to follow.
            controller: ``"pd"``, ``"ff-pd"``, ``"computed-torque"``, a controller of
                :mod:`pru_upr.control` or a callable ``(t, q, q_dot) -> (3,)`` forces (N).
            rate: Sample rate (Hz).
            model: The controller's parameter set (model error); this robot's by default.
            dt: RK4 step (s); by default the period or its largest divisor not above 1 ms.
            sensors: Encoder quantization and noise (:class:`pru_upr.control.Sensors`).
            saturation: Clip the forces to what the motors' peak torque delivers.
            eta0: Initial pose (the reference's first one by default).
            eta_dot0: Initial rates (the reference's first ones by default).
            solver: ``"screw"`` (compiled loop) or ``"pinocchio"`` (this robot's Pinocchio model).
            backend: For the screw path: ``"auto"`` or ``"compiled"``.
            max_samples: The budget: most control samples of the run; more are refused before
                anything is allocated, with the estimate of memory and time.
        """
        from pru_upr.control import track

        return track(
            self.params, reference, controller, rate, model=model, dt=dt, sensors=sensors, saturation=saturation,
            eta0=eta0, eta_dot0=eta_dot0, solver=solver, backend=backend, max_samples=max_samples,
            pinocchio_model=self.mechanism.pinocchio if solver == "pinocchio" else None,
        )  # fmt: skip

    # Manipulability ---------------------------------------------------------------------------
    def manipulability(self, eta: ArrayLike, *, solver: Solver = DEFAULT_SOLVER) -> Manipulability:
        """Dynamic manipulability indices omega_R, omega_T and the ellipsoid axes (section VI)."""
        from pru_upr.manipulability import manipulability

        return manipulability(self.params, eta, solver=solver, model=self.mechanism.model_if(solver))

    def dme_map(
        self,
        z: float,
        alpha: ArrayLike | None = None,
        beta: ArrayLike | None = None,
        *,
        solver: Solver = DEFAULT_SOLVER,
    ) -> DmeMap:
        """omega_T and omega_R over alpha x beta at height z (the paper's Figs. 3 and 4)."""
        from pru_upr.manipulability import dme_map

        return dme_map(self.params, z, alpha, beta, solver, model=self.mechanism.model_if(solver))

    # Planning ---------------------------------------------------------------------------------
    def time_optimal(
        self,
        waypoints: ArrayLike,
        kind: str = "tool",
        *,
        tool_speed: float | None = None,
        tool_acceleration: float | None = None,
        peak_torque: ArrayLike | None = None,
        max_speed: ArrayLike | None = None,
        grid: int = 1000,
        solver: str = "seidel",
        tolerance: float = 0.005,
        max_rounds: int = 8,
        check_solver: Solver = "screw",
        backend: Backend = "auto",
        curves: bool = True,
        max_grid: int = 100_000,
    ) -> TimeOptimal:
        """The fastest rest-to-rest motion along a C2 path through waypoints, within the drives' limits.

        Returns a :class:`~pru_upr.planning.TimeOptimal`, which is a :class:`Trajectory` (write it
        with ``to_csv``, give it to every command) that also holds the timing s(t), the motor
        torques and speeds, and the use of every limit at every sample (``use``, ``max_use``,
        ``binding()``). Method and errors: :func:`pru_upr.planning.time_optimal` and
        ``docs/planning.md``. Needs the ``planning`` extra (toppra).

        Args:
            waypoints: (M, 3), M >= 2: tool points o' (m, fixed frame) or eta (m, rad).
            kind: ``"tool"`` or ``"eta"``: what the waypoints are.
            tool_speed: Bound on the tool point's speed (m/s), e.g. a machining feed; None for none.
            tool_acceleration: Bound on its acceleration (m/s^2); None for none.
            peak_torque: Motor torque bound (N m), scalar or (3,); the drives' peak torque by default.
            max_speed: Motor speed bound (rad/s), scalar or (3,); the drives' maximum speed by default.
            grid: Planning grid points; the check runs on a grid ten times denser.
            solver: toppra's solver wrapper (``"seidel"``, ``"cvxpy"``, ...).
            tolerance: Largest overshoot of any limit accepted on the dense check (0.005 = 0.5 %).
            max_rounds: Most solves (each tightens where the previous one overshot).
            check_solver: Inverse dynamics of the dense check, ``"screw"`` or ``"pinocchio"``.
            backend: Screw solver backend.
            curves: Also compute the limit curves.
            max_grid: The budget: most grid points accepted; a larger grid is refused before
                anything is computed, with its estimate of memory and time.
        """
        from pru_upr.planning import time_optimal

        return time_optimal(
            self.mechanism, waypoints, kind, tool_speed=tool_speed, tool_acceleration=tool_acceleration,
            peak_torque=peak_torque, max_speed=max_speed, grid=grid, solver=solver, tolerance=tolerance,
            max_rounds=max_rounds, check_solver=check_solver, backend=backend, curves=curves,
            max_grid=max_grid,
        )  # fmt: skip
