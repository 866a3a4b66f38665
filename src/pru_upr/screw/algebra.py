"""Screw algebra: twists, wrenches, their products and rigid motions (paper section II).

Conventions (used by the whole :mod:`pru_upr.screw` package):

- A **twist** is a 6-vector ``(omega; v)``: angular velocity, then the velocity of the body point
  that is momentarily at the reference point (the fixed-frame origin O unless said otherwise).
  A joint screw has the same layout: ``(s; r x s)`` for a revolute joint of unit axis ``s``
  through ``r`` (eqs. 1-2, pitch 0), ``(0; d)`` for a prismatic joint along ``d`` (infinite
  pitch).
- A **wrench** is a 6-vector ``(f; m)``: force, then the moment about the reference point.
- Their **reciprocal product** (the Klein form of eq. 21) is the power
  ``F . V = f . v + m . omega = F^T Delta V`` with ``Delta = [[0, I], [I, 0]]``; it does not
  depend on the reference point as long as both are referred to the same one.
- Poses are homogeneous matrices ``T = [[R, p], [0, 1]]`` of shape (..., 4, 4).

Every function broadcasts over leading axes: (6,) and (N, 6) or (N, k, 6) work alike, with no
Python loop over samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError

Array = NDArray[np.float64]

#: The 6x6 matrix of the Klein form (eq. 21): ``a . b = a^T DELTA b``; DELTA = DELTA^-1.
DELTA: Array = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])
DELTA.setflags(write=False)
#: ``x[..., DELTA_INDEX] = Delta x``: Delta as an index permutation of a 6-vector's halves.
DELTA_INDEX: tuple[int, ...] = (3, 4, 5, 0, 1, 2)

# skew(a)[i, j] = _SKEW_SIGN[i, j] * a[_SKEW_INDEX[i, j]]
_SKEW_INDEX = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_SKEW_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
#: Below this rotation angle (rad) the exponential uses its Taylor series.
_SMALL_ANGLE = 1e-4


def _halves(x: Array, axis: int) -> tuple[Array, Array]:
    """Primary and dual parts (views) of 6-vectors laid along ``axis``."""
    if axis == 0:
        return x[:3], x[3:]
    if axis == -1 or axis == x.ndim - 1:
        return x[..., :3], x[..., 3:]
    y = np.moveaxis(x, axis, 0)
    return np.moveaxis(y[:3], 0, axis), np.moveaxis(y[3:], 0, axis)


def cross(a: ArrayLike, b: ArrayLike, axis: int = -1) -> Array:
    """Cross product of 3-vectors laid along ``axis``, broadcasting the other axes.

    ``axis=0`` suits the samples-last layout the solvers use internally ((3, ..., N) arrays,
    long contiguous rows); the default suits batch-first (..., 3) arrays. Written out by
    components, which costs less per call than :func:`numpy.cross`.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if axis != 0:
        a = np.moveaxis(a, axis, 0)
        b = np.moveaxis(b, axis, 0)
    c0 = a[1] * b[2]
    c0 -= a[2] * b[1]
    out = np.empty((3, *np.shape(c0)))
    out[0] = c0
    np.multiply(a[2], b[0], out=out[1, ...])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2, ...])
    out[2] -= a[1] * b[0]
    return out if axis == 0 else np.moveaxis(out, 0, axis)


def skew(a: ArrayLike) -> Array:
    """The cross-product matrix of a vector: ``skew(a) @ b == cross(a, b)``, (..., 3) -> (..., 3, 3)."""
    a = np.asarray(a, dtype=np.float64)
    return a[..., _SKEW_INDEX] * _SKEW_SIGN


def pitch(screw: ArrayLike) -> Array:
    """Pitch ``h = S . S0 / (S . S)`` of screws ``(S; S0)`` (eq. 2), shape (...,).

    A screw with ``S = 0`` (a prismatic joint, a couple) has infinite pitch: ``inf`` is returned.

    Raises:
        InputError: The last axis is not 6 long, or a screw is zero altogether.
    """
    s = np.asarray(screw, dtype=np.float64)
    if s.shape[-1:] != (6,):
        raise InputError(f"a screw has 6 components, got shape {s.shape}", name="screw", shape=s.shape)
    ss = np.einsum("...i,...i->...", s[..., :3], s[..., :3])
    s0s0 = np.einsum("...i,...i->...", s[..., 3:], s[..., 3:])
    if np.any((ss == 0.0) & (s0s0 == 0.0)):
        raise InputError("the zero screw has no pitch", name="screw", shape=s.shape)
    safe = np.where(ss > 0.0, ss, 1.0)
    return np.where(ss > 0.0, np.einsum("...i,...i->...", s[..., :3], s[..., 3:]) / safe, np.inf)


def reciprocal_product(a: ArrayLike, b: ArrayLike, axis: int = -1) -> Array:
    """Klein form (reciprocal product) of two screws, ``a^T Delta b`` (eq. 21).

    For a wrench ``F = (f; m)`` and a twist ``V = (omega; v)`` referred to the same point this
    is the power ``f . v + m . omega``. It is symmetric in its arguments. The 6-vectors lie
    along ``axis``; that axis is summed away.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a1, a2 = _halves(a, axis)
    b1, b2 = _halves(b, axis)
    ax = axis if axis >= 0 else max(a.ndim, b.ndim) + axis
    return np.sum(a1 * b2 + a2 * b1, axis=ax)


def twist_bracket(a: ArrayLike, b: ArrayLike, axis: int = -1) -> Array:
    """Lie bracket of two twists (eq. 6): ``[a, b] = (w_a x w_b; w_a x v_b - w_b x v_a)``.

    ``[V, S]`` is the rate of change of a screw ``S`` carried by a body of twist ``V``, both in
    the fixed frame (eqs. 29-31). The bracket is antisymmetric and satisfies the Jacobi identity.
    6-vectors along ``axis`` (last by default), other axes broadcast.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    wa, va = _halves(a, axis)
    wb, vb = _halves(b, axis)
    return np.concatenate([cross(wa, wb, axis), cross(wa, vb, axis) - cross(wb, va, axis)], axis=axis)


def wrench_bracket(twist: ArrayLike, wrench: ArrayLike, axis: int = -1) -> Array:
    """Rate of change of a wrench ``(f; m)`` carried by a body of twist ``(omega; v)``.

    ``d/dt (f; m) = (omega x f; omega x m + v x f)``. In these Pluecker coordinates this is the
    same formula as ``twist_bracket(V, F)``: the Klein form is invariant under the bracket, so the
    co-adjoint action on wrenches coincides with the adjoint action on twists, and
    ``F . [V, S] + wrench_bracket(V, F) . S = 0`` (power is frame-invariant). Kept as its own
    function so that code says which of the two it means.
    """
    t = np.asarray(twist, dtype=np.float64)
    f = np.asarray(wrench, dtype=np.float64)
    w, v = _halves(t, axis)
    ff, mm = _halves(f, axis)
    return np.concatenate([cross(w, ff, axis), cross(w, mm, axis) + cross(v, ff, axis)], axis=axis)


def ad(twist: ArrayLike) -> Array:
    """The 6x6 matrix of ``[V, .]``: ``ad(V) @ S == twist_bracket(V, S)``, (..., 6) -> (..., 6, 6)."""
    t = np.asarray(twist, dtype=np.float64)
    W, V = skew(t[..., :3]), skew(t[..., 3:])
    out = np.zeros((*t.shape[:-1], 6, 6))
    out[..., :3, :3] = W
    out[..., 3:, 3:] = W
    out[..., 3:, :3] = V
    return out


def transport_twist(twist: ArrayLike, r: ArrayLike, axis: int = -1) -> Array:
    """Refer a twist to another point (eq. 5, corrected).

    ``v_P = v_O + omega x r_{P/O}`` with ``r_{P/O} = P - O``. The paper's eq. (5) prints
    ``D(V_O) x r_{P/O}`` (the linear part crossed with r), a misprint: the primary (angular)
    part must be crossed, as the paper itself does in eqs. (16), (28) and (30).
    Shapes (..., 6) and (..., 3) -> (..., 6) (components along ``axis``).
    """
    t = np.asarray(twist, dtype=np.float64)
    w, v = _halves(t, axis)
    v = v + cross(w, r, axis)
    return np.concatenate([np.broadcast_to(w, v.shape), v], axis=axis)


def transport_wrench(wrench: ArrayLike, r: ArrayLike, axis: int = -1) -> Array:
    """Refer a wrench ``(f; m_O)`` to the point ``P = O + r``: ``m_P = m_O - r x f``."""
    x = np.asarray(wrench, dtype=np.float64)
    f, m = _halves(x, axis)
    m = m - cross(r, f, axis)
    return np.concatenate([np.broadcast_to(f, m.shape), m], axis=axis)


def line_screw(axis_direction: ArrayLike, point: ArrayLike) -> Array:
    """Zero-pitch screw ``(s; r x s)`` of a line along ``axis_direction`` through ``point`` (eqs. 1-2)."""
    s = np.asarray(axis_direction, dtype=np.float64)
    r = np.asarray(point, dtype=np.float64)
    s, r = np.broadcast_arrays(s, r)
    return np.concatenate([s, cross(r, s)], axis=-1)


def pose(R: ArrayLike, p: ArrayLike) -> Array:
    """Homogeneous matrix (..., 4, 4) from a rotation (..., 3, 3) and a position (..., 3)."""
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros((*shape, 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def adjoint(T: ArrayLike) -> Array:
    """Adjoint matrix (..., 6, 6) of poses (..., 4, 4) for twists ``(omega; v)``.

    ``Ad_T = [[R, 0], [skew(p) R, R]]``: a screw given in the frame of T, referred to that
    frame's origin, becomes ``Ad_T @ S`` in the reference frame.
    """
    T = np.asarray(T, dtype=np.float64)
    R, p = T[..., :3, :3], T[..., :3, 3]
    out = np.zeros((*T.shape[:-2], 6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = skew(p) @ R
    return out


def adjoint_apply(T: ArrayLike, screw: ArrayLike) -> Array:
    """``Ad_T @ S`` without forming the 6x6 matrix: ``(R w; p x R w + R v)``, broadcasting."""
    T = np.asarray(T, dtype=np.float64)
    s = np.asarray(screw, dtype=np.float64)
    R, p = T[..., :3, :3], T[..., :3, 3]
    w = np.einsum("...ij,...j->...i", R, s[..., :3])
    v = np.einsum("...ij,...j->...i", R, s[..., 3:])
    return np.concatenate([w, v + cross(p, w)], axis=-1)


def exp_twist(screw: ArrayLike, theta: ArrayLike) -> Array:
    """Rigid motion ``exp([S] theta)`` (..., 4, 4) of a screw (..., 6) moved by ``theta`` (...,).

    Rodrigues' formula in closed form for any ``|omega|`` (the screw need not be unit):
    with ``K = skew(omega)`` and ``phi = |omega| theta``,
    ``R = I + sin(phi)/|omega| K + (1 - cos phi)/|omega|^2 K^2`` and
    ``p = (theta I + (1 - cos phi)/|omega|^2 K + (phi - sin phi)/|omega|^3 K^2) v``.
    A pure translation (``omega = 0``) gives ``R = I``, ``p = v theta``; small angles use the
    Taylor series, so there is no division by zero.
    """
    s = np.asarray(screw, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    w, v = s[..., :3], s[..., 3:]
    nw = np.sqrt(np.einsum("...i,...i->...", w, w))
    nw, th = np.broadcast_arrays(nw, th)
    phi = nw * th
    small = np.abs(phi) < _SMALL_ANGLE
    nws = np.where(small, 1.0, nw)
    p2 = phi * phi
    # a = sin(phi)/|w|, b = (1 - cos phi)/|w|^2, c = (phi - sin phi)/|w|^3, each as a function of theta
    a = np.where(small, th * (1.0 - p2 / 6.0), np.sin(phi) / nws)
    b = np.where(small, th * th * (0.5 - p2 / 24.0), (1.0 - np.cos(phi)) / nws**2)
    c = np.where(small, th**3 * (1.0 / 6.0 - p2 / 120.0), (phi - np.sin(phi)) / nws**3)
    K = skew(w)
    K2 = K @ K
    eye = np.eye(3)
    R = eye + a[..., None, None] * K + b[..., None, None] * K2
    V = th[..., None, None] * eye + b[..., None, None] * K + c[..., None, None] * K2
    p = np.einsum("...ij,...j->...i", V, v)
    return pose(R, p)


def inverse_pose(T: ArrayLike) -> Array:
    """Inverse of rigid motions (..., 4, 4): ``[[R^T, -R^T p], [0, 1]]``."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return pose(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))
