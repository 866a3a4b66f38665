"""Hyper-dual numbers: exact first and mixed second derivatives by forward propagation.

A :class:`Jet` carries a value ``x`` and three derivative parts: ``da`` (along a direction a),
``db`` (along b) and ``dab`` (the mixed second derivative along a and b). Functions of jets
propagate them with the chain rule, so every derivative is exact to rounding, with no step
size. Seeding the inputs chooses what comes out:

- ``(eta, eta_dot, eta_dot, eta_ddot)`` gives ``(f, f_dot, f_dot, f_ddot)``: time derivatives
  along a motion;
- ``(eta, e_k, 0, 0)`` gives the Jacobian column ``df/deta_k`` in ``da``;
- ``(eta, eta_dot, e_k, 0)`` gives ``d/dt (df/deta_k)`` in ``dab``: the time derivative of a
  Jacobian.

The parts broadcast: the value may have shape (N, 1) while the derivatives have (N, K), which
evaluates K directions at once. The kinematics module writes its formulas once, with the
functions below, and they work on plain arrays and on jets alike.
"""

from __future__ import annotations

from typing import Any, Union

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class Jet:
    """A hyper-dual number ``x + da e1 + db e2 + dab e1 e2`` with e1^2 = e2^2 = 0."""

    __slots__ = ("da", "dab", "db", "x")
    __array_priority__ = 100.0
    __array_ufunc__ = None  # numpy defers to the reflected operators below

    def __init__(self, x: Any, da: Any, db: Any, dab: Any) -> None:
        self.x = x
        self.da = da
        self.db = db
        self.dab = dab

    # Arithmetic ------------------------------------------------------------------------------
    def _same(self, o: Jet | None = None) -> bool:
        """Whether da and db are one object (here and in o): then db's arithmetic repeats da's."""
        return self.db is self.da and (o is None or o.db is o.da)

    def __add__(self, o: Number) -> Jet:
        if isinstance(o, Jet):
            da = self.da + o.da
            return Jet(self.x + o.x, da, da if self._same(o) else self.db + o.db, self.dab + o.dab)
        return Jet(self.x + o, self.da, self.db, self.dab)

    __radd__ = __add__

    def __neg__(self) -> Jet:
        da = -self.da
        return Jet(-self.x, da, da if self._same() else -self.db, -self.dab)

    def __sub__(self, o: Number) -> Jet:
        if isinstance(o, Jet):
            da = self.da - o.da
            return Jet(self.x - o.x, da, da if self._same(o) else self.db - o.db, self.dab - o.dab)
        return Jet(self.x - o, self.da, self.db, self.dab)

    def __rsub__(self, o: Number) -> Jet:
        da = -self.da
        return Jet(o - self.x, da, da if self._same() else -self.db, -self.dab)

    def __mul__(self, o: Number) -> Jet:
        if isinstance(o, Jet):
            da = self.da * o.x + self.x * o.da
            if self._same(o):
                cross = self.da * o.da  # added twice, in the general case's order: the same bits
                return Jet(self.x * o.x, da, da, self.dab * o.x + cross + cross + self.x * o.dab)
            return Jet(
                self.x * o.x,
                da,
                self.db * o.x + self.x * o.db,
                self.dab * o.x + self.da * o.db + self.db * o.da + self.x * o.dab,
            )
        da = self.da * o
        return Jet(self.x * o, da, da if self._same() else self.db * o, self.dab * o)

    __rmul__ = __mul__

    def __truediv__(self, o: Number) -> Jet:
        if isinstance(o, Jet):
            return self * reciprocal(o)
        da = self.da / o
        return Jet(self.x / o, da, da if self._same() else self.db / o, self.dab / o)

    def __rtruediv__(self, o: Number) -> Jet:
        return reciprocal(self) * o

    def __pow__(self, n: float) -> Jet:
        if n == 2:
            return self * self
        return _unary(self, self.x**n, n * self.x ** (n - 1), n * (n - 1) * self.x ** (n - 2))


Number = Union[Jet, float, "NDArray[np.float64]"]


def _unary(j: Jet, f: Any, f1: Any, f2: Any) -> Jet:
    """Apply a scalar function with value f, first derivative f1 and second derivative f2."""
    da = f1 * j.da
    if j._same():
        return Jet(f, da, da, f1 * j.dab + f2 * j.da * j.da)
    return Jet(f, da, f1 * j.db, f1 * j.dab + f2 * j.da * j.db)


def reciprocal(j: Jet) -> Jet:
    """1 / j."""
    r = 1.0 / j.x
    return _unary(j, r, -r * r, 2.0 * r * r * r)


def sin(x: Any) -> Any:
    """Sine of an array or a jet."""
    if isinstance(x, Jet):
        s, c = np.sin(x.x), np.cos(x.x)
        return _unary(x, s, c, -s)
    return np.sin(x)


def cos(x: Any) -> Any:
    """Cosine of an array or a jet."""
    if isinstance(x, Jet):
        s, c = np.sin(x.x), np.cos(x.x)
        return _unary(x, c, -s, -c)
    return np.cos(x)


def tan(x: Any) -> Any:
    """Tangent of an array or a jet."""
    if isinstance(x, Jet):
        t = np.tan(x.x)
        sec2 = 1.0 + t * t
        return _unary(x, t, sec2, 2.0 * t * sec2)
    return np.tan(x)


def sqrt(x: Any) -> Any:
    """Square root of an array or a jet (the caller checks the argument is positive)."""
    if isinstance(x, Jet):
        r = np.sqrt(x.x)
        return _unary(x, r, 0.5 / r, -0.25 / (r * x.x))
    return np.sqrt(x)


def arcsin(x: Any) -> Any:
    """Arcsine of an array or a jet."""
    if isinstance(x, Jet):
        k = 1.0 / np.sqrt(1.0 - x.x * x.x)
        return _unary(x, np.arcsin(x.x), k, x.x * k * k * k)
    return np.arcsin(x)


def arctan(x: Any) -> Any:
    """Arctangent of an array or a jet."""
    if isinstance(x, Jet):
        k = 1.0 / (1.0 + x.x * x.x)
        return _unary(x, np.arctan(x.x), k, -2.0 * x.x * k * k)
    return np.arctan(x)


def arctan2(y: Any, x: Any) -> Any:
    """Two-argument arctangent of arrays or jets."""
    if not isinstance(y, Jet) and not isinstance(x, Jet):
        return np.arctan2(y, x)
    yj = y if isinstance(y, Jet) else constant(y)
    xj = x if isinstance(x, Jet) else constant(x)
    r2 = xj.x * xj.x + yj.x * yj.x
    fx = -yj.x / r2
    fy = xj.x / r2
    r4 = r2 * r2
    fxx = 2.0 * xj.x * yj.x / r4
    fyy = -fxx
    fxy = (yj.x * yj.x - xj.x * xj.x) / r4
    return Jet(
        np.arctan2(yj.x, xj.x),
        fx * xj.da + fy * yj.da,
        fx * xj.db + fy * yj.db,
        fx * xj.dab
        + fy * yj.dab
        + fxx * xj.da * xj.db
        + fxy * (xj.da * yj.db + xj.db * yj.da)
        + fyy * yj.da * yj.db,
    )


def constant(x: Any) -> Jet:
    """A jet with value x and zero derivatives."""
    return Jet(x, 0.0, 0.0, 0.0)


def value(x: Any) -> Any:
    """The value part of a jet, or x itself."""
    return x.x if isinstance(x, Jet) else x
