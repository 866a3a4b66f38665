"""Estimating the dynamic parameters from measured motions (issue 14, section 3).

Data: times t, actuator positions q (encoders) and motor-side forces tau = motor torque x 2 pi /
lead, which hold the armature, the friction and the drives' efficiency losses. The steps:

1. **Checks**: enough samples, t strictly increasing and evenly spaced (the filter needs one
   sample rate, ``fs = 1 / median(dt)``), finite values; every failure names the sample.
2. **Poses**: eta from q by forward kinematics (:meth:`pru_upr.Robot.forward_kinematics`, the
   whole batch at once).
3. **Filtering and differentiation**: eta goes through a zero-phase Butterworth low-pass
   (``scipy.signal.butter`` order 4, ``filtfilt``: no delay, so the motion stays aligned with
   the forces). The cut-off defaults to ``fs / 20`` (50 Hz at 1 kHz), well above the few hertz
   an excitation contains and far below the encoder-quantisation noise that differentiation
   amplifies by (2 pi f)^2. Rates and accelerations are central differences
   (``numpy.gradient``) of the filtered eta. ``trim`` seconds at both ends, where the filter's
   start-up transient lives, are dropped (default 2 / cut-off). The forces are used as
   measured by default: their noise is white, which least squares averages out without bias,
   while low-passing them would smear the steps that Coulomb friction and the efficiency
   branch put in them at every reversal (the model has those steps sharp);
   ``filter_forces=True`` runs them through the same filter.
4. **Efficiency**: the drives' efficiencies are taken as known (``Parameters.drives`` of the
   robot): the motor side supplies ``g (tau_rigid + friction) + m_a q_ddot`` with
   ``g = 1 / efficiency`` while motoring and ``back_efficiency`` while braking
   (:func:`pru_upr.drives.motor_torque`). The branch of each sample is decided from the
   force the model predicts and re-decided after each fit until no sample changes (at most
   :data:`BRANCH_ITERATIONS` fits; the first from the measured force). Efficiency 1 (set it in
   the parameter set) gives the plain linear model.
5. **Weighted least squares** on the base parameters (:mod:`pru_upr.identification.base`).
   The rows of an actuator moving slower than ``min_speed`` (:data:`MIN_SPEED`, 5 mm/s) are
   left out: near a reversal, friction is not ``coulomb sign(q_dot)`` (stiction, Stribeck
   effect) and the efficiency branch flips, so a sample there carries a force step of tens of
   newtons that the estimated rate places a millisecond early or late (on simulated data those
   few rows were the whole misfit). The fits:
   ordinary least squares first, then each axis weighted by 1 / sigma_i, sigma_i the rms of
   its residual (Gautier's two-step WLS). Standard deviations from the covariance
   ``(Phi_w^T Phi_w)^-1``, in % of each value. A stacked base regressor of rank below the
   number of base parameters (relative tolerance :data:`DATA_RANK_TOLERANCE` on its
   column-normalised pivoted QR) raises :class:`~pru_upr.errors.IdentificationError` naming
   the rank and the base parameters the motion leaves undetermined, instead of returning noise.
6. **Physically consistent estimate** (cvxpy, Clarabel): the 79 standard parameters that fit
   the same weighted data, with every body's 4x4 pseudo-inertia positive semidefinite (the
   exact condition for a rigid body to exist: Wensing, Kim and Slotine 2017), masses >= 0
   (>= :data:`MIN_MASS` for the bodies that have mass in the nominal set), friction and
   armature >= 0. Least squares alone can return negative masses or inertias that no body
   has, which break simulation and the dynamic manipulability; the constraints cost little fit
   when the data are good. The standard parameters the data do not determine are pulled
   towards the nominal set by a small regulariser (weight :data:`PRIOR_WEIGHT` on unit-norm
   columns), so that they take plausible values rather than whatever the solver lands on.
7. **A full Parameters**: a :class:`~pru_upr.parameters.BodyInertia` holds principal moments
   along the body axes, so the consistent estimate is mapped onto that form by a bounded
   nonlinear least squares (``scipy.optimize.least_squares``) on (mass, centroid, second
   moments s >= 0) per body, started from the SDP solution and fitting the same objective.
   Any s >= 0 is a rigid body, so the result is consistent too.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from pru_upr.drives import DriveArrays
from pru_upr.errors import ConvergenceError, IdentificationError, InputError, WorkspaceError
from pru_upr.identification import layout as L
from pru_upr.identification.base import BaseParameters, base_parameters
from pru_upr.identification.regressor import motor_side_gain, motor_side_regressor, regressor
from pru_upr.parameters import BODY_NAMES, Parameters

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from pru_upr.robot import Robot

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Fewest samples :func:`identify` accepts.
MIN_SAMPLES = 100
#: Largest relative deviation of a time step from the median step.
UNEVEN_TOLERANCE = 1e-3
#: Butterworth order of the low-pass filter.
FILTER_ORDER = 4
#: Default cut-off as a fraction of the sample rate.
CUTOFF_FRACTION = 1.0 / 20.0
#: Relative rank tolerance on the data's column-normalised base regressor.
DATA_RANK_TOLERANCE = 1e-6
#: Actuator speed (m/s) below which a sample's row is left out of the fits (see step 5).
MIN_SPEED = 0.005
#: Fits at most while the motoring/braking branches settle.
BRANCH_ITERATIONS = 5
#: Smallest mass (kg) of a body that has mass in the nominal set.
MIN_MASS = 1e-3
#: Evaluations at most of the nonlinear fit that maps the SDP estimate onto Parameters (step 8).
NLS_EVALUATIONS = 100
#: Weight of the pull towards the nominal set, per unit-norm column (see module docstring).
PRIOR_WEIGHT = 1e-6

_ARMATURE = np.array([L.N_BODY_PARAMETERS + L.PER_DRIVE * i for i in range(3)])


# ---------------------------------------------------------------------------------------------
# Data checks and preprocessing
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Processed:
    """Measured data after forward kinematics, filtering and differentiation.

    Attributes:
        t: (N,) times kept (s).
        eta: (N, 3) filtered poses; eta_dot, eta_ddot their derivatives.
        tau: (N, 3) motor-side forces (N), as measured (filtered with ``filter_forces``).
        forces_filtered: Whether tau went through the low-pass.
        sample_rate: fs (Hz).
        cutoff: Low-pass cut-off (Hz).
        kept: (N,) indices of the kept samples in the input.
    """

    t: Array
    eta: Array
    eta_dot: Array
    eta_ddot: Array
    tau: Array
    sample_rate: float
    cutoff: float
    kept: NDArray[np.intp]
    forces_filtered: bool = False


def _as_columns(x: ArrayLike, name: str, n: int | None) -> Array:
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array, got {type(x).__name__}", name=name) from exc
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and a.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise InputError(f"{name} must have shape {want}, got {a.shape}", name=name, shape=a.shape)
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InputError(f"{name}[{i}, {j}] is {a[i, j]} (sample {i}); every value must be finite", name=name)
    return a


def check_samples(t: ArrayLike, q: ArrayLike, tau: ArrayLike) -> tuple[Array, Array, Array, float]:
    """Validated (t, q, tau) and the sample rate (Hz).

    Raises:
        InputError: Shapes, NaN or infinity, too few samples, t not increasing or not evenly
            spaced; each message names the sample.
    """
    try:
        tt = np.array(t, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"t must be a numeric array, got {type(t).__name__}", name="t") from exc
    if tt.ndim != 1:
        raise InputError(f"t must be 1-D, got shape {tt.shape}", name="t", shape=tt.shape)
    if not np.isfinite(tt).all():
        i = int(np.argmax(~np.isfinite(tt)))
        raise InputError(f"t[{i}] is {tt[i]}; every time must be finite", name="t")
    n = tt.size
    if n < MIN_SAMPLES:
        raise InputError(f"identification needs at least {MIN_SAMPLES} samples, got {n}", name="t", shape=tt.shape)
    qq = _as_columns(q, "q", n)
    ff = _as_columns(tau, "tau", n)
    dt = np.diff(tt)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        raise InputError(f"t must increase: t[{i}] = {tt[i]} s follows t[{i - 1}] = {tt[i - 1]} s", name="t")
    h = float(np.median(dt))
    dev = np.abs(dt - h) / h
    if dev.max() > UNEVEN_TOLERANCE:
        i = int(np.argmax(dev))
        raise InputError(
            f"t must be evenly spaced for the filter: step t[{i + 1}] - t[{i}] = {dt[i]:.6g} s differs from the "
            f"median step {h:.6g} s by {100 * dev[i]:.3g} % (tolerance {100 * UNEVEN_TOLERANCE:g} %); resample first",
            name="t",
        )
    return tt, qq, ff, 1.0 / h


def preprocess(
    robot: Robot,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    cutoff: float | None = None,
    trim: float | None = None,
    filter_forces: bool = False,
) -> Processed:
    """Forward kinematics, zero-phase low-pass and differentiation (module docstring, steps 1-3).

    Raises:
        InputError: As :func:`check_samples`, or a cut-off outside (0, fs/2).
        WorkspaceError: A q sample outside the actuator limits or out of reach (names it).
    """
    tt, qq, ff, fs = check_samples(t, q, tau)
    fc = CUTOFF_FRACTION * fs if cutoff is None else float(cutoff)
    if not (np.isfinite(fc) and 0 < fc < 0.5 * fs):
        raise InputError(f"cutoff must be in (0, {0.5 * fs:.6g}) Hz (half the sample rate), got {fc}", name="cutoff")
    try:
        eta = robot.forward_kinematics(qq)
    except (WorkspaceError, ConvergenceError) as exc:
        raise WorkspaceError(f"identify: forward kinematics of the measured q fails: {exc}") from exc
    b, a = scipy.signal.butter(FILTER_ORDER, fc / (0.5 * fs))
    h = 1.0 / fs
    eta_f = scipy.signal.filtfilt(b, a, eta, axis=0)
    tau_f = scipy.signal.filtfilt(b, a, ff, axis=0) if filter_forces else ff
    ed = np.gradient(eta_f, h, axis=0)
    edd = np.gradient(ed, h, axis=0)
    cut = int(np.ceil((2.0 / fc if trim is None else float(trim)) * fs))
    kept = np.arange(cut, tt.size - cut)
    if kept.size < MIN_SAMPLES:
        raise InputError(
            f"only {kept.size} samples remain after trimming {cut} at each end (filter start-up); "
            f"identification needs {MIN_SAMPLES}: record longer",
            name="t",
        )
    s = kept
    return Processed(tt[s], eta_f[s], ed[s], edd[s], tau_f[s], fs, fc, kept, filter_forces)


# ---------------------------------------------------------------------------------------------
# The result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Identification:
    """Identified dynamic parameters and how well they fit.

    Attributes:
        base: The base parameters (their names and combinations).
        beta: (r,) weighted least-squares estimate of the base parameters.
        beta_std: (r,) their standard deviations (same units).
        sigma: (3,) noise rms of each axis after the first fit (N), the WLS weights' inverse.
        residual_rms: (3,) rms of measured - predicted (WLS) per axis (N), over the rows used.
        residual_relative: (3,) that rms over the rms of the measured force, per axis.
        consistent: (79,) the physically consistent standard parameters (SDP).
        consistent_residual_rms: (3,) its residual rms per axis (N).
        params: The full parameter set of the consistent estimate in BodyInertia form.
        params_residual_rms: (3,) the residual rms of ``params`` per axis (N).
        nominal: The parameter set the robot held (geometry, limits, efficiencies, prior).
        condition: Condition number of the weighted, column-normalised base regressor.
        data: The processed data the fit used.
        predicted: (N, 3) motor-side forces of the WLS estimate at the data's samples.
        branch_iterations: Fits until the motoring/braking branches settled.
        sdp_status: cvxpy's status of the consistent fit.
    """

    base: BaseParameters
    beta: Array
    beta_std: Array
    sigma: Array
    residual_rms: Array
    residual_relative: Array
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

    @property
    def beta_std_percent(self) -> Array:
        """Standard deviations in % of each base parameter's value (inf where the value is 0)."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.beta_std / np.abs(self.beta)

    def predict(self, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, estimate: str = "consistent") -> Array:
        """Motor-side forces (N, 3) (N) of a motion: rigid forces, friction, armature, efficiency.

        Args:
            eta: (3,) or (N, 3) poses (m, rad).
            eta_dot: Their rates.
            eta_ddot: Their accelerations.
            estimate: ``"consistent"`` (the SDP's standard parameters), ``"least_squares"`` (the
                WLS base parameters) or ``"parameters"`` (:attr:`params`).

        Raises:
            InputError: Unknown estimate, bad shapes.
            WorkspaceError, SingularityError: As the regressor.
        """
        Y = regressor(self.nominal, eta, eta_dot, eta_ddot, enforce_limits=False)
        single = Y.ndim == 2
        if single:
            Y = Y[None]
        if estimate == "least_squares":
            F = _motor_forces_base(Y, self.base, self.beta, self.drives)
        elif estimate == "consistent":
            F = _motor_forces(Y, self.consistent, self.drives)
        elif estimate == "parameters":
            F = _motor_forces(Y, L.parameter_vector(self.params), self.drives)
        else:
            raise InputError(
                f"estimate must be 'consistent', 'least_squares' or 'parameters', got {estimate!r}", name="estimate"
            )
        return F[0] if single else F

    @property
    def drives(self) -> DriveArrays:
        """The drives' figures (efficiencies, ratios) of the nominal set."""
        return DriveArrays.of(self.nominal.drives)

    def report(self) -> str:
        """A Markdown report: data, filter, fit per axis, base parameters with their deviations."""
        d = self.data
        lines = [
            "# Dynamic parameter identification",
            "",
            f"- samples used: {d.t.size} ({d.t[0]:.4g} s to {d.t[-1]:.4g} s), sample rate {d.sample_rate:.6g} Hz",
            f"- filter: Butterworth order {FILTER_ORDER}, zero phase (filtfilt), cut-off {d.cutoff:.4g} Hz, on eta"
            f"{' and the forces' if d.forces_filtered else ' (forces as measured)'}",
            f"- base parameters: {self.base.count}; condition number of the weighted base regressor "
            f"(unit-norm columns) {self.condition:.4g}",
            f"- efficiency: known from the parameter set ({', '.join(f'{e:g}' for e in self.drives.efficiency)}"
            f" forward, {', '.join(f'{e:g}' for e in self.drives.back_efficiency)} back); "
            f"branches settled after {self.branch_iterations} fit(s)",
            f"- consistent fit (SDP): {self.sdp_status}",
            "",
            "| axis | rms measured (N) | rms residual WLS (N) | relative | consistent (N) | parameters (N) |",
            "|---|---|---|---|---|---|",
        ]
        rms = np.sqrt(np.mean(d.tau**2, axis=0))
        for i in range(3):
            lines.append(
                f"| q{i + 1} | {rms[i]:.4g} | {self.residual_rms[i]:.4g} | {100 * self.residual_relative[i]:.3g} % | "
                f"{self.consistent_residual_rms[i]:.4g} | {self.params_residual_rms[i]:.4g} |"
            )
        lines += ["", "| # | base parameter | WLS value | std (%) | consistent value |", "|---|---|---|---|---|"]
        cons = self.base.base_vector(self.consistent)
        pct = self.beta_std_percent
        for k, e in enumerate(self.base.expressions):
            lines.append(f"| {k} | `{e}` | {self.beta[k]:.6g} | {pct[k]:.3g} | {cons[k]:.6g} |")
        lines += ["", "## Identified bodies (consistent estimate, BodyInertia form)", ""]
        lines += ["| body | mass (kg) | centroid (m) | principal moments (kg m^2) |", "|---|---|---|---|"]
        for name, b in self.params.bodies.items():
            com = ", ".join(f"{x:.5g}" for x in b.com)
            mom = ", ".join(f"{x:.5g}" for x in b.moments)
            lines.append(f"| {name} | {b.mass:.5g} | ({com}) | ({mom}) |")
        lines += ["", "| drive | armature (kg) | viscous (N s/m) | Coulomb (N) |", "|---|---|---|---|"]
        for i, dr in enumerate(self.params.drives):
            lines.append(f"| {i + 1} | {dr.armature:.5g} | {dr.viscous:.5g} | {dr.coulomb:.5g} |")
        return "\n".join(lines) + "\n"

    def figure(self) -> Figure:
        """Measured against predicted motor-side forces per axis (a matplotlib Figure, no pyplot)."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9, 7), layout="constrained")
        axes = fig.subplots(3, 1, sharex=True)
        d = self.data
        cons = self.predict(d.eta, d.eta_dot, d.eta_ddot, "consistent")
        for i, ax in enumerate(axes):
            ax.plot(d.t, d.tau[:, i], color="0.3", lw=1.0, label="measured")
            ax.plot(d.t, self.predicted[:, i], color="tab:blue", lw=1.0, ls="--", label="WLS")
            ax.plot(d.t, cons[:, i], color="tab:orange", lw=1.0, ls=":", label="consistent (SDP)")
            ax.set_ylabel(f"tau{i + 1} motor side [N]")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle("Identification: measured and predicted motor-side forces")
        return fig


# ---------------------------------------------------------------------------------------------
# Forces of an estimate
# ---------------------------------------------------------------------------------------------
def _linear_side(Y: Array, pi: Array) -> Array:
    """tau_rigid + friction (N, 3) of standard parameters: every column but the armature's."""
    p = pi.copy()
    p[_ARMATURE] = 0.0
    return Y @ p


def _motor_forces(Y: Array, pi: Array, d: DriveArrays) -> Array:
    """Motor-side forces (N, 3) of standard parameters pi (79,), regressor Y (N, 3, 79)."""
    lin = _linear_side(Y, pi)
    qd = Y[:, [0, 1, 2], _ARMATURE + 1]
    qdd = Y[:, [0, 1, 2], _ARMATURE]
    return motor_side_gain(d, lin, qd) * lin + pi[_ARMATURE] * qdd


def _motor_forces_base(Y: Array, base: BaseParameters, beta: Array, d: DriveArrays, gain: Array | None = None) -> Array:
    """Motor-side forces of base parameters; the branch from the predicted force (iterated)."""
    qd = Y[:, [0, 1, 2], _ARMATURE + 1]
    if gain is None:
        gain = np.ones(qd.shape)
        for _ in range(BRANCH_ITERATIONS):
            lin = _base_linear_side(Y, base, beta, gain)
            new = motor_side_gain(d, lin, qd)
            if np.array_equal(new, gain):
                break
            gain = new
    return base.base_regressor(motor_side_regressor(Y, gain)) @ beta


def _base_linear_side(Y: Array, base: BaseParameters, beta: Array, gain: Array) -> Array:
    """tau_rigid + friction from base parameters, with the armature's base columns removed."""
    Yb = base.base_regressor(motor_side_regressor(Y, gain))
    qdd = Y[:, [0, 1, 2], _ARMATURE]
    arm = np.zeros(Y.shape[:2])
    for i, col in enumerate(_ARMATURE):
        if col in base.independent:
            arm[:, i] = beta[base.independent.index(int(col))] * qdd[:, i]
    return (Yb @ beta - arm) / gain


# ---------------------------------------------------------------------------------------------
# The estimation
# ---------------------------------------------------------------------------------------------
def _gram(A: Array, y: Array) -> tuple[Array, Array]:
    """A^T A and A^T y, the normal equations the fits below work on.

    Forming them is one pass over the tall (3N x r) matrix, while a QR of it was many times
    slower on a loaded machine; with unit-norm columns and the condition numbers an excitation
    has (< 1e5), the squared condition stays far from double precision's limit. numpy's own
    einsum loop is used rather than BLAS: on a machine whose cores are busy, a multithreaded
    BLAS call on these shapes was measured 10-30 times slower than a single-threaded one.
    """
    return np.einsum("ij,ik->jk", A, A), np.einsum("ij,i->j", A, y)


def _root(G: Array, b: Array) -> tuple[Array, Array]:
    """(R, z) with ``R^T R = G`` and ``R^T z = b`` (where G is regular).

    So ``|R x - z|^2 = x^T G x - 2 b^T x + const``.
    """
    lam, V = np.linalg.eigh(G)
    lam = np.clip(lam, 0.0, None)
    root = np.sqrt(lam)
    R = root[:, None] * V.T
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(root > 1e-12 * root.max(), (V.T @ b) / root, 0.0)
    return R, z


def _check_rank(Phi: Array, base: BaseParameters) -> None:
    """Raise IdentificationError when the column-normalised Phi (M, r) has rank < r (names the lost ones)."""
    norms = np.linalg.norm(Phi, axis=0)
    dead = np.flatnonzero(norms == 0)
    if dead.size:
        names = [base.expressions[k] for k in dead]
        raise IdentificationError(
            f"the motion does not excite {dead.size} of the {base.count} base parameters at all: {names}; "
            "use a richer excitation (Robot.excitation)",
            rank=base.count - dead.size,
            expected=base.count,
            undetermined=tuple(base.names[k] for k in dead),
        )
    Gn = _gram(Phi / norms, np.zeros(Phi.shape[0]))[0]
    R, _ = _root(Gn, np.zeros(Gn.shape[0]))
    # pivoted QR of a square root of the Gram matrix pivots as that of Phi itself would
    _, Rq, piv = scipy.linalg.qr(R, pivoting=True)
    d = np.abs(np.diag(Rq))
    rank = int(np.sum(d > DATA_RANK_TOLERANCE * d[0]))
    if rank < base.count:
        lost = piv[rank:]
        raise IdentificationError(
            f"the motion excites only {rank} of the {base.count} base-parameter directions (relative tolerance "
            f"{DATA_RANK_TOLERANCE:g}); these cannot be found from it: {[base.names[k] for k in lost]}. "
            "Use a richer excitation (Robot.excitation)",
            rank=rank,
            expected=base.count,
            undetermined=tuple(base.names[k] for k in lost),
        )


def _wls(Phi: Array, y: Array, used: NDArray[np.bool_]) -> tuple[Array, Array, Array, Array, float]:
    """Two-step WLS on (n*3, r) rows ordered sample-major (normal equations, Cholesky).

    Rows where ``used`` (n*3,) is False get weight 0. The normal equations of each axis are
    formed once; the ordinary and the weighted fit both sum them.

    Returns:
        beta, std, sigma (3,), weights (n*3,) and the condition number of the weighted,
        column-normalised regressor.
    """
    r = Phi.shape[1]
    u = used.astype(np.float64)
    P3 = (Phi * u[:, None]).reshape(-1, 3, r)
    y3 = (y * u).reshape(-1, 3)
    grams = [_gram(np.ascontiguousarray(P3[:, a]), np.ascontiguousarray(y3[:, a])) for a in range(3)]
    G = np.stack([g for g, _ in grams])  # (3, r, r): one per axis
    b = np.stack([v for _, v in grams])
    beta0 = scipy.linalg.cho_solve(scipy.linalg.cho_factor(G.sum(axis=0)), b.sum(axis=0))
    res = y3 - P3 @ beta0
    dof = np.maximum(used.reshape(-1, 3).sum(axis=0) - r / 3.0, 1.0)
    sigma = np.sqrt(np.sum(res**2, axis=0) / dof)
    sigma = np.where(sigma > 0, sigma, np.finfo(float).tiny)
    w2 = 1.0 / sigma**2
    w = np.tile(1.0 / sigma, res.shape[0]) * u
    Gw = np.einsum("a,aij->ij", w2, G)
    c = scipy.linalg.cho_factor(Gw)
    beta = scipy.linalg.cho_solve(c, np.einsum("a,ai->i", w2, b))
    std = np.sqrt(np.diag(scipy.linalg.cho_solve(c, np.eye(r))))
    dn = np.sqrt(np.diag(Gw))
    ev = np.linalg.eigvalsh(Gw / np.outer(dn, dn))
    return beta, std, sigma, w, float(np.sqrt(ev[-1] / ev[0]))


def identify(
    robot: Robot,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    *,
    cutoff: float | None = None,
    trim: float | None = None,
    filter_forces: bool = False,
    min_speed: float = MIN_SPEED,
    base: BaseParameters | None = None,
    solver: str = "CLARABEL",
) -> Identification:
    """Identify the dynamic parameters from measured (t, q, tau) (module docstring).

    Args:
        robot: The robot with its nominal parameter set (geometry, limits, drive efficiencies
            and ratios; its inertias are the prior for the directions the data leave free).
        t: (N,) evenly spaced, increasing times (s).
        q: (N, 3) actuator positions (m).
        tau: (N, 3) motor-side forces (N): motor torque x 2 pi / lead.
        cutoff: Low-pass cut-off (Hz); ``fs / 20`` by default.
        trim: Seconds dropped at each end after filtering; 2 / cutoff by default.
        filter_forces: Low-pass the forces too (module docstring, step 3).
        min_speed: Rows of an actuator slower than this (m/s) are left out (step 5).
        base: Base parameters (:func:`~pru_upr.identification.base.base_parameters` by default).
        solver: cvxpy solver of the consistent fit (``"CLARABEL"`` or ``"SCS"``).

    Returns:
        An :class:`Identification`.

    Raises:
        InputError: Bad samples (names the sample).
        WorkspaceError: q that forward kinematics cannot reach.
        IdentificationError: The motion excites too few directions (rank and names).
    """
    nominal = robot.params
    data = preprocess(robot, t, q, tau, cutoff, trim, filter_forces)
    base = base if base is not None else base_parameters(nominal)
    d = DriveArrays.of(nominal.drives)
    Y = regressor(nominal, data.eta, data.eta_dot, data.eta_ddot, enforce_limits=False)
    n = Y.shape[0]
    qd = Y[:, [0, 1, 2], _ARMATURE + 1]
    y = data.tau.reshape(-1)

    moving = np.abs(qd) >= min_speed  # (n, 3): rows away from a reversal of their actuator
    used = moving.ravel()
    if moving.sum(axis=0).min() < MIN_SAMPLES:
        i = int(np.argmin(moving.sum(axis=0)))
        raise IdentificationError(
            f"actuator q{i + 1} moves faster than min_speed = {min_speed:g} m/s in only "
            f"{int(moving[:, i].sum())} of {n} samples (need {MIN_SAMPLES}): the motion barely moves it",
            rank=0,
            expected=base.count,
        )
    gain = motor_side_gain(d, data.tau, qd)  # first branch guess from the measured force
    its = 0
    cond = 0.0
    Yb = base.base_regressor(Y)  # column selection commutes with the per-row gains
    keep = np.isin(np.asarray(base.independent), _ARMATURE)  # armature columns carry no gain
    for its in range(1, BRANCH_ITERATIONS + 1):
        Phi = np.where(keep, Yb, Yb * gain[..., None]).reshape(-1, base.count)
        if its == 1:
            _check_rank(Phi[used], base)
        beta, std, sigma, w, cond = _wls(Phi, y, used)
        arm = np.zeros((n, 3))
        for i, col in enumerate(_ARMATURE):
            if int(col) in base.independent:
                arm[:, i] = beta[base.independent.index(int(col))] * Y[:, i, col]
        new = motor_side_gain(d, ((Phi @ beta).reshape(n, 3) - arm) / gain, qd)
        if np.array_equal(new, gain):
            break
        gain = new
    pred = (Phi @ beta).reshape(n, 3)

    def rms(x: Array) -> Array:
        return np.sqrt(np.sum(x**2 * moving, axis=0) / moving.sum(axis=0))

    res_rms = rms(data.tau - pred)
    rel = res_rms / rms(data.tau)

    full = motor_side_regressor(Y, gain).reshape(-1, L.N_PARAMETERS)
    reduced = _reduced(full, y, w)
    consistent, status = _consistent(reduced, nominal, solver)
    cons_rms = rms(data.tau - (full @ consistent).reshape(n, 3))
    params = _to_parameters(reduced, consistent, nominal)
    par_rms = rms(data.tau - (full @ L.parameter_vector(params)).reshape(n, 3))
    logger.info("identify: WLS residual rms %s N, consistent %s N", res_rms, cons_rms)
    return Identification(
        base=base,
        beta=beta,
        beta_std=std,
        sigma=sigma,
        residual_rms=res_rms,
        residual_relative=rel,
        consistent=consistent,
        consistent_residual_rms=cons_rms,
        params=params,
        params_residual_rms=par_rms,
        nominal=nominal,
        condition=cond,
        data=data,
        predicted=pred,
        branch_iterations=its,
        sdp_status=status,
    )


def _must_have_mass(nominal: Parameters) -> list[bool]:
    return [getattr(nominal.bodies, b).mass > 0 for b in BODY_NAMES]


#: Typical magnitude of each kind of standard parameter, the unit the fits work in: masses
#: 1 kg, first moments 0.1 kg m, inertias 0.01 kg m^2, armature 10 kg, viscous 100 N s/m,
#: Coulomb 10 N (so that the solver sees numbers near 1).
TYPICAL = np.concatenate(
    [np.tile([1.0, 0.1, 0.1, 0.1, *([0.01] * 6)], len(BODY_NAMES)), np.tile([10.0, 100.0, 10.0], 3)]
)


def _reduced(full: Array, y: Array, w: Array) -> tuple[Array, Array, Array]:
    """(R, z, D): ``|R x - z|^2 = |W (full pi - y)|^2 / M + const`` for x = pi / TYPICAL.

    R (79, 79) is a square root of the weighted, rescaled normal matrix (the data in 79
    numbers, :func:`_root`); D (79,) the column norms that weight the prior, floored at 1e-3 of
    the largest so that parameters the data never see are still pulled towards the nominal set.
    """
    m = full.shape[0]
    A = full * (w / np.sqrt(m))[:, None] * TYPICAL
    G, b = _gram(A, y * w / np.sqrt(m))
    R, z = _root(G, b)
    D = np.sqrt(np.diag(G))
    return R, z, np.maximum(D, 1e-3 * D.max())


def _consistent(reduced: tuple[Array, Array, Array], nominal: Parameters, solver: str) -> tuple[Array, str]:
    """The SDP of the module docstring, step 6: (79,) standard parameters and cvxpy's status."""
    import cvxpy as cp

    R, z, D = reduced
    x0 = L.parameter_vector(nominal) / TYPICAL
    # one 4x4 PSD variable per body, its pseudo-inertia; pi_b is a fixed linear map of vec(J_b)
    basis = np.zeros((16, 4, 4))
    for i in range(4):
        for j in range(4):
            basis[i + 4 * j, i, j] = 1.0  # cvxpy's vec is column-major
    vec_to_pi = L.vector_from_pseudo_inertia(basis).T  # (10, 16)
    massive = _must_have_mass(nominal)
    Js = [cp.Variable((4, 4), PSD=True) for _ in BODY_NAMES]
    drives = cp.Variable(L.N_PARAMETERS - L.N_BODY_PARAMETERS, nonneg=True)
    pi = cp.hstack([vec_to_pi @ cp.vec(J, order="F") for J in Js] + [drives])
    x = cp.multiply(1.0 / TYPICAL, pi)
    cons = [J[3, 3] >= (MIN_MASS if massive[k] else 0.0) for k, J in enumerate(Js)]
    obj = cp.sum_squares(R @ x - z) + PRIOR_WEIGHT * cp.sum_squares(cp.multiply(D, x - x0))
    prob = cp.Problem(cp.Minimize(obj), cons)
    try:
        prob.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise ConvergenceError(f"the consistent (SDP) fit failed in {solver}: {exc}") from exc
    if pi.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise ConvergenceError(f"the consistent (SDP) fit ended with status {prob.status!r} in {solver}")
    return np.asarray(pi.value, dtype=np.float64), str(prob.status)


def _theta_of(pi: Array, nominal: Parameters) -> Array:
    """(m, c, s) per body and the nine drive numbers from standard parameters (start of step 7)."""
    out = []
    for name in BODY_NAMES:
        p = pi[L.body_slice(name)]
        m = max(float(p[0]), 0.0)
        if m <= 1e-9:
            out += [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            continue
        _, c, I_c = L.centroidal(p)
        S = 0.5 * np.trace(I_c) * np.eye(3) - I_c  # second moments about the centroid
        out += [m, *c, *np.clip(np.diag(S), 0.0, None)]
    out += list(np.clip(pi[L.N_BODY_PARAMETERS :], 0.0, None))
    return np.array(out)


_EYE = np.eye(3)
_SYM_I = np.array([0, 0, 1, 0, 1, 2])
_SYM_J = np.array([0, 1, 1, 2, 2, 2])
#: d moments / d s: moment i is the sum of the two second moments other than i
_DMOM = 1.0 - np.eye(3)


def _pi_of(theta: Array) -> tuple[Array, Array]:
    """Standard parameters (79,) of theta and their Jacobian (79, len(theta)), all bodies at once."""
    nb = len(BODY_NAMES)
    T = theta[: 7 * nb].reshape(nb, 7)
    m, c, s = T[:, 0], T[:, 1:4], T[:, 4:7]
    moments = s @ _DMOM  # (nb, 3)
    cc = np.einsum("bi,bi->b", c, c)
    shift = cc[:, None, None] * _EYE - c[:, :, None] * c[:, None, :]  # (nb, 3, 3)
    I_o = moments[:, :, None] * _EYE + m[:, None, None] * shift
    body = np.concatenate([m[:, None], m[:, None] * c, I_o[:, _SYM_I, _SYM_J]], axis=1)  # (nb, 10)
    pi = np.concatenate([body.ravel(), theta[7 * nb :]])
    Jb = np.zeros((nb, 10, 7))
    Jb[:, 0, 0] = 1.0
    Jb[:, 1:4, 0] = c
    Jb[:, 4:, 0] = shift[:, _SYM_I, _SYM_J]
    Jb[:, 1:4, 1:4] = m[:, None, None] * _EYE
    # d shift / d c_j = 2 c_j 1 - e_j c^T - c e_j^T
    dshift = (
        2.0 * c[:, :, None, None] * _EYE
        - _EYE[None, :, :, None] * c[:, None, None, :]
        - c[:, None, :, None] * _EYE[None, :, None, :]
    )  # (nb, j, 3, 3)
    Jb[:, 4:, 1:4] = m[:, None, None] * np.swapaxes(dshift[:, :, _SYM_I, _SYM_J], 1, 2)
    Jb[:, 4:, 4:7] = (_DMOM[:, :, None] * _EYE)[:, _SYM_I, _SYM_J].T[None]  # d I / d s_j: diag(_DMOM[j])
    jac = np.zeros((L.N_PARAMETERS, theta.size))
    for k in range(nb):
        jac[10 * k : 10 * k + 10, 7 * k : 7 * k + 7] = Jb[k]
    nd = L.N_PARAMETERS - L.N_BODY_PARAMETERS
    jac[L.N_BODY_PARAMETERS :, 7 * nb :] = np.eye(nd)
    return pi, jac


def _to_parameters(reduced: tuple[Array, Array, Array], consistent: Array, nominal: Parameters) -> Parameters:
    """Step 7 of the module docstring: a Parameters fitting the data as the SDP does."""
    R, z, D = reduced
    x0 = L.parameter_vector(nominal) / TYPICAL
    root = np.sqrt(PRIOR_WEIGHT) * D
    A = np.concatenate([R, np.diag(root)]) / TYPICAL
    b = np.concatenate([z, root * x0])

    def residual(theta: Array) -> Array:
        return A @ _pi_of(theta)[0] - b

    def jacobian(theta: Array) -> Array:
        return A @ _pi_of(theta)[1]

    theta0 = _theta_of(consistent, nominal)
    massive = _must_have_mass(nominal)
    lo = np.full(theta0.size, -np.inf)
    hi = np.full(theta0.size, np.inf)
    for k in range(len(BODY_NAMES)):
        lo[7 * k] = MIN_MASS if massive[k] else 0.0
        lo[7 * k + 4 : 7 * k + 7] = 0.0
        lo[7 * k + 1 : 7 * k + 4] = -1.0  # centroids within a metre of the body origin
        hi[7 * k + 1 : 7 * k + 4] = 1.0
    lo[7 * len(BODY_NAMES) :] = 0.0
    theta0 = np.clip(theta0, lo, hi)
    theta0[lo == hi] = lo[lo == hi]
    sol = scipy.optimize.least_squares(
        residual, theta0, jac=jacobian, bounds=(lo, hi), x_scale="jac", max_nfev=NLS_EVALUATIONS, tr_solver="lsmr"
    )
    theta = sol.x
    pi = _pi_of(theta)[0]
    for k, name in enumerate(BODY_NAMES):  # a body without mass carries nothing
        if theta[7 * k] <= 1e-9 and not massive[k]:
            pi[L.body_slice(name)] = 0.0
    return L.parameters_from_vector(pi, nominal, products="drop", name=f"{nominal.name} identified")
