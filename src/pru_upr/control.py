"""Sampled-data control of the 2PRU-UPR prototype: controllers, sensors, tracking (issue 12).

A servo drive samples its encoder, computes a force and holds it until the next sample
(zero-order hold). :func:`track` simulates that loop on a plant, the mechanism plus its drives
(armature and friction of ``Parameters.drives``, motor torque saturation at ``peak_torque``),
integrated with RK4 in eta by the screw path (:mod:`pru_upr.screw.forward`, compiled) or by
Pinocchio's constrained dynamics (the independent check, slower).

Controllers (all output the force ``u`` (N) the drive delivers on the linear side, the
quantity of ``Robot.inverse_dynamics(..., drives=True)``):

- :class:`PD`: independent-joint PD on q, ``u = kp (q_ref - q) + kd (q_dot_ref - q_dot)``;
- :class:`FeedForwardPD`: the model's inverse dynamics along the reference (drives included)
  plus the same PD;
- :class:`ComputedTorque`: ``u = J_d^-T (M (eta_ddot_ref + kd e_dot + kp e) + h)`` in eta, with
  M and h those of the forward dynamics (drives included) on the model's parameters, and eta,
  eta_dot estimated from the measured q, q_dot by Newton's method on the model's kinematics;
- any Python callable ``controller(t, q, q_dot) -> (3,)`` on the measured q, q_dot.

The three built-in ones run inside the compiled loop. The model is a :class:`Parameters` that
may differ from the plant's (``track(..., model=...)``), to study model error.

Default gains (:func:`default_gains`), one rule, not tuned: a closed-loop natural frequency
``omega = 2 pi rate * BANDWIDTH_FRACTION`` (1/20 of the sample rate: 314 rad/s at 1 kHz),
critically damped. For PD on q, axis i gets ``kp_i = m_i omega^2`` and ``kd_i = 2 m_i omega``
with ``m_i`` the largest diagonal entry, along the reference, of the model's actuator-space
inertia ``J_d^-T (M_eta + J_d^T diag(m_a) J_d) J_d^-1`` (87, 87 and 114 kg on the paper's helix
with the prototype's drives, 38 kg of each the reflected armature). For computed torque the error dynamics are
unit-mass per coordinate: ``kp = omega^2``, ``kd = 2 omega``.

Saturation: the motor delivers at most ``peak_torque``; the largest force is the inverse of
:func:`pru_upr.drives.motor_torque` at the sample (acceleration term aside):
``peak_torque * ratio * efficiency`` when the drive motors (``u q_dot >= 0``) and
``peak_torque * ratio / back_efficiency`` when it brakes. The plant is efficiency-aside (as the
inverse dynamics with drives); the motor torques reported are :func:`pru_upr.drives.motor_torque`
of the applied force, so with an efficiency below 1 they may exceed the peak by the armature's
share of the loss.

Sensors (:class:`Sensors`): q quantized to the encoder's counts per motor revolution (one count
is ``lead / counts`` of slider travel), Gaussian noise on q and q_dot from a seeded generator.
With an encoder, q_dot is the backward difference of the measured q over one sample (what a
servo drive computes); without one it is the true rate plus its noise.
"""

from __future__ import annotations

import csv
import functools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import budget, topology
from pru_upr import kinematics as K
from pru_upr._jitcache import announce_compile
from pru_upr.drives import Drive, DriveArrays, friction_force, motor_torque
from pru_upr.errors import InputError, SingularityError, WorkspaceError, single_state_message
from pru_upr.mechanism import Mechanism
from pru_upr.parameters import Parameters
from pru_upr.sampled import LoopSetup
from pru_upr.screw import forward as F
from pru_upr.summary import summary_repr
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Closed-loop natural frequency of the default gains as a fraction of the sample rate (Hz / Hz).
BANDWIDTH_FRACTION = 1.0 / 20.0
#: Reference poses at which the default PD gains look for the largest inertia.
GAIN_POSES = 25
#: Lowest sample rate accepted (Hz).
MIN_RATE = 50.0
#: Most control samples of one run by default (``max_samples`` raises it).
MAX_SAMPLES = 1_000_000
#: Cost of one control sample of a whole screw-path ``track`` call with a built-in controller
#: (set-up, loop and result): measured with ``bench/budgets.py --job track`` (between 20,000 and
#: 100,000 samples: 26.9 us and 0.92 kB on a loaded machine), rounded up. A Python controller
#: costs about 2.5x the loop's time, the Pinocchio plant about 7x (``bench/control.py``).
SAMPLE_COST = budget.Cost("control sample", bytes_per_item=1e3, seconds_per_item=30e-6)
#: Names of the built-in controllers (CLI and :func:`controller_from_name`).
CONTROLLER_NAMES: tuple[str, ...] = ("pd", "ff-pd", "computed-torque")
#: Solvers of :func:`track`.
SOLVERS: tuple[str, ...] = ("screw", "pinocchio")


# ---------------------------------------------------------------------------------------------
# Controllers and sensors
# ---------------------------------------------------------------------------------------------
def _real(value: Any) -> Array:
    """``value`` as a float64 array when it holds real numbers only.

    Raises:
        TypeError: Booleans (also inside a list of numbers), strings, complex numbers, objects.
    """
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise TypeError(f"not real numbers: {a.dtype}")
    # numpy makes [True, 1.0] a float array: look at the items of anything but an array
    items = () if isinstance(value, np.ndarray) else np.asarray(value, dtype=object).flat
    if any(isinstance(x, bool | np.bool_) for x in items):
        raise TypeError("booleans are not numbers here")
    return a.astype(np.float64, copy=False)


def _gains(value: ArrayLike | None, name: str) -> Array | None:
    if value is None:
        return None
    try:
        a = np.array(_real(value))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be 3 real numbers (or one), got {value!r}", name=name) from exc
    a = np.broadcast_to(a, (3,)).copy() if a.ndim == 0 or a.shape == (1,) else a
    if a.shape != (3,):
        raise InputError(f"{name} must be 3 numbers (or one), got shape {a.shape}", name=name, shape=a.shape)
    bad = ~(np.isfinite(a) & (a >= 0.0))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{name}[{i}] = {float(a[i])}: gains must be finite and >= 0", name=name, shape=a.shape)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class PD:
    """Independent-joint PD on q: ``u = kp (q_ref - q) + kd (q_dot_ref - q_dot)``.

    Attributes:
        kp: (3,) stiffness per actuator (N/m), or None for :func:`default_gains`.
        kd: (3,) damping per actuator (N s/m), or None for :func:`default_gains`.
    """

    kp: ArrayLike | None = None
    kd: ArrayLike | None = None
    name: str = field(default="pd", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _gains(self.kp, "kp"))
        object.__setattr__(self, "kd", _gains(self.kd, "kd"))


@dataclass(frozen=True)
class FeedForwardPD(PD):
    """The model's inverse dynamics along the reference (drives included) plus PD on q (N/m, N s/m)."""

    name: str = field(default="ff-pd", init=False)


@dataclass(frozen=True)
class ComputedTorque:
    """Computed torque in eta: ``u = J_d^-T (M (eta_ddot_ref + kd e_dot + kp e) + h)`` on the model.

    Attributes:
        kp: (3,) per eta coordinate (1/s^2), or None for :func:`default_gains`.
        kd: (3,) per eta coordinate (1/s), or None for :func:`default_gains`.
    """

    kp: ArrayLike | None = None
    kd: ArrayLike | None = None
    name: str = field(default="computed-torque", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _gains(self.kp, "kp"))
        object.__setattr__(self, "kd", _gains(self.kd, "kd"))


Controller = PD | ComputedTorque | Callable[[float, Array, Array], ArrayLike]


def scale_inertias(params: Parameters, factor: float) -> Parameters:
    """The parameter set with every body's principal moments (Table 1) times ``factor``; masses kept."""
    import dataclasses

    if isinstance(factor, bool) or not isinstance(factor, int | float) or not (math.isfinite(factor) and factor > 0):
        raise InputError(f"the inertia scale must be a finite number > 0, got {factor!r}", name="factor")
    def scaled(b: Any) -> Any:
        ix, iy, iz = b.moments
        return dataclasses.replace(b, moments=(factor * ix, factor * iy, factor * iz))

    bodies = {n: scaled(b) for n, b in params.bodies.items()}
    return dataclasses.replace(
        params, bodies=dataclasses.replace(params.bodies, **bodies), name=f"{params.name}, moments x {factor:g}"
    )


def controller_from_name(name: str) -> PD | ComputedTorque:
    """The built-in controller called ``name`` (one of :data:`CONTROLLER_NAMES`), default gains."""
    table: dict[str, Callable[[], PD | ComputedTorque]] = {
        "pd": PD,
        "ff-pd": FeedForwardPD,
        "computed-torque": ComputedTorque,
    }
    if name not in table:
        raise InputError(f"controller must be one of {', '.join(CONTROLLER_NAMES)}, got {name!r}", name="controller")
    return table[name]()


def refuse_built_computed_torque(controller: object, model: object, solver: str) -> None:
    """Refuse computed torque with a built controller model on ``solver="pinocchio"``, before any work.

    The computed-torque law runs in the compiled screw kernel, which holds the ideal geometry
    only (the screw path refuses any built set, plant or model, by itself).

    Raises:
        InputError: ``controller`` is computed torque (its name or a :class:`ComputedTorque`),
            ``solver`` is ``"pinocchio"`` and ``model`` has build errors.
    """
    ct = controller == "computed-torque" or isinstance(controller, ComputedTorque)
    if ct and solver == "pinocchio" and isinstance(model, Parameters) and not model.geometry.is_ideal:
        raise InputError(
            f"track(solver='pinocchio'): computed torque's model {model.name!r} has build errors, which its "
            "compiled law does not model (ideal geometry only); give it an ideal controller model (model=, "
            "--model-params), or use the pd or ff-pd controller",
            name="model",
        )


@dataclass(frozen=True)
class Sensors:
    """What the controller measures.

    Attributes:
        counts_per_rev: Encoder counts per motor revolution (None: q exact).
        position_noise: Standard deviation of the noise on q (m).
        velocity_noise: Standard deviation of the noise on q_dot (m/s); unused with an encoder
            (q_dot is then the difference of the measured q).
        seed: Seed of the noise generator.
    """

    counts_per_rev: int | None = None
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        c = self.counts_per_rev
        if c is not None and (isinstance(c, bool) or not isinstance(c, int | np.integer) or c < 1):
            raise InputError(f"counts_per_rev must be a positive integer or None, got {c!r}", name="counts_per_rev")
        for name in ("position_noise", "velocity_noise"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) or not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a finite standard deviation >= 0, got {v!r}", name=name)


# ---------------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackSummary:
    """Headline figures of a tracking run.

    Attributes:
        max_tool_error: Largest tool-point error (m).
        rms_tool_error: RMS tool-point error over the samples (m).
        max_torque_use: Largest |motor torque| / peak_torque over samples and axes. It can pass
            1 where the drive saturates: the plant clips the force, and the torque reported
            adds the efficiency loss on the armature's share (see the module docstring).
        saturated_samples: Samples at which some axis was saturated.
        duration: Simulated time (s).
    """

    max_tool_error: float
    rms_tool_error: float
    max_torque_use: float
    saturated_samples: int
    duration: float

    def __str__(self) -> str:
        return (
            f"max tool error {self.max_tool_error:.3e} m, RMS {self.rms_tool_error:.3e} m, "
            f"max torque use {100 * self.max_torque_use:.1f} % of peak, "
            f"{self.saturated_samples} saturated samples, {self.duration:.3f} s"
        )


@dataclass(frozen=True)
class TrackResult:
    """A closed-loop run, sampled at the control rate (K samples, K - 1 holds).

    Attributes:
        t: (K,) sample times (s).
        eta: (K, 3) plant poses; ``eta_dot`` (K, 3) their rates.
        eta_reference: (K, 3) the reference at the sample times.
        q: (K, 3) true actuator positions (m); ``q_dot`` (K, 3) rates (m/s).
        q_measured: (K, 3) what the controller saw; ``q_dot_measured`` (K, 3).
        tool: (K, 3) tool point o' (m); ``tool_reference`` (K, 3) the reference's.
        tool_error: (K,) |tool - tool_reference| (m).
        command: (K - 1, 3) the controller's forces (N).
        force: (K - 1, 3) the forces applied over each hold, after saturation (N).
        motor_torque: (K - 1, 3) motor torques at the start of each hold (N m).
        saturated: (K - 1, 3) where the command was clipped.
        closure_position: (K,) max |log6| of the Pinocchio welds (m, rad); zeros on the screw path.
        summary: :class:`TrackSummary`.
        stop_reason: Empty when the whole reference was tracked, else why the run stopped.
        controller: Name of the controller.
        solver: "screw" or "pinocchio".
        rate: Sample rate (Hz); ``dt`` the RK4 step (s).
    """

    __repr__ = summary_repr

    t: Array
    eta: Array
    eta_dot: Array
    eta_reference: Array
    q: Array
    q_dot: Array
    q_measured: Array
    q_dot_measured: Array
    tool: Array
    tool_reference: Array
    tool_error: Array
    command: Array
    force: Array
    motor_torque: Array
    saturated: NDArray[np.bool_]
    closure_position: Array
    summary: TrackSummary
    stop_reason: str
    controller: str
    solver: str
    rate: float
    dt: float

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per sample: t, eta, reference, q, tool error, force, motor torque, saturation.

        The force, torque and saturation of a row are those held from its sample to the next;
        the last sample ends the run and holds none: its nine fields are ``nan`` (every row
        has every field, so ``np.loadtxt(path, delimiter=",", skiprows=1)`` reads the file).
        """
        out = Path(path)
        head = ["t", "z", "alpha", "beta", "z_ref", "alpha_ref", "beta_ref", "q1", "q2", "q3", "tool_error"]
        head += ["u1", "u2", "u3", "torque1", "torque2", "torque3", "sat1", "sat2", "sat3"]
        k = self.t.size
        with out.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(head)
            for i in range(k):
                hold = i < k - 1
                row = [self.t[i], *self.eta[i], *self.eta_reference[i], *self.q[i], self.tool_error[i]]
                row += list(self.force[i]) if hold else ["nan"] * 3
                row += list(self.motor_torque[i]) if hold else ["nan"] * 3
                row += [int(x) for x in self.saturated[i]] if hold else ["nan"] * 3
                w.writerow([f"{x:.12g}" if isinstance(x, float) else x for x in row])
        return out


# ---------------------------------------------------------------------------------------------
# Gains, reference, plant
# ---------------------------------------------------------------------------------------------
def check_rate(rate: float, dt: float | None) -> tuple[float, float, int]:
    """(rate, dt, RK4 steps per sample); dt defaults to the period, or its largest divisor <= 1 ms.

    Raises:
        InputError: A rate below :data:`MIN_RATE` or not finite, a step above 1 ms, or a
            period that is not a whole number of steps.
    """
    if isinstance(rate, bool) or not isinstance(rate, int | float | np.integer | np.floating):
        raise InputError(f"rate must be a number (Hz), got {rate!r}", name="rate")
    rate = float(rate)
    if not (math.isfinite(rate) and rate >= MIN_RATE):
        raise InputError(f"rate = {rate} Hz: the sample rate must be at least {MIN_RATE:g} Hz", name="rate")
    period = 1.0 / rate
    if dt is None:
        sub = max(1, math.ceil(period / 1e-3 - 1e-9))
        return rate, period / sub, sub
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.integer | np.floating) or not 0 < dt <= 1e-3:
        raise InputError(f"dt must be in (0, 1e-3] s, got {dt!r}", name="dt")
    sub = round(period / dt)
    if sub < 1 or abs(sub * dt - period) > 1e-9 * period:
        raise InputError(
            f"the sample period 1/rate = {period:.9g} s is not a multiple of the integrator step dt = {dt:.9g} s",
            name="rate",
        )
    return rate, float(dt), int(sub)


def sample_reference(reference: Trajectory, rate: float, max_samples: int = MAX_SAMPLES) -> Trajectory:
    """The reference at the sample times k / rate over its span (its own samples when they match).

    Between samples, eta and eta_dot are cubic Hermite interpolants (scipy) of the samples and
    their derivatives, eta_ddot the derivative of the eta_dot interpolant.

    Raises:
        BudgetError: More than ``max_samples`` control samples (with the estimate of the run).
    """
    if not isinstance(reference, Trajectory):
        raise InputError(f"reference must be a pru_upr.Trajectory, got {type(reference).__name__}", name="reference")
    t0 = float(reference.t[0])
    n = math.floor((float(reference.t[-1]) - t0) * rate + 1e-6)
    if n < 1:
        raise InputError(f"the reference lasts {reference.duration:.6g} s, less than one sample at {rate:g} Hz",
                         name="reference")  # fmt: skip
    budget.check(
        f"track(rate={rate:g} Hz) of a {reference.duration:.6g} s reference", n, SAMPLE_COST, max_samples,
        "max_samples", "track at a lower rate or a shorter reference", name="rate",
    )  # fmt: skip
    t = t0 + np.arange(n + 1) / rate
    if reference.t.size >= n + 1:
        idx = np.searchsorted(reference.t, t - 1e-12)
        idx = np.minimum(idx, reference.t.size - 1)
        if np.allclose(reference.t[idx], t, rtol=0.0, atol=1e-12):
            return Trajectory(reference.t[idx], reference.eta[idx], reference.eta_dot[idx], reference.eta_ddot[idx])
    from scipy.interpolate import CubicHermiteSpline

    pos = CubicHermiteSpline(reference.t, reference.eta, reference.eta_dot, axis=0)
    vel = CubicHermiteSpline(reference.t, reference.eta_dot, reference.eta_ddot, axis=0)
    t = np.minimum(t, reference.t[-1])
    return Trajectory(t, pos(t), vel(t), vel(t, 1))


@functools.lru_cache(maxsize=16)
def _drive_arrays(drives: tuple[Drive, Drive, Drive]) -> DriveArrays:
    return DriveArrays.of(drives)


def actuator_inertia(model: Parameters, eta: ArrayLike) -> Array:
    """Actuator-space inertia with the drives, ``J_d^-T (M_eta + J_d^T diag(m_a) J_d) J_d^-1`` (N, 3, 3) (kg)."""
    from pru_upr.screw import reduced_inertia

    e, _ = K.as_batch(eta, "eta")
    zero = np.zeros((1, 3))
    fast = K.compiled_tree_motion(model.geometry, model.limits, e, zero, zero)  # J_d^-1 compiled, if it can
    Ji = fast[4] if fast is not None else np.linalg.inv(K.actuator_jacobian(model.geometry, e))
    M = reduced_inertia(model, e, enforce_limits=False)
    return np.einsum("nji,njk,nkl->nil", Ji, M, Ji) + np.diag(_drive_arrays(model.drives).armature)


def _actuator_reference(model: Parameters, eta: Array, eta_dot: Array) -> Array:
    """(N, 6) q and q_dot of a checked reference on the model's kinematics.

    From the compiled tree kinematics (:func:`pru_upr.kinematics.compiled_tree_motion`, about
    half the time of the numpy jets on a long reference) when they accept every sample, else
    from :func:`pru_upr.kinematics.actuator_motion`, which raises what it always raises.
    """
    zero = np.zeros((1, 3))
    fast = K.compiled_tree_motion(model.geometry, model.limits, eta, eta_dot, zero)
    if fast is not None:
        act = list(topology.ACTUATED_INDICES)
        return np.hstack([fast[0][:, act], fast[1][:, act]])
    q, qd, _ = K.actuator_motion(model.geometry, eta, eta_dot, zero, model.limits)
    return np.hstack([q, qd])


def default_gains(
    controller: PD | ComputedTorque, model: Parameters, eta: ArrayLike, rate: float
) -> tuple[Array, Array]:
    """(kp, kd) by the module docstring's rule, for the reference poses ``eta`` (N, 3) and the sample rate.

    The inertia's maximum is taken over at most :data:`GAIN_POSES` poses evenly spread along the reference.
    """
    omega = 2.0 * math.pi * rate * BANDWIDTH_FRACTION
    if isinstance(controller, ComputedTorque):
        return np.full(3, omega**2), np.full(3, 2.0 * omega)
    e, _ = K.as_batch(eta, "eta")
    e = e[np.unique(np.linspace(0, e.shape[0] - 1, min(e.shape[0], GAIN_POSES)).round().astype(np.intp))]
    m = np.diagonal(actuator_inertia(model, e), axis1=1, axis2=2).max(axis=0)
    return m * omega**2, 2.0 * m * omega


def force_limits(params: Parameters) -> Array:
    """(2, 3) the largest force each drive delivers when motoring and when braking (N)."""
    d = _drive_arrays(params.drives)
    return np.stack([d.peak_torque * d.ratio * d.efficiency, d.peak_torque * d.ratio / d.back_efficiency])


def _noise(sensors: Sensors, n: int) -> Array:
    out = np.zeros((n, 6))
    if sensors.position_noise > 0 or sensors.velocity_noise > 0:
        g = np.random.default_rng(sensors.seed)
        out[:, :3] = sensors.position_noise * g.standard_normal((n, 3))
        out[:, 3:] = sensors.velocity_noise * g.standard_normal((n, 3))
    return out


def _setup(
    plant: Parameters,
    reference: Trajectory,
    controller: Any,
    rate: float,
    model: Parameters | None,
    dt: float | None,
    sensors: Sensors | None,
    saturation: bool,
    eta0: ArrayLike | None,
    eta_dot0: ArrayLike | None,
    max_samples: int = MAX_SAMPLES,
) -> LoopSetup:
    from pru_upr.screw import _forward as FW  # the mode numbers; numba compiles nothing on import

    rate, dt, sub = check_rate(rate, dt)
    if isinstance(controller, str):
        controller = controller_from_name(controller)
    model = plant if model is None else model
    if not isinstance(model, Parameters):
        raise InputError(f"model must be a pru_upr.Parameters, got {type(model).__name__}", name="model")
    sensors = Sensors() if sensors is None else sensors
    if not isinstance(sensors, Sensors):
        raise InputError(f"sensors must be a pru_upr.control.Sensors, got {type(sensors).__name__}", name="sensors")
    if isinstance(reference, Trajectory):  # its own samples first, by their own index (as every command)
        own_eta = np.asarray(reference.eta)
        err = K.first_violation(plant.geometry, own_eta, plant.limits)
        if err is not None:
            raise err.restated(f"the reference's {err}")
        sing = K.first_singularity(plant.geometry, own_eta, plant.limits.actuator_condition)
        if sing is not None:
            sing.args = (f"the reference's {sing}",)
            raise sing
    ref = sample_reference(reference, rate, max_samples)
    own = ref.t.size == reference.t.size and np.array_equal(ref.t, reference.t)  # its own samples, checked
    err = None if own else K.first_violation(plant.geometry, np.asarray(ref.eta), plant.limits)
    if err is not None:  # between the reference's samples, where it is interpolated: no index of its own
        k = err.index if err.index is not None else 0
        raise WorkspaceError(
            f"the reference interpolated at t = {ref.t[k]:.6g} s (control sample {k} at {rate:g} Hz): "
            f"{single_state_message(err)}",
            limb=err.limb, condition=err.condition, value=err.value, limit=err.limit,
        )  # fmt: skip
    sing = None if own else K.first_singularity(plant.geometry, np.asarray(ref.eta), plant.limits.actuator_condition)
    if sing is not None:  # the same, for a singularity between the reference's samples
        k = sing.index if sing.index is not None else 0
        raise SingularityError(
            f"the reference interpolated at t = {ref.t[k]:.6g} s (control sample {k} at {rate:g} Hz): "
            f"{single_state_message(sing)}",
            kind=sing.kind, condition_number=sing.condition_number, limit=sing.limit,
        )  # fmt: skip
    n = ref.t.size - 1
    x0 = np.concatenate([ref.eta[0], ref.eta_dot[0]])
    for name, value, cols in (("eta0", eta0, slice(0, 3)), ("eta_dot0", eta_dot0, slice(3, 6))):
        if value is not None:
            a, single = K.as_batch(value, name)
            if not single:
                raise InputError(f"{name} must have shape (3,), got {a.shape}", name=name, shape=a.shape)
            x0[cols] = a[0]
    if eta0 is not None:  # else x0 is the reference's first pose, checked above
        e0 = K.first_violation(plant.geometry, x0[None, :3], plant.limits)
        if e0 is not None:
            raise e0
    qref = np.zeros((n + 1, 6))
    ff = np.zeros((n + 1, 3))
    gains = np.zeros((2, 3))
    callback = None
    if isinstance(controller, PD | ComputedTorque):
        kp, kd = default_gains(controller, model, ref.eta, rate)
        gains[0] = kp if controller.kp is None else controller.kp
        gains[1] = kd if controller.kd is None else controller.kd
        name = controller.name
        if isinstance(controller, ComputedTorque):
            mode = FW.COMPUTED_TORQUE
        else:
            qref = _actuator_reference(model, ref.eta, ref.eta_dot)
            mode = FW.PD
            if isinstance(controller, FeedForwardPD):
                ff = Mechanism(model).inverse_dynamics(ref.eta, ref.eta_dot, ref.eta_ddot, solver="screw", drives=True)
                mode = FW.FF_PD
    elif callable(controller):
        callback = controller
        mode = FW.EXTERNAL
        name = getattr(controller, "__name__", type(controller).__name__)
    else:
        raise InputError(
            f"controller must be one of {', '.join(CONTROLLER_NAMES)}, a PD / FeedForwardPD / ComputedTorque, "
            f"or a callable (t, q, q_dot) -> (3,), got {controller!r:.80}",
            name="controller",
        )
    lim = force_limits(plant) if saturation else np.full((2, 3), np.inf)
    d = _drive_arrays(plant.drives)
    quantum = np.zeros(3) if sensors.counts_per_rev is None else d.lead / sensors.counts_per_rev
    return LoopSetup(
        ref=ref, mode=mode, gains=np.ascontiguousarray(gains), qref=np.ascontiguousarray(qref),
        ff=np.ascontiguousarray(ff), lim=np.ascontiguousarray(lim), quantum=np.ascontiguousarray(quantum),
        noise=_noise(sensors, n + 1), differencing=sensors.counts_per_rev is not None, callback=callback,
        name=name, rate=rate, dt=dt, sub=sub, x0=x0,
    )  # fmt: skip


def checked_force(value: ArrayLike, t: float) -> Array:
    """A controller's output as a (3,) float array; InputError naming the value otherwise."""
    try:
        out = _real(value)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"the controller returned {value!r:.80} at t = {t:.6g} s; it must return 3 finite real forces (N)",
            name="controller",
        ) from exc
    if out.shape != (3,) or not (math.isfinite(out[0]) and math.isfinite(out[1]) and math.isfinite(out[2])):
        raise InputError(
            f"the controller returned {value!r:.80} (shape {out.shape}) at t = {t:.6g} s; "
            "it must return 3 finite forces (N)",
            name="controller",
            shape=out.shape,
        )
    return out


# ---------------------------------------------------------------------------------------------
# Tracking
# ---------------------------------------------------------------------------------------------
def track(
    plant: Parameters,
    reference: Trajectory,
    controller: Controller | str,
    rate: float = 1000.0,
    *,
    model: Parameters | None = None,
    dt: float | None = None,
    sensors: Sensors | None = None,
    saturation: bool = True,
    eta0: ArrayLike | None = None,
    eta_dot0: ArrayLike | None = None,
    solver: str = "screw",
    backend: str = "auto",
    pinocchio_model: Any = None,
    max_samples: int = MAX_SAMPLES,
) -> TrackResult:
    """Track a reference with a sampled controller on the plant (module docstring).

    Args:
        plant: The plant's parameter set (mechanism and drives).
        reference: The platform motion to follow; sampled at ``k / rate`` over its span.
        controller: "pd", "ff-pd", "computed-torque", a :class:`PD`, :class:`FeedForwardPD` or
            :class:`ComputedTorque`, or a callable ``(t, q, q_dot) -> (3,)`` forces (N).
        rate: Sample rate (Hz), at least :data:`MIN_RATE`.
        model: The controller's parameter set (gains, feed-forward, computed torque); the
            plant's by default.
        dt: RK4 step (s); the period 1/rate must be a whole number of steps. By default the
            period itself, or its largest divisor not above 1 ms.
        sensors: Encoder quantization and noise (:class:`Sensors`); exact by default.
        saturation: Clip the forces to what the motors' peak torque delivers.
        eta0: Initial pose (the reference's first one by default).
        eta_dot0: Initial rates (the reference's first ones by default).
        solver: "screw" (compiled, fast) or "pinocchio" (constraintDynamics, the independent check).
        backend: For the screw path: "auto" or "compiled" (the loop needs numba).
        pinocchio_model: For ``solver="pinocchio"``, the plant's
            :class:`~pru_upr.pinocchio.ClosedLoopModel` if built already (``Robot.pinocchio``).
        max_samples: The budget: most control samples of the run (:data:`MAX_SAMPLES`); more
            are refused before anything is allocated, with the estimate of memory and time.

    Returns:
        A :class:`TrackResult`. A run that leaves the workspace stops there: ``stop_reason``
        says why and the samples before are kept.

    Raises:
        InputError: Bad gains, rate, step, sensors, controller, a controller output that is
            not 3 finite numbers, or computed torque with a built model on ``solver="pinocchio"``.
        BudgetError: More than ``max_samples`` control samples.
        WorkspaceError: The reference (or the initial pose) leaves the plant's workspace.
        SingularityError: A sample of the reference (its own, by its index, or one interpolated
            between them) has cond(J_d) above the limit or is on the other assembly mode.
    """
    if solver not in SOLVERS:
        raise InputError(f"solver must be 'screw' or 'pinocchio', got {solver!r}", name="solver")
    refuse_built_computed_torque(controller, plant if model is None else model, solver)
    mod = F.compiled_module(backend) if solver == "screw" else None
    if mod is not None:  # the set-up's kernels (gains, reference) announce themselves when they compile
        announce_compile("the control loop", F.COMPILE_SECONDS["control loop"], mod.run)
    s = _setup(plant, reference, controller, rate, model, dt, sensors, saturation, eta0, eta_dot0, max_samples)
    model = plant if model is None else model
    if solver == "pinocchio":
        from pru_upr.pinocchio.track import track_pinocchio

        X, QQ, QM, UC, UA, SAT, QDD, closure, k, reason = track_pinocchio(
            plant, model, s, pinocchio_model, checked_force
        )
    else:
        X, QQ, QM, UC, UA, SAT, QDD, k, reason = _track_screw(plant, model, s, backend)
        closure = np.zeros(k + 1)
    if reason:
        logger.info("tracking stopped early: %s", reason)
    return _result(plant, s, X[: k + 1], QQ[: k + 1], QM[: k + 1], UC[:k], UA[:k], SAT[:k], QDD[:k], closure, reason,
                   solver)  # fmt: skip


def _track_screw(plant: Parameters, model: Parameters, s: LoopSetup, backend: str) -> tuple[Any, ...]:
    for which, p in (("plant", plant), ("model", model)):
        if not p.geometry.is_ideal:  # the compiled loop holds the ideal robot's kinematics only
            raise InputError(
                f"track(solver='screw'): the {which} parameter set {p.name!r} has build errors, which the "
                "compiled screw loop does not model yet; use solver='pinocchio' with an ideal controller model",
                name="solver",
            )
    mod = F.compiled_module(backend)
    if mod is None:
        raise InputError("track(solver='screw') needs the compiled backend (numba); use solver='pinocchio'",
                         name="backend")  # fmt: skip
    n = s.ref.t.size - 1
    P = F.plant_tuple(plant, drives=True)
    Pm = F.plant_tuple(model, drives=True, enforce_limits=False)
    ref = np.ascontiguousarray(np.hstack([s.ref.eta, s.ref.eta_dot, s.ref.eta_ddot]))
    U = np.zeros((n, 3))
    C = (s.mode, s.gains, ref, s.qref, s.ff, U, s.lim)
    Sm = (s.quantum, s.noise, s.differencing, s.rate)
    O = F.loop_outputs(n)
    x, head, est, bad = s.x0.copy(), np.zeros(21), s.x0.copy(), np.zeros(6)
    if s.callback is None:
        k, flag = mod.run(0, n, s.sub, s.dt, x, head, est, P, Pm, C, Sm, O, bad)
    else:
        QM = O[2]
        k, flag = mod.run(0, 0, s.sub, s.dt, x, head, est, P, Pm, C, Sm, O, bad)
        run = _compiled_entry(mod.run, (0, 0, s.sub, s.dt, x, head, est, P, Pm, C, Sm, O, bad))
        cb = s.callback
        t = s.ref.t
        while flag == 0 and k < n:
            U[k] = checked_force(cb(float(t[k]), QM[k, :3].copy(), QM[k, 3:].copy()), float(t[k]))
            k, flag = run(k, k + 1, s.sub, s.dt, x, head, est, P, Pm, C, Sm, O, bad)
    reason = ""
    if flag == mod.NO_ESTIMATE:
        reason = (
            f"stopped at t = {s.ref.t[k]:.6g} s: the computed-torque estimate of eta from the measured q did not "
            f"converge in {mod.FK_ITERATIONS} Newton steps on the model (last estimate "
            f"{np.array2string(bad[:3], precision=6)})"
        )
    elif flag != 0:
        when = s.ref.t[0] + (k + 1) / s.rate
        model_state = s.mode == mod.COMPUTED_TORQUE and np.array_equal(bad, est)
        why = F.why_not(model if model_state else plant, bad, not model_state)
        reason = f"stopped before t = {when:.6g} s: {'the model at the estimate: ' if model_state else ''}{why}"
    X, QQ, QM, _EST, UC, UA, SAT, QDD = O
    return X, QQ, QM, UC, UA, SAT, QDD, k, reason


def _compiled_entry(dispatcher: Any, args: tuple[Any, ...]) -> Callable[..., Any]:
    """The compiled function a numba dispatcher chose for ``args``, or the dispatcher itself.

    Calling the chosen overload's entry point skips the dispatcher's type resolution of the
    36 arrays in ``run``'s arguments on every call: about a quarter of a Python controller's
    per-sample overhead. It relies on numba's ``overloads`` and ``typeof_pyval``; if they are
    not there, the dispatcher is used.
    """
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[sig].entry_point  # type: ignore[no-any-return]
    except (AttributeError, KeyError, TypeError):
        return dispatcher  # type: ignore[no-any-return]


def _result(
    plant: Parameters,
    s: LoopSetup,
    X: Array,
    QQ: Array,
    QM: Array,
    UC: Array,
    UA: Array,
    SAT: Array,
    QDD: Array,
    closure: Array,
    reason: str,
    solver: str,
) -> TrackResult:
    kk = X.shape[0]
    t = s.ref.t[:kk]
    eta_ref = s.ref.eta[:kk]
    tool = K.tool_point(plant.geometry, X[:, :3])
    tool_ref = K.tool_point(plant.geometry, eta_ref)
    err = np.linalg.norm(tool - tool_ref, axis=1)
    d = _drive_arrays(plant.drives)
    qd, qdd = QQ[: kk - 1, 3:], QDD
    rigid = UA - d.armature * qdd - friction_force(d, qd)
    torque = motor_torque(d, rigid, qd, qdd) if kk > 1 else np.zeros((0, 3))
    use = float(np.max(np.abs(torque) / d.peak_torque)) if kk > 1 else 0.0
    sat = SAT.astype(bool)
    summary = TrackSummary(
        max_tool_error=float(err.max()),
        rms_tool_error=float(np.sqrt(np.mean(err**2))),
        max_torque_use=use,
        saturated_samples=int(sat.any(axis=1).sum()),
        duration=float(t[-1] - t[0]),
    )
    arrays = [t, X[:, :3], X[:, 3:], eta_ref, QQ[:, :3], QQ[:, 3:], QM[:, :3], QM[:, 3:], tool, tool_ref, err, UC, UA,
              torque, sat, closure]  # fmt: skip
    arrays = [np.ascontiguousarray(a) for a in arrays]
    for a in arrays:
        a.setflags(write=False)
    return TrackResult(*arrays, summary=summary, stop_reason=reason, controller=s.name, solver=solver,  # type: ignore[arg-type, misc]
                       rate=s.rate, dt=s.dt)  # fmt: skip
