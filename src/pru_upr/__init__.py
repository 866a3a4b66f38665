"""pru-upr: kinematics, closed-loop dynamics and dynamic manipulability of the 2PRU-UPR robot.

The entry points are :class:`Parameters` (a validated parameter set, ``Parameters.paper()``
for the paper's), :class:`Robot` (everything computed for one parameter set), its
:class:`Mechanism` (the parameter set with both solvers, what the analysis modules take) and
:func:`paper_helix` (the paper's reference trajectory, eq. 48).
"""

from typing import Any

from pru_upr.description import package_dirs, packaged_sidecar_path, packaged_urdf_path, write_description
from pru_upr.drives import Drive
from pru_upr.errors import (
    BudgetError,
    ConvergenceError,
    DescriptionError,
    IdentificationError,
    InputError,
    MissingDependencyError,
    ParameterError,
    PruUprError,
    SingularityError,
    TrajectoryError,
    ViewerError,
    WorkspaceError,
)
from pru_upr.kinematics import PoseReport
from pru_upr.mechanism import Mechanism
from pru_upr.mjcf import export_mjcf, load_mujoco
from pru_upr.options import DEFAULT_SOLVER, Backend, Solver
from pru_upr.parameters import Bodies, BodyInertia, Geometry, Limits, Parameters
from pru_upr.planning import TimeOptimal
from pru_upr.results import InverseDynamics, Mobility, Reactions, Simulation, TreeMotion
from pru_upr.robot import Robot
from pru_upr.sizing import DriveSizing, LimitCheck, MotorLoads
from pru_upr.topology import TREE_JOINT_NAMES
from pru_upr.trajectory import Trajectory, paper_helix, quintic, tool_path

__version__ = "0.1.0"

# Names whose modules import Pinocchio: loaded on first use, so that ``import pru_upr`` (and the
# screw-theory solver) never imports it.
_LAZY = {
    "Actuation": "pru_upr.pinocchio.loader",
    "ClosedLoopModel": "pru_upr.pinocchio.model",
    "PinocchioDescription": "pru_upr.pinocchio.loader",
    "load_pinocchio": "pru_upr.pinocchio.loader",
    "load_yourdfpy": "pru_upr.pinocchio.loader",
}


def __getattr__(name: str) -> Any:
    """Import the Pinocchio-backed names lazily (PEP 562)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pru_upr' has no attribute {name!r}")


__all__ = [
    "DEFAULT_SOLVER",
    "TREE_JOINT_NAMES",
    "Actuation",
    "Backend",
    "Bodies",
    "BodyInertia",
    "BudgetError",
    "ClosedLoopModel",
    "ConvergenceError",
    "DescriptionError",
    "Drive",
    "DriveSizing",
    "Geometry",
    "IdentificationError",
    "InputError",
    "InverseDynamics",
    "LimitCheck",
    "Limits",
    "Mechanism",
    "MissingDependencyError",
    "Mobility",
    "MotorLoads",
    "ParameterError",
    "Parameters",
    "PinocchioDescription",
    "PoseReport",
    "PruUprError",
    "Reactions",
    "Robot",
    "Simulation",
    "SingularityError",
    "Solver",
    "TimeOptimal",
    "Trajectory",
    "TrajectoryError",
    "TreeMotion",
    "ViewerError",
    "WorkspaceError",
    "__version__",
    "export_mjcf",
    "load_mujoco",
    "load_pinocchio",
    "load_yourdfpy",
    "package_dirs",
    "packaged_sidecar_path",
    "packaged_urdf_path",
    "paper_helix",
    "quintic",
    "tool_path",
    "write_description",
]
