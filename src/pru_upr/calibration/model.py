"""The error model a calibration fits: a vector of build errors <-> a parameter set and its poses.

A calibration needs a few things from the geometry it identifies, and nothing else:

- a vector x of error parameters (names and units), zero for the nominal set;
- the parameter set x describes (:meth:`ErrorModel.params`), usable by every capability;
- the platform pose (p, R) the built robot takes for encoder readings
  (:meth:`ErrorModel.platform`: forward kinematics of q = reading + offset, MECHANISM s.9),
  and in closed form at a pose eta (:meth:`ErrorModel.pose`, :meth:`ErrorModel.ik`), from which
  the identification Jacobian follows by implicit differentiation.

:class:`ErrorModel` states that interface; :class:`BuildErrorModel` implements it on the build
errors of :class:`pru_upr.build.BuildErrors` (joint and anchor positions, slider and piston axis
tilts, encoder offsets, tool point), keeping the compatibility conditions of the overconstrained
closure: the dependent entries (``ujoint_2[0]``, ``anchor_2[0]``, ``anchor_2[2]``, the sliders'
tilts about z) follow from the free ones, so that every x is a robot that assembles.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from pru_upr import kinematics as kin
from pru_upr.build import TILT_FIELDS, BuildErrors
from pru_upr.errors import ConvergenceError, InputError, ParameterError, WorkspaceError
from pru_upr.parameters import Geometry, Parameters

Array = NDArray[np.float64]

#: Scale of a length error in the scaled identification Jacobian (m): a column is the change of
#: the measurements per millimetre of that error.
LENGTH_SCALE = 1e-3
#: Scale of an angle error (rad): per milliradian (1 mrad turns 0.26 m of link by 0.26 mm).
ANGLE_SCALE = 1e-3

#: Entries of :class:`~pru_upr.build.BuildErrors` fixed by the others (the compatible set):
#: limb 2's plane follows limb 1's, A2 shares A1's u and w, the sliders do not tilt about z.
DEPENDENT = ("ujoint_2[0]", "anchor_2[0]", "anchor_2[2]", "slider_1_axis[1]", "slider_2_axis[1]")


#: Entries a calibration names first when several explain the same motion: the encoder offsets,
#: then the seven lengths' own directions (l1, l2, a1, a2, a3, b3, H).
PREFERRED = (
    "encoder_offset[0]", "encoder_offset[1]", "encoder_offset[2]", "ujoint_1[2]", "ujoint_2[2]",
    "anchor_1[1]", "anchor_2[1]", "anchor_3[0]", "ujoint_3[0]", "tool[2]",
)  # fmt: skip


def _entries() -> tuple[tuple[str, int, str], ...]:
    out = []
    for f in dataclasses.fields(BuildErrors):
        n = 2 if f.name in TILT_FIELDS else 3
        unit = "rad" if f.name in TILT_FIELDS else "m"
        for i in range(n):
            if f"{f.name}[{i}]" not in DEPENDENT:
                out.append((f.name, i, unit))
    rank = {name: k for k, name in enumerate(PREFERRED)}
    return tuple(sorted(out, key=lambda e: rank.get(f"{e[0]}[{e[1]}]", len(rank))))


#: The free entries (field, index, unit) of the build errors, in the order of x: the
#: :data:`PREFERRED` ones first, then the others in the order of
#: :class:`~pru_upr.build.BuildErrors`.
FREE_ENTRIES = _entries()


class ErrorModel(Protocol):
    """What a calibration needs of a geometry with build errors (see the module docstring)."""

    @property
    def nominal(self) -> Parameters:
        """The nominal parameter set (x = 0)."""
        ...

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the error parameters, in the order of x."""
        ...

    @property
    def units(self) -> tuple[str, ...]:
        """``"m"`` or ``"rad"`` per error parameter."""
        ...

    def params(self, x: Array) -> Parameters:
        """The parameter set with build errors x."""
        ...

    def offsets(self, x: Array) -> Array:
        """The encoder zero offsets (3,) of x (m): q = reading + offset."""
        ...

    def platform(self, x: Array, readings: Array, eta_guess: Array | None = None) -> tuple[Array, Array, Array]:
        """Pose of the built robot x at encoder readings (N, 3): eta (N, 3), p (N, 3), R (N, 3, 3)."""
        ...

    def pose(self, x: Array, eta: Array) -> tuple[Array, Array]:
        """Platform centre p (N, 3) and orientation R (N, 3, 3) of the robot x at poses eta."""
        ...

    def ik(self, x: Array, eta: Array) -> Array:
        """Encoder readings (N, 3) at poses eta, unchecked (NaN where out of reach)."""
        ...

    def readings(self, x: Array, eta: Array) -> Array:
        """Encoder readings (N, 3) that put the built robot x at the poses eta, checked."""
        ...


class BuildErrorModel:
    """The build errors of :class:`~pru_upr.build.BuildErrors`, on top of a nominal set.

    x holds the free entries (:data:`FREE_ENTRIES`: 12 positions of 3, 3 tilts of 2 less the
    sliders' tilts about z, the encoder offsets, less the three dependent position entries): 40
    numbers in m or rad, added to the nominal set's own build errors (zero for the drawing's).

    Args:
        nominal: The nominal parameter set.
    """

    def __init__(self, nominal: Parameters) -> None:
        self._nominal = nominal
        self._base = nominal.geometry.errors
        self._geometry_cache: dict[bytes, Geometry] = {}

    @property
    def nominal(self) -> Parameters:
        """The nominal parameter set (x = 0)."""
        return self._nominal

    @property
    def names(self) -> tuple[str, ...]:
        """``field[i]`` of each free entry."""
        return tuple(f"{f}[{i}]" for f, i, _ in FREE_ENTRIES)

    @property
    def units(self) -> tuple[str, ...]:
        """``"m"`` for positions and offsets, ``"rad"`` for the axis tilts."""
        return tuple(u for _, _, u in FREE_ENTRIES)

    def vector(self, params: Parameters) -> Array:
        """The error vector x of a parameter set relative to the nominal one (its free entries)."""
        e, b = params.geometry.errors, self._base
        return np.array([getattr(e, f)[i] - getattr(b, f)[i] for f, i, _ in FREE_ENTRIES])

    def errors(self, x: Array) -> BuildErrors:
        """The build errors of x, the dependent entries set so that the closure assembles."""
        values = {f.name: list(getattr(self._base, f.name)) for f in dataclasses.fields(BuildErrors)}
        for (f, i, _), v in zip(FREE_ENTRIES, np.asarray(x, dtype=float), strict=True):
            values[f][i] += float(v)
        p1 = values["slider_1"][0] + values["revolute_1"][0] + values["ujoint_1"][0]
        values["ujoint_2"][0] = values["slider_2"][0] - values["revolute_2"][0] - p1
        values["anchor_2"][0] = values["anchor_1"][0]
        values["anchor_2"][2] = values["anchor_1"][2]
        return BuildErrors(**{k: tuple(v) for k, v in values.items()})

    def geometry(self, x: Array) -> Geometry:
        """The geometry of x (cached on x's bytes: the fit asks for the same x many times)."""
        key = np.asarray(x, dtype=float).tobytes()
        g = self._geometry_cache.get(key)
        if g is None:
            if len(self._geometry_cache) > 256:
                self._geometry_cache.clear()
            g = dataclasses.replace(self._nominal.geometry, errors=self.errors(x))
            self._geometry_cache[key] = g
        return g

    def params(self, x: Array) -> Parameters:
        """The nominal set with the build errors of x."""
        return dataclasses.replace(self._nominal, geometry=self.geometry(x), name=f"{self._nominal.name}-calibrated")

    def offsets(self, x: Array) -> Array:
        """The encoder offsets (3,) of x (m)."""
        return np.array(self.geometry(x).errors.encoder_offset)

    def platform(self, x: Array, readings: Array, eta_guess: Array | None = None) -> tuple[Array, Array, Array]:
        """Pose of the robot x at encoder readings: forward kinematics of q = reading + offset.

        Raises:
            WorkspaceError: A reading reaches no pose (naming the sample and its q).
        """
        g = self.geometry(x)
        q = g.errors.q_of_readings(readings)
        try:
            eta = np.asarray(kin.forward_kinematics(g, q, eta_guess=eta_guess))
        except ConvergenceError as exc:  # its message names the sample and its q
            raise WorkspaceError(
                f"encoder readings that reach no pose of the robot (q = reading + offset): {exc}", condition="reach"
            ) from exc
        p, R = kin.platform_pose(eta, g)
        return eta, p, R

    def pose(self, x: Array, eta: Array) -> tuple[Array, Array]:
        """Platform centre and orientation of the robot x at poses eta (closed form, parasitic x and y)."""
        return kin.platform_pose(eta, self.geometry(x))

    def ik(self, x: Array, eta: Array) -> Array:
        """Encoder readings q - offset (N, 3) at poses eta, unchecked (NaN where out of reach)."""
        g = self.geometry(x)
        return g.errors.readings_of_q(kin.reach(g, eta, tree=False).q)

    def readings(self, x: Array, eta: Array) -> Array:
        """Encoder readings q - offset (N, 3) that put the robot x at the poses eta.

        Raises:
            WorkspaceError: A pose is out of reach or outside the nominal actuator limits.
        """
        g = self.geometry(x)
        return g.errors.readings_of_q(kin.inverse_kinematics(g, eta, self._nominal.limits))


def error_model(nominal: Parameters) -> BuildErrorModel:
    """The error model of a nominal parameter set.

    Raises:
        InputError: ``nominal`` is not a :class:`~pru_upr.parameters.Parameters`.
    """
    if not isinstance(nominal, Parameters):
        raise InputError(f"nominal must be a pru_upr.Parameters, got {type(nominal).__name__}", name="nominal")
    return BuildErrorModel(nominal)


def checked_params(model: ErrorModel, x: Array) -> Parameters:
    """``model.params(x)``, with a parameter set it refuses named as a build the fit cannot hold."""
    try:
        return model.params(x)
    except ParameterError as exc:
        raise ParameterError(
            f"the identified build errors give no valid parameter set: {exc}", field=exc.field
        ) from exc
