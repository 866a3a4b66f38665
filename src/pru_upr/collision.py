"""Deprecated: the self-collision checks moved to :mod:`pru_upr.pinocchio.collision`; re-exported for one release."""

import warnings

from pru_upr.pinocchio.collision import DESIGNED_CONTACTS, Clearance, SelfCollision

warnings.warn(
    "pru_upr.collision is deprecated: import from pru_upr.pinocchio.collision (or pru_upr.pinocchio)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["DESIGNED_CONTACTS", "Clearance", "SelfCollision"]
