"""Build errors of a real 2PRU-UPR: where its joints, anchors and axes really are.

A prototype is built with errors: anchors a few tenths of a millimetre off, sliders not exactly
along y, a piston axis tilted, encoders whose zero is not where the drawing says. A
:class:`BuildErrors` holds them, as offsets from the ideal set of the seven lengths
(:class:`pru_upr.parameters.Geometry`); the ideal robot has every field zero (the default).
Every offset is given in the frame of the body that carries it (``docs/conventions.md``,
"The robot as built"), as the URDF writes it.

The mechanism is overconstrained (12 weld rows of rank 9), so a rigid model cannot assemble
every error set. :meth:`BuildErrors.incompatibility` names the first field that breaks the
loops and the gap it would leave; :class:`~pru_upr.parameters.Geometry` refuses such a set.
The compatible set was derived by closing the loops numerically in Pinocchio
(``bench/closure_probe.py`` prints the proof, one error direction at a time).

This module imports nothing of the package but :mod:`pru_upr.errors`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pru_upr.errors import ParameterError

#: Tolerance (m, rad) of the compatibility conditions: a set is compatible when every condition
#: holds to this. A set written to TOML and read back keeps its conditions exactly; one built by
#: arithmetic (``Parameters.perturbed``) keeps them to about 1e-19.
COMPATIBILITY_TOLERANCE = 1e-12

#: Largest axis tilt accepted (rad): beyond it an "error" is a different robot, and the outboard
#: branch of limbs 1 and 2 and the upward branch of limb 3 are no longer the paper's.
MAX_TILT = math.pi / 8

#: Fields holding a position offset (m), 3 entries, and the frame each is written in.
POSITION_FIELDS: dict[str, str] = {
    "slider_1": "base frame: origin of slider 1's axis (B1 at q1 = 0 is there in the ideal set)",
    "revolute_1": "slider_1 frame: the revolute joint's point, from the slider's origin",
    "ujoint_1": "link_1 frame: the U-joint centre at A1, from (0, 0, l1)",
    "anchor_1": "platform frame (u, v, w): A1, from (0, a1, 0)",
    "slider_2": "base frame: origin of slider 2's axis",
    "revolute_2": "slider_2 frame (the base turned by pi about z): the revolute joint's point",
    "ujoint_2": "link_2 frame: the U-joint centre at A2, from (0, 0, l2)",
    "anchor_2": "platform frame (u, v, w): A2, from (0, -a2, 0)",
    "ujoint_3": "base frame: the U-joint centre B3, from (b3, 0, 0)",
    "piston_3": "cylinder_3 frame: a point of the piston's axis (its origin at q3 = 0), from B3",
    "anchor_3": "platform frame (u, v, w): A3 (the revolute at the piston's end), from (a3, 0, 0)",
    "tool": "platform frame (u, v, w): the tool point o', from (0, 0, H)",
}
#: Fields holding an axis tilt (rad), 2 entries, and how the tilted axis is formed.
TILT_FIELDS: dict[str, str] = {
    "slider_1_axis": "slider_1 frame: axis Rz(t[1]) Rx(t[0]) e_y",
    "slider_2_axis": "slider_2 frame: axis Rz(t[1]) Rx(t[0]) e_y",
    "piston_3_axis": "cylinder_3 frame: axis Ry(t[1]) Rx(t[0]) e_z",
}
#: The encoder zero offsets (m): the actuated coordinate is q = reading + offset.
ENCODER_FIELD = "encoder_offset"


def finite_number(name: str, value: Any) -> float:
    """``value`` as a finite float, or ParameterError naming ``name`` (booleans are refused, not converted)."""
    if isinstance(value, bool | np.bool_):
        raise ParameterError(f"{name} must be a number, got the boolean {value!r}", field=name, value=value)
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a number, got {value!r}", field=name, value=value) from exc
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {x}", field=name, value=x)
    return x


def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    if isinstance(value, str | bytes) or not hasattr(value, "__len__"):
        raise ParameterError(f"{name} must be a list of {n} numbers, got {value!r:.60}", field=name, value=value)
    items = list(value)
    if len(items) != n:
        raise ParameterError(f"{name} must have {n} entries, got {len(items)}", field=name, value=value)
    return tuple(finite_number(f"{name}[{i}]", v) for i, v in enumerate(items))


def slider_axis(tilt: tuple[float, ...]) -> np.ndarray:
    """Unit axis Rz(t1) Rx(t0) e_y of a slider in its own frame, (3,)."""
    c0, s0, c1, s1 = math.cos(tilt[0]), math.sin(tilt[0]), math.cos(tilt[1]), math.sin(tilt[1])
    return np.array([-s1 * c0, c1 * c0, s0])


def piston_axis(tilt: tuple[float, ...]) -> np.ndarray:
    """Unit axis Ry(t1) Rx(t0) e_z of the piston in the cylinder_3 frame, (3,)."""
    c0, s0, c1, s1 = math.cos(tilt[0]), math.sin(tilt[0]), math.cos(tilt[1]), math.sin(tilt[1])
    return np.array([c0 * s1, -s0, c0 * c1])


_ZERO3 = (0.0, 0.0, 0.0)
_ZERO2 = (0.0, 0.0)


@dataclass(frozen=True, repr=False)
class BuildErrors:
    """Offsets of a built robot's joints, anchors and axes from the ideal set (m, rad).

    Every field is a tuple; the default (all zero) is the ideal robot. Position fields have 3
    entries in the frame :data:`POSITION_FIELDS` names, tilts 2 entries (:data:`TILT_FIELDS`),
    ``encoder_offset`` 3 entries (m, ``q = reading + offset``). The revolute axes and the U-joint
    axes keep their directions (x, and the platform's v): see ``docs/conventions.md`` for why.
    """

    slider_1: tuple[float, ...] = _ZERO3
    slider_1_axis: tuple[float, ...] = _ZERO2
    revolute_1: tuple[float, ...] = _ZERO3
    ujoint_1: tuple[float, ...] = _ZERO3
    anchor_1: tuple[float, ...] = _ZERO3
    slider_2: tuple[float, ...] = _ZERO3
    slider_2_axis: tuple[float, ...] = _ZERO2
    revolute_2: tuple[float, ...] = _ZERO3
    ujoint_2: tuple[float, ...] = _ZERO3
    anchor_2: tuple[float, ...] = _ZERO3
    ujoint_3: tuple[float, ...] = _ZERO3
    piston_3: tuple[float, ...] = _ZERO3
    piston_3_axis: tuple[float, ...] = _ZERO2
    anchor_3: tuple[float, ...] = _ZERO3
    tool: tuple[float, ...] = _ZERO3
    encoder_offset: tuple[float, ...] = _ZERO3

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            n = 2 if f.name in TILT_FIELDS else 3
            name = f"geometry.errors.{f.name}"
            value = _vector(name, getattr(self, f.name), n)
            if f.name in TILT_FIELDS:
                for i, t in enumerate(value):
                    if abs(t) > MAX_TILT:
                        raise ParameterError(
                            f"{name}[{i}] = {t} rad: an axis tilt must stay within +-{MAX_TILT:.4g} rad "
                            "(a build error, not a different robot)",
                            field=f"{name}[{i}]",
                            value=t,
                        )
            object.__setattr__(self, f.name, value)

    def __repr__(self) -> str:
        given = ", ".join(f"{k}={tuple(v)!r}" for k, v in self.to_dict().items())
        return f"BuildErrors({given})"

    @property
    def is_ideal(self) -> bool:
        """True when every offset is zero (the ideal robot; the encoder offsets do not count)."""
        return all(
            all(v == 0.0 for v in getattr(self, f.name)) for f in dataclasses.fields(self) if f.name != ENCODER_FIELD
        )

    def q_of_readings(self, readings: Any) -> np.ndarray:
        """Actuated coordinates q = reading + encoder_offset (m), of (3,) or (N, 3) encoder readings."""
        return np.asarray(readings, dtype=np.float64) + np.asarray(self.encoder_offset)

    def readings_of_q(self, q: Any) -> np.ndarray:
        """Encoder readings q - encoder_offset (m) that command the actuated coordinates q, (3,) or (N, 3)."""
        return np.asarray(q, dtype=np.float64) - np.asarray(self.encoder_offset)

    def to_dict(self) -> dict[str, list[float]]:
        """The fields as lists (the ``[geometry.errors]`` table); zero fields are left out."""
        return {
            f.name: list(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if any(v != 0.0 for v in getattr(self, f.name))
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> BuildErrors:
        """Read the ``[geometry.errors]`` table; unknown keys are refused, missing ones are zero."""
        if not isinstance(data, dict):
            raise ParameterError(f"{source}: [geometry.errors] must be a table", field="geometry.errors")
        known = [f.name for f in dataclasses.fields(cls)]
        extra = [k for k in data if k not in known]
        if extra:
            raise ParameterError(
                f"{source}: [geometry.errors] has unknown keys {extra}; known: {known}",
                field=f"geometry.errors.{extra[0]}",
                value=extra[0],
            )
        return cls(**data)

    def planes(self) -> tuple[float, float]:
        """X of the plane limb 1 and limb 2 each move in (m), at zero slider tilt about z."""
        p1 = self.slider_1[0] + self.revolute_1[0] + self.ujoint_1[0]
        p2 = self.slider_2[0] - self.revolute_2[0] - self.ujoint_2[0]  # slider_2's x is -x
        return p1, p2

    def incompatibility(self, lever: float) -> tuple[str, float, float, str] | None:
        """The first condition of the compatible set that fails, or None.

        Args:
            lever: Length (m) over which an axis tilt opens a gap (a slider's stroke).

        Returns:
            ``(field, value, gap, why)``: the field that breaks the loops, its value, the loop
            gap it would leave (m, to first order), and the condition in words.
        """
        tol = COMPATIBILITY_TOLERANCE
        for i in (1, 2):
            t = getattr(self, f"slider_{i}_axis")[1]
            if abs(t) > tol:
                return (
                    f"geometry.errors.slider_{i}_axis[1]",
                    t,
                    abs(math.sin(t)) * lever,
                    f"slider {i}'s axis must stay in the limbs' common plane (no tilt about z)",
                )
        p1, p2 = self.planes()
        if abs(p1 - p2) > tol:
            return (
                "geometry.errors.ujoint_2[0]",
                self.ujoint_2[0],
                abs(p1 - p2),
                f"limbs 1 and 2 must move in one plane x = const (limb 1's at x = {p1:.6g} m, limb 2's at "
                f"x = {p2:.6g} m: slider_i[0] + revolute_i[0] + ujoint_i[0] for limb 1, slider_2[0] - "
                "revolute_2[0] - ujoint_2[0] for limb 2)",
            )
        for k, axis in ((0, "u"), (2, "w")):
            d = self.anchor_1[k] - self.anchor_2[k]
            if abs(d) > tol:
                return (
                    f"geometry.errors.anchor_2[{k}]",
                    self.anchor_2[k],
                    abs(d),
                    f"A1 and A2 must have the same {axis} coordinate on the platform (anchor_1[{k}] = "
                    f"{self.anchor_1[k]:.6g}, anchor_2[{k}] = {self.anchor_2[k]:.6g})",
                )
        return None

    @classmethod
    def random(cls, position: float, angle: float, seed: int | None = 0) -> BuildErrors:
        """A random compatible set: every free offset uniform in +-position (m), tilts in +-angle (rad).

        The dependent offsets (``ujoint_2[0]``, ``anchor_2[0]``, ``anchor_2[2]``) are set so that
        the compatibility conditions hold; the tilts about z of the sliders are zero.

        Raises:
            ParameterError: Negative or non-finite sizes, a tilt above the limit, or a seed that
                is not None or a whole number >= 0.
        """
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
            raise ParameterError(f"seed must be None or a whole number >= 0, got {seed!r}", field="seed", value=seed)
        pos = finite_number("position", position)
        ang = finite_number("angle", angle)
        if pos < 0.0 or ang < 0.0:
            raise ParameterError(
                f"position ({pos} m) and angle ({ang} rad) are error sizes and must be >= 0",
                field="position" if pos < 0.0 else "angle",
                value=pos if pos < 0.0 else ang,
            )
        if ang > MAX_TILT:
            raise ParameterError(
                f"angle = {ang} rad exceeds the largest axis tilt {MAX_TILT:.4g} rad",
                field="angle",
                value=ang,
            )
        rng = np.random.default_rng(seed)
        values: dict[str, tuple[float, ...]] = {}
        for name in POSITION_FIELDS:
            values[name] = tuple(float(x) for x in rng.uniform(-pos, pos, 3))
        for name in TILT_FIELDS:
            values[name] = tuple(float(x) for x in rng.uniform(-ang, ang, 2))
        values[ENCODER_FIELD] = tuple(float(x) for x in rng.uniform(-pos, pos, 3))
        for i in (1, 2):
            values[f"slider_{i}_axis"] = (values[f"slider_{i}_axis"][0], 0.0)
        p1 = values["slider_1"][0] + values["revolute_1"][0] + values["ujoint_1"][0]
        u2 = list(values["ujoint_2"])
        u2[0] = values["slider_2"][0] - values["revolute_2"][0] - p1
        values["ujoint_2"] = tuple(u2)
        a2 = list(values["anchor_2"])
        a2[0], a2[2] = values["anchor_1"][0], values["anchor_1"][2]
        values["anchor_2"] = tuple(a2)
        return cls(**values)
