"""The screw-theory regressor: actuator forces linear in the 79 standard parameters (no Pinocchio).

The screw solver's generalized force (eq. 47) is ``tau_i = sum_b S_b^i . W_b``, with ``S_b^i``
body b's partial screw per unit q_dot_i and ``W_b`` the wrench the body needs (inertia and
weight, eqs. 38-41). ``W_b`` is linear in the body's spatial inertia. Written in the body frame
about its origin, with twist (omega; v) and spatial acceleration (omega_dot; a), a the
acceleration of the origin point minus gravity minus ``omega x v`` (beta = a + omega x v is the
origin point's acceleration relative to free fall):

    f = m beta + omega_dot x h + omega x (omega x h)
    n = I omega_dot + omega x (I omega) + h x beta

(h = m c, I the inertia about the origin). The partial screw (omega^i; v^i), in the same frame
and point, pairs as ``v^i . f + omega^i . n``, so each body contributes ten regressor columns

    m:  v^i . beta
    h:  v^i x omega_dot + omega x (omega x v^i) + beta x omega^i
    I:  sym(omega_dot, omega^i) + sym(omega, omega^i x omega)

with ``sym(x, y) = (x0 y0, x0 y1 + x1 y0, x1 y1, x0 y2 + x2 y0, x1 y2 + x2 y1, x2 y2)`` (so that
``x . I y = sym(x, y) . (Ixx, Ixy, Iyy, Ixz, Iyz, Izz)``). The drives add, on row i,
``q_ddot_i`` (armature), ``q_dot_i`` (viscous) and ``sign(q_dot_i)`` (Coulomb), the
:func:`pru_upr.drives.drive_force` model. Twists, accelerations and partial screws come from
:func:`pru_upr.screw.solve` (they do not depend on the inertias); all arrays are batch-first.
"""

from __future__ import annotations

import functools
import logging
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as K
from pru_upr.drives import DriveArrays
from pru_upr.errors import InputError
from pru_upr.identification.layout import N_BODY_PARAMETERS, N_PARAMETERS, PER_BODY
from pru_upr.parameters import Parameters
from pru_upr.screw import pru_upr as _SP
from pru_upr.screw.algebra import cross
from pru_upr.screw.pose import body_frames, body_origins

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)


def _sym(x: Array, y: Array) -> Array:
    """(6, ...) sym(x, y) of (3, ...) vectors: ``x . I y`` per inertia entry (xx, xy, yy, xz, yz, zz)."""
    x0, x1, x2 = x
    y0, y1, y2 = y
    return np.stack([x0 * y0, x0 * y1 + x1 * y0, x1 * y1, x0 * y2 + x2 * y0, x1 * y2 + x2 * y1, x2 * y2])


def _to_body(R: Array, x: Array) -> Array:
    """``R^T x`` for body axes R (3, 3, B, N) and vectors x (3, B, N) or (3, B, k, N)."""
    if x.ndim == 4:
        R = R[:, :, :, None]
    return R[0] * x[0] + R[1] * x[1] + R[2] * x[2]


def regressor(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    *,
    enforce_limits: bool = True,
    backend: str = "auto",
) -> Array:
    """Regressor Y with ``tau + drive_force = Y pi`` (79 standard parameters), by screw theory.

    ``Y @ parameter_vector(params)`` equals ``Robot(params).inverse_dynamics(eta, eta_dot,
    eta_ddot, drives=True)`` (no external load), and its first 70 columns times the body
    parameters the rigid forces tau. Only the geometry, gravity and limits of ``params`` are
    used.

    Args:
        params: The parameter set (geometry, gravity, limits).
        eta: (3,) or (N, 3) poses (z, alpha, beta) in m, rad.
        eta_dot: Rates, same shape.
        eta_ddot: Accelerations, same shape.
        enforce_limits: Check the actuator and passive-joint limits.
        backend: ``"compiled"`` (the body columns by a numba kernel,
            :mod:`pru_upr.identification._kernel`), ``"numpy"``, or ``"auto"`` (compiled when
            numba imports). They agree to rounding.

    Returns:
        (N, 3, 79), or (3, 79) for one pose: rows q1, q2, q3; columns
        :data:`~pru_upr.identification.layout.PARAMETER_NAMES`.

    Raises:
        InputError: Bad shapes or non-finite values.
        WorkspaceError: A pose is out of reach (or outside the limits).
        SingularityError: J_d is singular at a sample.
        InputError: Also for an unknown backend, or "compiled" without numba.
    """
    e, single = K.as_batch(eta, "eta")
    n = e.shape[0]
    ed = _SP._matching(eta_dot, n, "eta_dot")
    edd = _SP._matching(eta_ddot, n, "eta_ddot")
    mo = _SP._motion(params, e, ed, edd, enforce_limits)
    vel = mo.vel
    Rb, _ = body_frames(vel.geo, np.zeros((7, 3)))  # (3, 3 axes, 7, N), internal order
    origin = body_origins(vel.geo)  # (3, 7, N), the built robot's slider origins included
    g = np.asarray(params.gravity, dtype=np.float64)[:, None, None]

    kernel = _load_kernel() if backend != "numpy" else None
    if backend not in ("auto", "numpy", "compiled"):
        raise InputError(f"backend must be 'auto', 'compiled' or 'numpy', got {backend!r}", name="backend")
    if backend == "compiled" and kernel is None:
        raise InputError("backend 'compiled' needs numba, which cannot be imported", name="backend")
    if kernel is not None:
        Y = np.zeros((n, 3, N_PARAMETERS))
        kernel.body_columns(
            np.ascontiguousarray(Rb), np.ascontiguousarray(origin), mo.TA, vel.Pb, vel.Jd_inv,
            np.asarray(params.gravity, dtype=np.float64), _PUBLIC_POSITION, Y,
        )  # fmt: skip
        _drive_columns(Y, mo.rates[_SP._ACTUATED].T, mo.accs[_SP._ACTUATED].T)
        return Y[0] if single else Y
    W, A = mo.TA[:3], mo.TA[3:]  # (3, 2, 7, N): angular / linear parts of twists and accelerations at O
    w = _to_body(Rb, W[:, 0])
    v = _to_body(Rb, A[:, 0] + cross(W[:, 0], origin, axis=0))
    wd = _to_body(Rb, W[:, 1])
    a = _to_body(Rb, A[:, 1] + cross(W[:, 1], origin, axis=0) - g)
    beta = a + cross(w, v, axis=0)
    # partial screws per unit eta_dot_j at O (6, 7, 3, N) -> body frame, at the origin
    Pb = vel.Pb
    wj = _to_body(Rb, Pb[:3])
    vj = _to_body(Rb, Pb[3:] + cross(Pb[:3], origin[:, :, None], axis=0))

    wx, wdx, bx = w[:, :, None], wd[:, :, None], beta[:, :, None]
    body = np.empty((PER_BODY, 7, 3, n))  # (10, body, eta_j, N)
    body[0] = np.einsum("ibjn,ibn->bjn", vj, beta)
    wxv = cross(wx, vj, axis=0)
    body[1:4] = cross(vj, wdx, axis=0) + cross(wx, wxv, axis=0) + cross(bx, wj, axis=0)
    body[4:10] = _sym(np.broadcast_to(wdx, wj.shape), wj) + _sym(np.broadcast_to(wx, wj.shape), cross(wj, wx, axis=0))
    # generalized forces in eta -> in q: tau = J_d^-T tau_eta
    Yq = np.einsum("jin,pbjn->nibp", vel.Jd_inv, body)  # (N, 3 i, 7 internal bodies, 10)
    Y = np.empty((n, 3, N_PARAMETERS))
    Y[:, :, :N_BODY_PARAMETERS] = Yq[:, :, _SP._PUBLIC].reshape(n, 3, N_BODY_PARAMETERS)
    Y[:, :, N_BODY_PARAMETERS:] = 0.0
    q_dot = mo.rates[_SP._ACTUATED].T
    q_ddot = mo.accs[_SP._ACTUATED].T
    _drive_columns(Y, q_dot, q_ddot)
    return Y[0] if single else Y


#: Public (BODY_NAMES) position of each internal body of the screw solver.
_PUBLIC_POSITION = np.asarray(_SP._INTERNAL, dtype=np.int64)


@functools.lru_cache(maxsize=1)
def _load_kernel() -> ModuleType | None:
    """The compiled kernel module, or None when numba cannot be imported."""
    try:
        from pru_upr.identification import _kernel
    except (ImportError, OSError) as exc:
        logger.info("compiled regressor unavailable, using numpy: %s", exc)
        return None
    return _kernel


def _drive_columns(Y: Array, q_dot: Array, q_ddot: Array) -> None:
    """Fill the armature, viscous and Coulomb columns of Y (N, 3, 79) in place."""
    for i in range(3):
        c = N_BODY_PARAMETERS + 3 * i
        Y[:, i, c] = q_ddot[:, i]
        Y[:, i, c + 1] = q_dot[:, i]
        Y[:, i, c + 2] = np.sign(q_dot[:, i])


def motor_side_gain(drives: DriveArrays, linear_force: ArrayLike, q_dot: ArrayLike) -> Array:
    """Per-sample factor from the linear-side force to the motor-side force, shape like the force.

    ``1 / efficiency`` when the motor drives the load (``F q_dot >= 0``), ``back_efficiency``
    otherwise (:func:`pru_upr.drives.motor_torque`).
    """
    F = np.asarray(linear_force, dtype=np.float64)
    motoring = F * np.asarray(q_dot, dtype=np.float64) >= 0.0
    return np.where(motoring, 1.0 / drives.efficiency, drives.back_efficiency)


def motor_side_regressor(Y: ArrayLike, gain: ArrayLike) -> Array:
    """Regressor of the motor-side force from Y (N, 3, 79) and per-sample gains (N, 3).

    The motor side supplies ``gain (tau + friction) + m_a q_ddot``
    (:func:`pru_upr.drives.motor_torque` times 2 pi / lead): every column but the armature's is
    multiplied by the gain of its row.
    """
    Ym = np.array(Y, dtype=np.float64, copy=True)
    G = np.asarray(gain, dtype=np.float64)[..., None]
    arm = Ym[..., [N_BODY_PARAMETERS + 3 * i for i in range(3)]].copy()
    Ym *= G
    for i in range(3):
        Ym[..., N_BODY_PARAMETERS + 3 * i] = arm[..., i]
    return Ym
