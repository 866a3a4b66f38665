"""Dynamic parameter identification of the 2PRU-UPR (issue 14).

- :mod:`~pru_upr.identification.layout`: the 79 standard parameters (ten per moving body in
  its frame about its origin, three per drive), ``Parameters`` <-> pi, pseudo-inertia
  (re-exported from the base layer's :mod:`pru_upr.inertial_parameters`).
- :mod:`~pru_upr.identification.regressor`: the screw-theory regressor ``tau = Y pi`` (no
  Pinocchio) and the motor-side (efficiency) form;
  :mod:`pru_upr.pinocchio.regressor` the same from Pinocchio's
  ``computeJointTorqueRegressor`` (imported on use).
- :mod:`~pru_upr.identification.base`: base parameters by pivoted QR.
- :mod:`~pru_upr.identification.excitation`: rest-to-rest Fourier excitations.
- :mod:`~pru_upr.identification.estimate`: filtering, the fit with the drives' efficiencies
  as unknowns (:mod:`~pru_upr.identification.efficiency`: what motor-side forces determine,
  and the scale a payload run or a known value fixes), the physically consistent SDP estimate
  and the nearest valid ``Parameters`` (:mod:`~pru_upr.identification.consistent`); the result
  (:mod:`~pru_upr.identification.result`) predicts, reports and plots.
- :mod:`~pru_upr.identification.synthetic`: measurements the package simulates itself.
- :mod:`~pru_upr.identification.io`: the data CSV (t, q1, q2, q3, tau1, tau2, tau3).

Nothing here imports Pinocchio (the Pinocchio regressor lives in :mod:`pru_upr.pinocchio.regressor`).
"""

from pru_upr.identification.base import BaseParameters, base_parameters, find_base, random_states
from pru_upr.identification.estimate import PayloadRun, determined_alone, identify, preprocess
from pru_upr.identification.excitation import Excitation, FourierMotion, excitation
from pru_upr.identification.io import IDENTIFY_COLUMNS, read_csv, write_csv
from pru_upr.identification.layout import (
    N_PARAMETERS,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    parameter_vector,
    parameters_from_vector,
)
from pru_upr.identification.regressor import motor_side_regressor, regressor
from pru_upr.identification.result import SCALE_STATEMENT, Efficiencies, Identification
from pru_upr.identification.synthetic import Measurements, demo_truth, motor_side_forces, simulate_measurements

__all__ = [
    "IDENTIFY_COLUMNS",
    "N_PARAMETERS",
    "PARAMETER_NAMES",
    "PARAMETER_UNITS",
    "SCALE_STATEMENT",
    "BaseParameters",
    "Efficiencies",
    "Excitation",
    "FourierMotion",
    "Identification",
    "Measurements",
    "PayloadRun",
    "base_parameters",
    "demo_truth",
    "determined_alone",
    "excitation",
    "find_base",
    "identify",
    "motor_side_forces",
    "motor_side_regressor",
    "parameter_vector",
    "parameters_from_vector",
    "preprocess",
    "random_states",
    "read_csv",
    "regressor",
    "simulate_measurements",
    "write_csv",
]
