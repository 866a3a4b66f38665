"""The 79 standard dynamic parameters: re-exported from :mod:`pru_upr.inertial_parameters`.

The layout lives in the base layer so that the Pinocchio regressor (solver layer) can fill the
same columns without importing this analysis package.
"""

from pru_upr.inertial_parameters import (
    BODY_PARAMETERS,
    DRIVE_NAMES,
    DRIVE_PARAMETERS,
    N_BODY_PARAMETERS,
    N_PARAMETERS,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    PER_BODY,
    PER_DRIVE,
    body_from_vector,
    body_slice,
    body_vector,
    centroidal,
    drive_columns,
    drive_from_vector,
    drive_slice,
    drive_vector,
    inertia_entries,
    inertia_matrix,
    parameter_vector,
    parameters_from_vector,
    pseudo_inertia,
    transform_matrix,
    vector_from_pseudo_inertia,
)

__all__ = [
    "BODY_PARAMETERS",
    "DRIVE_NAMES",
    "DRIVE_PARAMETERS",
    "N_BODY_PARAMETERS",
    "N_PARAMETERS",
    "PARAMETER_NAMES",
    "PARAMETER_UNITS",
    "PER_BODY",
    "PER_DRIVE",
    "body_from_vector",
    "body_slice",
    "body_vector",
    "centroidal",
    "drive_columns",
    "drive_from_vector",
    "drive_slice",
    "drive_vector",
    "inertia_entries",
    "inertia_matrix",
    "parameter_vector",
    "parameters_from_vector",
    "pseudo_inertia",
    "transform_matrix",
    "vector_from_pseudo_inertia",
]
