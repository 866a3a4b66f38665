"""The error model a calibration fits: a vector of build errors <-> a parameter set and its poses.

A calibration needs three things from the geometry it identifies, and nothing else:

- a vector x of error parameters (names and units), zero for the nominal set;
- the parameter set x describes (:meth:`ErrorModel.params`), usable by every capability;
- the platform pose (p, R) the built robot takes for encoder readings q
  (:meth:`ErrorModel.platform`), and the readings that put it at a pose eta
  (:meth:`ErrorModel.readings`).

:class:`ErrorModel` states that interface; :class:`LengthErrors` implements it for the errors
the ideal kinematics of :mod:`pru_upr.kinematics` express exactly: the encoder zero offsets
(q = reading + offset, MECHANISM s.9) and the seven lengths of
:class:`~pru_upr.parameters.Geometry`.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.errors import ConvergenceError, InputError, ParameterError, WorkspaceError
from pru_upr.parameters import Geometry, Parameters

Array = NDArray[np.float64]

#: Scale of a length error in the scaled identification Jacobian (m): a column is the change of
#: the measurements per millimetre of that error.
LENGTH_SCALE = 1e-3
#: Scale of an angle error (rad): per milliradian (1 mrad turns 0.26 m of link by 0.26 mm).
ANGLE_SCALE = 1e-3

_LENGTHS = tuple(f.name for f in dataclasses.fields(Geometry))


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

    def readings(self, x: Array, eta: Array) -> Array:
        """Encoder readings (N, 3) that put the built robot x at the poses eta (N, 3)."""
        ...


class LengthErrors:
    """Build errors of the ideal kinematics: three encoder offsets and the seven lengths.

    x = (offset_q1, offset_q2, offset_q3, dl1, dl2, da1, da2, da3, db3, dH) in m: the offsets,
    then each length minus its nominal value. The platform keeps eq. (7): its pose follows
    from eta in closed form, and eta from q by :func:`pru_upr.kinematics.forward_kinematics`.

    Args:
        nominal: The nominal parameter set.
    """

    def __init__(self, nominal: Parameters) -> None:
        self._nominal = nominal
        self._lengths = np.array([getattr(nominal.geometry, k) for k in _LENGTHS])

    @property
    def nominal(self) -> Parameters:
        """The nominal parameter set (x = 0)."""
        return self._nominal

    @property
    def names(self) -> tuple[str, ...]:
        """``offset_q1..3`` and the seven lengths of :class:`~pru_upr.parameters.Geometry`."""
        return ("offset_q1", "offset_q2", "offset_q3", *_LENGTHS)

    @property
    def units(self) -> tuple[str, ...]:
        """All ten are lengths (m)."""
        return ("m",) * 10

    @property
    def scale(self) -> Array:
        """Scale of each error parameter in the scaled Jacobian (:data:`LENGTH_SCALE`)."""
        return np.full(10, LENGTH_SCALE)

    def vector(self, params: Parameters, offsets: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
        """The error vector x (10,) of a parameter set and encoder offsets, relative to the nominal set."""
        lengths = np.array([getattr(params.geometry, k) for k in _LENGTHS])
        off = np.asarray(offsets, dtype=float).reshape(3)
        return np.concatenate([off, lengths - self._lengths])

    def geometry(self, x: Array) -> Geometry:
        """The lengths of x.

        Raises:
            ParameterError: A length would not be positive.
        """
        values = self._lengths + np.asarray(x, dtype=float)[3:]
        return Geometry(**{k: float(v) for k, v in zip(_LENGTHS, values, strict=True)})

    def params(self, x: Array) -> Parameters:
        """The nominal set with the lengths of x (the offsets are not part of a parameter set here)."""
        return dataclasses.replace(self._nominal, geometry=self.geometry(x), name=f"{self._nominal.name}-calibrated")

    def offsets(self, x: Array) -> Array:
        """The encoder offsets (3,) of x (m)."""
        return np.array(np.asarray(x, dtype=float)[:3])

    def platform(self, x: Array, readings: Array, eta_guess: Array | None = None) -> tuple[Array, Array, Array]:
        """Pose of the robot x at encoder readings: FK of q = reading + offset, then eq. (7).

        Raises:
            WorkspaceError: A reading reaches no pose (naming the row and its q).
        """
        g = self.geometry(x)
        q = np.asarray(readings, dtype=float) + self.offsets(x)
        try:
            eta = kin.forward_kinematics(g, q, eta_guess=eta_guess)
        except ConvergenceError as exc:
            bad = _first_unreached(g, q)
            raise WorkspaceError(
                f"encoder readings row {bad}: q = {np.array2string(q[bad] - self.offsets(x), precision=6)} m "
                f"reaches no pose of the model ({exc})",
                condition="reach",
                index=bad,
            ) from exc
        p, R = kin.platform_pose(eta)
        return np.asarray(eta), p, R

    def readings(self, x: Array, eta: Array) -> Array:
        """Encoder readings q - offset (N, 3) of the poses eta (closed-form IK, eq. 8).

        Raises:
            WorkspaceError: A pose is out of reach or outside the nominal actuator limits.
        """
        q = kin.inverse_kinematics(self.geometry(x), eta, self._nominal.limits)
        return np.asarray(q) - self.offsets(x)


def _first_unreached(g: Geometry, q: Array) -> int:
    """Index of the first row of q that forward kinematics cannot reach (row by row)."""
    for i in range(q.shape[0]):
        try:
            kin.forward_kinematics(g, q[i])
        except ConvergenceError:
            return i
    return 0


def error_model(nominal: Parameters) -> LengthErrors:
    """The error model of a nominal parameter set.

    Raises:
        InputError: ``nominal`` is not a :class:`~pru_upr.parameters.Parameters`.
    """
    if not isinstance(nominal, Parameters):
        raise InputError(f"nominal must be a pru_upr.Parameters, got {type(nominal).__name__}", name="nominal")
    return LengthErrors(nominal)


def checked_params(model: ErrorModel, x: Array) -> Parameters:
    """``model.params(x)``, with a parameter set it refuses named as a build the fit cannot hold."""
    try:
        return model.params(x)
    except ParameterError as exc:
        raise ParameterError(
            f"the identified build errors give no valid parameter set: {exc}", field=exc.field
        ) from exc
