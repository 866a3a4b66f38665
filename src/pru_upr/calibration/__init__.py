"""Kinematic calibration from laser-tracker measurements, and accuracy compensation (issue 22).

- :mod:`~pru_upr.calibration.frames`: the measurement model y = R_t^T (p + R r - t_t), the
  tracker frame, the rigid registration that starts a fit.
- :mod:`~pru_upr.calibration.model`: the error model interface (build errors <-> a parameter
  set and its platform poses) and its implementation on the ideal kinematics.
- :mod:`~pru_upr.calibration.observability`: the scaled identification Jacobian and which build
  errors position data identify (pivoted QR).
- :mod:`~pru_upr.calibration.fit`: :func:`calibrate` (Levenberg-Marquardt, scipy).
- :mod:`~pru_upr.calibration.result`: :class:`Calibration` (params, frame, reflector, predict,
  compensate, report, figure).
- :mod:`~pru_upr.calibration.plan`: :func:`calibration_poses`, chosen for observability.
- :mod:`~pru_upr.calibration.simulate`: :func:`simulate`, campaigns on a known build.
- :mod:`~pru_upr.calibration.io`: the campaign CSV (q1, q2, q3, x, y, z in m).

This is the analysis layer: it takes a :class:`~pru_upr.parameters.Parameters`, never a
``Robot``, and imports no presentation module (``Calibration.figure`` imports
:mod:`pru_upr.plots` when called).
"""

from pru_upr.calibration.fit import DEFAULT_SIGMA, calibrate, reference_identifiability
from pru_upr.calibration.frames import TrackerFrame, register
from pru_upr.calibration.io import CALIBRATION_COLUMNS, read_csv, write_csv
from pru_upr.calibration.model import BuildErrorModel, ErrorModel, error_model
from pru_upr.calibration.observability import Identifiability, identifiable, jacobian
from pru_upr.calibration.plan import CalibrationPlan, calibration_poses, candidate_poses
from pru_upr.calibration.result import Calibration, Fit
from pru_upr.calibration.simulate import DEMO_REFLECTOR, Campaign, readings_to_points, simulate

__all__ = [
    "CALIBRATION_COLUMNS",
    "DEFAULT_SIGMA",
    "DEMO_REFLECTOR",
    "BuildErrorModel",
    "Calibration",
    "CalibrationPlan",
    "Campaign",
    "ErrorModel",
    "Fit",
    "Identifiability",
    "TrackerFrame",
    "calibrate",
    "calibration_poses",
    "candidate_poses",
    "error_model",
    "identifiable",
    "jacobian",
    "read_csv",
    "readings_to_points",
    "reference_identifiability",
    "register",
    "simulate",
    "write_csv",
]
