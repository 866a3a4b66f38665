"""Estimating the dynamic parameters from measured motions (issue 14, section 3).

Data: times t, actuator positions q (encoders) and motor-side forces tau = motor torque x 2 pi /
lead, which hold the armature, the friction and the drives' efficiency losses. The steps:

1. **Checks**: enough samples, t strictly increasing and evenly spaced (the filter needs one
   sample rate, ``fs = 1 / median(dt)``), finite values; every failure names the sample.
2. **Poses**: eta from q by forward kinematics (:func:`pru_upr.kinematics.forward_kinematics`,
   the whole batch at once).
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
4. **Efficiencies** (:mod:`pru_upr.identification.efficiency`): unknowns of the fit, forward
   and back per actuator. The motor side supplies ``g (tau_rigid + friction) + m_a q_ddot``
   with ``g = 1 / efficiency`` while motoring and ``back_efficiency`` while braking
   (:func:`pru_upr.drives.motor_torque`). The data determine the scaled parameters (each over
   kappa, the geometric mean of the forward efficiencies), the ratios of the forward
   efficiencies between actuators and forward times back efficiency per actuator; kappa itself
   comes from a payload run, known values (:func:`determined_alone`) or the nominal set. The
   branch of each sample is decided from the measured force first, then from the fitted
   linear-side force, and the fit repeated until no sample changes (at most
   :data:`~pru_upr.identification.efficiency.BRANCH_FITS` fits).
5. **Weighted least squares** on the base parameters (:mod:`pru_upr.identification.base`).
   The rows of an actuator moving slower than ``min_speed`` (:data:`MIN_SPEED`, 5 mm/s) are
   left out: near a reversal, friction is not ``coulomb sign(q_dot)`` (stiction, Stribeck
   effect) and the efficiency branch flips, so a sample there carries a force step of tens of
   newtons that the estimated rate places a millisecond early or late. Each axis is weighted by
   1 / sigma_i, sigma_i the rms of its residual in the previous fit (Gautier's two-step WLS,
   iterated with the branches). Standard deviations from the Gauss-Newton covariance. A
   stacked base regressor of rank below the number of base parameters (relative tolerance
   :data:`DATA_RANK_TOLERANCE` on its column-normalised pivoted QR, with a lossy drive's
   branch gains) raises :class:`~pru_upr.errors.IdentificationError` naming the rank and the
   base parameters the motion leaves undetermined, instead of returning noise.
6-7. The physically consistent estimate (SDP) at the chosen scale and the nearest valid
   ``Parameters``: :mod:`pru_upr.identification.consistent`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.drives import DriveArrays
from pru_upr.errors import ConvergenceError, IdentificationError, InputError, WorkspaceError
from pru_upr.identification import consistent as C
from pru_upr.identification import efficiency as E
from pru_upr.identification import layout as L
from pru_upr.identification.base import BaseParameters, base_parameters
from pru_upr.identification.regressor import motor_side_regressor, regressor
from pru_upr.identification.result import (
    ARMATURE,
    Efficiencies,
    Identification,
    armature_positions,
    determined_forces,
    gained_columns,
    motor_forces,
)
from pru_upr.identification.synthetic import payload_vector
from pru_upr.parameters import Parameters

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Butterworth order of the low-pass filter.
FILTER_ORDER = 4
#: Fewest samples :func:`identify` accepts.
MIN_SAMPLES = 100
#: Largest relative deviation of a time step from the median step.
UNEVEN_TOLERANCE = 1e-3
#: Default cut-off as a fraction of the sample rate.
CUTOFF_FRACTION = 1.0 / 20.0
#: Relative rank tolerance on the data's column-normalised base regressor.
DATA_RANK_TOLERANCE = 1e-6
#: Actuator speed (m/s) below which a sample's row is left out of the fits (see step 5).
MIN_SPEED = 0.005
#: Smallest mass (kg) of a body that has mass in the nominal set (:mod:`.consistent`).
MIN_MASS = C.MIN_MASS
#: A standard parameter is determined on its own when its unit vector lies in the row space of
#: the base map E to this relative residual.
ALONE_TOLERANCE = 1e-8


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
        high: (N, 3) each measured force minus its low-passed self: its content above the
            cut-off, where the motion has none (white noise, and the steps friction and the
            efficiency branch put at reversals).
        filter_order: Butterworth order of the low-pass.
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
    high: Array | None = None
    filter_order: int = FILTER_ORDER

    def noise(self, away: NDArray[np.bool_] | None = None) -> Array:
        """(3,) noise level of each measured force (N rms), from its content above the cut-off alone.

        No model is involved: 1.4826 x the median absolute deviation of :attr:`high` over the
        samples ``away`` (N, 3) from reversals, over the white noise's share of the band
        (1 - 2 cut-off / fs), so that a fit's residual can be set beside it.
        """
        if self.high is None:
            return np.full(3, np.nan)
        mask = np.ones(self.high.shape, dtype=bool) if away is None else away
        out = np.empty(3)
        for i in range(3):
            h = self.high[mask[:, i], i] if mask[:, i].any() else self.high[:, i]
            out[i] = 1.4826 * np.median(np.abs(h - np.median(h)))
        return out / np.sqrt(1.0 - 2.0 * self.cutoff / self.sample_rate)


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
    params: Parameters,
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
        eta = kin.forward_kinematics(params.geometry, qq, params.limits)
        err = kin.first_violation(params.geometry, np.atleast_2d(eta), params.limits)
        if err is not None:
            raise err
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
    high = (ff - scipy.signal.filtfilt(b, a, ff, axis=0))[s]
    return Processed(tt[s], eta_f[s], ed[s], edd[s], tau_f[s], fs, fc, kept, filter_forces, high)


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
    Gn = C.gram(Phi / norms, np.zeros(Phi.shape[0]))[0]
    R, _ = C.root(Gn, np.zeros(Gn.shape[0]))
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


# ---------------------------------------------------------------------------------------------
# The payload run and known values: what fixes the scale
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PayloadRun:
    """A second run: the same kind of motion with a known point mass fixed to the platform.

    Attributes:
        t: (N,) times (s).
        q: (N, 3) actuator positions (m).
        tau: (N, 3) motor-side forces (N).
        mass: The added mass (kg), > 0.
        point: (3,) where it sits, in the platform frame (m).
    """

    t: ArrayLike
    q: ArrayLike
    tau: ArrayLike
    mass: float
    point: tuple[float, float, float]

    def vector(self) -> Array:
        """The payload's ten parameters in the platform frame, about its origin (a point mass).

        Raises:
            InputError: A mass that is not > 0 and finite, or a point that is not 3 finite numbers.
        """
        try:
            m = float(self.mass)
            c = np.array(self.point, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"payload mass and point must be numbers, got {self.mass!r}, {self.point!r}") from exc
        if not (np.isfinite(m) and m > 0):
            raise InputError(f"payload mass must be > 0 kg and finite, got {m}", name="payload.mass")
        if c.shape != (3,) or not np.isfinite(c).all():
            raise InputError(f"payload point must be 3 finite numbers (m), got {self.point!r}", name="payload.point")
        return payload_vector(m, c)


def determined_alone(base: BaseParameters) -> tuple[str, ...]:
    """Standard parameters (no armature) that the data determine on their own, up to the scale.

    A parameter qualifies when its unit vector lies in the row space of the base map E (the
    gained rows): then ``pi_j = c . beta`` for some c, and a known value of it fixes kappa.
    """
    Eg = base.matrix[np.isin(np.asarray(base.independent), gained_columns(base))]
    out = []
    for j in range(L.N_PARAMETERS):
        if j in ARMATURE:
            continue
        e = np.zeros(L.N_PARAMETERS)
        e[j] = 1.0
        c = np.linalg.lstsq(Eg.T, e, rcond=None)[0]
        if np.abs(Eg.T @ c - e).max() < ALONE_TOLERANCE:
            out.append(L.PARAMETER_NAMES[j])
    return tuple(out)


def _known_scale(base: BaseParameters, theta_g: Array, cov_g: Array, known: Mapping[str, float]) -> tuple[float, float]:
    """Kappa (and its std) from known values of parameters the data determine alone."""
    alone = determined_alone(base)
    Eg = base.matrix[np.isin(np.asarray(base.independent), gained_columns(base))]
    rows, values = [], []
    for name, value in known.items():
        if name not in L.PARAMETER_NAMES:
            raise InputError(f"known: unknown parameter {name!r}; these fix the scale: {', '.join(alone)}", name=name)
        if name not in alone:
            masses = [a for a in alone if a.endswith(".m")]
            raise InputError(
                f"known: {name} is not determined by motor-side data on its own (it enters the base parameters "
                f"combined with others), so its value cannot fix the scale; parameters that can: {', '.join(alone)}"
                f"{'' if masses else ' (no body mass qualifies: use a payload run)'}",
                name=name,
            )
        try:
            v = float(value)
        except (TypeError, ValueError) as exc:
            raise InputError(f"known: {name} must be a number, got {value!r}", name=name) from exc
        if not (np.isfinite(v) and v != 0.0):
            raise InputError(f"known: {name} must be finite and not 0, got {v}", name=name)
        e = np.zeros(L.N_PARAMETERS)
        e[L.PARAMETER_NAMES.index(name)] = 1.0
        rows.append(np.linalg.lstsq(Eg.T, e, rcond=None)[0])
        values.append(v)
    Cm, vv = np.array(rows), np.array(values)
    s = Cm @ theta_g  # the scaled values the data give
    kappa = float(vv @ s / (s @ s))
    if not kappa > 0:
        raise InputError(
            f"known: the values {dict(known)} have the opposite sign of what the data give ({s}): no positive scale "
            "fits them",
            name="known",
        )
    grad = (vv * (s @ s) - 2.0 * s * (vv @ s)) / (s @ s) ** 2
    var = float(grad @ Cm @ cov_g @ Cm.T @ grad)
    return kappa, float(np.sqrt(max(var, 0.0)))


def _nominal_kappa(nominal: Parameters) -> float:
    e = np.array([d.efficiency for d in nominal.drives])
    return float(np.exp(np.mean(np.log(e))))


def _start_gains(nominal: Parameters) -> Array:
    d = DriveArrays.of(nominal.drives)
    return E.design_gains(d.efficiency, d.back_efficiency)


def _branch_fits(
    X: Array,
    qdd: Array,
    y: Array,
    qd: Array,
    moving: NDArray[np.bool_],
    fwd: NDArray[np.bool_],
    gains: Array,
    prior: Array,
    tied: NDArray[np.bool_],
    weight: Array | None = None,
) -> tuple[E.GainFit, E.Blocks, NDArray[np.bool_], Array, Array, int]:
    """Fits until the branches settle, each axis re-weighted by its residual (step 5).

    Returns:
        The last fit, its blocks, the branch pattern, sigma (3,), the weights (3,), fits made.
    """
    p = X.shape[2]
    weight = np.ones(3) if weight is None else weight
    fit: E.GainFit | None = None
    its = 0
    for its in range(1, E.BRANCH_FITS + 1):
        bl = E.blocks(X, qdd, y, moving, fwd)
        fit = E.fit_gains(bl, gains, weight, prior, tied=tied)
        gains = fit.gains
        dof = np.maximum(moving.sum(axis=0) - (p + 8) / 3.0, 1.0)
        sigma = np.sqrt(fit.axis_sse / dof)
        weight = 1.0 / np.maximum(sigma, np.finfo(float).tiny) ** 2
        new = (X @ fit.x[:p]) * qd >= 0.0
        if its > 1 and np.array_equal(new, fwd):
            break
        fwd = new
    assert fit is not None
    return fit, bl, fwd, sigma, weight, its


def _efficiencies(gains: Array, cz: Array, scale: tuple[float, float, str], tied: NDArray[np.bool_]) -> Efficiencies:
    """The :class:`Efficiencies` of fitted gains, the covariance cz (5, 5) of z and the scale."""
    u, w = gains[:, 0], gains[:, 1]
    prod = w / u
    prod_std = np.array(
        [prod[i] * np.sqrt(max((v := E.DLOG[2 * i + 1] - E.DLOG[2 * i]) @ cz @ v, 0.0)) for i in range(3)]
    )
    ratio = 1.0 / u
    ratio_std = np.array([ratio[i] * np.sqrt(max(E.DLOG[2 * i] @ cz @ E.DLOG[2 * i], 0.0)) for i in range(3)])
    lo, hi = float(w.max()), float(u.min())
    kappa, kappa_std, source = scale
    notes = [
        f"q{i + 1}: forward x back efficiency indistinguishable from 1 (lossless): taken as 1, so its armature and "
        "the masses moving with its slider are not separated (the nominal split is kept)"
        for i in np.flatnonzero(tied)
    ]
    if source == "nominal set":
        k0 = kappa
        kappa = min(max(k0, lo), hi) if lo <= hi else float(np.sqrt(lo * hi))
        if kappa != k0:
            notes.append(
                f"the nominal set's kappa = {k0:.4g} would put an efficiency above 1 (the data allow "
                f"{lo:.4g} to {hi:.4g}): kappa taken as {kappa:.4g}, the nearest the data allow"
            )
    fwd, back = kappa / u, w / kappa
    for name, x in (("forward", fwd), ("back", back)):
        for i in np.flatnonzero(x > 1.0):
            notes.append(f"q{i + 1} {name} efficiency {x[i]:.4f} > 1 at kappa = {kappa:.4g}: clipped to 1 in params")
    return Efficiencies(
        forward_gain=u,
        back_gain=w,
        product=prod,
        product_std=prod_std,
        ratio=ratio,
        ratio_std=ratio_std,
        scale=float(kappa),
        scale_std=float(kappa_std),
        scale_source=source,
        bounds=(lo, hi),
        forward=np.minimum(fwd, 1.0),
        back=np.minimum(back, 1.0),
        notes=tuple(notes),
    )


# ---------------------------------------------------------------------------------------------
# identify
# ---------------------------------------------------------------------------------------------
def identify(
    params: Parameters,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    *,
    payload: PayloadRun | None = None,
    known: Mapping[str, float] | None = None,
    cutoff: float | None = None,
    trim: float | None = None,
    filter_forces: bool = False,
    min_speed: float = MIN_SPEED,
    base: BaseParameters | None = None,
    solver: str = "CLARABEL",
) -> Identification:
    """Identify the dynamic parameters and the drives' efficiencies from measured (t, q, tau).

    Args:
        params: The nominal parameter set (geometry, limits, drive ratios; its inertias are the
            prior for the directions the data leave free, its forward efficiencies the scale
            when neither ``payload`` nor ``known`` fixes it).
        t: (N,) evenly spaced, increasing times (s).
        q: (N, 3) actuator positions (m).
        tau: (N, 3) motor-side forces (N): motor torque x 2 pi / lead.
        payload: A payload run (known mass at a known platform point): fixes the scale.
        known: Known values of standard parameters that the data determine on their own
            (:func:`determined_alone`), e.g. ``{"drive_1.coulomb": 20.0}``: fix the scale.
        cutoff: Low-pass cut-off (Hz); ``fs / 20`` by default.
        trim: Seconds dropped at each end after filtering; 2 / cutoff by default.
        filter_forces: Low-pass the forces too (module docstring, step 3).
        min_speed: Rows of an actuator slower than this (m/s) are left out (step 5).
        base: Base parameters (:func:`~pru_upr.identification.base.base_parameters` by default);
            they must hold the three armatures.
        solver: cvxpy solver of the consistent fit (``"CLARABEL"`` or ``"SCS"``).

    Raises:
        InputError: Bad samples (names the sample), both ``payload`` and ``known``, an unknown
            or undetermined known parameter.
        WorkspaceError: q that forward kinematics cannot reach.
        IdentificationError: The motion excites too few directions (rank and names).
    """
    if not isinstance(params, Parameters):
        raise InputError(f"identify takes a Parameters (e.g. robot.params), got {type(params).__name__}", name="params")
    nominal = params
    if payload is not None and known:
        raise InputError("give a payload run or known values to fix the scale, not both", name="known")
    base = base if base is not None else base_parameters(nominal)
    pos = armature_positions(base)
    if any(k is None for k in pos):
        raise InputError(
            "the base parameters must hold the three armatures (base_parameters(params), efficiency=True)", name="base"
        )
    data = preprocess(nominal, t, q, tau, cutoff, trim, filter_forces)
    runs = [data]
    pi_p = None
    if payload is not None:
        pi_p = payload.vector()
        runs.append(preprocess(nominal, payload.t, payload.q, payload.tau, cutoff, trim, filter_forces))
    cols = gained_columns(base)
    Ys = [regressor(nominal, d.eta, d.eta_dot, d.eta_ddot, enforce_limits=False) for d in runs]
    n0 = Ys[0].shape[0]
    parts = [Y[:, :, cols] for Y in Ys]
    if pi_p is not None:
        plat = L.body_slice("platform")
        extra = [np.zeros((n0, 3, 1)), (Ys[1][:, :, plat] @ pi_p)[:, :, None]]
        parts = [np.concatenate([a, b], axis=2) for a, b in zip(parts, extra, strict=True)]
    X = np.concatenate(parts)
    Yall = np.concatenate(Ys)
    qd = Yall[:, [0, 1, 2], ARMATURE + 1]
    qdd = Yall[:, [0, 1, 2], ARMATURE]
    y = np.concatenate([d.tau for d in runs])
    moving = np.abs(qd) >= min_speed
    for k, d in enumerate(runs):
        rows = slice(0, n0) if k == 0 else slice(n0, None)
        count = moving[rows].sum(axis=0)
        if count.min() < MIN_SAMPLES:
            i = int(np.argmin(count))
            raise IdentificationError(
                f"{'payload run: ' if k else ''}actuator q{i + 1} moves faster than min_speed = {min_speed:g} m/s in "
                f"only {int(count[i])} of {d.t.size} samples (need {MIN_SAMPLES}): the motion barely moves it",
                rank=0,
                expected=base.count,
            )
    # the motion must excite every base direction for a lossy drive (branch gains of the start)
    g0 = _start_gains(nominal)
    fwd = y * qd >= 0.0
    g_rows = np.where(fwd[:n0], g0[:, 0], g0[:, 1])
    Phi0 = base.base_regressor(motor_side_regressor(Ys[0], g_rows)).reshape(-1, base.count)
    _check_rank(Phi0[moving[:n0].ravel()], base)

    kappa0 = _nominal_kappa(nominal)
    pi_nom = L.parameter_vector(nominal)
    beta_nom = base.base_vector(np.where(np.isin(np.arange(L.N_PARAMETERS), ARMATURE), 0.0, pi_nom))
    prior_th = beta_nom[np.isin(np.asarray(base.independent), cols)] / kappa0
    prior = np.concatenate([prior_th, [1.0 / kappa0]] if pi_p is not None else [prior_th])
    prior = np.concatenate([prior, pi_nom[ARMATURE]])
    p = X.shape[2]
    tied = np.zeros(3, dtype=bool)
    fit, bl, fwd, sigma, weight, its = _branch_fits(X, qdd, y, qd, moving, fwd, g0, prior, tied)
    cov = E.covariance(bl, fit.gains, fit.x, weight)
    prod = fit.gains[:, 1] / fit.gains[:, 0]
    cz = cov[p + 3 :, p + 3 :]
    prod_std = np.array(
        [prod[i] * np.sqrt(max((v := E.DLOG[2 * i + 1] - E.DLOG[2 * i]) @ cz @ v, 0.0)) for i in range(3)]
    )
    tied = np.abs(1.0 - prod) <= E.TIE_SIGMAS * prod_std
    if tied.any():  # drives the data cannot tell from lossless: tie their gains, refit
        logger.info(
            "identify: forward x back efficiency of q%s indistinguishable from 1: taken as 1", np.flatnonzero(tied) + 1
        )
        fit, bl, fwd, sigma, weight, more = _branch_fits(X, qdd, y, qd, moving, fwd, fit.gains, prior, tied, weight)
        its += more
        cov = E.covariance(bl, fit.gains, fit.x, weight, tied)
    gains = fit.gains
    theta_ext, arm = fit.x[:p], fit.x[p:]
    rg = cols.size
    ind = np.asarray(base.independent)
    is_g = np.isin(ind, cols)
    cov_g = cov[:rg, :rg]
    if pi_p is not None:
        rho, rho_std = float(theta_ext[rg]), float(np.sqrt(max(cov[rg, rg], 0.0)))
        if not rho > 0:
            raise IdentificationError(
                f"the payload run gives a non-positive scale (1/kappa = {rho:.3g}): "
                "is the payload's mass or point wrong?",
                rank=base.count,
                expected=base.count,
            )
        scale = (1.0 / rho, rho_std / rho**2, "payload run")
    elif known:
        kk, ks = _known_scale(base, theta_ext[:rg], cov_g, known)
        scale = (kk, ks, "known values")
    else:
        scale = (kappa0, float("nan"), "nominal set")
    eff = _efficiencies(gains, cov[p + 3 :, p + 3 :], scale, tied)
    kappa = eff.scale
    theta = np.empty(base.count)
    theta[is_g] = theta_ext[:rg]
    std = np.sqrt(np.clip(np.diag(cov)[: p + 3], 0.0, None))
    beta_std = np.empty(base.count)
    beta_std[is_g] = std[:rg] * kappa
    for i, kp in enumerate(pos):
        assert kp is not None
        theta[kp] = arm[i]
        beta_std[kp] = std[p + i]
    beta = np.where(is_g, theta * kappa, theta)

    Y0 = Ys[0]
    pred = determined_forces(Y0, base, theta, gains)
    used0 = moving[:n0]

    def rms(x: Array) -> Array:
        return np.sqrt(np.sum(x**2 * used0, axis=0) / used0.sum(axis=0))

    res_rms = rms(data.tau - pred)
    rel = res_rms / rms(data.tau)
    G, _, _ = E.system(bl, gains, weight)
    dn = np.sqrt(np.maximum(np.diag(G), 1e-300))
    ev = np.linalg.eigvalsh(G / np.outer(dn, dn))
    cond = float(np.sqrt(ev[-1] / max(ev[0], 1e-300)))

    # the physically consistent estimate at the chosen scale, on every run (the payload's known forces removed)
    gain_rows = np.where(fwd, 1.0 / eff.forward, eff.back)  # the data's gains, clipped to efficiencies <= 1
    full = motor_side_regressor(Yall, gain_rows)
    yk = y.copy()
    if pi_p is not None:
        yk[n0:] -= gain_rows[n0:] * (Ys[1][:, :, L.body_slice("platform")] @ pi_p)
    w_rows = (np.tile(1.0 / sigma, (y.shape[0], 1)) * moving).ravel()
    reduced = C.reduced_system(full.reshape(-1, L.N_PARAMETERS), yk.ravel(), w_rows)
    consistent, status = C.consistent_fit(reduced, nominal, solver)
    params_id, notes = C.to_parameters(reduced, consistent, nominal, eff.forward, eff.back)
    cons_rms = rms(data.tau - motor_forces(Y0, consistent, 1.0 / eff.forward, eff.back))
    e_id = np.array([d.efficiency for d in params_id.drives])
    b_id = np.array([d.back_efficiency for d in params_id.drives], dtype=np.float64)
    par_rms = rms(data.tau - motor_forces(Y0, L.parameter_vector(params_id), 1.0 / e_id, b_id))
    logger.info(
        "identify: residual rms %s N, consistent %s N; kappa %.4g (%s)", res_rms, cons_rms, kappa, eff.scale_source
    )
    return Identification(
        base=base,
        theta=theta,
        beta=beta,
        beta_std=beta_std,
        sigma=sigma,
        residual_rms=res_rms,
        residual_relative=rel,
        efficiency=eff,
        consistent=consistent,
        consistent_residual_rms=cons_rms,
        params=params_id,
        params_residual_rms=par_rms,
        nominal=nominal,
        condition=cond,
        data=data,
        predicted=pred,
        branch_iterations=its,
        sdp_status=status,
        notes=notes,
        payload=runs[1] if payload is not None else None,
        used=used0,
        noise=data.noise(_away_from_reversals(used0, int(np.ceil(2.0 * data.sample_rate / data.cutoff)))),
    )


def _away_from_reversals(used: NDArray[np.bool_], width: int) -> NDArray[np.bool_]:
    """``used`` (N, 3) less ``width`` samples either side of every sample it leaves out."""
    out = np.ones_like(used)
    for i in range(used.shape[1]):
        bad = ~used[:, i]
        grown = np.convolve(bad.astype(float), np.ones(2 * width + 1), mode="same") > 0
        out[:, i] = ~grown
    return out
