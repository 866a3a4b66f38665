"""Excitation motions: periodic Fourier series in eta that start and end at rest (issue 14, section 2).

Each coordinate is a finite Fourier series of period T (the duration), written so that the motion
starts and ends at rest at the centre pose c:

    eta_k(t) = c_k + sum_l A_kl sin(l w t) + B_kl (cos(l w t) - 1),   w = 2 pi / T, l = 1..H

eta(0) = eta(T) = c; ``eta_dot(0) = w sum_l l A_kl`` and ``eta_ddot(0) = -w^2 sum_l l^2 B_kl``
vanish when A_k is orthogonal to (1, 2, .., H) and B_k to (1, 4, .., H^2), so the coefficients
are written in an orthonormal basis of those complements (H - 1 free numbers each) and every
choice is a motion from rest to rest. Derivatives are exact.

:func:`excitation` chooses the coefficients (seeded random starts scaled to the constraints,
then scipy's Nelder-Mead with bounded evaluations) to minimise the condition number of the
stacked base regressor, subject to the workspace box :data:`EXCITATION_BOX`, reachability,
the actuator limits, cond(J_d) <= a bound, and the drives' peak torque and maximum speed
(:mod:`pru_upr.drives`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from pru_upr import budget
from pru_upr import kinematics as kin
from pru_upr.drives import DriveArrays, motor_speed, motor_torque
from pru_upr.errors import IdentificationError, InputError, TrajectoryError
from pru_upr.identification.base import BaseParameters, base_parameters
from pru_upr.identification.efficiency import design_gains
from pru_upr.identification.estimate import CUTOFF_FRACTION
from pru_upr.identification.layout import N_BODY_PARAMETERS, parameter_vector
from pru_upr.identification.regressor import motor_side_regressor, regressor
from pru_upr.parameters import Parameters
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Box the excitation stays in: z (m), alpha (rad), beta (rad).
EXCITATION_BOX = ((0.11, 0.19), (-0.4, 0.4), (-0.4, 0.4))
#: Default centre pose of the excitation (m, rad, rad).
EXCITATION_CENTRE = (0.15, 0.0, 0.0)
#: Default bound on cond(J_d) along the excitation (the clearance from singularities).
EXCITATION_MAX_CONDITION = 200.0
#: Share of the peak motor torque and maximum motor speed the excitation may use.
EXCITATION_DRIVE_MARGIN = 0.8
#: Largest condition number of the stacked base regressor an excitation may have: above it the
#: data would not determine the parameters (the defaults give about 1e3).
USABLE_CONDITION = 1e4
#: Most samples (duration x rate) an excitation accepts by default (1000 s at 1 kHz).
MAX_EXCITATION_SAMPLES = 1_000_000
#: Samples per chunk of the dense constraint check (bounds its memory).
CHECK_CHUNK = 20_000
#: Bytes kept per sample of the returned motion, the CSV and the simulated measurements the
#: command line makes of it, and seconds per sample of sampling, simulating and writing them:
#: the estimate a refused excitation reports. Measured as the slope of peak RSS and wall time
#: between ``pru-upr excitation --simulate demo`` runs of 10 and 100 s (590 B and 98 us a
#: sample, on the loaded 2-core development machine).
SAMPLE_COST = budget.Cost("sample", bytes_per_item=700.0, seconds_per_item=1e-4)


def _null_basis(weights: Array) -> Array:
    """Orthonormal (H, H - 1) basis of the vectors orthogonal to ``weights`` (H,)."""
    return scipy.linalg.null_space(weights[None, :])


@dataclass(frozen=True)
class FourierMotion:
    """A rest-to-rest Fourier-series motion in eta (module docstring).

    Attributes:
        centre: (3,) the pose at t = 0 and t = T (m, rad, rad).
        period: T (s).
        A: (3, H) sine coefficients.
        B: (3, H) cosine coefficients.
    """

    centre: Array
    period: float
    A: Array
    B: Array

    @property
    def harmonics(self) -> int:
        """H, the number of harmonics."""
        return int(self.A.shape[1])

    @classmethod
    def from_vector(cls, x: ArrayLike, centre: ArrayLike, period: float, harmonics: int) -> FourierMotion:
        """The motion of free coefficients x (3 * 2 * (H - 1),), first the sines of each axis."""
        H = harmonics
        v = np.asarray(x, dtype=np.float64).reshape(3, 2, H - 1)
        l = np.arange(1, H + 1, dtype=np.float64)
        A = v[:, 0] @ _null_basis(l).T
        B = v[:, 1] @ _null_basis(l**2).T
        return cls(np.asarray(centre, dtype=np.float64), float(period), A, B)

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(eta, eta_dot, eta_ddot), each (N, 3), at times t (N,)."""
        tt = np.asarray(t, dtype=np.float64)
        w = 2.0 * np.pi / self.period * np.arange(1, self.harmonics + 1)
        ph = np.outer(tt, w)  # (N, H)
        s, c = np.sin(ph), np.cos(ph)
        eta = self.centre + s @ self.A.T + (c - 1.0) @ self.B.T
        eta_dot = (c * w) @ self.A.T - (s * w) @ self.B.T
        eta_ddot = -(s * w**2) @ self.A.T - (c * w**2) @ self.B.T
        return eta, eta_dot, eta_ddot

    def trajectory(self, rate: float = 1000.0, periods: int = 1) -> Trajectory:
        """The motion sampled at ``rate`` Hz over ``periods`` periods, both ends included."""
        n = round(periods * self.period * rate) + 1
        t = np.linspace(0.0, periods * self.period, n)
        return Trajectory(t, *self.sample(t))


@dataclass(frozen=True)
class Excitation:
    """The result of :func:`excitation`.

    Attributes:
        trajectory: The motion sampled at the requested rate.
        motion: Its Fourier coefficients.
        condition: Condition number of the stacked, column-normalised base regressor.
        initial_condition: The same for the best of the random starts (both after the check
            on the dense samples; the better of the two motions is returned).
        iterations: Nelder-Mead evaluations used.
        success: Whether Nelder-Mead reported convergence (the motion satisfies the
            constraints either way: :func:`excitation` checks them on the dense samples).
    """

    trajectory: Trajectory
    motion: FourierMotion
    condition: float
    initial_condition: float
    iterations: int
    success: bool


def stacked_condition(params: Parameters, base: BaseParameters, eta: Array, eta_dot: Array, eta_ddot: Array) -> float:
    """Condition number of the stacked motor-side base regressor with unit-norm columns.

    The branch of the efficiency at each sample is that of the nominal set's forces, the gains
    those of its drives (a lossless drive taken as a typical 0.9,
    :func:`~pru_upr.identification.efficiency.design_gains`: the efficiencies are unknowns of
    the identification, whose data must separate the armatures from the masses).
    """
    d = DriveArrays.of(params.drives)
    Y = regressor(params, eta, eta_dot, eta_ddot, enforce_limits=False)
    lin = Y[..., :N_BODY_PARAMETERS] @ parameter_vector(params)[:N_BODY_PARAMETERS]
    _, qd, _ = kin.actuator_motion(params.geometry, eta, eta_dot, eta_ddot)
    g = design_gains(d.efficiency, d.back_efficiency)
    gain = np.where(lin * qd >= 0.0, g[:, 0], g[:, 1])
    Yb = base.base_regressor(motor_side_regressor(Y, gain)).reshape(-1, base.count)
    n = np.linalg.norm(Yb, axis=0)
    if not (n > 0).all():
        return float("inf")
    s = np.linalg.svd(Yb / n, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def constraint_margins(
    params: Parameters,
    eta: Array,
    eta_dot: Array,
    eta_ddot: Array,
    max_condition: float = EXCITATION_MAX_CONDITION,
    drive_margin: float = EXCITATION_DRIVE_MARGIN,
    box: tuple[tuple[float, float], ...] = EXCITATION_BOX,
) -> Array:
    """Margins (>= 0 where satisfied) of every excitation constraint at every sample, flattened.

    Box (6 per sample), reachability (any failed sample gives -1 everywhere), actuator limits
    (6), cond(J_d) (1, relative), peak motor torque (3, relative) and maximum motor speed (3,
    relative). Forces are the nominal parameter set's, drives included.
    """
    lo, hi = np.array(box).T
    m_box = np.concatenate([eta - lo, hi - eta], axis=1).ravel() / (hi - lo).max()
    rep = kin.check(params.geometry, eta, params.limits)
    if not np.all(rep.reachable):
        return np.concatenate([m_box, -np.ones(eta.shape[0] * 13)])
    lim_lo, lim_hi = np.array(params.limits.actuator_lower), np.array(params.limits.actuator_upper)
    q, qd, qdd = kin.actuator_motion(params.geometry, eta, eta_dot, eta_ddot)
    m_lim = np.concatenate([q - lim_lo, lim_hi - q], axis=1).ravel() / 0.1
    m_cond = 1.0 - rep.actuator_condition / max_condition
    d = DriveArrays.of(params.drives)
    Y = regressor(params, eta, eta_dot, eta_ddot, enforce_limits=False)
    tau = Y[..., :N_BODY_PARAMETERS] @ parameter_vector(params)[:N_BODY_PARAMETERS]
    torque = motor_torque(d, tau, qd, qdd)
    m_torque = 1.0 - np.abs(torque) / (drive_margin * d.peak_torque)
    m_speed = 1.0 - np.abs(motor_speed(d, qd)) / (drive_margin * d.max_speed)
    return np.concatenate([m_box, m_lim, m_cond, m_torque.ravel(), m_speed.ravel()])


def excitation(
    params: Parameters,
    duration: float = 10.0,
    harmonics: int = 5,
    *,
    periods: int = 10,
    rate: float = 1000.0,
    centre: ArrayLike = EXCITATION_CENTRE,
    max_condition: float = EXCITATION_MAX_CONDITION,
    drive_margin: float = EXCITATION_DRIVE_MARGIN,
    samples: int = 60,
    starts: int = 8,
    iterations: int = 60,
    seed: int = 0,
    base: BaseParameters | None = None,
    usable_condition: float = USABLE_CONDITION,
    max_samples: int = MAX_EXCITATION_SAMPLES,
    progress: bool | None = None,
) -> Excitation:
    """An optimised excitation motion (module docstring) for identifying ``params``' robot.

    The search: ``starts`` random coefficient directions (seeded); each direction is scaled
    to the largest amplitude that keeps every constraint (bisection), so the motion uses the
    room the workspace and the drives give; the best is refined by Nelder-Mead
    (``scipy.optimize.minimize``, at most ``iterations`` evaluations) on the same scaled
    objective, log cond. The result is checked on every sample at ``rate``.

    Args:
        params: The nominal parameter set (geometry, limits, drives; its inertias give the
            forces the drive constraints are checked with).
        duration: Total length (s); the motion repeats ``periods`` times, each period from rest
            at ``centre`` to rest there.
        harmonics: H >= 2 harmonics of the period's frequency.
        periods: Repetitions of the period (an integer >= 1): averaging over periods lowers
            the noise, short periods give the high frequencies that show the inertias.
        rate: Sample rate of the returned trajectory (Hz).
        centre: Pose at the start and end of every period (m, rad, rad).
        max_condition: Bound on cond(J_d) along the motion.
        drive_margin: Share of peak motor torque and maximum speed the motion may use.
        samples: Samples per period the optimiser evaluates.
        starts: Random directions tried.
        iterations: Nelder-Mead evaluations at most.
        seed: Seed of the random directions.
        base: The base parameters (:func:`~pru_upr.identification.base.base_parameters` by default).
        usable_condition: Largest condition number of the stacked base regressor accepted
            (:data:`USABLE_CONDITION`).
        max_samples: Most samples (duration x rate + 1) accepted (:data:`MAX_EXCITATION_SAMPLES`).
        progress: Show a tqdm bar on stderr over the dense check; ``None``: only on a terminal
            and above one chunk (:data:`CHECK_CHUNK` samples).

    Raises:
        InputError: Bad arguments, among them: a seed < 0; more harmonics than half the
            optimiser's samples per period; a highest harmonic above the identification's
            low-pass cut-off (rate / 20), which would filter it away; more samples than
            ``max_samples`` (with the estimate of memory and time), all before any work.
        TrajectoryError: No feasible motion was found (the centre itself violates a constraint).
        IdentificationError: The best motion found has a condition number above
            ``usable_condition`` (names it and what would make the motion usable).
    """
    if not isinstance(params, Parameters):
        got = type(params).__name__
        raise InputError(f"excitation takes a Parameters (e.g. robot.params), got {got}", name="params")
    H, period, n_total = check_arguments(
        duration, harmonics, periods, rate, samples, starts, iterations, seed, max_samples
    )
    duration = float(duration)
    c = np.asarray(centre, dtype=np.float64)
    if c.shape != (3,) or not np.isfinite(c).all():
        raise InputError(f"centre must be 3 finite numbers, got {centre!r}", name="centre")
    if not (isinstance(usable_condition, int | float) and usable_condition > 1):
        raise InputError(f"usable_condition must be a number > 1, got {usable_condition!r}", name="usable_condition")
    base = base if base is not None else base_parameters(params)
    t_opt = np.linspace(0.0, period, samples, endpoint=False)
    span = np.array([b[1] - b[0] for b in EXCITATION_BOX])

    def motion(x: Array) -> FourierMotion:
        return FourierMotion.from_vector(x, c, period, H)

    def feasible(x: Array) -> bool:
        try:
            return bool(constraint_margins(params, *motion(x).sample(t_opt), max_condition, drive_margin).min() >= 0)
        except (ValueError, np.linalg.LinAlgError):
            return False

    if not feasible(np.zeros(6 * (H - 1))):
        raise TrajectoryError(f"excitation: the centre pose {c} itself violates a constraint")

    def scaled(u: Array) -> Array:
        """Direction u scaled to the largest feasible amplitude (bisection on the scale)."""
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        lo, hi = 0.0, float(span.max())
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            if feasible(mid * u):
                lo = mid
            else:
                hi = mid
        return lo * u

    def objective(u: Array) -> float:
        x = scaled(u)
        if not np.any(x):
            return 50.0
        try:
            return float(np.log(stacked_condition(params, base, *motion(x).sample(t_opt))))
        except (ValueError, np.linalg.LinAlgError):
            return 50.0

    rng = np.random.default_rng(seed)
    weights = np.repeat(span, 2 * (H - 1))  # larger coefficients on the wider axes
    tried = [rng.normal(size=6 * (H - 1)) * weights for _ in range(max(1, starts))]
    values = [objective(u) for u in tried]
    best = int(np.argmin(values))
    f0 = values[best]
    res = scipy.optimize.minimize(
        objective, tried[best], method="Nelder-Mead", options={"maxfev": iterations, "xatol": 1e-3, "fatol": 1e-3}
    )

    def holds(mo: FourierMotion) -> bool:
        """Every constraint at every sample at ``rate`` of one period (the periods repeat it)."""
        traj = mo.trajectory(rate, 1)
        return all(
            constraint_margins(
                params, traj.eta[s], traj.eta_dot[s], traj.eta_ddot[s], max_condition, drive_margin
            ).min() >= 0
            for s in (slice(k, k + CHECK_CHUNK) for k in range(0, len(traj), CHECK_CHUNK))
        )  # fmt: skip

    def finish(u: Array) -> tuple[FourierMotion, float]:
        """Scale u to the constraints, then shrink until they hold at every sample at ``rate``."""
        x = scaled(u)
        for _ in range(40):
            mo = motion(x)
            if holds(mo):
                return mo, stacked_condition(params, base, *mo.sample(t_opt))
            x = 0.95 * x
        raise TrajectoryError("excitation: the motion violates a constraint between the optimiser's samples")

    start = finish(tried[best])
    final = finish(res.x) if res.fun < f0 else start
    mo, cond = final if final[1] <= start[1] else start
    logger.info("excitation: cond %.4g (best start %.4g) after %d evaluations", cond, start[1], res.nfev)
    if not cond <= usable_condition:
        raise IdentificationError(
            f"excitation: the best motion found has a condition number {cond:.3g} of the stacked base regressor, "
            f"above usable_condition = {usable_condition:.3g}: its data would not determine the parameters. "
            f"Make it usable with a longer period (now duration / periods = {period:.3g} s, the defaults use 1 s), "
            f"fewer harmonics (now {H}) or more search (starts, iterations)",
            rank=base.count,
            expected=base.count,
        )
    traj = _sample_with_progress(mo, rate, periods, n_total, progress)
    return Excitation(traj, mo, cond, start[1], int(res.nfev), bool(res.success))


def _sample_with_progress(mo: FourierMotion, rate: float, periods: int, n: int, progress: bool | None) -> Trajectory:
    """The motion over every period at ``rate``, sampled in chunks (a tqdm bar on stderr when shown)."""
    import sys

    from tqdm import tqdm

    t = np.linspace(0.0, periods * mo.period, n)
    show = (n > CHECK_CHUNK and sys.stderr.isatty()) if progress is None else bool(progress)
    eta, ed, edd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    with tqdm(total=n, desc="excitation", unit="sample", disable=not show, file=sys.stderr) as bar:
        for k in range(0, n, CHECK_CHUNK):
            s = slice(k, k + CHECK_CHUNK)
            eta[s], ed[s], edd[s] = mo.sample(t[s])
            bar.update(min(CHECK_CHUNK, n - k))
    return Trajectory(t, eta, ed, edd)


def check_arguments(
    duration: float,
    harmonics: int,
    periods: int,
    rate: float,
    samples: int,
    starts: int,
    iterations: int,
    seed: int,
    max_samples: int,
) -> tuple[int, float, int]:
    """Check :func:`excitation`'s arguments before any work; (H, period, samples of the result).

    Raises:
        InputError: As :func:`excitation` (each message names the value and the limit).
    """

    def whole(name: str, value: object, low: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise InputError(f"{name} must be an integer >= {low}, got {value!r}", name=name)
        return int(value)

    H = whole("harmonics", harmonics, 2)
    P = whole("periods", periods, 1)
    S = whole("samples", samples, 4)
    whole("starts", starts, 1)
    whole("iterations", iterations, 0)
    whole("seed", seed, 0)
    whole("max_samples", max_samples, 1)
    for name, value in (("duration", duration), ("rate", rate)):
        try:
            x = float(value)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name} must be a number, got {value!r}", name=name) from exc
        if not (np.isfinite(x) and x > 0):
            raise InputError(f"{name} must be finite and > 0, got {x}", name=name)
    duration, rate = float(duration), float(rate)
    if H > S // 2:
        raise InputError(
            f"harmonics = {H} exceeds {S // 2}, half the {S} samples per period the optimiser evaluates "
            "(it could not see the highest ones); use fewer harmonics or raise samples",
            name="harmonics",
        )
    period = duration / P
    cutoff = rate * CUTOFF_FRACTION
    if H / period > cutoff:
        raise InputError(
            f"the highest harmonic, harmonics / period = {H} / {period:.3g} s = {H / period:.3g} Hz, is above the "
            f"identification's low-pass cut-off rate / {1 / CUTOFF_FRACTION:g} = {cutoff:.3g} Hz, which would filter "
            f"it away: make the period (duration / periods) at least {H / cutoff:.3g} s, or use fewer harmonics",
            name="duration",
        )
    n = round(duration * rate) + 1
    if n > max_samples:
        est = budget.estimate(n, SAMPLE_COST)
        raise InputError(
            f"excitation(duration={duration:g} s, rate={rate:g} Hz) has {n:.3g} samples, above the budget "
            f"max_samples = {max_samples:,}: about {budget.human_bytes(est.bytes)} of memory and "
            f"{budget.human_seconds(est.seconds)} to check, simulate and write it; record a shorter "
            "excitation (its periods repeat: 10 s give the figures of docs/identification.md), or raise max_samples",
            name="duration",
        )
    return H, period, n


