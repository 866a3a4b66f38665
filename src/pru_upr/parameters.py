"""Parameter sets of the 2PRU-UPR robot: geometry, body inertias, gravity and limits.

Everything is in SI units (m, kg, kg m^2, N). A parameter set is a tree of frozen dataclasses;
change one with :func:`dataclasses.replace` and the new set is validated on construction.

The paper's Table 1 is printed in mm and kg mm^2; :meth:`Parameters.paper` converts it. Body
frames are those of ``docs/conventions.md``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from pru_upr.build import BuildErrors
from pru_upr.build import finite_number as _finite
from pru_upr.drives import PROTOTYPE_STROKE, Drive, check_drives, drives_from_list, prototype_drives
from pru_upr.errors import ParameterError
from pru_upr.topology import BODY_NAMES, PASSIVE_JOINT_NAMES

#: Default largest condition number of J_d (Frobenius norm, :func:`pru_upr.kinematics.actuator_condition`).
#: Measured on the paper set (``bench/accuracy.py`` prints both figures): the paper helix (eq. 48)
#: reaches at most 42.8; poses 1e-3 rad in beta from det J_d = 0 (z from 0.06 to 0.24 m, alpha
#: within +-40 deg) have at least 5,600 (5,600 to 89,000). 500 is the round number nearest their
#: geometric mean (490): about 11x of margin on each side.
ACTUATOR_CONDITION_LIMIT: float = 500.0


def _vector3(name: str, value: Any) -> tuple[float, float, float]:
    try:
        items = list(value)
    except TypeError as exc:
        raise ParameterError(f"{name} must be a list of 3 numbers, got {value!r}", field=name, value=value) from exc
    if len(items) != 3:
        raise ParameterError(f"{name} must have 3 entries, got {len(items)}", field=name, value=value)
    return (_finite(f"{name}[0]", items[0]), _finite(f"{name}[1]", items[1]), _finite(f"{name}[2]", items[2]))


@dataclass(frozen=True)
class Geometry:
    """Lengths of the mechanism (m), named as in the paper.

    Attributes:
        l1: Length of link 1, |A1 - B1|.
        l2: Length of link 2, |A2 - B2|.
        a1: Distance o -> A1 on the platform, along v.
        a2: Distance o -> A2 on the platform, along -v.
        a3: Distance o -> A3 on the platform, along u (not given by the paper).
        b3: Distance O -> B3 on the base, along x.
        H: Distance o -> o' (tool point) along the platform normal w.
        errors: The build errors (:class:`~pru_upr.build.BuildErrors`); all zero (the ideal
            robot) by default. A set the rigid model cannot assemble is refused
            (``docs/conventions.md``, "The robot as built").
    """

    l1: float
    l2: float
    a1: float
    a2: float
    a3: float
    b3: float
    H: float
    errors: BuildErrors = field(default_factory=BuildErrors)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "errors":
                continue
            value = _finite(f"geometry.{f.name}", getattr(self, f.name))
            object.__setattr__(self, f.name, value)
            if value <= 0.0:
                raise ParameterError(
                    f"geometry.{f.name} must be a positive length in m, got {value}",
                    field=f"geometry.{f.name}",
                    value=value,
                )
        if not isinstance(self.errors, BuildErrors):
            raise ParameterError(
                f"geometry.errors must be a BuildErrors, got {type(self.errors).__name__}", field="geometry.errors"
            )
        object.__setattr__(self, "_ideal", self.errors.is_ideal)
        bad = self.errors.incompatibility(lever=max(self.l1, self.l2))
        if bad is not None:
            name, value, gap, why = bad
            raise ParameterError(
                f"{name} = {value:.6g} makes the build errors incompatible with the rigid closure: {why}; "
                f"the loops would be left open by about {gap:.3g} m (limit: the conditions hold to "
                "1e-12). See docs/conventions.md, 'The robot as built'",
                field=name,
                value=value,
            )

    @property
    def is_ideal(self) -> bool:
        """True when the robot has no build errors (the encoder offsets aside)."""
        return self._ideal  # type: ignore[attr-defined, no-any-return]

    def ideal(self) -> Geometry:
        """The same seven lengths without build errors."""
        return dataclasses.replace(self, errors=BuildErrors())


@dataclass(frozen=True)
class BodyInertia:
    """Inertia of one rigid body, in its own body frame.

    Attributes:
        mass: Mass (kg), >= 0.
        com: Centroid in the body frame (m).
        moments: Principal moments of inertia about the centroid, along the body axes (kg m^2).
            They must be positive and satisfy the triangle inequality, or all be zero for a
            massless body.
        name: Body name used in error messages.
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moments: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = field(default="body", compare=False)

    def __post_init__(self) -> None:
        n = self.name
        mass = _finite(f"{n}.mass", self.mass)
        com = _vector3(f"{n}.com", self.com)
        moments = _vector3(f"{n}.moments", self.moments)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "moments", moments)
        if mass < 0.0:
            raise ParameterError(f"{n}.mass must be >= 0 kg, got {mass}", field=f"{n}.mass", value=mass)
        if all(m == 0.0 for m in moments):
            return
        if any(m <= 0.0 for m in moments):
            raise ParameterError(
                f"{n}.moments must all be > 0 (inertia positive definite) or all be 0, got {moments}",
                field=f"{n}.moments",
                value=moments,
            )
        ix, iy, iz = moments
        for a, b, c in ((ix, iy, iz), (iy, iz, ix), (iz, ix, iy)):
            if a + b < c * (1.0 - 1e-12):
                raise ParameterError(
                    f"{n}.moments {moments} violate the triangle inequality ({a} + {b} < {c}); "
                    "no rigid body has such an inertia",
                    field=f"{n}.moments",
                    value=moments,
                )
        if mass == 0.0:
            raise ParameterError(
                f"{n}.mass is 0 but {n}.moments are {moments}; a massless body has no rotational inertia",
                field=f"{n}.mass",
                value=mass,
            )

    @property
    def is_massless(self) -> bool:
        """True when the body has neither mass nor rotational inertia."""
        return self.mass == 0.0 and all(m == 0.0 for m in self.moments)


@dataclass(frozen=True)
class Bodies:
    """One inertia record per body of the mechanism (the U-joint crosses are massless)."""

    slider_1: BodyInertia
    link_1: BodyInertia
    slider_2: BodyInertia
    link_2: BodyInertia
    cylinder_3: BodyInertia
    piston_3: BodyInertia
    platform: BodyInertia

    def __post_init__(self) -> None:
        for name in BODY_NAMES:
            body = getattr(self, name)
            if not isinstance(body, BodyInertia):
                raise ParameterError(f"bodies.{name} must be a BodyInertia, got {body!r}", field=f"bodies.{name}")
            if body.name != name:
                object.__setattr__(self, name, dataclasses.replace(body, name=name))

    def items(self) -> list[tuple[str, BodyInertia]]:
        """The (name, inertia) pairs in :data:`BODY_NAMES` order."""
        return [(name, getattr(self, name)) for name in BODY_NAMES]

    @property
    def total_mass(self) -> float:
        """Sum of all body masses (kg)."""
        return sum(b.mass for _, b in self.items())


@dataclass(frozen=True)
class Limits:
    """Joint limits.

    Attributes:
        actuator_lower: Lower limits of (q1, q2, q3) in m.
        actuator_upper: Upper limits of (q1, q2, q3) in m.
        passive: Optional limits (rad) of passive joints, by joint name (see
            :data:`PASSIVE_JOINT_NAMES`); joints not listed are free.
        actuator_condition: Largest condition number of J_d accepted, in the Frobenius norm
            (:func:`pru_upr.kinematics.actuator_condition`); a pose above it is refused as
            singular by both solvers, the kinematics commands and ``check_trajectory``. The
            default :data:`ACTUATOR_CONDITION_LIMIT` refuses every pose 1e-3 rad from
            det J_d = 0 and accepts the whole paper helix (see there for the measured numbers).
    """

    actuator_lower: tuple[float, float, float] = (0.03, 0.03, 0.03)
    actuator_upper: tuple[float, float, float] = (0.45, 0.45, 0.45)
    passive: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    actuator_condition: float = ACTUATOR_CONDITION_LIMIT

    def __post_init__(self) -> None:
        cmax = _finite("limits.actuator_condition", self.actuator_condition)
        if not cmax > 1.0:
            raise ParameterError(
                f"limits.actuator_condition must be > 1 (a condition number is at least 1), got {cmax}",
                field="limits.actuator_condition",
                value=cmax,
            )
        object.__setattr__(self, "actuator_condition", cmax)
        lo = _vector3("limits.actuator_lower", self.actuator_lower)
        hi = _vector3("limits.actuator_upper", self.actuator_upper)
        object.__setattr__(self, "actuator_lower", lo)
        object.__setattr__(self, "actuator_upper", hi)
        for i in range(3):
            if not lo[i] < hi[i]:
                raise ParameterError(
                    f"limits.actuator_lower[{i}] = {lo[i]} must be below limits.actuator_upper[{i}] = {hi[i]}",
                    field=f"limits.actuator_lower[{i}]",
                    value=lo[i],
                )
        passive: dict[str, tuple[float, float]] = {}
        try:
            given = dict(self.passive)
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                f"limits.passive must map joint names to [lower, upper], got {self.passive!r:.80}",
                field="limits.passive",
                value=self.passive,
            ) from exc
        for name, bounds in given.items():
            if name not in PASSIVE_JOINT_NAMES:
                raise ParameterError(
                    f"limits.passive names unknown joint {name!r}; known: {', '.join(PASSIVE_JOINT_NAMES)}",
                    field=f"limits.passive.{name}",
                    value=name,
                )
            try:
                a, b = (_finite(f"limits.passive.{name}", x) for x in bounds)
            except (TypeError, ValueError) as exc:
                raise ParameterError(
                    f"limits.passive.{name} must be [lower, upper] in rad, got {bounds!r}",
                    field=f"limits.passive.{name}",
                    value=bounds,
                ) from exc
            if not (math.isfinite(a) and math.isfinite(b) and a < b):
                raise ParameterError(
                    f"limits.passive.{name} must be finite with lower < upper, got {bounds!r}",
                    field=f"limits.passive.{name}",
                    value=bounds,
                )
            passive[name] = (a, b)
        object.__setattr__(self, "passive", passive)

    @classmethod
    def prototype_stroke(
        cls,
        offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
        passive: Mapping[str, tuple[float, float]] | None = None,
    ) -> Limits:
        """The prototype's stroke window, 75-310 mm, as actuator limits (see ``docs/drives.md``).

        The paper does not relate the stroke d to q. This assumes ``q_i = d_i + offset_i``: with
        the default zero offsets, d is the slider coordinate itself (q1 = y of B1, q2 = -y of B2)
        and, for limb 3, the length |A3 - B3|. Under that assumption the paper's helix, which
        reaches q1 = 0.3115 m, leaves the window by 1.5 mm.

        Args:
            offset: q_i - d_i for each actuator (m).
            passive: Passive-joint limits to keep, as in :class:`Limits`.
        """
        lo, hi = PROTOTYPE_STROKE
        off = _vector3("offset", offset)
        return cls(
            actuator_lower=(lo + off[0], lo + off[1], lo + off[2]),
            actuator_upper=(hi + off[0], hi + off[1], hi + off[2]),
            passive=dict(passive or {}),
        )


@dataclass(frozen=True)
class Parameters:
    """A complete parameter set.

    Attributes:
        geometry: Lengths (m).
        bodies: Inertia of each body.
        gravity: Gravity vector in the fixed frame (m/s^2).
        limits: Actuator and passive-joint limits.
        name: A label for the set (used in generated file names and plots).
        drives: One :class:`~pru_upr.drives.Drive` per actuator (q1, q2, q3); the prototype's
            (:func:`~pru_upr.drives.prototype_drives`) unless given. They change none of the
            mechanism's own results (forces, M_eta, DME); see :mod:`pru_upr.drives`.
    """

    geometry: Geometry
    bodies: Bodies
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    limits: Limits = field(default_factory=Limits)
    name: str = "custom"
    drives: tuple[Drive, Drive, Drive] = field(default_factory=prototype_drives)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gravity", _vector3("gravity", self.gravity))
        object.__setattr__(self, "drives", check_drives(self.drives))
        if not isinstance(self.geometry, Geometry):
            raise ParameterError("geometry must be a Geometry", field="geometry")
        if not isinstance(self.bodies, Bodies):
            raise ParameterError("bodies must be a Bodies", field="bodies")
        if not isinstance(self.limits, Limits):
            raise ParameterError("limits must be a Limits", field="limits")
        _check_assembly(self)

    @classmethod
    def paper(cls) -> Parameters:
        """The parameter set of the paper's section V and Table 1 (with a3 = a1 assumed)."""
        return load(resources.files("pru_upr") / "data" / "paper.toml")

    def perturbed(self, position: float = 5e-4, angle: float = 5e-3, seed: int | None = 0) -> Parameters:
        """A random build of this set: compatible errors of about that size (m, rad).

        Every free offset of :class:`~pru_upr.build.BuildErrors` is drawn uniformly in
        ``+-position`` (m) and every free tilt in ``+-angle`` (rad); the dependent ones are set
        so that the rigid model assembles (``docs/conventions.md``). For tolerance studies and
        tests. The name gets the suffix ``-built``.

        Raises:
            ParameterError: Negative or non-finite sizes, a tilt above the limit, errors so
                large that the robot cannot assemble, or a seed that is not None or >= 0.
        """
        errors = BuildErrors.random(position, angle, seed)
        return dataclasses.replace(
            self, geometry=dataclasses.replace(self.geometry, errors=errors), name=f"{self.name}-built"
        )

    # File I/O --------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path) -> Parameters:
        """Read a parameter set from a TOML file (see ``paper.toml`` for the layout).

        Raises:
            ParameterError: ``path`` is not a path, or as :func:`load`.
        """
        if not isinstance(path, str | os.PathLike):
            raise ParameterError(
                f"from_toml takes the path of a TOML file (str or pathlib.Path), "
                f"got {type(path).__name__} {path!r:.60}",
                field="",
                value=path,
            )
        return load(path)

    def to_toml(self, path: str | Path) -> None:
        """Write this parameter set as TOML; :meth:`from_toml` reads it back unchanged."""
        Path(path).write_text(dumps(self), encoding="utf-8")

    def to_dict(self) -> dict[str, Any]:
        """A plain nested dict of this set, in SI units (the TOML layout)."""
        g = self.geometry
        return {
            "name": self.name,
            "gravity": list(self.gravity),
            "geometry": {k: getattr(g, k) for k in _GEOMETRY_KEYS}
            | ({"errors": g.errors.to_dict()} if g.errors.to_dict() else {}),
            "bodies": {
                name: {"massless": True}
                if b.is_massless and b.com == (0.0, 0.0, 0.0)
                else {"mass": b.mass, "com": list(b.com), "moments": list(b.moments)}
                for name, b in self.bodies.items()
            },
            "limits": {
                "actuator_lower": list(self.limits.actuator_lower),
                "actuator_upper": list(self.limits.actuator_upper),
                "actuator_condition": self.limits.actuator_condition,
                "passive": {k: list(v) for k, v in self.limits.passive.items()},
            },
            "drives": [d.to_dict() for d in self.drives],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> Parameters:
        """Build a parameter set from the nested dict layout of :meth:`to_dict`."""
        return _from_dict(data, source)


def _check_assembly(p: Parameters) -> None:
    """Refuse geometry for which no pose with alpha = beta = 0 is reachable inside the limits."""
    g = p.geometry
    lo, hi = p.limits.actuator_lower, p.limits.actuator_upper
    zmax = min(g.l1, g.l2)
    n = 400
    z = zmax * np.arange(1, n) / n
    # The closed-form IK (eq. 8, kinematics.reach) at alpha = beta = 0, where it reduces to these three
    # lines (parameters sits below kinematics, so it does not import it; test_parameters checks they agree).
    # A built robot's closed form is pru_upr._built's, in the base layer beside this module.
    if g.is_ideal:
        with np.errstate(invalid="ignore"):
            q = np.stack(
                [g.a1 + np.sqrt(g.l1**2 - z**2), g.a2 + np.sqrt(g.l2**2 - z**2), np.hypot(g.a3 - g.b3, z)], axis=-1
            )
        inside = np.all((q >= np.asarray(lo)) & (q <= np.asarray(hi)), axis=1)
    else:
        from pru_upr import _built  # imports this module: at call time

        zero = np.zeros_like(z)
        with np.errstate(invalid="ignore", divide="ignore"):
            bt = _built.terms(g, z, zero, zero)
        q = np.stack(np.broadcast_arrays(*bt["q"]), axis=-1)
        inside = np.all((q >= np.asarray(lo)) & (q <= np.asarray(hi)), axis=1)
        # a built robot must also reach upward, with every anchor above the base
        inside &= (
            (np.stack(np.broadcast_arrays(*bt["radicands"]), axis=-1) > 0).all(axis=1)
            & (np.stack(np.broadcast_arrays(*bt["heights"]), axis=-1) > 0).all(axis=1)
            & (np.broadcast_to(bt["limb3_height"], z.shape) > 0)
        )
    if bool(inside.any()):
        return
    if not g.is_ideal:
        errors = g.errors.to_dict()
        entries = [(f"geometry.errors.{k}[{i}]", x) for k, v in errors.items() for i, x in enumerate(v)]
        name, value = max(entries, key=lambda t: abs(t[1]))
        raise ParameterError(
            f"the build errors are too large for the robot to assemble: no height z in (0, {zmax:.4g}) m with "
            f"alpha = beta = 0 is reachable with (q1, q2, q3) inside the actuator limits {lo} .. {hi}; the "
            f"largest error is {name} = {value:.6g}",
            field=name,
            value=value,
        )
    raise ParameterError(
        f"geometry {g} cannot assemble: no height z in (0, {zmax:.4g}) m with alpha = beta = 0 puts "
        f"(q1, q2, q3) inside the actuator limits {lo} .. {hi}",
        field="geometry",
    )


_GEOMETRY_KEYS = tuple(f.name for f in dataclasses.fields(Geometry) if f.name != "errors")


def _from_dict(data: Mapping[str, Any], source: str) -> Parameters:
    if not isinstance(data, Mapping):
        raise ParameterError(f"{source}: top level must be a table", field="")
    known = {"name", "gravity", "geometry", "bodies", "limits", "drives"}
    for key in data:
        if key not in known:
            raise ParameterError(f"{source}: unknown key {key!r}; known keys: {sorted(known)}", field=key)
    for key in ("geometry", "bodies"):
        if key not in data:
            raise ParameterError(f"{source}: missing table [{key}]", field=key)
    geo = data["geometry"]
    if not isinstance(geo, Mapping):
        raise ParameterError(f"{source}: [geometry] must be a table", field="geometry")
    missing = [k for k in _GEOMETRY_KEYS if k not in geo]
    if missing:
        raise ParameterError(f"{source}: [geometry] is missing {missing}", field=f"geometry.{missing[0]}")
    extra = [k for k in geo if k not in (*_GEOMETRY_KEYS, "errors")]
    if extra:
        raise ParameterError(
            f"{source}: [geometry] has unknown keys {extra}; known: {list(_GEOMETRY_KEYS)}",
            field=f"geometry.{extra[0]}",
        )
    errors = BuildErrors.from_dict(geo["errors"], source) if "errors" in geo else BuildErrors()
    geometry = Geometry(**{k: geo[k] for k in _GEOMETRY_KEYS}, errors=errors)
    bodies_in = data["bodies"]
    if not isinstance(bodies_in, Mapping):
        raise ParameterError(f"{source}: [bodies] must be a table", field="bodies")
    bodies: dict[str, BodyInertia] = {}
    for name in BODY_NAMES:
        bodies[name] = _body_from_dict(bodies_in.get(name), name, source)
    extra_bodies = [k for k in bodies_in if k not in BODY_NAMES]
    if extra_bodies:
        raise ParameterError(
            f"{source}: [bodies] has unknown bodies {extra_bodies}; known: {list(BODY_NAMES)}",
            field=f"bodies.{extra_bodies[0]}",
        )
    lim = data.get("limits", {})
    if not isinstance(lim, Mapping):
        raise ParameterError(f"{source}: [limits] must be a table", field="limits")
    default = Limits()
    bad_lim = [k for k in lim if k not in ("actuator_lower", "actuator_upper", "actuator_condition", "passive")]
    if bad_lim:
        raise ParameterError(
            f"{source}: [limits] has unknown keys {bad_lim}; known: actuator_lower, actuator_upper, "
            "actuator_condition, passive",
            field=f"limits.{bad_lim[0]}",
        )
    limits = Limits(
        actuator_lower=lim.get("actuator_lower", default.actuator_lower),
        actuator_upper=lim.get("actuator_upper", default.actuator_upper),
        passive=lim.get("passive", {}),
        actuator_condition=lim.get("actuator_condition", default.actuator_condition),
    )
    return Parameters(
        geometry=geometry,
        bodies=Bodies(**bodies),
        gravity=data.get("gravity", (0.0, 0.0, -9.81)),
        limits=limits,
        name=_name(data.get("name", "custom"), source),
        drives=drives_from_list(data["drives"], source) if "drives" in data else prototype_drives(),
    )


def _name(value: Any, source: str) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"{source}: name must be a string, got {value!r}", field="name", value=value)
    return value


_INERTIA_KEYS = ("mass", "com", "moments")


def _body_from_dict(rec: Any, name: str, source: str) -> BodyInertia:
    """One ``[bodies.NAME]`` table: mass, com and moments, or ``massless = true`` alone.

    Leaving out a field is an error (a body without ``moments`` would silently become a point
    mass); a body without inertia says so with ``massless = true``.
    """
    if rec is None:
        raise ParameterError(f"{source}: [bodies.{name}] is missing", field=f"bodies.{name}")
    if not isinstance(rec, Mapping):
        raise ParameterError(f"{source}: [bodies.{name}] must be a table", field=f"bodies.{name}")
    bad = [k for k in rec if k not in (*_INERTIA_KEYS, "massless")]
    if bad:
        raise ParameterError(
            f"{source}: [bodies.{name}] has unknown keys {bad}; known: mass, com, moments, massless",
            field=f"bodies.{name}.{bad[0]}",
        )
    if "massless" in rec:
        flag = rec["massless"]
        if not isinstance(flag, bool):
            raise ParameterError(
                f"{source}: bodies.{name}.massless must be true or false, got {flag!r}",
                field=f"bodies.{name}.massless",
                value=flag,
            )
        given = [k for k in _INERTIA_KEYS if k in rec]
        if flag and given:
            raise ParameterError(
                f"{source}: [bodies.{name}] says massless = true but also gives {given}; give one or the other",
                field=f"bodies.{name}.{given[0]}",
            )
        if flag:
            return BodyInertia(mass=0.0, name=name)
    missing = [k for k in _INERTIA_KEYS if k not in rec]
    if missing:
        raise ParameterError(
            f"{source}: [bodies.{name}] is missing {missing}; give mass, com and moments, or write "
            "massless = true for a body without inertia",
            field=f"bodies.{name}.{missing[0]}",
        )
    return BodyInertia(mass=rec["mass"], com=rec["com"], moments=rec["moments"], name=name)


def load(path: Any) -> Parameters:
    """Read a parameter set from a TOML file or an :mod:`importlib.resources` traversable.

    Raises:
        ParameterError: The file is missing, is not valid TOML, or holds an invalid set.
    """
    try:
        text = path.read_text(encoding="utf-8") if hasattr(path, "read_text") else Path(path).read_text("utf-8")
    except FileNotFoundError as exc:
        raise ParameterError(f"parameter file {path} does not exist", field="") from exc
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})", field="") from exc
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc}", field="") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}", field="") from exc
    return _from_dict(data, str(path))


def _toml_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in x) + "]"
    return repr(float(x))


def dumps(p: Parameters) -> str:
    """The TOML text of a parameter set (SI units)."""
    d = p.to_dict()
    lines = [
        "# pru-upr parameter set. SI units: m, kg, kg m^2, m/s^2.",
        f"name = {_toml_value(d['name'])}",
        f"gravity = {_toml_value(d['gravity'])}",
        "",
        "[geometry]",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in d["geometry"].items() if k != "errors"]
    if "errors" in d["geometry"]:
        lines += ["", "[geometry.errors]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["geometry"]["errors"].items()]
    for name, rec in d["bodies"].items():
        lines += ["", f"[bodies.{name}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in rec.items()]
    lines += ["", "[limits]"]
    lines.append(f"actuator_lower = {_toml_value(d['limits']['actuator_lower'])}")
    lines.append(f"actuator_upper = {_toml_value(d['limits']['actuator_upper'])}")
    lines.append(f"actuator_condition = {_toml_value(d['limits']['actuator_condition'])}")
    lines += ["", "[limits.passive]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in d["limits"]["passive"].items()]
    for rec in d["drives"]:
        lines += ["", "[[drives]]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in rec.items()]
    return "\n".join(lines) + "\n"
