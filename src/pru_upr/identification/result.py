"""The result of :func:`pru_upr.identification.identify`: estimates, efficiencies, prediction, report, figure."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.drives import DriveArrays
from pru_upr.errors import InputError
from pru_upr.identification import layout as L
from pru_upr.identification.base import BaseParameters
from pru_upr.identification.efficiency import SCALE_STATEMENT as SCALE_STATEMENT
from pru_upr.identification.regressor import regressor
from pru_upr.parameters import Parameters

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from pru_upr.identification.estimate import Processed

Array = NDArray[np.float64]

#: Columns of the armatures in the 79 standard parameters.
ARMATURE = np.array([L.N_BODY_PARAMETERS + L.PER_DRIVE * i for i in range(3)])


@dataclass(frozen=True)
class Efficiencies:
    """What the data determine about the drives' efficiencies, and the scale that fixes the rest.

    ``kappa = (e_1 e_2 e_3)^(1/3)`` is the geometric mean of the forward efficiencies (the
    scale, :mod:`pru_upr.identification.efficiency`).

    Attributes:
        forward_gain: (3,) u_i = kappa / e_i, determined (their product is 1).
        back_gain: (3,) w_i = kappa b_i, determined.
        product: (3,) e_i b_i, forward times back efficiency per actuator, determined.
        product_std: (3,) its standard deviation.
        ratio: (3,) e_i / kappa, each forward efficiency relative to their geometric mean, determined.
        ratio_std: (3,) its standard deviation.
        scale: kappa, as fixed by ``scale_source``.
        scale_std: Its standard deviation (nan when the nominal set's value was taken).
        scale_source: ``"payload run"``, ``"known values"`` or ``"nominal set"``.
        bounds: (lowest, highest) kappa for which every efficiency is <= 1 (by the data alone).
        forward: (3,) e_i at that scale (at most 1).
        back: (3,) b_i at that scale (at most 1).
        notes: What was clipped or assumed, in words.
    """

    forward_gain: Array
    back_gain: Array
    product: Array
    product_std: Array
    ratio: Array
    ratio_std: Array
    scale: float
    scale_std: float
    scale_source: str
    bounds: tuple[float, float]
    forward: Array
    back: Array
    notes: tuple[str, ...] = ()


def gained_columns(base: BaseParameters) -> NDArray[np.intp]:
    """Standard columns of the base parameters that carry the efficiency (all but the armatures)."""
    ind = np.asarray(base.independent)
    return ind[~np.isin(ind, ARMATURE)]


def armature_positions(base: BaseParameters) -> list[int | None]:
    """Position in the base vector of each actuator's armature (None when it is not a base parameter)."""
    return [base.independent.index(int(c)) if int(c) in base.independent else None for c in ARMATURE]


def motor_forces(Y: Array, pi: Array, forward_gain: Array, back_gain: Array) -> Array:
    """Motor-side forces (N, 3) of standard parameters pi (79,), regressor Y (N, 3, 79).

    ``forward_gain`` (3,) multiplies the linear-side force while it drives the load (1 /
    efficiency), ``back_gain`` (3,) otherwise (back efficiency).
    """
    p = pi.copy()
    p[ARMATURE] = 0.0
    lin = Y @ p
    qd = Y[:, [0, 1, 2], ARMATURE + 1]
    qdd = Y[:, [0, 1, 2], ARMATURE]
    return np.where(lin * qd >= 0.0, forward_gain, back_gain) * lin + pi[ARMATURE] * qdd


def determined_forces(Y: Array, base: BaseParameters, theta: Array, gains: Array) -> Array:
    """Motor-side forces (N, 3) from what the data determine: scaled base parameters and gains.

    ``f_i = g_i L_i + m_a,i q_ddot_i`` with ``L_i = Y_i theta`` (the gained base columns),
    ``g_i = u_i`` when ``L_i q_dot_i >= 0`` and ``w_i`` otherwise.
    """
    cols = gained_columns(base)
    ind = list(base.independent)
    th = np.array([theta[ind.index(int(c))] for c in cols])
    lin = Y[:, :, cols] @ th
    qd = Y[:, [0, 1, 2], ARMATURE + 1]
    g = np.where(lin * qd >= 0.0, gains[:, 0], gains[:, 1])
    out = g * lin
    for i, k in enumerate(armature_positions(base)):
        if k is not None:
            out[:, i] += theta[k] * Y[:, i, ARMATURE[i]]
    return out


@dataclass(frozen=True)
class Identification:
    """Identified dynamic parameters, the drives' efficiencies, and how well they fit.

    Attributes:
        base: The base parameters (their names and combinations).
        theta: (r,) the **scaled** base parameters the data determine: each gained base
            parameter over kappa (:class:`Efficiencies`), the armatures as they are.
        beta: (r,) the base parameters at the chosen scale (``theta`` x kappa, armatures as they are).
        beta_std: (r,) their standard deviations at that scale (the scale's own not included).
        sigma: (3,) noise rms of each axis (N), the WLS weights' inverse.
        residual_rms: (3,) rms of measured - predicted (determined model) per axis (N), rows used.
        residual_relative: (3,) that rms over the rms of the measured force, per axis.
        efficiency: The drives' efficiencies: what the data determine and the scale chosen.
        consistent: (79,) the physically consistent standard parameters (SDP) at that scale.
        consistent_residual_rms: (3,) its residual rms per axis (N).
        params: The nearest valid parameter set (BodyInertia form, the identified efficiencies).
        params_residual_rms: (3,) the residual rms of ``params`` per axis (N).
        nominal: The nominal parameter set (geometry, limits, ratios, the prior).
        condition: Condition number of the weighted, column-normalised base regressor.
        data: The processed data the fit used.
        predicted: (N, 3) motor-side forces of the determined model at the data's samples.
        branch_iterations: Fits until the motoring/braking branches settled.
        sdp_status: cvxpy's status of the consistent fit.
        notes: What was clipped or floored to make ``params`` valid, in words.
        payload: The processed payload run, when one was given.
        used: (N, 3) the rows the fit used (actuators faster than ``min_speed``).
        noise: (3,) the measured forces' noise level (N rms), from their content above the
            cut-off away from reversals, no model involved (:meth:`Processed.noise`).
    """

    base: BaseParameters
    theta: Array
    beta: Array
    beta_std: Array
    sigma: Array
    residual_rms: Array
    residual_relative: Array
    efficiency: Efficiencies
    consistent: Array
    consistent_residual_rms: Array
    params: Parameters
    params_residual_rms: Array
    nominal: Parameters
    condition: float
    data: Processed
    predicted: Array
    branch_iterations: int
    sdp_status: str
    notes: tuple[str, ...] = ()
    payload: Processed | None = None
    used: NDArray[np.bool_] | None = None
    noise: Array | None = None

    @property
    def beta_std_percent(self) -> Array:
        """Standard deviations in % of each base parameter's value (inf where the value is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 100.0 * self.beta_std / np.abs(self.beta)

    @property
    def drives(self) -> DriveArrays:
        """The drives of :attr:`params` (identified efficiencies, the nominal ratios)."""
        return DriveArrays.of(self.params.drives)

    def predict(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, estimate: str = "consistent") -> Array:
        """Motor-side forces (N, 3) (N) of a motion: rigid forces, friction, armature, efficiency.

        ``"least_squares"`` uses only what the data determine (the scaled base parameters and
        the gains); ``"consistent"`` (the default) the SDP's standard parameters with the
        efficiencies at the chosen scale, whose product is again only what the data determine
        (the SDP's constraints are cones, blind to the scale), so neither depends on the
        efficiencies the nominal set assumed. When no scale keeps every efficiency <= 1 (drives
        the data cannot tell from lossless), the efficiencies are clipped to 1 at a scale
        independent of the nominal set, and the SDP fits with those physical ones. The
        physical constraints make ``"consistent"`` the better predictor away from the
        excitation. ``"parameters"`` uses :attr:`params`, the nearest valid set.

        Args:
            eta: (3,) or (N, 3) poses (m, rad).
            eta_dot: Their rates.
            eta_ddot: Their accelerations.
            estimate: ``"least_squares"``, ``"consistent"`` or ``"parameters"``.

        Raises:
            InputError: Unknown estimate, bad shapes.
            WorkspaceError, SingularityError: As the regressor.
        """
        if estimate not in ("least_squares", "consistent", "parameters"):
            raise InputError(
                f"estimate must be 'least_squares', 'consistent' or 'parameters', got {estimate!r}", name="estimate"
            )
        Y = regressor(self.nominal, eta, eta_dot, eta_ddot, enforce_limits=False)
        single = Y.ndim == 2
        if single:
            Y = Y[None]
        if estimate == "least_squares":
            gains = np.stack([self.efficiency.forward_gain, self.efficiency.back_gain], axis=1)
            F = determined_forces(Y, self.base, self.theta, gains)
        elif estimate == "consistent":
            e = self.efficiency
            F = motor_forces(Y, self.consistent, 1.0 / e.forward, e.back)
        else:
            d = self.drives
            F = motor_forces(Y, L.parameter_vector(self.params), 1.0 / d.efficiency, d.back_efficiency)
        return F[0] if single else F

    def report(self) -> str:
        """A Markdown report: data, filter, efficiencies and scale, fit per axis, base parameters, bodies."""
        from pru_upr.identification.report import report

        return report(self)

    def figure(self) -> Figure:
        """Measured and predicted motor-side forces, and the residual beside the noise level, per axis."""
        from pru_upr.identification.report import figure

        return figure(self)
