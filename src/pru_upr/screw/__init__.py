"""Screw-theory kinematics and virtual-work dynamics, with no Pinocchio anywhere below.

- :mod:`pru_upr.screw.algebra`: twists, wrenches, reciprocal product, Lie bracket, exponentials.
- :mod:`pru_upr.screw.chain`: serial chains: body twists and accelerations, products of
  exponentials, space Jacobians.
- :mod:`pru_upr.screw.dynamics`: inertia, weight and external wrenches; generalized forces by
  virtual work; serial-chain inverse dynamics.
- :mod:`pru_upr.screw.pru_upr`: the 2PRU-UPR robot after the paper (eqs. 13-47).
- :mod:`pru_upr.screw.reactions`: the minimum-norm weld reactions of the 2PRU-UPR from the
  same joint screws and body wrenches (the tree cut at the two welds, as in Pinocchio).
- :mod:`pru_upr.screw._kernel`: the same solver compiled with numba (``backend="compiled"``,
  the default ``"auto"`` when numba imports); imported, and compiled or loaded from numba's
  disk cache, on the first call that uses it.
- :mod:`pru_upr.screw.urdf_adapter`: a serial robot read from a URDF (through yourdfpy).

This package imports numpy, :mod:`pru_upr.parameters`, :mod:`pru_upr.errors` and
:mod:`pru_upr.kinematics` only (and numba on first use of the compiled backend); a test runs
it, both backends, with Pinocchio made unimportable.
"""

from pru_upr.screw.algebra import (
    DELTA,
    ad,
    adjoint,
    adjoint_apply,
    cross,
    exp_twist,
    inverse_pose,
    line_screw,
    pitch,
    pose,
    reciprocal_product,
    skew,
    transport_twist,
    transport_wrench,
    twist_bracket,
    wrench_bracket,
)
from pru_upr.screw.chain import (
    SerialChain,
    bracket_terms,
    chain_accelerations,
    chain_twists,
    product_of_exponentials,
    screw_derivatives,
    space_jacobian,
)
from pru_upr.screw.dynamics import (
    body_wrenches,
    centroid_motion,
    generalized_forces,
    gravity_wrench,
    inertia_in_fixed_frame,
    inertia_wrench,
    kinetic_energy,
    potential_energy,
    principal_inertia_in_fixed_frame,
    serial_inverse_dynamics,
)
from pru_upr.screw.pru_upr import (
    BACKENDS,
    BODIES,
    ScrewSolution,
    actuator_jacobian,
    body_poses,
    inverse_dynamics,
    mechanical_energy,
    reduced_inertia,
    solve,
)
from pru_upr.screw.reactions import ScrewReactions, reactions
from pru_upr.screw.urdf_adapter import serial_chain_from_urdf

__all__ = [
    "BACKENDS",
    "BODIES",
    "DELTA",
    "ScrewReactions",
    "ScrewSolution",
    "SerialChain",
    "actuator_jacobian",
    "ad",
    "adjoint",
    "adjoint_apply",
    "body_poses",
    "body_wrenches",
    "bracket_terms",
    "centroid_motion",
    "chain_accelerations",
    "chain_twists",
    "cross",
    "exp_twist",
    "generalized_forces",
    "gravity_wrench",
    "inertia_in_fixed_frame",
    "inertia_wrench",
    "inverse_dynamics",
    "inverse_pose",
    "kinetic_energy",
    "line_screw",
    "mechanical_energy",
    "pitch",
    "pose",
    "potential_energy",
    "principal_inertia_in_fixed_frame",
    "product_of_exponentials",
    "reactions",
    "reciprocal_product",
    "reduced_inertia",
    "screw_derivatives",
    "serial_chain_from_urdf",
    "serial_inverse_dynamics",
    "skew",
    "solve",
    "space_jacobian",
    "transport_twist",
    "transport_wrench",
    "twist_bracket",
    "wrench_bracket",
]
