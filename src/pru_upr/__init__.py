"""pru-upr: kinematics, closed-loop dynamics and dynamic manipulability of the 2PRU-UPR robot.

The entry points are :class:`Parameters` (a validated parameter set, ``Parameters.paper()``
for the paper's), :class:`Robot` (everything computed for one parameter set) and
:func:`paper_helix` (the paper's reference trajectory, eq. 48).
"""

from pru_upr.errors import (
    ConvergenceError,
    DescriptionError,
    InputError,
    ParameterError,
    PruUprError,
    SingularityError,
    TrajectoryError,
    ViewerError,
    WorkspaceError,
)
from pru_upr.kinematics import TREE_JOINT_NAMES, PoseReport
from pru_upr.parameters import Bodies, BodyInertia, Geometry, Limits, Parameters
from pru_upr.robot import Robot
from pru_upr.trajectory import Trajectory, paper_helix, quintic, tool_path

__version__ = "0.1.0"

__all__ = [
    "TREE_JOINT_NAMES",
    "Bodies",
    "BodyInertia",
    "ConvergenceError",
    "DescriptionError",
    "Geometry",
    "InputError",
    "Limits",
    "ParameterError",
    "Parameters",
    "PoseReport",
    "PruUprError",
    "Robot",
    "SingularityError",
    "Trajectory",
    "TrajectoryError",
    "ViewerError",
    "WorkspaceError",
    "__version__",
    "paper_helix",
    "quintic",
    "tool_path",
]
