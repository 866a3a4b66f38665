"""Deprecated: the closed-loop Pinocchio model moved to :mod:`pru_upr.pinocchio`.

``pru_upr.model`` re-exports the public names of :mod:`pru_upr.pinocchio.model` (with the result
types of :mod:`pru_upr.results` and the kinematics helpers ``eta_from_platform`` and
``eta_dot_from_twist``, now in :mod:`pru_upr.kinematics`) for one release.
"""

import warnings

from pru_upr.kinematics import eta_dot_from_twist, eta_from_platform
from pru_upr.pinocchio.model import (
    CLOSURE_TOLERANCE,
    END_INERTIA_SHARE,
    MOTION_TOLERANCE,
    PLATFORM_FRAME,
    RANK_TOLERANCE,
    TOOL_FRAME,
    ClosedLoopModel,
)
from pru_upr.results import InverseDynamics, Mobility, Reactions, Simulation, TreeMotion

warnings.warn(
    "pru_upr.model is deprecated: import ClosedLoopModel from pru_upr.pinocchio, the result types from "
    "pru_upr.results (or pru_upr), eta_from_platform and eta_dot_from_twist from pru_upr.kinematics",
    DeprecationWarning,
    stacklevel=2,
)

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
    "eta_dot_from_twist",
    "eta_from_platform",
]
