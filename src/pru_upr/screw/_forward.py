"""Compiled (numba) forward dynamics in eta and the sampled-data control loop of the screw path.

The model is that of :mod:`pru_upr.screw._kernel`, whose scalar routines this module calls
(:func:`~pru_upr.screw._kernel._velocity_level`, :func:`~pru_upr.screw._kernel._tau_eta`,
:func:`~pru_upr.screw._kernel._inertia_sample`): no second copy of the geometry or of the
acceleration level. At a state (eta, eta_dot), one evaluation gives

- ``M = M_eta + J_d^T diag(m_a) J_d`` (the reduced inertia with the drives' reflected armature;
  ``m_a = 0`` without drives), and
- ``b = tau_eta(eta, eta_dot, 0) + J_d^T (friction(q_dot) + m_a J_d_dot eta_dot)``, the forces at
  zero acceleration (gravity, velocity terms, the load wrench, the drives),

so that the plant moves by ``M eta_ddot = J_d^T u - b`` under the force ``u`` (N) the drives
deliver on the linear side: the equation whose inverse is ``Robot.inverse_dynamics(drives=True)``
(``u = J_d^-T (M eta_ddot + b)``). ``J_d_dot eta_dot`` is the actuated joints' acceleration
at zero eta_ddot, which the kernel's acceleration level (eq. 32) already computes.

:func:`run` integrates with RK4 at a fixed step, ``sub`` steps per control sample, the force
held over each sample (zero-order hold). At each sample it records the state, measures q and
q_dot (encoder quantization, noise drawn beforehand), evaluates the controller and saturates
the command. Controllers (``mode``): 0 the forces of ``U[k]`` (a Python callable's, or a
constant), 1 PD on q, 2 feed-forward ``FF[k]`` plus PD on q, 3 computed torque in eta on a
model's parameters (its own constants, inertia and drives), from eta and eta_dot estimated from
the measured q and q_dot by Newton's method on the model's closed-form kinematics.

Nothing is raised here: a flag from the kernel (a workspace margin, cond(J_d) near its limit,
a non-finite value) stops the loop, and the caller reports why from the numpy path, at the
state that was being evaluated (``bad``).

Tuples (numba passes them as structs; the small per-stage routines are inlined, and the model's
acceleration level, :func:`_dynamics_at`, is one compiled function that every caller calls:
numba compiles it once instead of once per call site, which cut the loop's first compile from
182 s to 22 s on a loaded machine (``bench/first_run.py``) for about 4 % of the loop's speed
(``bench/control.py``, CPU time, two interleaved runs each), with the same numbers to the last
bit):

- plant ``P`` and model ``Pm``: ``(k, mass, com, moments, nb, lo, hi, has_passive, wr,
  has_wrench, drv)``, the kernel's arguments plus ``wr`` (1, 6) a constant load at o' and
  ``drv`` (3, 3) rows armature m_a (kg), coulomb (N), viscous (N s/m) per actuator;
- controller ``C``: ``(mode, gains, ref, qref, FF, U, lim)``: ``gains`` (2, 3) kp, kd (N/m, N s/m
  for PD on q; 1/s^2, 1/s for computed torque), ``ref`` (n, 9) eta, eta_dot, eta_ddot of the
  reference at the samples, ``qref`` (n, 6) q and q_dot of the reference, ``FF`` (n, 3),
  ``U`` (n, 3), ``lim`` (2, 3) the largest force the drive delivers when motoring (u q_dot >= 0)
  and when braking (inf: no saturation);
- measurement ``S``: ``(quantum, noise, differencing, rate)``: ``quantum`` (3,) m per encoder
  count (0: none), ``noise`` (n + 1, 6) drawn position and rate noise, ``differencing``
  whether q_dot is the backward difference of the measured q;
- outputs ``O``: ``(X, QQ, QM, EST, UC, UA, SAT, QDD)``: ``X`` (n + 1, 6) true eta and eta_dot
  at the samples, ``QQ`` (n + 1, 6) true q and q_dot, ``QM`` (n + 1, 6) measured, ``EST``
  (n + 1, 6) the computed-torque estimate of eta and eta_dot, ``UC`` (n, 3) the commands,
  ``UA`` (n, 3) the applied forces, ``SAT`` (n, 3) uint8 where saturated, ``QDD`` (n, 3) the
  actuator accelerations at the start of each hold.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pru_upr import topology as _topology
from pru_upr._jitcache import key_on_sources
from pru_upr.screw import _kernel as _kernel_module
from pru_upr.screw._kernel import JIT as _JIT
from pru_upr.screw._kernel import (
    NONFINITE,
    actuated_q,
    work_arrays,
)
from pru_upr.screw._kernel import inertia_sample as _inertia_sample
from pru_upr.screw._kernel import tau_eta as _tau_eta
from pru_upr.screw._kernel import velocity_level as _velocity_level

#: Controller modes of :func:`run`.
EXTERNAL, PD, FF_PD, COMPUTED_TORQUE = 0, 1, 2, 3
#: Newton iterations of the computed-torque pose estimate, and its tolerance on q (m).
FK_ITERATIONS = 8
FK_TOLERANCE = 1e-13
#: Flag of a pose estimate whose Newton iterations did not converge.
NO_ESTIMATE = 8


@njit(**_JIT)
def workspace():  # pragma: no cover - compiled
    """The work arrays of one evaluation: the kernel's (:func:`~pru_upr.screw._kernel.work_arrays`), then M and e1.

    Allocated once per :func:`run` call.
    """
    return work_arrays() + (np.zeros((1, 3, 3)), np.zeros((1, 3)))  # noqa: RUF005 (numba: tuple concatenation)


@njit(inline="always", **_JIT)
def sign_of(x):  # pragma: no cover - compiled
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(inline="always", **_JIT)
def _dynamics(z, al, be, zd, ad, bd, P, W, mb):  # pragma: no cover - compiled
    """M and b of the module docstring at one state into ``mb`` (21,): M (9), b (3), J_d (9).

    Returns the kernel's flag (0 when the state is valid). ``W`` then holds the pose's
    geometry, ``Jd_inv`` and the joint rates (``rates[0], rates[4], rates[10]`` = q_dot).
    """
    k, lo, hi, has_passive = P[0], P[5], P[6], P[7]
    geo, S, L, JeO, H, Jd_inv, Pb, e1 = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[13]
    e1[0, 0], e1[0, 1], e1[0, 2] = z, al, be
    flag, _, ca, sa, ta = _velocity_level(e1, 0, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb)
    if flag != 0:
        return flag
    return _dynamics_at(z, zd, ad, bd, ca, sa, ta, P, W, mb)


@njit(**_JIT)
def _dynamics_at(z, zd, ad, bd, ca, sa, ta, P, W, mb):  # pragma: no cover - compiled
    """:func:`_dynamics` after the velocity level of the pose (in ``W``, with its ``ca, sa, ta``).

    Not inlined: compiled once (with the kernel's inlined ``_tau_eta``) and called by :func:`run`
    (three sites), :func:`accelerations` and :func:`ct_force`.
    """
    k, mass, com, moments, nb, wr, has_wrench, drv = P[0], P[1], P[2], P[3], P[4], P[8], P[9], P[10]
    geo, S, L, H, Pb, Rb, c, rates, accs, work, M = W[0], W[1], W[2], W[4], W[6], W[7], W[8], W[9], W[10], W[11], W[12]
    te0, te1, te2 = _tau_eta(
        z, zd, ad, bd, 0.0, 0.0, 0.0, wr, 0, has_wrench, ca, sa, ta, k, mass, com, moments, nb,
        geo, S, L, H, Pb, Rb, c, rates, accs, work,
    )  # fmt: skip
    _inertia_sample(mass, moments, Pb, Rb, c, M, 0)
    # drives: f_i = friction + m_a J_d_dot eta_dot on actuator i; b = tau_eta + J_d^T f
    f0 = drv[1, 0] * sign_of(rates[0]) + drv[2, 0] * rates[0] + drv[0, 0] * accs[0]
    f1 = drv[1, 1] * sign_of(rates[4]) + drv[2, 1] * rates[4] + drv[0, 1] * accs[4]
    f2 = drv[1, 2] * sign_of(rates[10]) + drv[2, 2] * rates[10] + drv[0, 2] * accs[10]
    mb[9] = te0 + H[0, 0] * f0 + H[4, 0] * f1 + H[10, 0] * f2
    mb[10] = te1 + H[0, 1] * f0 + H[4, 1] * f1 + H[10, 1] * f2
    mb[11] = te2 + H[0, 2] * f0 + H[4, 2] * f1 + H[10, 2] * f2
    m0, m1, m2 = drv[0, 0], drv[0, 1], drv[0, 2]
    for j in range(3):
        mb[12 + j] = H[0, j]
        mb[15 + j] = H[4, j]
        mb[18 + j] = H[10, j]
        for i in range(3):
            mb[3 * j + i] = M[0, j, i] + (m0 * H[0, j] * H[0, i] + m1 * H[4, j] * H[4, i] + m2 * H[10, j] * H[10, i])
    for i in range(12):
        if not math.isfinite(mb[i]):
            return NONFINITE
    return 0


@njit(inline="always", **_JIT)
def _solve(mb, u0, u1, u2):  # pragma: no cover - compiled
    """``M^-1 (J_d^T u - b)`` from ``mb`` (adjugate of the symmetric 3x3 M)."""
    r0 = mb[12] * u0 + mb[15] * u1 + mb[18] * u2 - mb[9]
    r1 = mb[13] * u0 + mb[16] * u1 + mb[19] * u2 - mb[10]
    r2 = mb[14] * u0 + mb[17] * u1 + mb[20] * u2 - mb[11]
    a, b_, c_, d, e, f = mb[0], mb[1], mb[2], mb[4], mb[5], mb[8]
    A = d * f - e * e
    B = c_ * e - b_ * f
    Cc = b_ * e - c_ * d
    D = a * f - c_ * c_
    E = b_ * c_ - a * e
    F = a * d - b_ * b_
    det = a * A + b_ * B + c_ * Cc
    return (A * r0 + B * r1 + Cc * r2) / det, (B * r0 + D * r1 + E * r2) / det, (Cc * r0 + E * r1 + F * r2) / det


@njit(**_JIT)
def accelerations(X, U, P, out, flags):  # pragma: no cover - compiled
    """eta_ddot (N, 3) of N states ``X`` (N, 6) under forces ``U`` (N, 3) into ``out``; flags (N,)."""
    W = workspace()
    mb = np.zeros(21)
    k, lo, hi, has_passive = P[0], P[5], P[6], P[7]
    geo, S, L, JeO, H, Jd_inv, Pb, e1 = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[13]
    for s in range(X.shape[0]):  # _dynamics written out, as in run's stage evaluation
        e1[0, 0], e1[0, 1], e1[0, 2] = X[s, 0], X[s, 1], X[s, 2]
        flag, _, ca, sa, ta = _velocity_level(e1, 0, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb)
        flag_at = _dynamics_at(X[s, 0], X[s, 3], X[s, 4], X[s, 5], ca, sa, ta, P, W, mb)
        if flag == 0:
            flag = flag_at
        if flag == 0:
            a0, a1, a2 = _solve(mb, U[s, 0], U[s, 1], U[s, 2])
            out[s, 0], out[s, 1], out[s, 2] = a0, a1, a2
            if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
                flag = NONFINITE
        else:
            out[s, 0] = out[s, 1] = out[s, 2] = math.nan
        flags[s] = flag


@njit(inline="always", **_JIT)
def _estimate(q0, q1, q2, qd0, qd1, qd2, e, Pm, W):  # pragma: no cover - compiled
    """Pose and rates from measured q, q_dot on the model (Newton from ``e`` (6,), updated in place).

    Returns ``(flag, cos alpha, sin alpha, tan alpha)`` of the kernel's velocity level at the
    accepted pose, which ``W`` then holds, so that :func:`_dynamics_at` can go on from it.
    """
    k, lo, hi, has_passive = Pm[0], Pm[5], Pm[6], Pm[7]
    geo, S, L, JeO, H, Jd_inv, Pb, e1 = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[13]
    ca = sa = ta = 0.0
    for it in range(FK_ITERATIONS + 1):
        e1[0, 0], e1[0, 1], e1[0, 2] = e[0], e[1], e[2]
        flag, _, ca, sa, ta = _velocity_level(e1, 0, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb)
        if flag != 0:
            return flag, ca, sa, ta
        p0, p1, p2 = actuated_q(W[0])
        r0, r1, r2 = q0 - p0, q1 - p1, q2 - p2
        if max(abs(r0), abs(r1), abs(r2)) <= FK_TOLERANCE:
            break
        if it == FK_ITERATIONS:
            return NO_ESTIMATE, ca, sa, ta
        for i in range(3):
            e[i] += Jd_inv[i, 0] * r0 + Jd_inv[i, 1] * r1 + Jd_inv[i, 2] * r2
    for i in range(3):
        e[3 + i] = Jd_inv[i, 0] * qd0 + Jd_inv[i, 1] * qd1 + Jd_inv[i, 2] * qd2
    return 0, ca, sa, ta


@njit(inline="always", **_JIT)
def clip_force(u, qd, motoring, braking):  # pragma: no cover - compiled
    """``u`` clipped to the force the drive delivers (motoring when u q_dot >= 0), and 1 if it was."""
    top = motoring if u * qd >= 0.0 else braking
    if u > top:
        return top, 1
    if u < -top:
        return -top, 1
    return u, 0


@njit(inline="always", **_JIT)
def _ct_law(qm0, qm1, qm2, qdm0, qdm1, qdm2, est, ref, kk, gains, Pm, W, mb):  # pragma: no cover - compiled
    """Computed torque at sample kk: ``(flag, u, v)`` with ``u = J_d^-T (M v + b)`` on the model.

    ``v = eta_ddot_ref + kd (eta_dot_ref - eta_dot) + kp (eta_ref - eta)`` on the estimate
    ``est`` (6,) of eta and eta_dot from the measured q, q_dot (updated in place). The model's
    M and b are evaluated at the estimate from the Newton iteration's last velocity level.
    """
    flag, ca, sa, ta = _estimate(qm0, qm1, qm2, qdm0, qdm1, qdm2, est, Pm, W)
    if flag == 0:
        flag = _dynamics_at(est[0], est[3], est[4], est[5], ca, sa, ta, Pm, W, mb)
    if flag != 0:
        return flag, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan
    v0 = ref[kk, 6] + gains[1, 0] * (ref[kk, 3] - est[3]) + gains[0, 0] * (ref[kk, 0] - est[0])
    v1 = ref[kk, 7] + gains[1, 1] * (ref[kk, 4] - est[4]) + gains[0, 1] * (ref[kk, 1] - est[1])
    v2 = ref[kk, 8] + gains[1, 2] * (ref[kk, 5] - est[5]) + gains[0, 2] * (ref[kk, 2] - est[2])
    g0 = mb[0] * v0 + mb[1] * v1 + mb[2] * v2 + mb[9]
    g1 = mb[3] * v0 + mb[4] * v1 + mb[5] * v2 + mb[10]
    g2 = mb[6] * v0 + mb[7] * v1 + mb[8] * v2 + mb[11]
    Ji = W[5]
    u0 = Ji[0, 0] * g0 + Ji[1, 0] * g1 + Ji[2, 0] * g2
    u1 = Ji[0, 1] * g0 + Ji[1, 1] * g1 + Ji[2, 1] * g2
    u2 = Ji[0, 2] * g0 + Ji[1, 2] * g1 + Ji[2, 2] * g2
    return 0, u0, u1, u2, v0, v1, v2


@njit(inline="always", **_JIT)
def _predict(est, v0, v1, v2, rate):  # pragma: no cover - compiled
    """The next sample's Newton start: ``eta + eta_dot / rate + v / (2 rate^2)``, v the commanded eta_ddot."""
    h = 1.0 / rate
    est[0] += h * (est[3] + 0.5 * h * v0)
    est[1] += h * (est[4] + 0.5 * h * v1)
    est[2] += h * (est[5] + 0.5 * h * v2)


@njit(**_JIT)
def ct_force(qm, est, ref, kk, gains, Pm, rate, out):  # pragma: no cover - compiled
    """The computed-torque force of sample kk into ``out`` (3,); returns the flag.

    ``qm`` (6,) the measured q, q_dot. ``est`` is left at the next sample's Newton start
    (:func:`_predict`). For loops run outside :func:`run` (the Pinocchio plant).
    """
    W = workspace()
    mb = np.zeros(21)
    flag, u0, u1, u2, v0, v1, v2 = _ct_law(qm[0], qm[1], qm[2], qm[3], qm[4], qm[5], est, ref, kk, gains, Pm, W, mb)
    out[0], out[1], out[2] = u0, u1, u2
    if flag == 0:
        _predict(est, v0, v1, v2, rate)
    return flag


@njit(**_JIT)
def run(k0, k1, sub, dt, x, head, est, P, Pm, C, Sm, O, bad):  # pragma: no cover - compiled
    """Control samples k0 .. k1 - 1 from the state ``x`` (6,), updated in place.

    ``head`` (21,) holds M, b, J_d at the current sample's state (the first RK4 stage), filled
    here when ``k0 == 0`` and at the end of every sample, so that a Python controller can be
    called between two calls. ``est`` (6,) is the computed-torque estimate of eta, eta_dot.
    Returns ``(k, flag)``: the sample reached and 0, or the sample whose hold failed and the
    kernel's flag, with the state that failed in ``bad`` (6,).

    Each RK4 step evaluates the plant four times, at the stages x2, x3, x4 and at the new state
    (which is the first stage of the next step): one evaluation site in the loop; the model's
    acceleration level there, at the first sample and in the computed-torque law is the one
    compiled :func:`_dynamics_at`.
    """
    mode, gains, ref, qref, FF, U, lim = C
    quantum, noise, differencing, rate = Sm
    X, QQ, QM, EST, UC, UA, SAT, QDD = O
    W = workspace()
    mb = np.zeros(21)
    if k0 == 0:
        flag = _dynamics(x[0], x[1], x[2], x[3], x[4], x[5], P, W, head)
        if flag != 0:
            for i in range(6):
                bad[i] = x[i]
            return 0, flag
        _record(0, x, W, quantum, noise, differencing, X, QQ, QM, EST, rate)
    xs = np.zeros(6)  # the stage state being evaluated
    acc = np.zeros((4, 3))  # eta_ddot of the four stages
    # the plant's velocity-level arrays, taken out of P and W once (see the stage evaluation)
    k, lo, hi, has_passive = P[0], P[5], P[6], P[7]
    geo, S, L, JeO, H, Jd_inv, Pb, e1 = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[13]
    vel = np.zeros((4, 3))  # eta_dot of the four stages
    for kk in range(k0, k1):
        # the controller, on the measured q, q_dot of sample kk
        qm0, qm1, qm2, qdm0, qdm1, qdm2 = QM[kk, 0], QM[kk, 1], QM[kk, 2], QM[kk, 3], QM[kk, 4], QM[kk, 5]
        if mode == EXTERNAL:
            u0, u1, u2 = U[kk, 0], U[kk, 1], U[kk, 2]
        elif mode == COMPUTED_TORQUE:
            flag, u0, u1, u2, v0, v1, v2 = _ct_law(qm0, qm1, qm2, qdm0, qdm1, qdm2, est, ref, kk, gains, Pm, W, mb)
            if flag != 0:
                for i in range(6):
                    bad[i] = est[i]
                return kk, flag
            for i in range(6):
                EST[kk, i] = est[i]
            _predict(est, v0, v1, v2, rate)  # the next sample's Newton start
        else:
            u0, u1, u2 = pd_law(kk, QM, gains, qref)
            if mode == FF_PD:
                u0 += FF[kk, 0]
                u1 += FF[kk, 1]
                u2 += FF[kk, 2]
        UC[kk, 0], UC[kk, 1], UC[kk, 2] = u0, u1, u2
        # saturation: the force the drive delivers at the true rate (motoring or braking)
        u0, s0 = clip_force(u0, QQ[kk, 3], lim[0, 0], lim[1, 0])
        u1, s1 = clip_force(u1, QQ[kk, 4], lim[0, 1], lim[1, 1])
        u2, s2 = clip_force(u2, QQ[kk, 5], lim[0, 2], lim[1, 2])
        UA[kk, 0], UA[kk, 1], UA[kk, 2] = u0, u1, u2
        SAT[kk, 0], SAT[kk, 1], SAT[kk, 2] = s0, s1, s2
        # RK4, sub steps with the force held; stage 1 of the first step is ``head``
        for i in range(21):
            mb[i] = head[i]
        for step in range(sub):
            a0, a1, a2 = _solve(mb, u0, u1, u2)
            acc[0, 0], acc[0, 1], acc[0, 2] = a0, a1, a2
            vel[0, 0], vel[0, 1], vel[0, 2] = x[3], x[4], x[5]
            if step == 0:  # q_ddot = J_d eta_ddot + J_d_dot eta_dot at the start of the hold
                QDD[kk, 0] = mb[12] * a0 + mb[13] * a1 + mb[14] * a2
                QDD[kk, 1] = mb[15] * a0 + mb[16] * a1 + mb[17] * a2
                QDD[kk, 2] = mb[18] * a0 + mb[19] * a1 + mb[20] * a2
            for stage in range(1, 5):
                if stage < 4:  # x + h k_{stage}, h = dt/2, dt/2, dt
                    h = dt if stage == 3 else 0.5 * dt
                    for i in range(3):
                        xs[i] = x[i] + h * vel[stage - 1, i]
                        xs[3 + i] = x[3 + i] + h * acc[stage - 1, i]
                else:  # the new state
                    h6 = dt / 6.0
                    for i in range(3):
                        xs[i] = x[i] + h6 * (vel[0, i] + 2.0 * vel[1, i] + 2.0 * vel[2, i] + vel[3, i])
                        xs[3 + i] = x[3 + i] + h6 * (acc[0, i] + 2.0 * acc[1, i] + 2.0 * acc[2, i] + acc[3, i])
                    for i in range(6):
                        x[i] = xs[i]
                # _dynamics written out: the pose's velocity level, then M and b evaluated even
                # when the pose was refused (on its partly filled arrays, and then discarded).
                # Without the branch around the second part and with the arrays taken out of the
                # tuples before the loop, numba's code for one evaluation is about 17 % faster
                # (1.06 against 1.27 us, measured); the numbers are the same.
                e1[0, 0], e1[0, 1], e1[0, 2] = xs[0], xs[1], xs[2]
                flag, _, ca, sa, ta = _velocity_level(e1, 0, k, lo, hi, has_passive, geo, S, L, JeO, H, Jd_inv, Pb)
                flag_at = _dynamics_at(xs[0], xs[3], xs[4], xs[5], ca, sa, ta, P, W, mb)
                if flag == 0:
                    flag = flag_at
                if flag != 0:
                    for i in range(6):
                        bad[i] = xs[i]
                    return kk, flag
                if stage < 4:
                    a0, a1, a2 = _solve(mb, u0, u1, u2)
                    if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
                        for i in range(6):
                            bad[i] = xs[i]
                        return kk, NONFINITE
                    acc[stage, 0], acc[stage, 1], acc[stage, 2] = a0, a1, a2
                    vel[stage, 0], vel[stage, 1], vel[stage, 2] = xs[3], xs[4], xs[5]
        # the next sample: mb holds the evaluation at its state, its first RK4 stage
        for i in range(21):
            head[i] = mb[i]
        _record(kk + 1, x, W, quantum, noise, differencing, X, QQ, QM, EST, rate)
    return k1, 0


@njit(inline="always", **_JIT)
def _record(kk, x, W, quantum, noise, differencing, X, QQ, QM, EST, rate):  # pragma: no cover - compiled
    """State, true and measured q, q_dot of sample kk (``W`` holds the evaluation at ``x``)."""
    rates = W[9]
    q = actuated_q(W[0])
    qd = (rates[0], rates[4], rates[10])
    for i in range(6):
        X[kk, i] = x[i]
        EST[kk, i] = math.nan
    for i in range(3):
        QQ[kk, i] = q[i]
        QQ[kk, 3 + i] = qd[i]
        QM[kk, i], QM[kk, 3 + i] = read_encoder(kk, i, q[i], qd[i], noise, quantum, differencing, rate, QM)


@njit(inline="always", **_JIT)
def read_encoder(kk, i, q, qd, noise, quantum, differencing, rate, QM):  # pragma: no cover - compiled
    """What actuator i's encoder gives at sample kk for the true q, q_dot: ``(q_m, q_dot_m)``.

    ``q_m = q + noise[kk, i]``, rounded to whole ``quantum[i]`` (m per count) where that is
    positive; ``q_dot_m`` the backward difference of the measured q (from ``QM[kk - 1]``) when
    ``differencing`` and kk > 0, else ``q_dot + noise[kk, 3 + i]``.
    """
    qm = q + noise[kk, i]
    if quantum[i] > 0.0:
        qm = math.floor(qm / quantum[i] + 0.5) * quantum[i]
    if differencing and kk > 0:
        return qm, (qm - QM[kk - 1, i]) * rate
    return qm, qd + noise[kk, 3 + i]


@njit(inline="always", **_JIT)
def pd_law(kk, QM, gains, qref):  # pragma: no cover - compiled
    """``kp (q_ref - q_m) + kd (q_dot_ref - q_dot_m)`` at sample kk, per actuator (3-tuple)."""
    return (
        gains[0, 0] * (qref[kk, 0] - QM[kk, 0]) + gains[1, 0] * (qref[kk, 3] - QM[kk, 3]),
        gains[0, 1] * (qref[kk, 1] - QM[kk, 1]) + gains[1, 1] * (qref[kk, 4] - QM[kk, 4]),
        gains[0, 2] * (qref[kk, 2] - QM[kk, 2]) + gains[1, 2] * (qref[kk, 5] - QM[kk, 5]),
    )


# the cached code inlines the kernel (and its topology tables): key it on those files too
key_on_sources(globals(), _kernel_module, _topology)
