"""Rigid-body wrenches and generalized forces by virtual work (paper section V, eqs. 37-47).

Each moving body b contributes the wrench ``F_b`` of eq. (41): its inertia wrench at the
centroid (eq. 38), its weight (eq. 39) and any external load (eq. 40). With the body's partial
screws ``S_b^j`` (its twist per unit rate of generalized coordinate j, eqs. 26-28), the
principle of virtual work gives the generalized forces that drive the motion (eq. 47):

    tau_j = - sum_b F_b . S_b^j        (reciprocal product, eq. 21)

Here wrenches and partial screws are both referred to the fixed-frame origin O (the reciprocal
product is the same at any common point; the paper refers both to the centroid). Arrays are
batch-first, bodies on the axis before the 6-vector: wrenches (..., b, 6), partial screws
(..., b, 6, k).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError
from pru_upr.screw.algebra import cross
from pru_upr.screw.chain import SerialChain, bracket_terms

Array = NDArray[np.float64]


def inertia_in_fixed_frame(R: ArrayLike, inertia: ArrayLike) -> Array:
    """Inertia tensor about the centroid in the fixed frame, ``I = R I_body R^T`` (eq. 38).

    Args:
        R: Body orientations (..., 3, 3), columns the body axes in the fixed frame.
        inertia: Body-frame tensors about the centroids (..., 3, 3) (kg m^2).

    Returns:
        (..., 3, 3) tensors in the fixed frame.
    """
    Rf = np.asarray(R, dtype=np.float64)
    return np.einsum("...ij,...jk,...lk->...il", Rf, np.asarray(inertia, dtype=np.float64), Rf)


def principal_inertia_in_fixed_frame(R: ArrayLike, moments: ArrayLike) -> Array:
    """``R diag(moments) R^T`` (eq. 38) for principal moments (..., 3) along the body axes."""
    Rf = np.asarray(R, dtype=np.float64)
    return np.einsum("...ij,...j,...kj->...ik", Rf, np.asarray(moments, dtype=np.float64), Rf)


def centroid_motion(twist: ArrayLike, acceleration: ArrayLike, centroid: ArrayLike) -> tuple[Array, Array]:
    """Velocity and acceleration of a body's centroid from its twist and acceleration at O.

    ``v_c = v_O + omega x c`` (eq. 5, corrected) and, from eqs. (29)-(34),
    ``a_c = D(A) + omega_dot x c + omega x v_c``, where ``D(A) = a_O - omega x v_O`` is the dual
    part of the acceleration referred to O.

    Args:
        twist: (..., 6) body twists ``(omega; v_O)``.
        acceleration: (..., 6) body accelerations ``(omega_dot; a_O - omega x v_O)``.
        centroid: (..., 3) centroid positions in the fixed frame (m).

    Returns:
        ``(v_c, a_c)``, each (..., 3).
    """
    V = np.asarray(twist, dtype=np.float64)
    A = np.asarray(acceleration, dtype=np.float64)
    w = V[..., :3]
    v_c = V[..., 3:] + cross(w, centroid)
    a_c = A[..., 3:] + cross(A[..., :3], centroid) + cross(w, v_c)
    return v_c, a_c


def inertia_wrench(
    mass: ArrayLike, inertia: ArrayLike, omega: ArrayLike, omega_dot: ArrayLike, a_c: ArrayLike
) -> Array:
    """Inertia (d'Alembert) wrench at the centroid (eq. 38), shape (..., 6).

    ``F_I = (-m a_c; -I omega_dot - omega x I omega)``, I the fixed-frame inertia about the
    centroid (:func:`inertia_in_fixed_frame`). The moment is about the centroid.
    """
    m = np.asarray(mass, dtype=np.float64)
    In = np.asarray(inertia, dtype=np.float64)
    Iw = np.einsum("...ij,...j->...i", In, np.asarray(omega, dtype=np.float64))
    Iwd = np.einsum("...ij,...j->...i", In, np.asarray(omega_dot, dtype=np.float64))
    return np.concatenate([-m[..., None] * np.asarray(a_c), -Iwd - cross(omega, Iw)], axis=-1)


def gravity_wrench(mass: ArrayLike, gravity: ArrayLike) -> Array:
    """Weight at the centroid (eq. 39), ``(m g; 0)``, shape (..., 6)."""
    m = np.asarray(mass, dtype=np.float64)
    g = np.asarray(gravity, dtype=np.float64)
    f = m[..., None] * g
    return np.concatenate([f, np.zeros_like(f)], axis=-1)


def body_wrenches(
    mass: ArrayLike,
    inertia: ArrayLike,
    twist: ArrayLike,
    acceleration: ArrayLike,
    centroid: ArrayLike,
    gravity: ArrayLike,
    external: ArrayLike | None = None,
) -> Array:
    """Total wrench on each body (eq. 41), referred to O, shape (..., 6).

    ``F = F_I + F_G + F_E`` (eqs. 38-40): inertia and weight act at the centroid; the result is
    carried to O (``m_O = m_c + c x f``) so that it pairs with twists referred to O.

    Args:
        mass: (...,) masses (kg).
        inertia: (..., 3, 3) fixed-frame inertia about the centroid (kg m^2).
        twist: (..., 6) twists at O.
        acceleration: (..., 6) accelerations at O (eq. 29).
        centroid: (..., 3) centroids (m).
        gravity: (3,) gravity (m/s^2).
        external: Optional (..., 6) external wrench already referred to O (N, N m).
    """
    V = np.asarray(twist, dtype=np.float64)
    A = np.asarray(acceleration, dtype=np.float64)
    c = np.asarray(centroid, dtype=np.float64)
    m = np.asarray(mass, dtype=np.float64)
    In = np.asarray(inertia, dtype=np.float64)
    w, wd = V[..., :3], A[..., :3]
    _, a_c = centroid_motion(V, A, c)
    Iw = np.einsum("...ij,...j->...i", In, w)
    Iwd = np.einsum("...ij,...j->...i", In, wd)
    f = m[..., None] * (np.asarray(gravity, dtype=np.float64) - a_c)
    mc = -Iwd - cross(w, Iw)
    F = np.concatenate([f, mc + cross(c, f)], axis=-1)
    if external is not None:
        F = F + np.asarray(external, dtype=np.float64)
    return F


def generalized_forces(wrenches: ArrayLike, partial_screws: ArrayLike) -> Array:
    """Generalized forces by virtual work (eqs. 45-47), ``tau_j = -sum_b F_b . S_b^j``.

    Args:
        wrenches: (..., b, 6) total wrench on each body (eq. 41), referred to O.
        partial_screws: (..., b, 6, k) partial screws of each body, referred to O (eq. 28).

    Returns:
        (..., k): the generalized forces the actuators must supply, conjugate to the k
        coordinates the partial screws are taken with respect to.
    """
    F = np.asarray(wrenches, dtype=np.float64)
    S = np.asarray(partial_screws, dtype=np.float64)
    # F . S = f . v + m . omega (Klein form, eq. 21)
    return -(np.einsum("...bi,...bij->...j", F[..., :3], S[..., 3:, :])
             + np.einsum("...bi,...bij->...j", F[..., 3:], S[..., :3, :]))  # fmt: skip


def kinetic_energy(mass: ArrayLike, inertia: ArrayLike, twist: ArrayLike, centroid: ArrayLike) -> Array:
    """Kinetic energy ``1/2 m |v_c|^2 + 1/2 omega . I omega`` of each body (J), shape (...,)."""
    V = np.asarray(twist, dtype=np.float64)
    w = V[..., :3]
    v_c = V[..., 3:] + cross(w, centroid)
    m = np.asarray(mass, dtype=np.float64)
    return 0.5 * (m * np.einsum("...i,...i->...", v_c, v_c)
                  + np.einsum("...i,...ij,...j->...", w, np.asarray(inertia, dtype=np.float64), w))  # fmt: skip


def potential_energy(mass: ArrayLike, centroid: ArrayLike, gravity: ArrayLike) -> Array:
    """Potential energy ``-m g . c`` of each body (J), shape (...,)."""
    c = np.asarray(centroid, dtype=np.float64)
    return -np.asarray(mass, dtype=np.float64) * np.einsum("...i,i->...", c, np.asarray(gravity, float))


def serial_inverse_dynamics(
    chain: SerialChain,
    q: ArrayLike,
    q_dot: ArrayLike,
    q_ddot: ArrayLike,
    gravity: ArrayLike = (0.0, 0.0, -9.81),
) -> Array:
    """Joint torques/forces of a serial chain by screws and virtual work, shape (..., n).

    Body twists and accelerations come from :mod:`pru_upr.screw.chain` (eqs. 15-17, 29-31);
    each body's wrench from eqs. (38)-(41). Body b moves with joints 1..b, so its partial screw
    for joint j is ``S_j`` when ``j <= b`` and zero otherwise, and eq. (47) becomes
    ``tau_j = -S_j . sum_{b >= j} F_b`` (a backward running sum over the bodies).

    Args:
        chain: The robot (see :func:`pru_upr.screw.urdf_adapter.serial_chain_from_urdf`).
        q: (..., n) joint positions.
        q_dot: (..., n) joint rates.
        q_ddot: (..., n) joint accelerations.
        gravity: (3,) gravity in the base frame (m/s^2).

    Raises:
        InputError: Arrays of the wrong shape.
    """
    n = chain.dof
    qq, qd, qdd = (np.asarray(x, dtype=np.float64) for x in (q, q_dot, q_ddot))
    for name, a in (("q", qq), ("q_dot", qd), ("q_ddot", qdd)):
        if a.shape[-1:] != (n,):
            raise InputError(f"{name} must have shape (..., {n}), got {a.shape}", name=name, shape=a.shape)
    S, T = chain.forward(qq)
    Sr = S * qd[..., None]
    V = np.cumsum(Sr, axis=-2)
    A = np.cumsum(S * qdd[..., None] + bracket_terms(S, qd), axis=-2)
    R = T[..., :3, :3]
    c = np.einsum("...ij,...j->...i", R, chain.coms) + T[..., :3, 3]
    inertia = inertia_in_fixed_frame(R, chain.inertias)
    F = body_wrenches(chain.masses, inertia, V, A, c, gravity)
    Fsum = np.flip(np.cumsum(np.flip(F, axis=-2), axis=-2), axis=-2)
    return -(np.einsum("...ki,...ki->...k", Fsum[..., :3], S[..., 3:])
             + np.einsum("...ki,...ki->...k", Fsum[..., 3:], S[..., :3]))  # fmt: skip
