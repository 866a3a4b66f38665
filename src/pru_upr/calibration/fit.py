"""Levenberg-Marquardt fit of a tracker campaign: build errors, tracker frame, reflector.

:func:`calibrate` starts from the nominal geometry and the rigid registration of the measured
points onto the nominal model's (:func:`~pru_upr.calibration.frames.register`), finds the
identifiable unknowns on the campaign's own poses
(:func:`~pru_upr.calibration.observability.identifiable`), and fits them with
``scipy.optimize.least_squares(method="lm")`` on the closed-loop model (forward kinematics of
each reading). It also fits the tracker frame and the reflector alone with the nominal geometry:
the "before" residual, what the robot achieves uncalibrated.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from pru_upr.calibration import checks
from pru_upr.calibration import observability as cj
from pru_upr.calibration.frames import TrackerFrame, measure, register
from pru_upr.calibration.model import ErrorModel, error_model
from pru_upr.calibration.plan import candidate_poses
from pru_upr.calibration.result import Calibration, Fit
from pru_upr.errors import ConvergenceError, InputError, ParameterError, SingularityError, WorkspaceError
from pru_upr.parameters import Parameters

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

#: Default noise of the tracker per axis (m): a laser tracker at 1-2 m.
DEFAULT_SIGMA = 1e-5
#: A fit whose rms residual per axis is below this many sigma needs no further start.
GOOD_FIT = 3.0
#: Residual (m) of every reading at a step the model cannot evaluate (see ``_Problem.residual``).
OUT_OF_MODEL = 1.0
#: Largest build error a fit may reach (m, rad): beyond 1 cm or 0.1 rad an "error" is another
#: robot, and a fit heading there has data the model does not describe (a step is refused).
MAX_BUILD_ERROR = (1e-2, 0.1)


class _Problem:
    """The residual and Jacobian of one fit, in scaled unknowns over a chosen subset of theta."""

    def __init__(
        self,
        model: ErrorModel,
        q: Array,
        measured: Array,
        frame: TrackerFrame,
        reflector: Array,
        free: tuple[int, ...],
        eta: Array,
        x0: Array | None = None,
    ) -> None:
        self.model, self.q, self.measured = model, q, measured
        self.x0 = np.zeros(len(model.names)) if x0 is None else x0
        self.frame0, self.r0 = frame, reflector
        self.free = list(free)
        self.scale = cj.scales(model)[self.free]
        self.k = len(model.names)
        self.eta = eta
        self.build_free = any(i >= cj.NUISANCE for i in self.free)
        unit = {"m": MAX_BUILD_ERROR[0], "rad": MAX_BUILD_ERROR[1]}
        self.limit = np.array([unit[u] for u in model.units])

    def unpack(self, s: Array) -> tuple[Array, TrackerFrame, Array]:
        theta = np.zeros(cj.NUISANCE + self.k)
        theta[self.free] = s * self.scale
        frame = self.frame0.moved(theta[0:3], theta[3:6])
        return self.x0 + theta[cj.NUISANCE :], frame, self.r0 + theta[6:9]

    def residual(self, s: Array) -> Array:
        x, frame, r = self.unpack(s)
        if (np.abs(x) > self.limit).any():
            return np.full(self.measured.size, OUT_OF_MODEL)
        try:
            eta, p, R = self.model.platform(x, self.q, eta_guess=self.eta)
        except (ParameterError, WorkspaceError, SingularityError, ConvergenceError):
            # a step to a robot that cannot exist or reach the readings: a residual far above any
            # real one, so that Levenberg-Marquardt refuses the step and shortens the next (the
            # same for errors beyond MAX_BUILD_ERROR, above)
            return np.full(self.measured.size, OUT_OF_MODEL)
        self.eta = eta
        return (measure(p, R, r, frame) - self.measured).reshape(-1)

    def jacobian(self, s: Array) -> Array:
        x, frame, r = self.unpack(s)
        # the poses at s itself: the last residual may have been a rejected trial step
        eta, _, _ = self.model.platform(x, self.q, eta_guess=self.eta)
        J = cj.jacobian(self.model, x, frame, r, self.q, eta, build=self.build_free)
        A = J.reshape(-1, J.shape[-1])
        # The frame rotation moves about the current frame: the columns above are exact there;
        # at s they differ from d/ds by O(|rho|), which the LM step absorbs.
        return A[:, self.free] * self.scale

    def solve(self, max_nfev: int) -> tuple[Array, scipy.optimize.OptimizeResult]:
        s0 = np.zeros(len(self.free))
        res = scipy.optimize.least_squares(
            self.residual, s0, jac=self.jacobian, method="lm", max_nfev=max_nfev, xtol=1e-12, ftol=1e-12
        )
        return np.asarray(res.x), res


def _fit(
    model: ErrorModel,
    q: Array,
    measured: Array,
    frame: TrackerFrame,
    r: Array,
    free: tuple[int, ...],
    eta: Array,
    max_nfev: int,
) -> tuple[Fit, scipy.optimize.OptimizeResult]:
    prob = _Problem(model, q, measured, frame, r, free, eta)
    s, res = prob.solve(max_nfev)
    x, frame_f, r_f = prob.unpack(s)
    # Re-centre on the solution so that the covariance is taken at the solution's own frame.
    prob2 = _Problem(model, q, measured, frame_f, r_f, free, prob.eta, x0=x)
    resid = prob2.residual(np.zeros(len(free)))
    A = prob2.jacobian(np.zeros(len(free)))
    dof = max(resid.size - len(free), 1)
    sigma_hat = float(np.sqrt(resid @ resid / dof))
    cov = np.asarray(sigma_hat**2 * np.linalg.pinv(A.T @ A), dtype=float)
    fit = Fit(
        x=x,
        frame=frame_f,
        reflector=r_f,
        free=free,
        covariance=cov,
        sigma_hat=sigma_hat,
        residual=resid.reshape(-1, 3),
        eta=prob2.eta,
        nfev=int(res.nfev),
    )
    return fit, res


def calibrate(
    nominal: Parameters,
    q: ArrayLike,
    measured: ArrayLike,
    measure: str = "position",
    *,
    sigma: float = DEFAULT_SIGMA,
    reflector: ArrayLike | None = None,
    max_evaluations: int = 100,
    first_row: int = 0,
) -> Calibration:
    """Identify build errors, the tracker frame and the reflector from a tracker campaign.

    Args:
        nominal: The nominal parameter set (the drawing's robot).
        q: Encoder readings (N, 3) at each measured pose (m).
        measured: Reflector positions (N, 3) the tracker gave, in its own frame (m).
        measure: ``"position"``: the tracker measures one reflector's position.
        sigma: The tracker's noise per axis (m); used to judge the fit (units, convergence).
        reflector: A guess of the reflector's position on the platform (u, v, w) (m); the tool
            point (0, 0, H) by default. The fit also tries the platform centre and (0, 0, 2H)
            when a start does not reach the noise.
        max_evaluations: Largest number of model evaluations per Levenberg-Marquardt run (a
            campaign of the kind the issue describes needs fewer than ten).
        first_row: Number of the first row in error messages (2 for a CSV with a header).

    Returns:
        The :class:`~pru_upr.calibration.result.Calibration`.

    Raises:
        InputError: Bad shapes, NaN rows (naming the row), measurements not in m ("units?"), a
            reflector guess that is not 3 finite numbers.
        WorkspaceError: A reading is outside the actuator limits or reaches no pose (naming the row).
        SingularityError: A pose is too near a singularity (naming the row).
        IdentificationError: Fewer poses than the identifiable combinations need (saying how many).
        ConvergenceError: No start converged (the residual and the starts tried).
    """
    checks.check_measure(measure)
    model = error_model(nominal)
    qq = checks.rows(q, "q", first_row=first_row)
    yy = checks.rows(measured, "measured", first_row=first_row)
    checks.same_rows(qq, yy)
    if not (isinstance(sigma, int | float) and np.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma must be a positive noise level in m, got {sigma!r}", name="sigma")
    checks.readings_inside(nominal, qq, first_row)
    x0 = np.zeros(len(model.names))
    eta0, p0, R0 = model.platform(x0, qq)
    checks.poses_inside(nominal, eta0, first_row)
    checks.units(p0, yy)
    ref = reference_identifiability(model)
    checks.enough_poses(qq.shape[0], ref.count, ref.build_errors)

    guess0 = checks.point(reflector, "reflector") if reflector is not None else np.array([0, 0, nominal.geometry.H])
    guesses = [guess0]
    guesses += [np.zeros(3), np.array([0.0, 0.0, 2.0 * nominal.geometry.H])]
    tried: list[str] = []
    best: tuple[Fit, Fit, cj.Identifiability] | None = None
    for guess in guesses:
        frame, r, reg_rms = register(p0, R0, yy, guess)
        J0 = cj.jacobian(model, x0, frame, r, qq, eta0)
        ident = cj.identifiable(model, J0)
        before, _ = _fit(model, qq, yy, frame, r, tuple(range(cj.NUISANCE)), eta0, max_evaluations)
        after, res = _fit(model, qq, yy, before.frame, before.reflector, ident.identified, before.eta, max_evaluations)
        rms = after.rms_per_axis
        tried.append(
            f"reflector guess {np.array2string(guess, precision=4)} m: registration rms {reg_rms:.3g} m, "
            f"LM {res.nfev} evaluations ({res.message.strip().rstrip('.')}), rms {rms:.3g} m per axis"
        )
        if res.status > 0 and np.isfinite(rms) and (best is None or rms < best[1].rms_per_axis):
            best = (before, after, ident)
        if best is not None and best[1].rms_per_axis < GOOD_FIT * sigma:
            break
    if best is None:
        raise ConvergenceError(
            "calibration did not converge from any start: " + "; ".join(tried),
            residual=float("nan"),
            tolerance=sigma,
            iterations=max_evaluations,
        )
    before, after, ident = best
    if after.rms_per_axis > checks.UNITS_RESIDUAL * sigma:
        raise InputError(
            f"units? the best fit leaves {after.rms_per_axis:.4g} m rms per axis, "
            f"{after.rms_per_axis / sigma:.3g} times the noise {sigma:.3g} m; are the readings in m "
            f"(q1, q2, q3 of the encoders, x, y, z of the tracker)? Tried: " + "; ".join(tried),
            name="measured",
            shape=yy.shape,
        )
    if after.rms_per_axis > GOOD_FIT * sigma:
        log.warning(
            "calibration: the residual %.3g m rms per axis is %.3g times the noise; the model does not "
            "explain everything in the data",
            after.rms_per_axis,
            after.rms_per_axis / sigma,
        )
    if ident.count < ref.count:
        log.warning(
            "calibration: these poses identify %d build-error combinations, a richer campaign %d; "
            "the others are kept at nominal",
            ident.count - cj.NUISANCE,
            ref.count - cj.NUISANCE,
        )
    return Calibration(
        model=model,
        q=qq,
        measured=yy,
        sigma=float(sigma),
        before=before,
        after=after,
        identifiability=ident,
        reference=ref,
        starts=tuple(tried),
    )


#: Poses of the reference set on which the identifiable build errors of a model are counted.
REFERENCE_POSES = 200


def reference_identifiability(model: ErrorModel, seed: int = 0) -> cj.Identifiability:
    """The build errors a rich campaign (200 random poses of the workspace) identifies on this model.

    This is the count the package quotes as "identifiable" for the geometry and the one
    :func:`calibrate` needs enough poses for.
    """
    eta = candidate_poses(model.nominal, REFERENCE_POSES, seed=seed)
    x0 = np.zeros(len(model.names))
    q = model.readings(x0, eta)
    r = np.array([0.0, 0.0, model.nominal.geometry.H])
    J = cj.jacobian(model, x0, TrackerFrame.identity(), r, q, eta)
    return cj.identifiable(model, J)
