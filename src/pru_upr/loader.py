"""Deprecated: the loaders moved to :mod:`pru_upr.pinocchio.loader`; this module re-exports them for one release."""

import warnings

from pru_upr.pinocchio.loader import (
    Actuation,
    PinocchioDescription,
    load_pinocchio,
    load_yourdfpy,
    massless_joints,
    parse_sidecar,
    validate_urdf,
)

warnings.warn(
    "pru_upr.loader is deprecated: import from pru_upr.pinocchio.loader (or pru_upr.pinocchio)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "Actuation",
    "PinocchioDescription",
    "load_pinocchio",
    "load_yourdfpy",
    "massless_joints",
    "parse_sidecar",
    "validate_urdf",
]
