"""The result of a calibration: the identified robot, its tracker, prediction and compensation."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from pru_upr.calibration import checks
from pru_upr.calibration import observability as cj
from pru_upr.calibration.frames import TrackerFrame, measure
from pru_upr.calibration.model import ErrorModel, checked_params
from pru_upr.errors import ConvergenceError, SingularityError, WorkspaceError
from pru_upr.parameters import Parameters
from pru_upr.summary import summary_repr

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Array = NDArray[np.float64]

#: Tolerance of the compensation's Newton solve on the reflector position (m).
COMPENSATION_TOLERANCE = 1e-11
#: Finite-difference step of the compensation's Jacobians (m or rad).
_STEP = 1e-7


@dataclass(frozen=True)
class Fit:
    """One Levenberg-Marquardt fit.

    Attributes:
        x: Build errors (k,) in the model's order (m or rad); zero where not fitted.
        frame: The tracker frame.
        reflector: The reflector r (3,) in the platform frame (m).
        free: Indices into theta of the unknowns fitted.
        covariance: Covariance of the fitted unknowns in scaled units (1 mm, 1 mrad).
        sigma_hat: Noise per reading estimated from the residual (m).
        residual: Model minus measured (N, 3), tracker frame (m).
        eta: Poses (N, 3) of the readings under x.
        nfev: Model evaluations the fit took.
    """

    __repr__ = summary_repr

    x: Array
    frame: TrackerFrame
    reflector: Array
    free: tuple[int, ...]
    covariance: Array
    sigma_hat: float
    residual: Array
    eta: Array
    nfev: int

    @property
    def errors(self) -> Array:
        """|model - measured| (N,) per pose, 3D (m)."""
        return np.asarray(np.linalg.norm(self.residual, axis=1))

    @property
    def rms_per_axis(self) -> float:
        """Rms residual per axis (m)."""
        return float(np.sqrt(np.mean(self.residual**2)))

    @property
    def rms(self) -> float:
        """Rms 3D residual per pose (m)."""
        return float(np.sqrt(np.mean(np.sum(self.residual**2, axis=1))))


@dataclass(frozen=True)
class Calibration:
    """A calibrated robot and its tracker, from :func:`pru_upr.calibration.calibrate`.

    Attributes:
        model: The error model that was fitted.
        q: Encoder readings of the campaign (N, 3) (m).
        measured: Tracker readings of the campaign (N, 3) (m).
        sigma: The tracker noise per axis the fit was told (m).
        before: The fit of the tracker frame and reflector alone, nominal geometry.
        after: The full fit (identified build errors, frame, reflector).
        identifiability: The identified unknowns on the campaign's poses.
        reference: The identifiable unknowns of a rich campaign on this model.
        starts: What each start tried gave (reflector guess, registration, LM).
    """

    def __repr__(self) -> str:
        n_err = len(self.identifiability.identified) - 9
        return (
            f"Calibration({self.q.shape[0]} poses, {n_err} build-error combinations identified "
            f"(+ tracker frame and reflector), rms error {self.before.rms * 1e6:.4g} um before, "
            f"{self.after.rms * 1e6:.4g} um after; tracker noise {self.sigma * 1e6:.3g} um per axis)"
        )

    model: ErrorModel
    q: Array
    measured: Array
    sigma: float
    before: Fit
    after: Fit
    identifiability: cj.Identifiability
    reference: cj.Identifiability
    starts: tuple[str, ...]

    # The identified robot and tracker ----------------------------------------------------------
    @property
    def params(self) -> Parameters:
        """The parameter set with the identified build errors (the others at nominal)."""
        return checked_params(self.model, self.after.x)

    @property
    def errors(self) -> dict[str, float]:
        """Every build error of the model by name (m or rad): identified, or 0 (nominal)."""
        return {n: float(v) for n, v in zip(self.model.names, self.after.x, strict=True)}

    @property
    def offsets(self) -> Array:
        """The identified encoder zero offsets (3,) (m): q = reading + offset."""
        return self.model.offsets(self.after.x)

    @property
    def frame(self) -> TrackerFrame:
        """The tracker frame in the base frame."""
        return self.after.frame

    @property
    def reflector(self) -> Array:
        """The reflector's position (u, v, w) on the platform, platform frame (m)."""
        return self.after.reflector

    @property
    def identified(self) -> tuple[str, ...]:
        """Names of the fitted unknowns: the nine tracker and reflector ones, then the build errors."""
        return tuple(self.identifiability.names[i] for i in self.identifiability.identified)

    @property
    def values(self) -> Array:
        """Value of each fitted unknown (m or rad): R_t as a rotation vector, t_t, r, x."""
        rotvec = Rotation.from_matrix(self.frame.rotation).as_rotvec()
        theta = np.concatenate([rotvec, self.frame.translation, self.reflector, self.after.x])
        return theta[list(self.identifiability.identified)]

    @property
    def std(self) -> Array:
        """Standard deviation of each fitted unknown (m or rad), from the fit's covariance."""
        s = cj.scales(self.model)[list(self.after.free)]
        return np.sqrt(np.diag(self.after.covariance)) * s

    # Prediction and compensation ---------------------------------------------------------------
    def predict(self, q: ArrayLike) -> Array:
        """Reflector positions (N, 3) in the tracker frame (m) from encoder readings (N, 3).

        Raises:
            InputError: Bad shape or NaN rows.
            WorkspaceError: A reading is outside the limits or reaches no pose.
        """
        qq = checks.rows(q, "q")
        checks.readings_inside(self.model.nominal, qq)
        _, p, R = self.model.platform(self.after.x, qq)
        return measure(p, R, self.reflector, self.frame)

    def predict_uncalibrated(self, q: ArrayLike) -> Array:
        """What the nominal geometry predicts (N, 3), with its own best tracker frame and reflector."""
        qq = checks.rows(q, "q")
        _, p, R = self.model.platform(self.before.x, qq)
        return measure(p, R, self.before.reflector, self.before.frame)

    def prediction_std(self, q: ArrayLike) -> Array:
        """Expected 3D prediction error (N,) at readings q (m) from the noise alone: sqrt(trace J C J^T)."""
        qq = checks.rows(q, "q")
        eta, _, _ = self.model.platform(self.after.x, qq)
        J = cj.jacobian(self.model, self.after.x, self.frame, self.reflector, qq, eta)
        A = J[:, :, list(self.after.free)] * cj.scales(self.model)[list(self.after.free)]
        return np.sqrt(np.einsum("nij,jk,nik->n", A, self.after.covariance, A))

    def floor(self, q: ArrayLike | None = None) -> float:
        """Rms 3D prediction error the noise allows at readings q (m); the campaign's own by default."""
        s = self.prediction_std(self.q if q is None else q)
        return float(np.sqrt(np.mean(s**2)))

    def compensate(self, targets: ArrayLike) -> Array:
        """Encoder readings (N, 3) that put the real reflector at targets (N, 3) given in the tracker frame.

        The pose is solved on the identified closed form first (Newton on p + R r = the target
        in the base frame), its readings by the identified IK, then refined by Newton on
        :meth:`predict` itself.

        Raises:
            InputError: Bad shape or NaN rows.
            WorkspaceError: A target is out of reach or outside the limits (naming the row).
            SingularityError: A target's pose is too near a singularity (naming the row).
            ConvergenceError: Newton's method did not converge for a target (naming the row).
        """
        return compensate(self.model, self.after, targets)

    def compensate_uncalibrated(self, targets: ArrayLike) -> Array:
        """The readings the nominal geometry would command for the targets (its own frame and reflector)."""
        return compensate(self.model, self.before, targets)

    # Presentation -------------------------------------------------------------------------------
    def report(self) -> str:
        """Markdown: the identified combinations with their deviations, the residual before and after."""
        from pru_upr.calibration.report import markdown

        return markdown(self)

    def figure(self) -> Figure:
        """Error per pose before and after calibration, and their histograms (a matplotlib Figure)."""
        from pru_upr.plots import calibration_figure

        return calibration_figure(self)


def compensate(model: ErrorModel, fit: Fit, targets: ArrayLike) -> Array:
    """Encoder readings (N, 3) that put the reflector of the robot ``fit.x`` at targets in ``fit.frame``.

    See :meth:`Calibration.compensate`.
    """
    y = checks.rows(targets, "targets")
    b = fit.frame.to_base(y)
    r, x = fit.reflector, fit.x

    def pose_residual(eta: Array) -> Array:
        p, R = model.pose(x, eta)
        return p + np.einsum("nij,j->ni", R, r) - b

    start = np.column_stack([b[:, 2] - r[2], np.zeros(len(b)), np.zeros(len(b))])
    eta = newton(pose_residual, start, "target")
    params = checked_params(model, x)
    try:
        checks.poses_inside(params, eta)
    except (WorkspaceError, SingularityError) as exc:
        exc.args = (f"target {exc}",)
        raise
    q0 = model.readings(x, eta)

    def reading_residual(q: Array) -> Array:
        _, p, R = model.platform(x, q, eta_guess=eta)
        return measure(p, R, r, fit.frame) - y

    q = newton(reading_residual, q0, "target")
    checks.readings_inside(model.nominal, q + model.offsets(x))
    return q


def newton(fun: Callable[[Array], Array], x0: Array, what: str, max_iter: int = 30) -> Array:
    """Solve fun(x) = 0 row by row, x (N, 3) -> (N, 3), by Newton's method with central differences.

    Raises:
        ConvergenceError: A row's residual stays above :data:`COMPENSATION_TOLERANCE` (naming it).
    """
    x = np.array(x0, dtype=float)
    f = fun(x)
    for _ in range(max_iter):
        norm = np.abs(f).max(axis=1)
        if (norm <= COMPENSATION_TOLERANCE).all():
            return x
        J = np.empty((x.shape[0], 3, 3))
        for j in range(3):
            d = np.zeros(3)
            d[j] = _STEP
            J[:, :, j] = (fun(x + d) - fun(x - d)) / (2 * _STEP)
        try:
            step = np.linalg.solve(J, f[..., None])[..., 0]
        except np.linalg.LinAlgError as exc:
            i = int(np.argmin(np.abs(np.linalg.det(J))))
            raise ConvergenceError(f"{what} row {i}: singular Jacobian in the compensation solve") from exc
        x = x - step
        f = fun(x)
    norm = np.abs(f).max(axis=1)
    if (norm > COMPENSATION_TOLERANCE).any():
        i = int(np.argmax(norm))
        raise ConvergenceError(
            f"{what} row {i}: the compensation solve left {norm[i]:.3g} m after {max_iter} Newton steps",
            residual=float(norm[i]),
            tolerance=COMPENSATION_TOLERANCE,
            iterations=max_iter,
        )
    return x
