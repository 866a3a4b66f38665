"""Compiled (numba) tree motion for the Pinocchio path: q, v, a, G and J_d^-1 of a platform motion.

The closed-form inverse kinematics of :mod:`pru_upr.kinematics` (``_terms``, ``_q_from_terms``,
``_tree_from_terms``: the same formulas, term for term), differentiated forward on scalar jets
instead of numpy hyper-dual arrays, so that one sample costs a few microseconds instead of a
few hundred numpy calls. It is the Pinocchio path's own kinematics (closed form and chain
rule), independent of the screw solver's reciprocal screws, so the two solvers still check
each other.

A jet is a 6-tuple ``(x, g0, g1, g2, v, h)``: the value, its gradient in (z, alpha, beta), its
rate ``v = grad . eta_dot`` and ``h = eta_dot^T Hess eta_dot``; a tree joint's acceleration is
``grad . eta_ddot + h`` (``a = G eta_ddot + G_dot eta_dot``).

Nothing is raised here. Each sample gets a flag, as in :mod:`pru_upr.screw._kernel`: a
workspace margin, an actuator or passive limit, cond(J_d) near or past the limit, det J_d off
the paper's sign, or a non-finite result; any flag sends the caller to the numpy path, which
raises the errors it always raises. Compiled on first use and cached on disk.

Constants vector ``k``: l1 l2 a1 a2 a3 b3 (m), the cond(J_d) limit, the paper's sign of det J_d;
for a robot with build errors, the 45 constants of :data:`N_BUILT_CONSTANTS` (the closed form of
:mod:`pru_upr._built`, on the same jets).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Flags, as in :mod:`pru_upr.screw._kernel`.
WORKSPACE, SINGULAR, NONFINITE = 1, 2, 4
#: Margins within this of zero (m^2, m, rad) are left to the numpy path.
WORKSPACE_BAND = 1e-12
#: Relative band below the condition-number limit within which the numpy path decides.
CONDITION_BAND = 1e-4
L1, L2, A1, A2, A3, B3, LIMIT, MODE = range(8)
N_CONSTANTS = 8
_ACT = (0, 4, 10)

_JIT: dict[str, Any] = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}


@njit(inline="always", **_JIT)
def _add(f, g):  # pragma: no cover - compiled
    return (f[0] + g[0], f[1] + g[1], f[2] + g[2], f[3] + g[3], f[4] + g[4], f[5] + g[5])


@njit(inline="always", **_JIT)
def _sub(f, g):  # pragma: no cover - compiled
    return (f[0] - g[0], f[1] - g[1], f[2] - g[2], f[3] - g[3], f[4] - g[4], f[5] - g[5])


@njit(inline="always", **_JIT)
def _neg(f):  # pragma: no cover - compiled
    return (-f[0], -f[1], -f[2], -f[3], -f[4], -f[5])


@njit(inline="always", **_JIT)
def _scale(c, f):  # pragma: no cover - compiled
    return (c * f[0], c * f[1], c * f[2], c * f[3], c * f[4], c * f[5])


@njit(inline="always", **_JIT)
def _shift(f, c):  # pragma: no cover - compiled
    return (f[0] + c, f[1], f[2], f[3], f[4], f[5])


@njit(inline="always", **_JIT)
def _mul(f, g):  # pragma: no cover - compiled
    return (
        f[0] * g[0],
        f[0] * g[1] + g[0] * f[1],
        f[0] * g[2] + g[0] * f[2],
        f[0] * g[3] + g[0] * f[3],
        f[0] * g[4] + g[0] * f[4],
        f[0] * g[5] + 2.0 * f[4] * g[4] + g[0] * f[5],
    )


@njit(inline="always", **_JIT)
def _unary(f, phi, d1, d2):  # pragma: no cover - compiled
    """phi(f) with phi' = d1 and phi'' = d2 at f's value."""
    return (phi, d1 * f[1], d1 * f[2], d1 * f[3], d1 * f[4], d1 * f[5] + d2 * f[4] * f[4])


@njit(inline="always", **_JIT)
def _cos(f):  # pragma: no cover - compiled
    c, s = math.cos(f[0]), math.sin(f[0])
    return _unary(f, c, -s, -c)


@njit(inline="always", **_JIT)
def _sin(f):  # pragma: no cover - compiled
    c, s = math.cos(f[0]), math.sin(f[0])
    return _unary(f, s, c, -s)


@njit(inline="always", **_JIT)
def _tan(f):  # pragma: no cover - compiled
    t = math.tan(f[0])
    sec2 = 1.0 + t * t
    return _unary(f, t, sec2, 2.0 * sec2 * t)


@njit(inline="always", **_JIT)
def _sqrt(f):  # pragma: no cover - compiled
    s = math.sqrt(f[0])
    return _unary(f, s, 0.5 / s, -0.25 / (s * f[0]))


@njit(inline="always", **_JIT)
def _div(f, g):  # pragma: no cover - compiled
    r = 1.0 / g[0]
    return _mul(f, _unary(g, r, -r * r, 2.0 * r * r * r))


@njit(inline="always", **_JIT)
def _atan2(y, x):  # pragma: no cover - compiled
    """atan2(y, x) of two jets (bivariate chain rule to second order)."""
    r2 = x[0] * x[0] + y[0] * y[0]
    dy, dx = x[0] / r2, -y[0] / r2
    r4 = r2 * r2
    dyy, dxx, dxy = -2.0 * x[0] * y[0] / r4, 2.0 * x[0] * y[0] / r4, (y[0] * y[0] - x[0] * x[0]) / r4
    h = dy * y[5] + dx * x[5] + dyy * y[4] * y[4] + 2.0 * dxy * x[4] * y[4] + dxx * x[4] * x[4]
    return (
        math.atan2(y[0], x[0]),
        dy * y[1] + dx * x[1],
        dy * y[2] + dx * x[2],
        dy * y[3] + dx * x[3],
        dy * y[4] + dx * x[4],
        h,
    )


@njit(inline="always", **_JIT)
def _finish(s, tree, e0, e1, e2, limit, mode, lo, hi, has_passive, Q, V, A, G, Jinv):  # pragma: no cover
    """Store the 12 tree jets of sample s, check the limits, J_d^-1 and cond(J_d); return the flag."""
    band = WORKSPACE_BAND
    bad = False
    for j in range(12):
        t = tree[j]
        Q[s, j] = t[0]
        G[s, j, 0], G[s, j, 1], G[s, j, 2] = t[1], t[2], t[3]
        V[s, j] = t[4]
        A[s, j] = t[1] * e0 + t[2] * e1 + t[3] * e2 + t[5]
        actuated = j == 0 or j == 4 or j == 10
        if (actuated or has_passive) and not (lo[j] + band < t[0] < hi[j] - band):
            bad = True
    if bad:
        return WORKSPACE
    # J_d^-1 by the adjugate, its Frobenius condition number (pru_upr.kinematics.inverse_and_condition)
    r0 = (G[s, 0, 0], G[s, 0, 1], G[s, 0, 2])
    rr1 = (G[s, 4, 0], G[s, 4, 1], G[s, 4, 2])
    rr2 = (G[s, 10, 0], G[s, 10, 1], G[s, 10, 2])
    C0 = (rr1[1] * rr2[2] - rr1[2] * rr2[1], rr1[2] * rr2[0] - rr1[0] * rr2[2], rr1[0] * rr2[1] - rr1[1] * rr2[0])
    C1 = (rr2[1] * r0[2] - rr2[2] * r0[1], rr2[2] * r0[0] - rr2[0] * r0[2], rr2[0] * r0[1] - rr2[1] * r0[0])
    C2 = (r0[1] * rr1[2] - r0[2] * rr1[1], r0[2] * rr1[0] - r0[0] * rr1[2], r0[0] * rr1[1] - r0[1] * rr1[0])
    det = r0[0] * C0[0] + r0[1] * C0[1] + r0[2] * C0[2]
    fro_m = 0.0
    fro_i = 0.0
    for i in range(3):
        Jinv[s, i, 0] = C0[i] / det
        Jinv[s, i, 1] = C1[i] / det
        Jinv[s, i, 2] = C2[i] / det
        fro_m += r0[i] * r0[i] + rr1[i] * rr1[i] + rr2[i] * rr2[i]
        fro_i += Jinv[s, i, 0] ** 2 + Jinv[s, i, 1] ** 2 + Jinv[s, i, 2] ** 2
    cond = math.sqrt(fro_m * fro_i)
    if not (cond <= limit * (1.0 - CONDITION_BAND)) or not (det * mode > 0.0):
        return SINGULAR
    finite = True
    for j in range(12):
        finite = finite and math.isfinite(V[s, j]) and math.isfinite(A[s, j])
    return 0 if finite else NONFINITE


@njit(**_JIT)
def motion_range(start, stop, eta, ed, edd, k, lo, hi, has_passive, Q, V, A, G, Jinv, flags):  # pragma: no cover
    """Tree q, v, a (N, 12), G (N, 12, 3) and J_d^-1 (N, 3, 3) of samples start .. stop - 1."""
    l1, l2, a1, a2, a3, b3 = k[L1], k[L2], k[A1], k[A2], k[A3], k[B3]
    band = WORKSPACE_BAND
    half_pi = 0.5 * math.pi
    one_ed, one_edd = ed.shape[0] == 1, edd.shape[0] == 1
    for s in range(start, stop):
        ie = 0 if one_ed else s
        ia = 0 if one_edd else s
        z0, al0, be0 = eta[s, 0], eta[s, 1], eta[s, 2]
        # the workspace margins of pru_upr.kinematics.workspace_violations, on plain floats first
        ca0, sa0, sb0 = math.cos(al0), math.sin(al0), math.sin(be0)
        za1_, za2_ = z0 - a1 * sa0, z0 + a2 * sa0
        inside = half_pi - abs(al0) > band and half_pi - abs(be0) > band
        inside = inside and l1 * l1 - za1_ * za1_ > band and l2 * l2 - za2_ * za2_ > band
        inside = inside and za1_ > band and za2_ > band and z0 - a3 * ca0 * sb0 > band
        inside = inside and z0 / ca0 - a3 * sb0 > band
        if not inside:
            flags[s] = WORKSPACE
            continue
        z = (z0, 1.0, 0.0, 0.0, ed[ie, 0], 0.0)
        a = (al0, 0.0, 1.0, 0.0, ed[ie, 1], 0.0)
        b = (be0, 0.0, 0.0, 1.0, ed[ie, 2], 0.0)
        # _terms
        ca, sa, cb, sb = _cos(a), _sin(a), _cos(b), _sin(b)
        y = _mul(z, _tan(a))
        ya1, za1 = _add(y, _scale(a1, ca)), _sub(z, _scale(a1, sa))
        ya2, za2 = _sub(y, _scale(a2, ca)), _add(z, _scale(a2, sa))
        r1 = _shift(_neg(_mul(za1, za1)), l1 * l1)
        r2 = _shift(_neg(_mul(za2, za2)), l2 * l2)
        x3 = _shift(_scale(a3, cb), -b3)
        z3 = _sub(_div(z, ca), _scale(a3, sb))
        # _q_from_terms and _tree_from_terms
        sq1, sq2 = _sqrt(r1), _sqrt(r2)
        q1 = _add(ya1, sq1)
        q2 = _add(_neg(ya2), sq2)
        q3 = _sqrt(_add(_mul(x3, x3), _mul(z3, z3)))
        th1 = _atan2(sq1, za1)
        th2 = _atan2(sq2, za2)
        psi3 = _atan2(x3, z3)
        tree = (
            q1, th1, _sub(_neg(a), th1), b, q2, th2, _sub(a, th2), _neg(b), _neg(a), psi3, q3, _sub(b, psi3),
        )  # fmt: skip
        flags[s] = _finish(s, tree, edd[ia, 0], edd[ia, 1], edd[ia, 2], k[LIMIT], k[MODE], lo, hi, has_passive,
                           Q, V, A, G, Jinv)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# The robot as built (pru_upr._built's closed form, the same formulas term for term)
# ---------------------------------------------------------------------------------------------
#: Layout of the built robot's constants vector (:func:`built_constants` in pru_upr.kinematics):
#: the limbs' plane x, per limb 1 and 2 the slider origin S, revolute point P, axis s and link
#: vector ell (3 each), the anchors A1, A2, A3 on the platform, B3, the piston's o3 and d3, the
#: cond(J_d) limit and the paper's sign of det J_d.
BX_PLANE = 0
BS1, BP1, BAX1, BELL1 = 1, 4, 7, 10
BS2, BP2, BAX2, BELL2 = 13, 16, 19, 22
BAN1, BAN2, BAN3 = 25, 28, 31
BB3, BO3, BD3 = 34, 37, 40
BLIMIT, BMODE = 43, 44
N_BUILT_CONSTANTS = 45


@njit(inline="always", **_JIT)
def _rot(ca, sa, cb, sb, au, av, aw):  # pragma: no cover - compiled
    """R a for R = Rx(-alpha) Ry(beta) on jets: a_u u + a_v v + a_w w (pru_upr._built._rotate)."""
    sab, cab, sacb, cacb = _mul(sa, sb), _mul(ca, sb), _mul(sa, cb), _mul(ca, cb)
    x = _add(_scale(au, cb), _scale(aw, sb))
    y = _add(_add(_scale(-au, sab), _scale(av, ca)), _scale(aw, sacb))
    zz = _add(_sub(_scale(-au, cab), _scale(av, sa)), _scale(aw, cacb))
    return x, y, zz


@njit(**_JIT)
def built_motion_range(start, stop, eta, ed, edd, k, lo, hi, has_passive, Q, V, A, G, Jinv, flags):  # pragma: no cover
    """:func:`motion_range` of a robot with build errors (constants of :data:`N_BUILT_CONSTANTS`)."""
    band = WORKSPACE_BAND
    half_pi = 0.5 * math.pi
    one_ed, one_edd = ed.shape[0] == 1, edd.shape[0] == 1
    o3x, o3y, o3z = k[BO3], k[BO3 + 1], k[BO3 + 2]
    d3x, d3y, d3z = k[BD3], k[BD3 + 1], k[BD3 + 2]
    od = o3x * d3x + o3y * d3y + o3z * d3z
    oo = o3x * o3x + o3y * o3y + o3z * o3z
    for s in range(start, stop):
        ie = 0 if one_ed else s
        ia = 0 if one_edd else s
        z0, al0, be0 = eta[s, 0], eta[s, 1], eta[s, 2]
        if not (half_pi - abs(al0) > band and half_pi - abs(be0) > band):
            flags[s] = WORKSPACE
            continue
        z = (z0, 1.0, 0.0, 0.0, ed[ie, 0], 0.0)
        a = (al0, 0.0, 1.0, 0.0, ed[ie, 1], 0.0)
        b = (be0, 0.0, 0.0, 1.0, ed[ie, 2], 0.0)
        ca, sa, cb, sb = _cos(a), _sin(a), _cos(b), _sin(b)
        R1 = _rot(ca, sa, cb, sb, k[BAN1], k[BAN1 + 1], k[BAN1 + 2])
        R2 = _rot(ca, sa, cb, sb, k[BAN2], k[BAN2 + 1], k[BAN2 + 2])
        R3 = _rot(ca, sa, cb, sb, k[BAN3], k[BAN3 + 1], k[BAN3 + 2])
        px = _shift(_neg(R1[0]), k[BX_PLANE])
        # limb 3: the quadratic in q3 (pru_upr._built.terms)
        cx = _shift(_add(px, R3[0]), -k[BB3])
        cy = _shift(R3[1], -k[BB3 + 1])
        cz = _shift(_add(z, R3[2]), -k[BB3 + 2])
        vc = _sub(_mul(ca, cy), _mul(sa, cz))
        k0 = _div(_shift(_neg(vc), o3y), ca)
        k1 = _div((d3y, 0.0, 0.0, 0.0, 0.0, 0.0), ca)
        qa = _shift(_mul(k1, k1), -1.0)
        qb = _scale(2.0, _shift(_add(_mul(cy, k1), _mul(k0, k1)), -od))
        qc = _add(_add(_mul(cx, cx), _mul(cy, cy)), _mul(cz, cz))
        qc = _shift(_add(_add(qc, _scale(2.0, _mul(cy, k0))), _mul(k0, k0)), -oo)
        disc = _sub(_mul(qb, qb), _scale(4.0, _mul(qa, qc)))
        if not disc[0] > band:
            flags[s] = WORKSPACE
            continue
        q3 = _div(_scale(2.0, qc), _sub(_sqrt(disc), qb))
        py = _add(k0, _mul(k1, q3))
        ry = _add(cy, py)
        rho_x, rho_z = cx, _add(_mul(sa, ry), _mul(ca, cz))
        mx, mz = _shift(_scale(d3x, q3), o3x), _shift(_scale(d3z, q3), o3z)
        psi3 = _atan2(_sub(_mul(mz, rho_x), _mul(mx, rho_z)), _add(_mul(mx, rho_x), _mul(mz, rho_z)))
        inside = rho_z[0] > band and z0 + R3[2][0] > band
        # limbs 1 and 2 in their sliders' frames
        qs = (z, z)
        ths = (z, z)
        for i in range(2):
            sg = 1.0 if i == 0 else -1.0
            S0, P0, X0, E0 = (BS1, BP1, BAX1, BELL1) if i == 0 else (BS2, BP2, BAX2, BELL2)
            Ri = R1 if i == 0 else R2
            dy = _shift(_scale(sg, _add(py, Ri[1])), -sg * k[S0 + 1] - k[P0 + 1])
            dz = _shift(_add(z, Ri[2]), -k[S0 + 2] - k[P0 + 2])
            inside = inside and z0 + Ri[2][0] > band
            sy, sz, ly, lz = k[X0 + 1], k[X0 + 2], k[E0 + 1], k[E0 + 2]
            sd = _add(_scale(sy, dy), _scale(sz, dz))
            r = _shift(_sub(_mul(sd, sd), _add(_mul(dy, dy), _mul(dz, dz))), ly * ly + lz * lz)
            if not r[0] > band:
                inside = False
                break
            qi = _add(sd, _sqrt(r))
            wy, wz = _sub(dy, _scale(sy, qi)), _sub(dz, _scale(sz, qi))
            th = _atan2(_sub(_scale(ly, wz), _scale(lz, wy)), _add(_scale(ly, wy), _scale(lz, wz)))
            if i == 0:
                qs, ths = (qi, qs[1]), (th, ths[1])
            else:
                qs, ths = (qs[0], qi), (ths[0], th)
        if not inside:
            flags[s] = WORKSPACE
            continue
        q1, q2 = qs
        th1, th2 = ths
        tree = (
            q1, th1, _sub(_neg(a), th1), b, q2, th2, _sub(a, th2), _neg(b), _neg(a), psi3, q3, _sub(b, psi3),
        )  # fmt: skip
        flags[s] = _finish(s, tree, edd[ia, 0], edd[ia, 1], edd[ia, 2], k[BLIMIT], k[BMODE], lo, hi, has_passive,
                           Q, V, A, G, Jinv)  # fmt: skip


def motion_batch(
    eta: Array, eta_dot: Array, eta_ddot: Array, constants: Array, lower: Array, upper: Array, has_passive: bool
) -> tuple[Array, Array, Array, Array, Array, NDArray[np.uint8]]:
    """Tree q, v, a (N, 12) in ``TREE_JOINT_NAMES`` order, G (N, 12, 3), J_d^-1 (N, 3, 3), flags (N,).

    Args:
        eta: (N, 3) poses (read-only C-contiguous float64, as :func:`pru_upr.kinematics.as_batch` gives).
        eta_dot: (N, 3) or (1, 3) rates.
        eta_ddot: (N, 3) or (1, 3) accelerations.
        constants: (N_CONSTANTS,) see the module docstring, or (N_BUILT_CONSTANTS,) for a robot
            with build errors (:func:`built_motion_range`).
        lower: (12,) tree-joint lower limits (-inf where free).
        upper: (12,) upper limits.
        has_passive: Check the passive joints against the limits too.
    """
    n = eta.shape[0]
    Q, V, A = np.empty((n, 12)), np.empty((n, 12)), np.empty((n, 12))
    G, Jinv = np.empty((n, 12, 3)), np.empty((n, 3, 3))
    flags = np.empty(n, dtype=np.uint8)
    kernel = built_motion_range if constants.shape[0] == N_BUILT_CONSTANTS else motion_range
    kernel(0, n, eta, eta_dot, eta_ddot, constants, lower, upper, bool(has_passive), Q, V, A, G, Jinv, flags)
    return Q, V, A, G, Jinv, flags
