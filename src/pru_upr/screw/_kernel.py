"""Compiled (numba) backend of the 2PRU-UPR screw-theory inverse dynamics.

The same method as :mod:`pru_upr.screw.pru_upr`, step for step and with the same names, written
as a scalar kernel per sample so that nothing is allocated and no numpy call is made inside the
loop over samples. The method is described in that module's docstring; the steps here are
(equation numbers are the paper's):

1. Closed-form geometry (eqs. 7-8), as in :mod:`pru_upr.kinematics`: ``p``, ``R = (u, v, w)``,
   the joint centres ``B1, B2, B3, A1, A2, A3``, ``q`` and the unit limb directions ``d_i``.
   The workspace margins (|alpha|, |beta| < pi/2, the radicands ``l_i^2 - z_Ai^2``, the anchor
   heights, the limb-3 direction, the actuator and passive limits) are evaluated on the way;
   a sample that fails one is flagged, never raised on.
2. The 12 joint screws of the limbs in the fixed frame (eq. 13 and its analogues).
3. The limb left inverses from reciprocal wrenches (eq. 19): for each joint a wrench reciprocal
   to the limb's other joints, divided by its reciprocal product with the joint's own screw.
4. ``J_e`` of the conventions (not the paper's eq. 11) referred to O, the joint rates per unit
   eta_dot ``H = L^T J_e^O``, and ``J_d`` = the rows of H for q1, q2, q3 (eqs. 20-22), inverted
   by its adjugate with its Frobenius condition number; then the partial screws per unit
   eta_dot of the bodies (eqs. 26-28).
5. The platform twist and acceleration at O (eqs. 16, 29), the running limb twists, the
   Lie-bracket derivatives of the joint screws and their sums ``S_L`` (eqs. 29-31), and the
   joint accelerations ``L (A_O - S_L)`` (eq. 32).
6. Body twists and accelerations; inertia and gravity wrenches at the centroids, referred to O
   (eqs. 38-41); the load at o'; virtual work ``tau_eta = -sum_b F_b . P_b`` (eqs. 45-46) and
   ``tau = J_d^-T tau_eta`` (eq. 47).

Per-sample arrays are joint- or body-first with the 6 (or 3) components last, the transposes
of the numpy solver's samples-last arrays: ``S[k]`` is the screw of tree joint k, ``L[k]`` its
left-inverse row (Delta applied), ``Pb[b, j]`` body b's partial screw per unit eta_dot_j,
``geo`` the rows B1, B2, B3, A1, A2, A3, p, u, v, w, d1, d2, d3. Bodies are in the numpy
solver's internal order (slider_1, link_1, slider_2, link_2, cylinder_3, platform, piston_3);
the first ``nb`` carry inertia. The work arrays are allocated once per chunk of samples and
passed as arguments; small vectors are tuples. No array is sliced inside the per-sample code,
and the per-sample loop calls no function with many array arguments: in numba every view, and
every array handed to a call that is not inlined, costs a reference-count round trip, which
was most of the time of a kernel this small.

Argument names shared by the compiled functions: ``eta`` (N, 3) poses (z, alpha, beta);
``ed``, ``edd`` (N, 3) or (1, 3) rates and accelerations (one row is broadcast); ``wr`` (N, 6)
or (1, 6) loads (f; m) at o' in the fixed frame, read when ``has_wrench``; ``k``
(N_CONSTANTS,) the constants l1 l2 a1 a2 a3 b3 H, gravity (3), condition-number limit, the
sign of det J_d on the paper's assembly mode;
``mass``, ``com``, ``moments`` (7,), (7, 3), (7, 3) the inertia table in the internal body
order; ``nb`` the number of bodies that carry inertia (6 when piston_3 is massless); ``lo``,
``hi`` (12,) limits of the tree joints, the actuated ones and any passive ones (-inf / inf
where free); ``has_passive`` whether to evaluate the passive joints against them; ``tau``
(N, 3) and ``flags`` (N,) uint8 outputs; ``s`` a sample.

Nothing is raised here. Every sample returns a flag; a flagged sample (a workspace margin, the
condition number near or past the limit, a non-finite result) makes the caller run the numpy
solver on the whole batch, which raises the errors it always raises. The margins are widened by
small bands, so that a pose on an edge, where the last bits of the two backends could disagree,
is always decided by the numpy solver.

Threads: the two compiled entry points, :func:`tau_range` and :func:`inertia_range`, work on
a range of samples and release the GIL (``nogil=True``). :func:`tau_batch` and
:func:`inertia_batch` split a batch of at least ``2 * THREAD_MIN`` samples into one contiguous
chunk per CPU, the calling thread taking the first and a small thread pool the others. This
gives the speed-up of numba's ``parallel=True`` (measured: about 2x on 2 cores at N = 10,000)
without a second compiled copy of each kernel (each ``parallel=True`` driver compiled its own,
as long again cold) and without numba's threading layers, of which ``workqueue`` must not be
entered from two Python threads at once and GNU OpenMP cannot run in a forked child. A forked
child makes its own pool.

Compilation is lazy (on the first call) and cached on disk (``cache=True``); importing
:mod:`pru_upr` or :mod:`pru_upr.screw` imports neither this module nor numba.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pru_upr import topology as T
from pru_upr._jitcache import key_on_sources
from pru_upr.threads import available_cpus, helper_pool

Array = NDArray[np.float64]

#: Flag bits returned per sample.
WORKSPACE = 1  # a workspace margin within its band of zero (or beyond)
SINGULAR = 2  # cond(J_d) above (1 - CONDITION_BAND) times the limit, or det J_d off the paper's sign
NONFINITE = 4  # the result is not finite
#: Workspace margins (m^2 for the radicands, m or rad for the others) up to this are left to numpy.
WORKSPACE_BAND = 1e-12
#: Relative band below the condition-number limit within which numpy decides.
CONDITION_BAND = 1e-4
#: Fewest samples per thread: below 2 * THREAD_MIN samples everything runs on the calling thread.
THREAD_MIN = 256

#: Layout of the constants vector ``k``.
L1, L2, A1, A2, A3, B3, H_TOOL, GX, GY, GZ, LIMIT, MODE = range(12)
N_CONSTANTS = 12
# rows of ``geo``: the point table of pru_upr.topology (B1, B2, B3, A1, A2, A3, p), then the
# platform axes u, v, w and the unit limb directions d1, d2, d3
_B1, _B2, _B3, _A1, _A2, _A3, _P = (
    T.POINT_B1, T.POINT_B2, T.POINT_B3, T.POINT_A1, T.POINT_A2, T.POINT_A3, T.POINT_P,
)  # fmt: skip
_U, _V, _W, _D1, _D2, _D3 = range(7, 13)
_GEO_ROWS = 13
# The index tables of pru_upr.topology, module-level tuples that numba compiles in as constants
# (the on-disk cache is keyed on topology.py too: see the end of this file and pru_upr._jitcache).
# tree index of each revolute joint and the geo row of a point of its axis
_REVOLUTE = T.REVOLUTE_JOINTS
_REVOLUTE_POINT = T.REVOLUTE_POINT
# joints whose reciprocal wrench is a force, and the geo row of the point it passes through
_FORCE_JOINTS = T.FORCE_JOINTS
_FORCE_POINT = T.FORCE_POINT
# body frame origins (internal order): B1, B1, B2, B2, B3, p, A3
_BODY_ORIGIN = T.BODY_ORIGIN

_JIT: dict[str, Any] = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}


# ---------------------------------------------------------------------------------------------
# Small vectors as tuples
# ---------------------------------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _x(a, b):  # pragma: no cover - compiled
    """``a x b`` of two 3-vectors (tuples or arrays), as a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(inline="always", **_JIT)
def _row3(A, r):  # pragma: no cover - compiled
    """Row r of a (., 3) array as a tuple."""
    return (A[r, 0], A[r, 1], A[r, 2])


@njit(inline="always", **_JIT)
def _set3(A, r, c, t):  # pragma: no cover - compiled
    """``A[r, c:c + 3] = t``."""
    A[r, c] = t[0]
    A[r, c + 1] = t[1]
    A[r, c + 2] = t[2]


@njit(inline="always", **_JIT)
def _bracket(a, b):  # pragma: no cover - compiled
    """Lie bracket of twists (eq. 6), 6-tuples: ``[a, b] = (w_a x w_b; w_a x v_b - w_b x v_a)``."""
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
        (a[1] * b[5] - a[2] * b[4]) - (b[1] * a[5] - b[2] * a[4]),
        (a[2] * b[3] - a[0] * b[5]) - (b[2] * a[3] - b[0] * a[5]),
        (a[0] * b[4] - a[1] * b[3]) - (b[0] * a[4] - b[1] * a[3]),
    )


@njit(inline="always", **_JIT)
def _srow(S, r, x):  # pragma: no cover - compiled
    """Row r of a (., 6) array times x, as a 6-tuple."""
    return (S[r, 0] * x, S[r, 1] * x, S[r, 2] * x, S[r, 3] * x, S[r, 4] * x, S[r, 5] * x)


@njit(inline="always", **_JIT)
def _add6(a, b):  # pragma: no cover - compiled
    """``a + b`` of two 6-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])



@njit(inline="always", **_JIT)
def _inertia(Rb, b, moments, x):  # pragma: no cover - compiled
    """``I x`` with ``I = R diag(moments[b]) R^T`` (eq. 38), R = Rb[b] (columns the body axes)."""
    l0 = (Rb[b, 0, 0] * x[0] + Rb[b, 1, 0] * x[1] + Rb[b, 2, 0] * x[2]) * moments[b, 0]
    l1 = (Rb[b, 0, 1] * x[0] + Rb[b, 1, 1] * x[1] + Rb[b, 2, 1] * x[2]) * moments[b, 1]
    l2 = (Rb[b, 0, 2] * x[0] + Rb[b, 1, 2] * x[1] + Rb[b, 2, 2] * x[2]) * moments[b, 2]
    return (
        Rb[b, 0, 0] * l0 + Rb[b, 0, 1] * l1 + Rb[b, 0, 2] * l2,
        Rb[b, 1, 0] * l0 + Rb[b, 1, 1] * l1 + Rb[b, 1, 2] * l2,
        Rb[b, 2, 0] * l0 + Rb[b, 2, 1] * l1 + Rb[b, 2, 2] * l2,
    )


# ---------------------------------------------------------------------------------------------
# Body wrenches (eqs. 38-41) at the centroids, referred to O
# ---------------------------------------------------------------------------------------------
# Internal bodies whose motion has structural zeros at every pose: the sliders
# translate along y (no rotation), and the links of the planar limbs 1 and 2 turn about the x
# axis only, with no x component in their twists and axes x = +-e_x. Their wrenches and partial
# screws are computed without the zero terms, the other terms summed in the general order, so
# that the results are the general formula's to the last bit.
_SLIDER_1, _LINK_1, _SLIDER_2, _LINK_2 = 0, 1, 2, 3


@njit(inline="always", **_JIT)
def _body_wrench(b, Vb, Ab, Rb, c, mass, moments, gx, gy, gz, F):  # pragma: no cover - compiled
    """``F[b] = (m (g - a_c); c x f - I w_dot - w x I w)`` of a body in general motion."""
    omega = (Vb[b, 0], Vb[b, 1], Vb[b, 2])
    omega_dot = (Ab[b, 0], Ab[b, 1], Ab[b, 2])
    cb_ = (c[b, 0], c[b, 1], c[b, 2])
    wc0 = _x(omega, cb_)  # omega x c
    wc1 = _x(omega_dot, cb_)  # omega_dot x c
    v_c = (Vb[b, 3] + wc0[0], Vb[b, 4] + wc0[1], Vb[b, 5] + wc0[2])
    Iw = _inertia(Rb, b, moments, omega)
    Iwd = _inertia(Rb, b, moments, omega_dot)
    wx0 = _x(omega, v_c)  # omega x v_c
    wx1 = _x(omega, Iw)  # omega x I omega
    m = mass[b]
    f = (
        (gx - ((Ab[b, 3] + wc1[0]) + wx0[0])) * m,
        (gy - ((Ab[b, 4] + wc1[1]) + wx0[1])) * m,
        (gz - ((Ab[b, 5] + wc1[2]) + wx0[2])) * m,
    )  # m (g - a_c)
    cf = _x(cb_, f)
    for i in range(3):
        F[b, i] = f[i]
        F[b, 3 + i] = cf[i] - (Iwd[i] + wx1[i])  # c x f - I w_dot - w x I w


@njit(inline="always", **_JIT)
def _slider_wrench(b, Ab, c, mass, gx, gy, gz, F):  # pragma: no cover - compiled
    """:func:`_body_wrench` of a body that does not rotate: ``(m (g - a); c x f)``."""
    m = mass[b]
    f = ((gx - Ab[b, 3]) * m, (gy - Ab[b, 4]) * m, (gz - Ab[b, 5]) * m)
    cf = _x((c[b, 0], c[b, 1], c[b, 2]), f)
    for i in range(3):
        F[b, i] = f[i]
        F[b, 3 + i] = cf[i]


@njit(inline="always", **_JIT)
def _link_wrench(b, Vb, Ab, c, mass, moments, gx, gy, gz, F):  # pragma: no cover - compiled
    """:func:`_body_wrench` of a body turning about x, with axes x = +-e_x and no x velocity.

    With w = (w, 0, 0): w x c = (0, -w c_z, w c_y), I w = (I_xx w, 0, 0), w x I w = 0.
    """
    w, wd = Vb[b, 0], Ab[b, 0]
    c0, c1, c2 = c[b, 0], c[b, 1], c[b, 2]
    vcy, vcz = Vb[b, 4] - w * c2, Vb[b, 5] + w * c1
    m = mass[b]
    f = (
        (gx - Ab[b, 3]) * m,
        (gy - ((Ab[b, 4] - wd * c2) - w * vcz)) * m,
        (gz - ((Ab[b, 5] + wd * c1) + w * vcy)) * m,
    )
    cf = _x((c0, c1, c2), f)
    F[b, 0], F[b, 1], F[b, 2] = f
    F[b, 3] = cf[0] - wd * moments[b, 0]
    F[b, 4] = cf[1]
    F[b, 5] = cf[2]


# ---------------------------------------------------------------------------------------------
# Velocity level: geometry, screws, left inverses, J_d, partial screws (steps 1-4)
# ---------------------------------------------------------------------------------------------
@njit(**_JIT)
def _velocity_level(eta, s, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb):  # pragma: no cover
    """Steps 1-4 for pose ``eta[s]``; returns ``(flag, cond(J_d), cos alpha, sin alpha, tan alpha)``.

    Fills ``geo`` (13, 3), ``S`` and ``L`` (12, 6), ``JeO`` (3, 6), ``H`` (12, 3), ``Jd_inv``
    (3, 3) and ``Pb`` (7, 3, 6); the other arguments are those of the module docstring.
    """
    l1, l2, a1, a2, a3, b3 = k[L1], k[L2], k[A1], k[A2], k[A3], k[B3]
    band = WORKSPACE_BAND
    z, al, be = eta[s, 0], eta[s, 1], eta[s, 2]

    # 1. geometry (eqs. 7-8) with the terms of pru_upr.kinematics, and the workspace margins
    ca, sa, cb, sb = math.cos(al), math.sin(al), math.cos(be), math.sin(be)
    ta = math.tan(al)
    y = z * ta
    ya1, za1 = y + a1 * ca, z - a1 * sa
    ya2, za2 = y - a2 * ca, z + a2 * sa
    r1 = l1 * l1 - za1 * za1
    r2 = l2 * l2 - za2 * za2
    x3 = a3 * cb - b3
    z3 = z / ca - a3 * sb
    za3 = z - a3 * ca * sb
    half_pi = 0.5 * math.pi
    inside = half_pi - abs(al) > band and half_pi - abs(be) > band
    inside = inside and r1 > band and r2 > band and z3 > band
    inside = inside and za1 > band and za2 > band and za3 > band
    if not inside:
        return WORKSPACE, math.inf, ca, sa, ta
    sq1, sq2 = math.sqrt(r1), math.sqrt(r2)
    q1 = ya1 + sq1
    q2 = -ya2 + sq2
    q3 = math.sqrt(x3 * x3 + z3 * z3)
    inside = lo[0] + band < q1 < hi[0] - band and lo[4] + band < q2 < hi[4] - band
    if not (inside and lo[10] + band < q3 < hi[10] - band):
        return WORKSPACE, math.inf, ca, sa, ta
    if has_passive:
        th1 = math.atan2(sq1, za1)
        th2 = math.atan2(sq2, za2)
        psi3 = math.atan2(x3, z3)
        tree = (q1, th1, -al - th1, be, q2, th2, al - th2, -be, -al, psi3, q3, be - psi3)
        for j in range(12):
            if not (lo[j] + band < tree[j] < hi[j] - band):
                return WORKSPACE, math.inf, ca, sa, ta
    p = (0.0, y, z)
    u = (cb, -sa * sb, -ca * sb)
    v = (0.0, ca, -sa)
    w = (sb, sa * cb, ca * cb)
    _set3(geo, _P, 0, p)
    _set3(geo, _U, 0, u)
    _set3(geo, _V, 0, v)
    _set3(geo, _W, 0, w)
    _set3(geo, _B1, 0, (0.0, q1, 0.0))
    _set3(geo, _B2, 0, (0.0, -q2, 0.0))
    _set3(geo, _B3, 0, (b3, 0.0, 0.0))
    for i in range(3):
        geo[_A1, i] = p[i] + a1 * v[i]  # A1 = p + a1 v
        geo[_A2, i] = p[i] - a2 * v[i]  # A2 = p - a2 v
        geo[_A3, i] = p[i] + a3 * u[i]  # A3 = p + a3 u
        geo[_D1, i] = (geo[_A1, i] - geo[_B1, i]) / l1
        geo[_D2, i] = (geo[_A2, i] - geo[_B2, i]) / l2
        geo[_D3, i] = (geo[_A3, i] - geo[_B3, i]) / q3

    # 2. joint screws (eq. 13): e_y, e_x, e_x, v | -e_y, -e_x, -e_x, -v | e_x, v, d3, v
    for kk in range(12):
        for i in range(6):
            S[kk, i] = 0.0
    S[1, 0] = S[2, 0] = S[8, 0] = 1.0
    S[5, 0] = S[6, 0] = -1.0
    for i in range(3):
        S[3, i] = S[9, i] = S[11, i] = v[i]
        S[7, i] = -v[i]
        S[10, 3 + i] = geo[_D3, i]
    S[0, 4] = 1.0
    S[4, 4] = -1.0
    for m in range(9):  # revolute joints (s; r x s)
        kk = _REVOLUTE[m]
        _set3(S, kk, 3, _x(_row3(geo, _REVOLUTE_POINT[m]), (S[kk, 0], S[kk, 1], S[kk, 2])))

    # 3. left inverses (eq. 19): unit couples along their own axes, forces for the other joints
    for kk in range(12):
        for i in range(6):
            L[kk, i] = 0.0
    L[2, 0] = L[8, 0] = 1.0
    L[6, 0] = -1.0
    for i in range(3):
        L[3, i] = L[11, i] = v[i]
        L[7, i] = -v[i]
    d1, d2, d3 = _row3(geo, _D1), _row3(geo, _D2), _row3(geo, _D3)
    e_z = (0.0, 0.0, 1.0)
    for m in range(6):
        kk = _FORCE_JOINTS[m]
        if m == 0:
            force = d1
        elif m == 2:
            force = d2
        elif m == 4:
            force = _x(d3, v)
        elif m == 5:
            force = d3
        else:
            force = e_z
        moment = _x(_row3(geo, _FORCE_POINT[m]), force)
        den = (moment[0] * S[kk, 0] + moment[1] * S[kk, 1] + moment[2] * S[kk, 2]) + (
            force[0] * S[kk, 3] + force[1] * S[kk, 4] + force[2] * S[kk, 5]
        )
        for i in range(3):
            L[kk, i] = moment[i] / den
            L[kk, 3 + i] = force[i] / den
    for i in range(6):  # a couple along an axis measures the sum of that axis's rates
        L[2, i] -= L[1, i]
        L[6, i] -= L[5, i]
        L[11, i] -= L[9, i]

    # 4. J_e (conventions, section 1) referred to O: v_O = v_o + p x omega; H = L^T J_e^O
    for j in range(3):
        for i in range(6):
            JeO[j, i] = 0.0
    JeO[1, 0] = -1.0
    JeO[2, 1] = ca
    JeO[2, 2] = -sa
    JeO[0, 4] = ta
    JeO[1, 4] = z / ca**2
    JeO[0, 5] = 1.0
    for j in range(3):
        pw = _x(p, (JeO[j, 0], JeO[j, 1], JeO[j, 2]))
        for i in range(3):
            JeO[j, 3 + i] += pw[i]
    # JeO's angular parts are (0, 0, 0), (-1, 0, 0), (0, ca, -sa): the zero terms are left out,
    # the others summed in the same order (the same sums to the last bit)
    for kk in range(12):
        lin = L[kk, 3] * JeO[0, 3] + L[kk, 4] * JeO[0, 4] + L[kk, 5] * JeO[0, 5]
        H[kk, 0] = lin
        H[kk, 1] = ((L[kk, 0] * JeO[1, 0] + L[kk, 3] * JeO[1, 3]) + L[kk, 4] * JeO[1, 4]) + L[kk, 5] * JeO[1, 5]
        H[kk, 2] = (
            (((L[kk, 1] * JeO[2, 1] + L[kk, 2] * JeO[2, 2]) + L[kk, 3] * JeO[2, 3]) + L[kk, 4] * JeO[2, 4])
            + L[kk, 5] * JeO[2, 5]
        )  # fmt: skip
    # J_d (eqs. 20-22): rows of H for q1, q2, q3; inverse by the adjugate
    r0, rr1, rr2 = _row3(H, 0), _row3(H, 4), _row3(H, 10)
    C0, C1, C2 = _x(rr1, rr2), _x(rr2, r0), _x(r0, rr1)
    det = r0[0] * C0[0] + r0[1] * C0[1] + r0[2] * C0[2]
    fro_m = 0.0
    fro_i = 0.0
    for a in range(3):
        Jd_inv[a, 0] = C0[a] / det
        Jd_inv[a, 1] = C1[a] / det
        Jd_inv[a, 2] = C2[a] / det
        fro_m += r0[a] * r0[a] + rr1[a] * rr1[a] + rr2[a] * rr2[a]
        fro_i += Jd_inv[a, 0] ** 2 + Jd_inv[a, 1] ** 2 + Jd_inv[a, 2] ** 2
    cond = math.sqrt(fro_m * fro_i)  # the Frobenius one of pru_upr.kinematics.inverse_and_condition
    if not (cond <= k[LIMIT] * (1.0 - CONDITION_BAND)) or not (det * k[MODE] > 0.0):
        return SINGULAR, cond, ca, sa, ta

    # partial screws per unit eta_dot (eqs. 26-28): each limb body moves with the joints
    # before it in its limb, the platform with J_e
    for j in range(3):
        for i in range(6):
            Pb[0, j, i] = S[0, i] * H[0, j]
            Pb[1, j, i] = S[1, i] * H[1, j] + Pb[0, j, i]  # link_1 = slider_1 + link_1_joint
            Pb[2, j, i] = S[4, i] * H[4, j]
            Pb[3, j, i] = S[5, i] * H[5, j] + Pb[2, j, i]  # link_2 = slider_2 + link_2_joint
            Pb[4, j, i] = S[9, i] * H[9, j] + S[8, i] * H[8, j]  # cylinder_3 = u_3a + u_3b
            Pb[6, j, i] = S[10, i] * H[10, j] + Pb[4, j, i]  # piston_3 = cylinder_3 + piston_3_joint
            Pb[5, j, i] = JeO[j, i]
    return 0, cond, ca, sa, ta


@njit(**_JIT)
def _body_frames(com, geo, Rb, c):  # pragma: no cover - compiled
    """Body axes ``Rb[b]`` (columns x, y, z) and centroids ``c[b]``, internal order.

    Frames of the conventions, section 3 (as in the numpy solver's ``_body_frames``): slider_1
    the fixed axes at B1; link_1 x = e_x, z = d1; slider_2 the fixed axes turned by pi about z
    at B2; link_2 x = -e_x, z = d2; cylinder_3 at B3 and piston_3 at A3 with z = d3, y = v;
    the platform at o with u, v, w. In every frame y = z x x, written out.
    """
    for b in range(7):
        for i in range(3):
            for j in range(3):
                Rb[b, i, j] = 0.0
    v, d1, d2, d3 = _row3(geo, _V), _row3(geo, _D1), _row3(geo, _D2), _row3(geo, _D3)
    x3 = _x(v, d3)
    Rb[0, 0, 0] = Rb[1, 0, 0] = 1.0
    Rb[2, 0, 0] = Rb[3, 0, 0] = -1.0
    for i in range(3):
        Rb[4, i, 0] = Rb[6, i, 0] = x3[i]
        Rb[5, i, 0] = geo[_U, i]
        Rb[4, i, 1] = Rb[5, i, 1] = Rb[6, i, 1] = v[i]
        Rb[1, i, 2] = d1[i]
        Rb[3, i, 2] = d2[i]
        Rb[4, i, 2] = Rb[6, i, 2] = d3[i]
        Rb[5, i, 2] = geo[_W, i]
    Rb[0, 1, 1] = 1.0
    Rb[1, 1, 1], Rb[1, 2, 1] = d1[2], -d1[1]
    Rb[2, 1, 1] = -1.0
    Rb[3, 1, 1], Rb[3, 2, 1] = -d2[2], d2[1]
    Rb[0, 2, 2] = Rb[2, 2, 2] = 1.0
    for b in range(7):  # centroid = origin + Rb com
        o = _BODY_ORIGIN[b]
        for i in range(3):
            c[b, i] = geo[o, i] + (Rb[b, i, 0] * com[b, 0] + Rb[b, i, 1] * com[b, 1] + Rb[b, i, 2] * com[b, 2])


# ---------------------------------------------------------------------------------------------
# Acceleration level and virtual work (steps 5-6)
# ---------------------------------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _tau_eta(
    z, zd, ad, bd, zdd, add, bdd, wr, iw, has_wrench, ca, sa, ta, k, mass, com, moments, nb,
    geo, S, L, H, Pb, Rb, c, rates, accs, work,
):  # pragma: no cover - compiled  # fmt: skip
    """Steps 5-6 at one pose after :func:`_velocity_level`: the generalized force tau_eta (eq. 46).

    ``z`` is the pose's height, ``zd, ad, bd`` its rates, ``zdd, add, bdd`` its accelerations,
    ``wr[iw]`` the load at o' (read when ``has_wrench``) and ``ca, sa, ta`` what
    :func:`_velocity_level` returned. Fills the joint rates ``rates`` and accelerations
    ``accs`` (12,) (eqs. 19, 32), the body frames ``Rb``, ``c`` and the body wrenches ``F``, and
    returns ``(tau_eta_z, tau_eta_alpha, tau_eta_beta)``. Inlined into its callers, so that
    its many array arguments cost nothing. ``work`` is the tuple (Vb, Ab, F) of
    :func:`work_arrays` (a call site takes at most 30 arguments, or numba cannot inline it).
    """
    Vb, Ab, F = work
    p = _row3(geo, _P)

    # joint rates (eq. 19)
    for kk in range(12):
        rates[kk] = H[kk, 0] * zd + H[kk, 1] * ad + H[kk, 2] * bd
    # platform twist and acceleration at o (J_e and its rate), then at O:
    # V_O = (w; v_o + p x w) (eq. 16), A_O = (w_dot; a_o + p x w_dot + v_o x w) (eq. 29)
    sec2 = 1.0 / ca**2
    w = (-ad, ca * bd, -sa * bd)
    v_o = (0.0, ta * zd + z / ca**2 * ad, zd)
    w_dot = (-add, ca * bdd + (-sa * ad) * bd, -sa * bdd + (-ca * ad) * bd)
    a_o = (
        0.0,
        (ta * zdd + z / ca**2 * add) + (sec2 * ad * zd + (zd * sec2 + 2.0 * z * ta * sec2 * ad) * ad),
        zdd,
    )
    pwd, vw, pw = _x(p, w_dot), _x(v_o, w), _x(p, w)
    A_O = (
        w_dot[0], w_dot[1], w_dot[2],
        a_o[0] + (pwd[0] + vw[0]), a_o[1] + (pwd[1] + vw[1]), a_o[2] + (pwd[2] + vw[2]),
    )  # fmt: skip
    V_O = (w[0], w[1], w[2], v_o[0] + pw[0], v_o[1] + pw[1], v_o[2] + pw[2])

    # running twists along each limb after its joints 1-3 (eqs. 15-17), the Lie-bracket terms
    # [V_{k-1}, S_k theta_dot_k] (eqs. 29-31), S_L and the joint accelerations (eq. 32); then the
    # body motion, internal order (eq. 29), referred to O. Six-vectors are tuples here.
    for limb in range(3):
        k0 = 4 * limb
        s0 = _srow(S, k0, rates[k0])
        s1 = _srow(S, k0 + 1, rates[k0 + 1])
        s2 = _srow(S, k0 + 2, rates[k0 + 2])
        s3 = _srow(S, k0 + 3, rates[k0 + 3])
        V1 = _add6(s0, s1)
        V2 = _add6(V1, s2)
        B0 = _bracket(s0, s1)
        B1 = _bracket(V1, s2)
        B2 = _bracket(V2, s3)
        dA = (
            A_O[0] - (B0[0] + B1[0] + B2[0]), A_O[1] - (B0[1] + B1[1] + B2[1]), A_O[2] - (B0[2] + B1[2] + B2[2]),
            A_O[3] - (B0[3] + B1[3] + B2[3]), A_O[4] - (B0[4] + B1[4] + B2[4]), A_O[5] - (B0[5] + B1[5] + B2[5]),
        )  # fmt: skip
        for m in range(4):
            kk = k0 + m
            accs[kk] = (
                L[kk, 0] * dA[0] + L[kk, 1] * dA[1] + L[kk, 2] * dA[2]
                + L[kk, 3] * dA[3] + L[kk, 4] * dA[4] + L[kk, 5] * dA[5]
            )  # fmt: skip
        if limb == 0:
            for i in range(6):
                a0 = S[0, i] * accs[0]
                Vb[0, i] = s0[i]
                Vb[1, i] = V1[i]
                Ab[0, i] = a0
                Ab[1, i] = S[1, i] * accs[1] + (a0 + B0[i])
        elif limb == 1:
            for i in range(6):
                a2 = S[4, i] * accs[4]
                Vb[2, i] = s0[i]
                Vb[3, i] = V1[i]
                Ab[2, i] = a2
                Ab[3, i] = S[5, i] * accs[5] + (a2 + B0[i])
        else:
            for i in range(6):
                a4 = S[9, i] * accs[9] + (S[8, i] * accs[8] + B0[i])
                Vb[4, i] = V1[i]
                Vb[6, i] = V2[i]
                Ab[4, i] = a4
                Ab[6, i] = S[10, i] * accs[10] + (a4 + B1[i])
    for i in range(6):
        Vb[5, i] = V_O[i]
        Ab[5, i] = A_O[i]

    # wrenches (eqs. 38-41) at the centroids, referred to O
    _body_frames(com, geo, Rb, c)
    gx, gy, gz = k[GX], k[GY], k[GZ]
    for b in range(nb):
        if b == _SLIDER_1 or b == _SLIDER_2:
            _slider_wrench(b, Ab, c, mass, gx, gy, gz, F)
        elif b == _LINK_1 or b == _LINK_2:
            _link_wrench(b, Vb, Ab, c, mass, moments, gx, gy, gz, F)
        else:
            _body_wrench(b, Vb, Ab, Rb, c, mass, moments, gx, gy, gz, F)
    if has_wrench:  # the load at o' = p + H w acts on the platform (internal body 5)
        tool = (p[0] + k[H_TOOL] * geo[_W, 0], p[1] + k[H_TOOL] * geo[_W, 1], p[2] + k[H_TOOL] * geo[_W, 2])
        tf = _x(tool, (wr[iw, 0], wr[iw, 1], wr[iw, 2]))
        for i in range(3):
            F[5, i] += wr[iw, i]
            F[5, 3 + i] += wr[iw, 3 + i] + tf[i]

    # virtual work (eqs. 45-47): tau_eta = -sum_b F_b . P_b, tau = J_d^-T tau_eta
    # (the sliders' and links' structural zeros left out, the other terms summed in the same order)
    te0 = te1 = te2 = 0.0
    for b in range(nb):
        if b == _SLIDER_1 or b == _SLIDER_2:  # P_b = (0, 0, 0; 0, P_y, 0)
            te0 += F[b, 1] * Pb[b, 0, 4]
            te1 += F[b, 1] * Pb[b, 1, 4]
            te2 += F[b, 1] * Pb[b, 2, 4]
        elif b == _LINK_1 or b == _LINK_2:  # P_b = (P_wx, 0, 0; 0, P_y, P_z)
            te0 = ((te0 + F[b, 3] * Pb[b, 0, 0]) + F[b, 1] * Pb[b, 0, 4]) + F[b, 2] * Pb[b, 0, 5]
            te1 = ((te1 + F[b, 3] * Pb[b, 1, 0]) + F[b, 1] * Pb[b, 1, 4]) + F[b, 2] * Pb[b, 1, 5]
            te2 = ((te2 + F[b, 3] * Pb[b, 2, 0]) + F[b, 1] * Pb[b, 2, 4]) + F[b, 2] * Pb[b, 2, 5]
        else:
            for i in range(3):
                te0 += F[b, 3 + i] * Pb[b, 0, i] + F[b, i] * Pb[b, 0, 3 + i]
                te1 += F[b, 3 + i] * Pb[b, 1, i] + F[b, i] * Pb[b, 1, 3 + i]
                te2 += F[b, 3 + i] * Pb[b, 2, i] + F[b, i] * Pb[b, 2, 3 + i]
    te0, te1, te2 = -te0, -te1, -te2
    return te0, te1, te2


@njit(**_JIT)
def work_arrays():  # pragma: no cover - compiled
    """The work arrays of one pose, allocated once per range of samples (every compiled caller's).

    ``(geo, S, L, JeO, H, Jd_inv, Pb, Rb, c, rates, accs, work)`` with ``work`` = (Vb, Ab, F) the
    body twists, accelerations and wrenches of :func:`_tau_eta`.
    """
    geo = np.zeros((_GEO_ROWS, 3))
    S = np.zeros((12, 6))  # joint screws
    L = np.zeros((12, 6))  # left-inverse rows, Delta applied
    JeO = np.zeros((3, 6))  # row j: platform twist at O per unit eta_dot_j
    H = np.zeros((12, 3))  # joint rates per unit eta_dot
    Jd_inv = np.zeros((3, 3))
    Pb = np.zeros((7, 3, 6))  # partial screws per unit eta_dot, at O
    Rb = np.zeros((7, 3, 3))  # body axes as columns
    c = np.zeros((7, 3))  # centroids
    rates = np.zeros(12)
    accs = np.zeros(12)
    work = (np.zeros((7, 6)), np.zeros((7, 6)), np.zeros((7, 6)))  # Vb, Ab, F
    return geo, S, L, JeO, H, Jd_inv, Pb, Rb, c, rates, accs, work


@njit(inline="always", **_JIT)
def actuated_q(geo):  # pragma: no cover - compiled
    """Actuated coordinates of the pose in ``geo``: slider 1, slider 2, |A3 - B3| (3-tuple)."""
    dx, dy, dz = geo[_A3, 0] - geo[_B3, 0], geo[_A3, 1] - geo[_B3, 1], geo[_A3, 2] - geo[_B3, 2]
    return geo[_B1, 1], -geo[_B2, 1], math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(**_JIT)
def tau_range(
    start, stop, eta, ed, edd, wr, has_wrench, k, mass, com, moments, nb, lo, hi, has_passive, tau, flags, record,
    motion,
):  # pragma: no cover - compiled
    """Actuator forces of samples start .. stop - 1 into ``tau``, their flags into ``flags``.

    With ``record``, ``motion`` (N, 9) gets each accepted sample's actuator motion q, q_dot,
    q_ddot: the geometry's slider positions and |A3 - B3|, and the actuated joints' rates and
    accelerations (eqs. 19, 32). The work arrays are allocated once per call. Arguments: see
    the module docstring.
    """
    geo, S, L, JeO, H, Jd_inv, Pb, Rb, c, rates, accs, work = work_arrays()
    one_ed, one_edd, one_wr = ed.shape[0] == 1, edd.shape[0] == 1, wr.shape[0] == 1
    for s in range(start, stop):
        ie = 0 if one_ed else s  # rows of ed, edd and wr to read
        ia = 0 if one_edd else s
        iw = 0 if one_wr else s
        flag, _, ca, sa, ta = _velocity_level(eta, s, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb)
        if flag != 0:
            tau[s, 0] = tau[s, 1] = tau[s, 2] = math.nan
            flags[s] = flag
            continue
        te0, te1, te2 = _tau_eta(
            eta[s, 0], ed[ie, 0], ed[ie, 1], ed[ie, 2], edd[ia, 0], edd[ia, 1], edd[ia, 2], wr, iw, has_wrench,
            ca, sa, ta, k, mass, com, moments, nb, geo, S, L, H, Pb, Rb, c, rates, accs, work,
        )  # fmt: skip
        for i in range(3):
            tau[s, i] = Jd_inv[0, i] * te0 + Jd_inv[1, i] * te1 + Jd_inv[2, i] * te2
        finite = math.isfinite(tau[s, 0]) and math.isfinite(tau[s, 1]) and math.isfinite(tau[s, 2])
        flags[s] = 0 if finite else NONFINITE
        if record:
            motion[s, 0], motion[s, 1], motion[s, 2] = actuated_q(geo)
            motion[s, 3], motion[s, 4], motion[s, 5] = rates[0], rates[4], rates[10]
            motion[s, 6], motion[s, 7], motion[s, 8] = accs[0], accs[4], accs[10]


# ---------------------------------------------------------------------------------------------
# Reduced inertia M_eta
# ---------------------------------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _inertia_sample(mass, moments, Pb, Rb, c, M, s):  # pragma: no cover - compiled
    """``M[s] = M_eta`` (eqs. 26-28, 38) from the partial screws and body frames of one pose.

    Called after :func:`_velocity_level` and :func:`_body_frames`; inlined into its callers.
    """
    for j in range(3):
        for kk in range(3):
            M[s, j, kk] = 0.0
    for b in range(7):
        if mass[b] == 0.0 and moments[b, 0] == 0.0 and moments[b, 1] == 0.0 and moments[b, 2] == 0.0:
            continue  # a massless body (piston_3 in the paper set) adds zeros
        if b == _SLIDER_1 or b == _SLIDER_2:  # translation along y only: m P_y P_y^T
            for j in range(3):
                for kk in range(3):
                    M[s, j, kk] += mass[b] * (Pb[b, j, 4] * Pb[b, kk, 4])
            continue
        cb_ = (c[b, 0], c[b, 1], c[b, 2])
        if b == _LINK_1 or b == _LINK_2:  # rotation about x, centroid velocity in the y-z plane
            for j in range(3):
                wj = Pb[b, j, 0]
                vyj, vzj = Pb[b, j, 4] - wj * cb_[2], Pb[b, j, 5] + wj * cb_[1]
                for kk in range(3):
                    wk = Pb[b, kk, 0]
                    vyk, vzk = Pb[b, kk, 4] - wk * cb_[2], Pb[b, kk, 5] + wk * cb_[1]
                    M[s, j, kk] += mass[b] * (vyj * vyk + vzj * vzk) + wj * (wk * moments[b, 0])
            continue
        Om0 = (Pb[b, 0, 0], Pb[b, 0, 1], Pb[b, 0, 2])
        Om1 = (Pb[b, 1, 0], Pb[b, 1, 1], Pb[b, 1, 2])
        Om2 = (Pb[b, 2, 0], Pb[b, 2, 1], Pb[b, 2, 2])
        x0, x1, x2 = _x(Om0, cb_), _x(Om1, cb_), _x(Om2, cb_)
        V0 = (Pb[b, 0, 3] + x0[0], Pb[b, 0, 4] + x0[1], Pb[b, 0, 5] + x0[2])
        V1 = (Pb[b, 1, 3] + x1[0], Pb[b, 1, 4] + x1[1], Pb[b, 1, 5] + x1[2])
        V2 = (Pb[b, 2, 3] + x2[0], Pb[b, 2, 4] + x2[1], Pb[b, 2, 5] + x2[2])
        I0, I1, I2 = _inertia(Rb, b, moments, Om0), _inertia(Rb, b, moments, Om1), _inertia(Rb, b, moments, Om2)
        Om, Vc, IOm = (Om0, Om1, Om2), (V0, V1, V2), (I0, I1, I2)
        for j in range(3):
            for kk in range(3):
                lin = Vc[j][0] * Vc[kk][0] + Vc[j][1] * Vc[kk][1] + Vc[j][2] * Vc[kk][2]
                ang = Om[j][0] * IOm[kk][0] + Om[j][1] * IOm[kk][1] + Om[j][2] * IOm[kk][2]
                M[s, j, kk] += mass[b] * lin + ang


@njit(**_JIT)
def inertia_range(start, stop, eta, k, mass, com, moments, lo, hi, has_passive, M, flags):  # pragma: no cover
    """``M_eta = sum_b m_b V_b^T V_b + Omega_b^T I_b Omega_b`` of samples start .. stop - 1.

    ``Omega_b`` and ``V_b`` are the angular and centroid-velocity parts of body b's partial
    screws per unit eta_dot (eqs. 26-28), summed over all seven bodies as in the numpy solver.
    """
    geo, S, L, JeO, H, Jd_inv, Pb, Rb, c, _, _, _ = work_arrays()
    for s in range(start, stop):
        flag, _, _, _, _ = _velocity_level(eta, s, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb)
        if flag == 0:
            _body_frames(com, geo, Rb, c)
            _inertia_sample(mass, moments, Pb, Rb, c, M, s)
            for j in range(3):
                for kk in range(3):
                    if not math.isfinite(M[s, j, kk]):
                        flag = NONFINITE
        else:
            for j in range(3):
                for kk in range(3):
                    M[s, j, kk] = math.nan
        flags[s] = flag


# ---------------------------------------------------------------------------------------------
# Python entry points (choose the driver, allocate the outputs)
# ---------------------------------------------------------------------------------------------
_NO_WRENCH = np.zeros((1, 6))
_NO_WRENCH.setflags(write=False)
_NO_MOTION = np.zeros((1, 9))  # tau_range's motion output when it records none (writable: one signature)
_threads = available_cpus  # the CPUs and helper threads of pru_upr.threads (no second pool)
_pool = helper_pool


def _chunks(n: int) -> int:
    """Number of chunks (threads) for n samples: 1 below 2 * THREAD_MIN samples."""
    return max(1, min(_threads(), n // THREAD_MIN))


def _run(kernel: Callable[..., None], n: int, *args: object) -> None:
    """``kernel(start, stop, *args)`` over [0, n) in contiguous chunks, one per thread.

    The kernels release the GIL (``nogil=True``); the calling thread runs the first chunk and
    helper threads the others. Each chunk writes its own rows of the outputs.
    """
    if n < 2 * THREAD_MIN:  # one sample or a few: no thread and no affinity query
        kernel(0, n, *args)
        return
    chunks = _chunks(n)
    bounds = [i * n // chunks for i in range(chunks + 1)]
    if chunks == 1:
        kernel(0, n, *args)
        return
    pool = _pool(_threads() - 1)
    futures = [pool.submit(kernel, bounds[i], bounds[i + 1], *args) for i in range(1, chunks)]
    kernel(bounds[0], bounds[1], *args)
    for f in futures:
        f.result()


def _frozen(a: Array) -> Array:
    """``a`` as a read-only C-contiguous float64 array, so that one compiled signature serves all calls."""
    if a.flags.c_contiguous and not a.flags.writeable and a.dtype == np.float64:
        return a
    b = np.array(a, dtype=np.float64, order="C")
    b.setflags(write=False)
    return b


def tau_batch(
    eta: Array,
    eta_dot: Array,
    eta_ddot: Array,
    wrench: Array | None,
    constants: Array,
    mass: Array,
    com: Array,
    moments: Array,
    nb: int,
    lower: Array,
    upper: Array,
    has_passive: bool,
    motion: Array | None = None,
) -> tuple[Array, NDArray[np.uint8]]:
    """Actuator forces (N, 3) (N) and per-sample flags (N,) of N validated samples.

    Args:
        eta: (N, 3) poses (z, alpha, beta), m and rad.
        eta_dot: (N, 3) or (1, 3) rates (one row is broadcast).
        eta_ddot: (N, 3) or (1, 3) accelerations.
        wrench: (N, 6) or (1, 6) loads (f; m) at o', fixed frame (N, N m), or None.
        constants: (N_CONSTANTS,) l1 l2 a1 a2 a3 b3 H (m), gravity (m/s^2), condition limit,
            the paper's sign of det J_d.
        mass: (7,) masses (kg), internal body order.
        com: (7, 3) centroids in the body frames (m).
        moments: (7, 3) principal moments about the centroids (kg m^2).
        nb: Number of bodies that carry inertia (the first nb).
        lower: (12,) lower limits of the tree joints (-inf where free).
        upper: (12,) upper limits (inf where free).
        has_passive: Check the passive joints against lower and upper too.
        motion: Optional (N, 9) C-contiguous array that gets q, q_dot and q_ddot of each
            accepted sample (m, m/s, m/s^2), from the same pass.

    Returns:
        tau, flags; tau is NaN where flags is nonzero.
    """
    n = eta.shape[0]
    tau = np.empty((n, 3))
    flags = np.empty(n, dtype=np.uint8)
    has_wrench = wrench is not None
    record = motion is not None
    _run(
        tau_range, n,
        _frozen(eta), _frozen(eta_dot), _frozen(eta_ddot), _frozen(wrench) if wrench is not None else _NO_WRENCH,
        has_wrench, constants, mass, com, moments, int(nb), lower, upper, bool(has_passive), tau, flags,
        record, motion if motion is not None else _NO_MOTION,
    )  # fmt: skip
    return tau, flags


def inertia_batch(
    eta: Array, constants: Array, mass: Array, com: Array, moments: Array, lower: Array, upper: Array, has_passive: bool
) -> tuple[Array, NDArray[np.uint8]]:
    """Reduced inertia M_eta (N, 3, 3) and per-sample flags (N,) (arguments as :func:`tau_batch`)."""
    n = eta.shape[0]
    M = np.empty((n, 3, 3))
    flags = np.empty(n, dtype=np.uint8)
    _run(inertia_range, n, _frozen(eta), constants, mass, com, moments, lower, upper, bool(has_passive), M, flags)
    return M, flags


# the cached code compiles in topology's index tables: key it on that file too
key_on_sources(globals(), T)


# Public names of the routines and settings the compiled loops of :mod:`pru_upr.screw._forward`
# build on (the same dispatchers: numba inlines or calls them as before).
JIT = _JIT
velocity_level = _velocity_level
tau_eta = _tau_eta
inertia_sample = _inertia_sample
