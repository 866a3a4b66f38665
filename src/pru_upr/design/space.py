"""The design space: named variables with bounds, and the parameter set of a design vector.

A design is the seven lengths of :class:`~pru_upr.parameters.Geometry` (l1, l2, a1, a2, a3, b3,
H) and, optionally, the common actuator stroke. :class:`DesignSpace` holds a base parameter set
(the starting design, whose bodies, limits and drives every design inherits), the bounds of the
free variables and the values of the fixed ones.

How the bodies follow the lengths (:func:`scaled_bodies`): every body is replaced by its
*equivalent box*, the uniform box of the same mass and principal moments (edges
``X^2 = 6 (Iyy + Izz - Ixx) / m`` and so on), and the box is stretched along the axes whose
length changed, with its section kept:

- ``link_i`` (z along B_i -> A_i): stretched along z by ``l_i / l_i0``, so its mass, its centroid's
  z and its axial moment grow as ``l_i / l_i0`` and its transverse moments as the box formula
  gives (a bar of the same section, about ``(l_i / l_i0)^3`` for a slender bar);
- ``platform`` (u, v, w): a plate of the same thickness, stretched along v by
  ``(a1 + a2) / (a1_0 + a2_0)`` and along u by ``a3 / a3_0``; its mass grows with its area;
- the sliders, ``cylinder_3`` (motor, screw and guide: a bought actuator) and ``piston_3`` do not
  depend on the lengths and keep their inertia; the tool offset H adds no mass (the tool is part
  of the platform record).

The base set's own bodies are the reference (``*_0`` above): the paper's bodies for
:meth:`DesignSpace.around` of :meth:`Parameters.paper`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError, ParameterError
from pru_upr.parameters import Bodies, BodyInertia, Geometry, Limits, Parameters

Array = NDArray[np.float64]

#: The lengths of :class:`~pru_upr.parameters.Geometry`, in order: the default variables.
LENGTHS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Geometry) if f.name != "errors")


def lengths_of(geometry: Geometry) -> dict[str, float]:
    """The seven lengths of a geometry by name (m); its build errors, if any, are not variables."""
    return {name: float(getattr(geometry, name)) for name in LENGTHS}
#: The optional variable: the common stroke of the three actuators (m), upper - lower limit.
STROKE = "stroke"
#: Every variable a space can have.
VARIABLES: tuple[str, ...] = (*LENGTHS, STROKE)


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"{name} must be a number in m, got {value!r}", field=name, value=value)
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ParameterError(f"{name} must be a positive finite length in m, got {x}", field=name, value=x)
    return x


def _box_edges(b: BodyInertia) -> Array:
    """Squared edges (X^2, Y^2, Z^2) of the uniform box with the body's mass and moments."""
    ix, iy, iz = b.moments
    return np.maximum(6.0 / b.mass * np.array([iy + iz - ix, ix + iz - iy, ix + iy - iz]), 0.0)


def _stretched(b: BodyInertia, factor: tuple[float, float, float]) -> BodyInertia:
    """The body's equivalent box stretched by ``factor`` along its (x, y, z) axes, same density."""
    if b.is_massless or factor == (1.0, 1.0, 1.0):
        return b
    f = np.asarray(factor)
    e2 = _box_edges(b) * f**2
    mass = b.mass * float(np.prod(f))
    moments = mass / 12.0 * np.array([e2[1] + e2[2], e2[0] + e2[2], e2[0] + e2[1]])
    com = tuple(float(c) for c in np.asarray(b.com) * f)
    return BodyInertia(mass=mass, com=com, moments=tuple(float(m) for m in moments), name=b.name)  # type: ignore[arg-type]


def scaled_bodies(base: Parameters, geometry: Geometry) -> Bodies:
    """The base set's bodies following new lengths, by the rule of the module docstring.

    Args:
        base: The reference parameter set (its geometry and bodies).
        geometry: The new lengths.

    Returns:
        The bodies of the design: links stretched along their axis, the platform as a plate of
        the same thickness, the other bodies unchanged.
    """
    g0, b0 = base.geometry, base.bodies
    s_v = (geometry.a1 + geometry.a2) / (g0.a1 + g0.a2)
    s_u = geometry.a3 / g0.a3
    return dataclasses.replace(
        b0,
        link_1=_stretched(b0.link_1, (1.0, 1.0, geometry.l1 / g0.l1)),
        link_2=_stretched(b0.link_2, (1.0, 1.0, geometry.l2 / g0.l2)),
        platform=_stretched(b0.platform, (s_u, s_v, 1.0)),
    )


def common_stroke(limits: Limits) -> float:
    """The stroke (upper - lower limit, m) the three actuators share.

    Raises:
        ParameterError: The three strokes differ (a space with the stroke needs one stroke).
    """
    strokes = [hi - lo for lo, hi in zip(limits.actuator_lower, limits.actuator_upper, strict=True)]
    if max(strokes) - min(strokes) > 1e-12:
        raise ParameterError(
            f"the stroke variable needs one stroke for the three actuators; the base set has {strokes} m",
            field="limits.actuator_upper",
            value=tuple(strokes),
        )
    return float(strokes[0])


@dataclass(frozen=True)
class Variable:
    """One design variable.

    Attributes:
        name: One of :data:`VARIABLES`.
        lower: Lower bound (m).
        upper: Upper bound (m), above ``lower``.
        fixed: The value when the variable is fixed (then ``lower == upper == fixed``), else None.
    """

    name: str
    lower: float
    upper: float
    fixed: float | None = None

    @property
    def free(self) -> bool:
        """True when the search varies it."""
        return self.fixed is None


class DesignSpace:
    """Named variables with bounds around a base parameter set.

    Args:
        base: The starting design: its lengths (and stroke) are the starting vector, its bodies
            the reference of :func:`scaled_bodies`, its limits, drives and gravity every
            design's.
        bounds: ``{name: (lower, upper)}`` in m for the free variables (names of
            :data:`VARIABLES`); every length not named here is fixed at the base value.
        fixed: Names to fix at the base value, or ``{name: value}`` to fix elsewhere.

    Raises:
        ParameterError: An unknown name, a bound that is not a positive finite length, an empty
            interval (``lower >= upper``), a base value outside its bounds, or no free variable.
    """

    def __init__(
        self,
        base: Parameters,
        bounds: Mapping[str, tuple[float, float]],
        fixed: Iterable[str] | Mapping[str, float] = (),
    ) -> None:
        if not isinstance(base, Parameters):
            raise InputError(f"base must be a pru_upr.Parameters, got {type(base).__name__}", name="base")
        self.base = base
        start = lengths_of(base.geometry)
        bounds = dict(bounds)
        fixed_values = dict(fixed) if isinstance(fixed, Mapping) else {name: None for name in fixed}
        if STROKE in bounds or STROKE in fixed_values:
            start[STROKE] = common_stroke(base.limits)
        for name in (*bounds, *fixed_values):
            if name not in VARIABLES:
                raise ParameterError(
                    f"unknown design variable {name!r}; known: {', '.join(VARIABLES)}", field=name, value=name
                )
        variables: dict[str, Variable] = {}
        for name in (n for n in VARIABLES if n in start):
            if name in fixed_values:
                value = fixed_values[name]
                v = start[name] if value is None else _positive(name, value)
                variables[name] = Variable(name, v, v, v)
                continue
            if name not in bounds:
                variables[name] = Variable(name, start[name], start[name], start[name])
                continue
            try:
                lo, hi = bounds[name]
            except (TypeError, ValueError) as exc:
                raise ParameterError(
                    f"bounds of {name} must be (lower, upper) in m, got {bounds[name]!r}",
                    field=name,
                    value=bounds[name],
                ) from exc
            lo, hi = _positive(f"lower bound of {name}", lo), _positive(f"upper bound of {name}", hi)
            if not lo < hi:
                raise ParameterError(
                    f"bounds of {name} are empty: lower {lo} m is not below upper {hi} m", field=name, value=(lo, hi)
                )
            if not lo <= start[name] <= hi:
                raise ParameterError(
                    f"the base design's {name} = {start[name]} m lies outside its bounds [{lo}, {hi}] m; "
                    "the starting design must be in the space",
                    field=name,
                    value=start[name],
                )
            variables[name] = Variable(name, lo, hi)
        self.variables: tuple[Variable, ...] = tuple(variables.values())
        if not self.names:
            raise ParameterError("the design space has no free variable (every variable is fixed)", field="bounds")

    @classmethod
    def around(
        cls,
        params: Parameters,
        rel: float = 0.2,
        *,
        stroke: bool = False,
        fixed: Iterable[str] | Mapping[str, float] = (),
    ) -> DesignSpace:
        """Each length within ``+-rel`` of a parameter set's (and the stroke, with ``stroke=True``).

        Args:
            params: The base (starting) design.
            rel: Relative half width of the bounds, in (0, 1).
            stroke: Also vary the common actuator stroke within ``+-rel``.
            fixed: Variables to fix (see :class:`DesignSpace`).

        Raises:
            ParameterError: ``rel`` not in (0, 1), or as :class:`DesignSpace`.
        """
        if isinstance(rel, bool) or not isinstance(rel, int | float) or not 0.0 < rel < 1.0:
            raise ParameterError(f"rel must be a fraction in (0, 1), got {rel!r}", field="rel", value=rel)
        start = lengths_of(params.geometry)
        if stroke:
            start[STROKE] = common_stroke(params.limits)
        skip = set(fixed)
        bounds = {k: (v * (1.0 - rel), v * (1.0 + rel)) for k, v in start.items() if k not in skip}
        return cls(params, bounds, fixed)

    def __repr__(self) -> str:
        free = ", ".join(f"{v.name} in [{v.lower:.4g}, {v.upper:.4g}]" for v in self.variables if v.free)
        return f"DesignSpace({free}; base {self.base.name!r})"

    # Vectors ---------------------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        """The free variables, in :data:`VARIABLES` order (the columns of a design vector)."""
        return [v.name for v in self.variables if v.free]

    @property
    def lower(self) -> Array:
        """(n,) lower bounds of the free variables (m)."""
        return np.array([v.lower for v in self.variables if v.free])

    @property
    def upper(self) -> Array:
        """(n,) upper bounds of the free variables (m)."""
        return np.array([v.upper for v in self.variables if v.free])

    @property
    def start(self) -> Array:
        """(n,) the base design's vector."""
        return self.vector(self.base)

    def vector(self, params: Parameters) -> Array:
        """(n,) the free variables of a parameter set."""
        values = lengths_of(params.geometry)
        if STROKE in self.names:
            values[STROKE] = common_stroke(params.limits)
        return np.array([values[n] for n in self.names])

    def values(self, x: ArrayLike) -> dict[str, float]:
        """Every variable (free and fixed) of a design vector, by name."""
        xv = np.asarray(x, dtype=np.float64)
        if xv.shape != (len(self.names),) or not np.isfinite(xv).all():
            raise InputError(
                f"a design vector has {len(self.names)} finite entries ({', '.join(self.names)}), got {xv!r:.80}",
                name="x",
                shape=xv.shape,
            )
        free = dict(zip(self.names, (float(v) for v in xv), strict=True))
        return {v.name: free.get(v.name, v.fixed if v.fixed is not None else v.lower) for v in self.variables}

    def params(self, x: ArrayLike, name: str = "design") -> Parameters:
        """The parameter set of a design vector: its lengths, stroke and scaled bodies.

        Raises:
            InputError: ``x`` has the wrong length or is not finite.
            ParameterError: The design cannot assemble (no level pose inside the limits).
        """
        vals = self.values(x)
        # the base's build errors, if any, are kept
        geometry = Geometry(**{k: vals[k] for k in LENGTHS}, errors=self.base.geometry.errors)
        limits = self.base.limits
        if STROKE in vals:
            lo = limits.actuator_lower
            upper = (lo[0] + vals[STROKE], lo[1] + vals[STROKE], lo[2] + vals[STROKE])
            limits = dataclasses.replace(limits, actuator_upper=upper)
        return dataclasses.replace(
            self.base, geometry=geometry, bodies=scaled_bodies(self.base, geometry), limits=limits, name=name
        )

    # Identity --------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The space as plain data: variables, bounds, fixed values and the base set."""
        return {
            "variables": [dataclasses.asdict(v) for v in self.variables],
            "base": self.base.to_dict(),
        }

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`to_dict` (a store records it and refuses another space's resume)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()
