"""The prototype's drive trains: a servo motor, a coupling and a ball screw per actuator.

Each actuator of the prototype (section VII of the paper) is a Delta ECMA-C10401FS servo motor,
a coupling and an R16-5T3 ball screw (16 mm, lead 5 mm, 400 mm long) driving a slider on an MGN9C
guide. The package's actuator force ``tau_i`` (conjugate to q_i) is the force the ball-screw nut
pushes on the slider; this module turns it into what the motor sees.

Sign conventions (``docs/drives.md``):

- q_dot > 0 turns the motor forward: motor speed = 2 pi q_dot / lead (rad/s).
- Friction on the linear side opposes motion; the force the drive must supply is
  ``F_total = tau + coulomb sign(q_dot) + viscous q_dot``.
- Motor torque = ``F_total lead / (2 pi efficiency)`` when ``F_total q_dot >= 0`` (the motor
  drives the load), else ``F_total lead back_efficiency / (2 pi)`` (the load drives the motor);
  plus ``(rotor + screw + coupling inertia) (2 pi / lead) q_ddot``.
- Armature seen on the linear side: ``m_a = (rotor + screw + coupling inertia) (2 pi / lead)^2``.
- Motor-side force (what identification data holds): motor torque times ``2 pi / lead``.

Everything here is plain numpy on (N, 3) arrays, one column per actuator.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import ParameterError

Array = NDArray[np.float64]

#: Density of the ball screw's steel (kg/m^3), used for its inertia.
STEEL_DENSITY = 7850.0

#: The prototype's ball screw (R16-5T3-FSI): nominal diameter, lead and length (m).
PROTOTYPE_SCREW_DIAMETER = 0.016
PROTOTYPE_SCREW_LEAD = 0.005
PROTOTYPE_SCREW_LENGTH = 0.400

#: Delta ECMA-C10401FS (100 W, 40 mm frame) catalogue figures.
PROTOTYPE_RATED_TORQUE = 0.32  # N m
PROTOTYPE_PEAK_TORQUE = 0.96  # N m
PROTOTYPE_RATED_SPEED = 3000.0 * 2.0 * math.pi / 60.0  # rad/s
PROTOTYPE_MAX_SPEED = 5000.0 * 2.0 * math.pi / 60.0  # rad/s
#: Rotor inertia without brake, 0.037e-4 kg m^2: the least certain catalogue figure.
PROTOTYPE_ROTOR_INERTIA = 0.037e-4  # kg m^2

#: The prototype's stroke window (m), held by optoelectronic switches at the screw's ends.
PROTOTYPE_STROKE = (0.075, 0.310)


def screw_inertia(diameter: float, length: float, density: float = STEEL_DENSITY) -> float:
    """Inertia (kg m^2) of a solid steel screw about its axis: pi rho L d^4 / 32."""
    for name, value in (("diameter", diameter), ("length", length), ("density", density)):
        if not (isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0):
            raise ParameterError(
                f"screw {name} must be a positive finite number, got {value!r}", field=name, value=value
            )
    return math.pi * density * length * diameter**4 / 32.0


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ParameterError(f"{name} must be a number, got {value!r}", field=name, value=value)
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {x}", field=name, value=x)
    return x


@dataclass(frozen=True)
class Drive:
    """One linear unit: servo motor, coupling and ball screw.

    Attributes:
        lead: Screw lead (m per revolution), > 0.
        efficiency: Forward efficiency (motor drives the load), in (0, 1].
        back_efficiency: Efficiency when the load drives the motor, in (0, 1]; ``None`` (the
            default) takes ``efficiency``.
        rotor_inertia: Motor rotor inertia (kg m^2), >= 0.
        screw_inertia: Ball-screw inertia about its axis (kg m^2), >= 0.
        coupling_inertia: Coupling inertia (kg m^2), >= 0.
        coulomb: Coulomb friction on the linear side (N), >= 0.
        viscous: Viscous friction on the linear side (N s/m), >= 0.
        rated_torque: Continuous motor torque (N m), > 0.
        peak_torque: Peak motor torque (N m), >= rated_torque.
        rated_speed: Rated motor speed (rad/s), > 0.
        max_speed: Maximum motor speed (rad/s), >= rated_speed.
        name: Label used in error messages (``"drives[0]"``).
    """

    lead: float
    efficiency: float
    rotor_inertia: float
    screw_inertia: float
    rated_torque: float
    peak_torque: float
    rated_speed: float
    max_speed: float
    back_efficiency: float | None = None
    coupling_inertia: float = 0.0
    coulomb: float = 0.0
    viscous: float = 0.0
    name: str = field(default="drive", compare=False)

    def __post_init__(self) -> None:
        n = self.name
        if self.back_efficiency is None:
            object.__setattr__(self, "back_efficiency", self.efficiency)
        for f in dataclasses.fields(self):
            if f.name == "name":
                continue
            object.__setattr__(self, f.name, _number(f"{n}.{f.name}", getattr(self, f.name)))
        positive = ("lead", "rated_torque", "peak_torque", "rated_speed", "max_speed")
        for key in positive:
            v = getattr(self, key)
            if v <= 0.0:
                raise ParameterError(f"{n}.{key} must be > 0, got {v}", field=f"{n}.{key}", value=v)
        for key in ("efficiency", "back_efficiency"):
            v = getattr(self, key)
            if not 0.0 < v <= 1.0:
                raise ParameterError(
                    f"{n}.{key} must be in (0, 1], got {v}", field=f"{n}.{key}", value=v
                )
        for key in ("rotor_inertia", "screw_inertia", "coupling_inertia", "coulomb", "viscous"):
            v = getattr(self, key)
            if v < 0.0:
                raise ParameterError(f"{n}.{key} must be >= 0, got {v}", field=f"{n}.{key}", value=v)
        if self.peak_torque < self.rated_torque:
            raise ParameterError(
                f"{n}.peak_torque = {self.peak_torque} N m is below {n}.rated_torque = {self.rated_torque} N m",
                field=f"{n}.peak_torque",
                value=self.peak_torque,
            )
        if self.max_speed < self.rated_speed:
            raise ParameterError(
                f"{n}.max_speed = {self.max_speed} rad/s is below {n}.rated_speed = {self.rated_speed} rad/s",
                field=f"{n}.max_speed",
                value=self.max_speed,
            )

    @property
    def ratio(self) -> float:
        """Transmission ratio 2 pi / lead (rad of motor per m of slider)."""
        return 2.0 * math.pi / self.lead

    @property
    def inertia(self) -> float:
        """Rotor + screw + coupling inertia (kg m^2)."""
        return self.rotor_inertia + self.screw_inertia + self.coupling_inertia

    @property
    def armature(self) -> float:
        """The drive's inertia seen on the linear side (kg): inertia (2 pi / lead)^2."""
        return self.inertia * self.ratio**2

    @property
    def peak_force(self) -> float:
        """Largest nut force (N) the peak torque pushes while motoring, at rest, without friction."""
        return self.peak_torque * self.ratio * self.efficiency

    @property
    def max_rate(self) -> float:
        """Largest slider speed (m/s) the motor's maximum speed allows."""
        return self.max_speed / self.ratio

    def to_dict(self) -> dict[str, float]:
        """The TOML layout of this drive (SI units)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "name"}


DRIVE_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Drive) if f.name != "name")
_REQUIRED = tuple(f.name for f in dataclasses.fields(Drive) if f.default is dataclasses.MISSING and f.name != "name")


def prototype_drive(name: str = "drive") -> Drive:
    """The prototype's linear unit: ECMA-C10401FS motor, R16-5T3 steel ball screw (docs/drives.md).

    The screw inertia is computed from its size (pi rho L d^4 / 32), not typed in. Friction and
    coupling inertia are zero: no cited figure exists for this prototype.
    """
    return Drive(
        lead=PROTOTYPE_SCREW_LEAD,
        efficiency=0.9,
        rotor_inertia=PROTOTYPE_ROTOR_INERTIA,
        screw_inertia=screw_inertia(PROTOTYPE_SCREW_DIAMETER, PROTOTYPE_SCREW_LENGTH),
        rated_torque=PROTOTYPE_RATED_TORQUE,
        peak_torque=PROTOTYPE_PEAK_TORQUE,
        rated_speed=PROTOTYPE_RATED_SPEED,
        max_speed=PROTOTYPE_MAX_SPEED,
        name=name,
    )


def prototype_drives() -> tuple[Drive, Drive, Drive]:
    """Three prototype drives, one per actuator (q1, q2, q3)."""
    return (prototype_drive("drives[0]"), prototype_drive("drives[1]"), prototype_drive("drives[2]"))


def check_drives(drives: Any) -> tuple[Drive, Drive, Drive]:
    """Validate a sequence of three :class:`Drive` records and name each one by its index."""
    if isinstance(drives, Drive) or not isinstance(drives, Sequence):
        raise ParameterError(f"drives must be a sequence of 3 Drive records, got {drives!r:.80}", field="drives")
    if len(drives) != 3:
        raise ParameterError(f"drives must hold 3 Drive records (one per actuator), got {len(drives)}", field="drives")
    out = []
    for i, d in enumerate(drives):
        if not isinstance(d, Drive):
            raise ParameterError(f"drives[{i}] must be a Drive, got {d!r:.80}", field=f"drives[{i}]")
        out.append(d if d.name == f"drives[{i}]" else dataclasses.replace(d, name=f"drives[{i}]"))
    return out[0], out[1], out[2]


def drives_from_list(data: Any, source: str) -> tuple[Drive, Drive, Drive]:
    """Drives from the TOML layout: an array of three tables ``[[drives]]``."""
    if not isinstance(data, list) or len(data) != 3:
        raise ParameterError(
            f"{source}: drives must be an array of 3 tables [[drives]] (one per actuator), got {data!r:.80}",
            field="drives",
        )
    out = []
    for i, rec in enumerate(data):
        if not isinstance(rec, Mapping):
            raise ParameterError(f"{source}: drives[{i}] must be a table", field=f"drives[{i}]")
        unknown = [k for k in rec if k not in DRIVE_KEYS]
        if unknown:
            raise ParameterError(
                f"{source}: drives[{i}] has unknown keys {unknown}; known: {list(DRIVE_KEYS)}",
                field=f"drives[{i}].{unknown[0]}",
            )
        missing = [k for k in _REQUIRED if k not in rec]
        if missing:
            raise ParameterError(f"{source}: drives[{i}] is missing {missing}", field=f"drives[{i}].{missing[0]}")
        out.append(Drive(**dict(rec), name=f"drives[{i}]"))
    return out[0], out[1], out[2]


@dataclass(frozen=True)
class DriveArrays:
    """The three drives' figures as arrays of shape (3,), for batch formulas."""

    lead: Array
    ratio: Array
    efficiency: Array
    back_efficiency: Array
    inertia: Array
    armature: Array
    coulomb: Array
    viscous: Array
    rated_torque: Array
    peak_torque: Array
    rated_speed: Array
    max_speed: Array
    rotor_inertia: Array

    @classmethod
    def of(cls, drives: Sequence[Drive]) -> DriveArrays:
        """Stack three drives."""
        def col(key: str) -> Array:
            a = np.array([getattr(d, key) for d in drives], dtype=float)
            a.setflags(write=False)
            return a

        return cls(**{f.name: col(f.name) for f in dataclasses.fields(cls)})


def friction_force(drives: DriveArrays, q_dot: ArrayLike) -> Array:
    """Linear-side friction the drive must overcome (N): coulomb sign(q_dot) + viscous q_dot."""
    qd = np.asarray(q_dot, dtype=float)
    return drives.coulomb * np.sign(qd) + drives.viscous * qd


def motor_torque(drives: DriveArrays, force: ArrayLike, q_dot: ArrayLike, q_ddot: ArrayLike) -> Array:
    """Motor torque (N m) from the nut force, the actuator rate and acceleration (section 7).

    Args:
        drives: The drives' figures.
        force: The actuator force tau of the rigid mechanism (N), (..., 3).
        q_dot: Actuator rates (m/s), same shape.
        q_ddot: Actuator accelerations (m/s^2), same shape.

    Returns:
        Motor torque (N m), same shape: the friction-loaded force through the screw with the
        forward efficiency when the motor drives the load (``F_total q_dot >= 0``), with the
        back efficiency otherwise, plus the drive's own inertia times the motor acceleration.
    """
    qd = np.asarray(q_dot, dtype=float)
    total = np.asarray(force, dtype=float) + friction_force(drives, qd)
    motoring = total * qd >= 0.0
    gain = np.where(motoring, 1.0 / drives.efficiency, drives.back_efficiency) / drives.ratio
    return total * gain + drives.inertia * drives.ratio * np.asarray(q_ddot, dtype=float)


def motor_speed(drives: DriveArrays, q_dot: ArrayLike) -> Array:
    """Motor speed (rad/s): 2 pi q_dot / lead."""
    return np.asarray(q_dot, dtype=float) * drives.ratio


def motor_side_force(drives: DriveArrays, torque: ArrayLike) -> Array:
    """Motor-side force (N): motor torque times 2 pi / lead (what identification data holds)."""
    return np.asarray(torque, dtype=float) * drives.ratio


def drive_force(drives: DriveArrays, q_dot: ArrayLike, q_ddot: ArrayLike) -> Array:
    """Force (N) the drive itself adds on the linear side: armature m_a q_ddot plus friction.

    ``tau + drive_force`` is the force the motor side must supply (efficiency aside): what
    ``Robot.inverse_dynamics(..., drives=True)`` returns.
    """
    return drives.armature * np.asarray(q_ddot, dtype=float) + friction_force(drives, q_dot)
