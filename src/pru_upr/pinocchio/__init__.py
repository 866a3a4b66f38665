"""The Pinocchio solver: the URDF tree closed by two welds, mirroring :mod:`pru_upr.screw`.

Every module of the package that imports ``pinocchio`` lives here (the viewer aside):

- :mod:`~pru_upr.pinocchio.loader`: URDF and sidecar checks, :func:`load_pinocchio` (tree, weld
  constraint models, actuation, geometry) and :func:`load_yourdfpy`;
- :mod:`~pru_upr.pinocchio.model`: :class:`ClosedLoopModel`, the model, its welds, index maps
  and conversions, and the public methods that check their inputs once;
- :mod:`~pru_upr.pinocchio.closures`: closure residual and Jacobians, constrained forward
  kinematics from q, constraint drift, mobility;
- :mod:`~pru_upr.pinocchio.dynamics`: projected RNEA, weld reactions, M_eta, energies;
- :mod:`~pru_upr.pinocchio.simulate`: forward dynamics (``constraintDynamics``, RK4);
- :mod:`~pru_upr.pinocchio.collision`: self-collision distances with Coal (imported on first use).

Results are the shared types of :mod:`pru_upr.results`.
"""

from typing import Any

from pru_upr.pinocchio.loader import (
    Actuation,
    PinocchioDescription,
    load_pinocchio,
    load_yourdfpy,
    massless_joints,
    parse_sidecar,
    validate_urdf,
)
from pru_upr.pinocchio.model import ClosedLoopModel
from pru_upr.results import InverseDynamics, Mobility, Reactions, Simulation, TreeMotion

#: Names of :mod:`pru_upr.pinocchio.collision` (Coal, trimesh), imported on first use.
_COLLISION = ("DESIGNED_CONTACTS", "Clearance", "SelfCollision")


def __getattr__(name: str) -> Any:
    """Import the collision names lazily (PEP 562)."""
    if name in _COLLISION:
        from pru_upr.pinocchio import collision

        return getattr(collision, name)
    raise AttributeError(f"module 'pru_upr.pinocchio' has no attribute {name!r}")


__all__ = [
    "DESIGNED_CONTACTS",
    "Actuation",
    "Clearance",
    "ClosedLoopModel",
    "InverseDynamics",
    "Mobility",
    "PinocchioDescription",
    "Reactions",
    "SelfCollision",
    "Simulation",
    "TreeMotion",
    "load_pinocchio",
    "load_yourdfpy",
    "massless_joints",
    "parse_sidecar",
    "validate_urdf",
]
