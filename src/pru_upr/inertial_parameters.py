"""The layout of the standard dynamic parameters pi (MECHANISM section 8) and its conversions.

A base-layer module (it imports parameters, drives and errors only): the screw regressor of
:mod:`pru_upr.identification.regressor` and the Pinocchio one of
:mod:`pru_upr.pinocchio.regressor` both fill its columns; :mod:`pru_upr.identification.layout`
re-exports it.

The actuator force is linear in 79 standard parameters (issue 14):

- ten per moving body, in :data:`~pru_upr.parameters.BODY_NAMES` order (slider_1, link_1,
  slider_2, link_2, cylinder_3, piston_3, platform), each in that body's frame
  (``docs/conventions.md``) and about its origin: mass m, first moments m c (3), and the
  inertia about the origin (xx, xy, yy, xz, yz, zz): the order of Pinocchio's
  ``Inertia.toDynamicParameters``;
- three per actuator (q1, q2, q3): armature m_a (kg), viscous (N s/m) and Coulomb (N)
  friction on the linear side (:mod:`pru_upr.drives`).

A :class:`~pru_upr.parameters.BodyInertia` is a mass, a centroid in the body frame and principal
moments about the centroid along the body axes; :func:`body_vector` turns it into the
origin-based ten-vector (parallel-axis theorem) and :func:`body_from_vector` back. A general
ten-vector has products of inertia about its centroid, which a ``BodyInertia`` cannot hold:
:func:`body_from_vector` says how large they are (``products="raise"``) or drops them
(``products="drop"``, which keeps a physically consistent body: the diagonal of a consistent
centroidal inertia satisfies the triangle inequality).

The pseudo-inertia ``J = [[Sigma, h], [h^T, m]]``, ``Sigma = tr(I)/2 1 - I`` (the second moment
of the mass distribution about the origin), is linear in the ten-vector; a body is physically
consistent exactly when J is positive semidefinite (Wensing, Kim, Slotine 2017), and a change of
frame ``x_A = R x_B + t`` maps it as ``J_A = T J_B T^T`` with ``T = [[R, t], [0, 1]]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.drives import Drive
from pru_upr.errors import ParameterError
from pru_upr.parameters import BODY_NAMES, Bodies, BodyInertia, Parameters

Array = NDArray[np.float64]

#: The ten parameters of one body, in Pinocchio's ``toDynamicParameters`` order.
BODY_PARAMETERS: tuple[str, ...] = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: The three parameters of one drive.
DRIVE_PARAMETERS: tuple[str, ...] = ("armature", "viscous", "coulomb")
#: Names of the drives' parameter groups (actuators q1, q2, q3).
DRIVE_NAMES: tuple[str, ...] = ("drive_1", "drive_2", "drive_3")
#: Columns per body and per drive.
PER_BODY = len(BODY_PARAMETERS)
PER_DRIVE = len(DRIVE_PARAMETERS)
#: Number of body parameters (70) and of all standard parameters (79).
N_BODY_PARAMETERS = PER_BODY * len(BODY_NAMES)
N_PARAMETERS = N_BODY_PARAMETERS + PER_DRIVE * len(DRIVE_NAMES)
#: The 79 names, ``"platform.Ixx"``, ``"drive_2.coulomb"``, in column order of the regressors.
PARAMETER_NAMES: tuple[str, ...] = tuple(f"{b}.{p}" for b in BODY_NAMES for p in BODY_PARAMETERS) + tuple(
    f"{d}.{p}" for d in DRIVE_NAMES for p in DRIVE_PARAMETERS
)
#: Units of each standard parameter, same order.
PARAMETER_UNITS: tuple[str, ...] = tuple(
    u for _ in BODY_NAMES for u in ("kg", "kg m", "kg m", "kg m", *(["kg m^2"] * 6))
) + tuple(u for _ in DRIVE_NAMES for u in ("kg", "N s/m", "N"))

# index pairs of the symmetric 3x3 inertia in the (xx, xy, yy, xz, yz, zz) order
_SYM = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def body_slice(name: str) -> slice:
    """Columns of body ``name`` in the 79-vector.

    Raises:
        ParameterError: Unknown body name (the message lists the known ones).
    """
    if name not in BODY_NAMES:
        raise ParameterError(f"unknown body {name!r}; known: {', '.join(BODY_NAMES)}", field=name)
    k = BODY_NAMES.index(name)
    return slice(PER_BODY * k, PER_BODY * (k + 1))


def drive_slice(i: int) -> slice:
    """Columns of drive i (0, 1, 2) in the 79-vector."""
    start = N_BODY_PARAMETERS + PER_DRIVE * i
    return slice(start, start + PER_DRIVE)


def inertia_matrix(six: ArrayLike) -> Array:
    """Symmetric (..., 3, 3) inertia from (..., 6) entries (xx, xy, yy, xz, yz, zz)."""
    s = np.asarray(six, dtype=np.float64)
    out = np.empty((*s.shape[:-1], 3, 3))
    for k, (i, j) in enumerate(_SYM):
        out[..., i, j] = out[..., j, i] = s[..., k]
    return out


def inertia_entries(matrix: ArrayLike) -> Array:
    """(..., 6) entries (xx, xy, yy, xz, yz, zz) of a symmetric (..., 3, 3) inertia."""
    m = np.asarray(matrix, dtype=np.float64)
    return np.stack([m[..., i, j] for i, j in _SYM], axis=-1)


def body_vector(body: BodyInertia) -> Array:
    """The ten parameters (m, m c, inertia about the origin) of one body, shape (10,).

    ``I_O = diag(moments) + m (|c|^2 1 - c c^T)`` (parallel axes), all in the body frame.
    """
    m = float(body.mass)
    c = np.asarray(body.com, dtype=np.float64)
    I_o = np.diag(np.asarray(body.moments, dtype=np.float64)) + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.concatenate([[m], m * c, inertia_entries(I_o)])


def centroidal(pi10: ArrayLike) -> tuple[float, Array, Array]:
    """Mass, centroid (3,) and inertia about the centroid (3, 3) of a ten-vector.

    A massless body's centroid is reported as the origin. Raises nothing: check the mass first.
    """
    p = np.asarray(pi10, dtype=np.float64)
    m = float(p[0])
    c = p[1:4] / m if m > 0 else np.zeros(3)
    I_c = inertia_matrix(p[4:10]) - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, I_c


def body_from_vector(
    pi10: ArrayLike, name: str = "body", *, products: str = "raise", tolerance: float = 1e-9
) -> BodyInertia:
    """The :class:`~pru_upr.parameters.BodyInertia` of a ten-vector (the inverse of :func:`body_vector`).

    Args:
        pi10: (10,) parameters in the layout of :data:`BODY_PARAMETERS`.
        name: Body name, for the record and the messages.
        products: What to do with products of inertia about the centroid (off the body axes),
            which a ``BodyInertia`` cannot hold: ``"raise"`` when one exceeds ``tolerance``
            times the largest moment, or ``"drop"`` them.
        tolerance: Relative size of the products that ``"raise"`` accepts.

    Raises:
        ParameterError: Negative mass, products of inertia (with ``products="raise"``), or a
            body that is not physically consistent.
    """
    if products not in ("raise", "drop"):
        raise ParameterError(f"products must be 'raise' or 'drop', got {products!r}", field="products")
    p = np.asarray(pi10, dtype=np.float64)
    if p.shape != (PER_BODY,) or not np.isfinite(p).all():
        raise ParameterError(f"{name}: need 10 finite parameters, got {p!r}", field=name)
    m = float(p[0])
    if m < 0:
        raise ParameterError(f"{name}.m = {m} kg is negative", field=f"{name}.m", value=m)
    if m == 0:
        if np.any(p[1:] != 0):
            raise ParameterError(
                f"{name}: massless but first moments / inertia {p[1:]} are not zero", field=f"{name}.m", value=m
            )
        return BodyInertia(mass=0.0, com=(0.0, 0.0, 0.0), moments=(0.0, 0.0, 0.0), name=name)
    _, c, I_c = centroidal(p)
    moments = np.diag(I_c).copy()
    off = np.abs(I_c[[0, 0, 1], [1, 2, 2]])
    scale = max(float(np.max(np.abs(moments))), np.finfo(float).tiny)
    if products == "raise" and off.max() > tolerance * scale:
        raise ParameterError(
            f"{name}: products of inertia about the centroid (xy, xz, yz) = {I_c[[0, 0, 1], [1, 2, 2]]} kg m^2 "
            f"exceed {tolerance:g} x the largest moment {scale:.3g} kg m^2; a BodyInertia holds principal "
            "moments along the body axes only (pass products='drop' to drop them)",
            field=f"{name}.moments",
        )
    com = (float(c[0]), float(c[1]), float(c[2]))
    mom = (float(moments[0]), float(moments[1]), float(moments[2]))
    return BodyInertia(mass=m, com=com, moments=mom, name=name)


def drive_vector(drive: Drive) -> Array:
    """(armature, viscous, coulomb) of one drive, shape (3,)."""
    return np.array([drive.armature, drive.viscous, drive.coulomb])


def drive_from_vector(values: ArrayLike, template: Drive) -> Drive:
    """``template`` with armature, viscous and Coulomb friction replaced by ``values`` (3,).

    Only the sum of the rotating inertias is identifiable: it is put in ``rotor_inertia`` and
    the screw and coupling inertias are set to zero.

    Raises:
        ParameterError: A negative value.
    """
    a, visc, coul = (float(x) for x in np.asarray(values, dtype=np.float64))
    return dataclasses.replace(
        template,
        rotor_inertia=a / template.ratio**2,
        screw_inertia=0.0,
        coupling_inertia=0.0,
        viscous=visc,
        coulomb=coul,
    )


def parameter_vector(params: Parameters) -> Array:
    """The 79 standard parameters pi of a parameter set (bodies, then drives), shape (79,)."""
    bodies = [body_vector(b) for _, b in params.bodies.items()]
    drives = [drive_vector(d) for d in params.drives]
    return np.concatenate(bodies + drives)


def parameters_from_vector(
    pi: ArrayLike, template: Parameters, *, products: str = "raise", tolerance: float = 1e-9, name: str | None = None
) -> Parameters:
    """A :class:`~pru_upr.parameters.Parameters` with the bodies and drives of ``pi`` (79,).

    Geometry, gravity, limits, efficiencies and motor ratings come from ``template``;
    :func:`parameter_vector` of the result gives ``pi`` back (to rounding) when the products of
    inertia about each centroid are zero. ``products`` and ``tolerance`` as in
    :func:`body_from_vector`.

    Raises:
        ParameterError: Wrong length, or a body or drive that :func:`body_from_vector` /
            :class:`~pru_upr.drives.Drive` refuses.
    """
    p = np.asarray(pi, dtype=np.float64)
    if p.shape != (N_PARAMETERS,):
        raise ParameterError(f"pi must have shape ({N_PARAMETERS},), got {p.shape}", field="pi")
    bodies = {b: body_from_vector(p[body_slice(b)], b, products=products, tolerance=tolerance) for b in BODY_NAMES}
    d0, d1, d2 = (drive_from_vector(p[drive_slice(i)], template.drives[i]) for i in range(3))
    drives = (d0, d1, d2)
    return dataclasses.replace(
        template, bodies=Bodies(**bodies), drives=drives, name=name if name is not None else template.name
    )


def drive_columns(Y: Array, q_dot: Array, q_ddot: Array) -> None:
    """Fill the armature, viscous and Coulomb columns of a regressor Y (N, 3, 79) in place.

    Row i gets ``q_ddot_i`` (armature), ``q_dot_i`` (viscous) and ``sign(q_dot_i)`` (Coulomb),
    the :func:`pru_upr.drives.drive_force` model; q_dot and q_ddot are (N, 3).
    """
    for i in range(3):
        c = N_BODY_PARAMETERS + PER_DRIVE * i
        Y[:, i, c] = q_ddot[:, i]
        Y[:, i, c + 1] = q_dot[:, i]
        Y[:, i, c + 2] = np.sign(q_dot[:, i])


# --- pseudo-inertia ---------------------------------------------------------------------------
def pseudo_inertia(pi10: ArrayLike) -> Array:
    """4x4 pseudo-inertia ``[[Sigma, h], [h^T, m]]`` of (..., 10) parameters, shape (..., 4, 4)."""
    p = np.asarray(pi10, dtype=np.float64)
    In = inertia_matrix(p[..., 4:10])
    tr = np.trace(In, axis1=-2, axis2=-1)
    J = np.zeros((*p.shape[:-1], 4, 4))
    J[..., :3, :3] = 0.5 * tr[..., None, None] * np.eye(3) - In
    J[..., :3, 3] = J[..., 3, :3] = p[..., 1:4]
    J[..., 3, 3] = p[..., 0]
    return J


def vector_from_pseudo_inertia(J: ArrayLike) -> Array:
    """(..., 10) parameters of a (..., 4, 4) pseudo-inertia (the inverse of :func:`pseudo_inertia`)."""
    Jm = np.asarray(J, dtype=np.float64)
    S = Jm[..., :3, :3]
    tr = np.trace(S, axis1=-2, axis2=-1)
    In = tr[..., None, None] * np.eye(3) - S
    return np.concatenate([Jm[..., 3, 3, None], Jm[..., :3, 3], inertia_entries(In)], axis=-1)


def transform_matrix(rotation: ArrayLike, translation: ArrayLike) -> Array:
    """(10, 10) map X with ``pi_A = X pi_B`` for a body frame B placed in frame A by (R, t).

    Points map as ``x_A = R x_B + t``; the pseudo-inertia maps as ``J_A = T J_B T^T``.
    """
    T = np.eye(4)
    T[:3, :3] = np.asarray(rotation, dtype=np.float64)
    T[:3, 3] = np.asarray(translation, dtype=np.float64)
    basis = np.eye(PER_BODY)
    return vector_from_pseudo_inertia(T @ pseudo_inertia(basis) @ T.T).T
