"""Small compiled (numba) helpers for RK4 loops driven from Python (the Pinocchio plant).

On this machine one numpy operation on a 24-vector costs about 1-3 us of overhead, which made
the arithmetic of an RK4 step cost more than its four ``constraintDynamics`` solves; these
helpers do each stage's arithmetic in one call.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

_JIT: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def stage(x, v, a, h, out):  # pragma: no cover - compiled
    """``out = x + h (v; a)``: the state (q; v) of an RK4 stage, ``v`` and ``a`` the previous stage's."""
    n = a.shape[0]
    for i in range(n):
        out[i] = x[i] + h * v[i]
        out[n + i] = x[n + i] + h * a[i]


@njit(**_JIT)
def finish(x, x2, x3, x4, a1, a2, a3, a4, dt):  # pragma: no cover - compiled
    """``x += dt / 6 (k1 + 2 k2 + 2 k3 + k4)`` with ``k_i = (v_i; a_i)``, v_i the stages' velocities."""
    n = a1.shape[0]
    h6 = dt / 6.0
    for i in range(n):
        x[i] += h6 * (x[n + i] + 2.0 * (x2[n + i] + x3[n + i]) + x4[n + i])
        x[n + i] += h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])


@njit(**_JIT)
def saturate(u, qd, lim, applied, sat):  # pragma: no cover - compiled
    """``applied`` = u clipped to the drive's force (motoring when u q_dot >= 0, else braking); ``sat`` where."""
    for i in range(u.shape[0]):
        top = lim[0, i] if u[i] * qd[i] >= 0.0 else lim[1, i]
        applied[i] = min(max(u[i], -top), top)
        sat[i] = 1 if (u[i] > top or u[i] < -top) else 0


@njit(**_JIT)
def drive_force(u, x, act, coulomb, viscous, tau):  # pragma: no cover - compiled
    """``tau[act] = u - friction`` at the rates of the state ``x`` = (q; v) (drives.friction_force)."""
    n = x.shape[0] // 2
    for i in range(act.shape[0]):
        qd = x[n + act[i]]
        sign = 1.0 if qd > 0.0 else (-1.0 if qd < 0.0 else 0.0)
        tau[act[i]] = u[i] - (coulomb[i] * sign + viscous[i] * qd)


@njit(**_JIT)
def stage_force(x, v, a, h, out, u, act, coulomb, viscous, tau):  # pragma: no cover - compiled
    """:func:`stage`, then :func:`drive_force` at the stage state ``out``: one call per RK4 stage."""
    n = a.shape[0]
    for i in range(n):
        out[i] = x[i] + h * v[i]
        out[n + i] = x[n + i] + h * a[i]
    drive_force(u, out, act, coulomb, viscous, tau)


@njit(**_JIT)
def apply(k, u, x, act, lim, coulomb, viscous, UC, UA, SAT, tau):  # pragma: no cover - compiled
    """Sample k's command ``u``: into ``UC[k]``, saturated into ``UA[k]`` and ``SAT[k]``, and the first stage's force.

    The saturation is :func:`saturate`'s at the true rates of ``x``; ``tau`` gets
    :func:`drive_force` of the applied force at ``x``.
    """
    n = x.shape[0] // 2
    for i in range(u.shape[0]):
        qd = x[n + act[i]]
        UC[k, i] = u[i]
        top = lim[0, i] if u[i] * qd >= 0.0 else lim[1, i]
        UA[k, i] = min(max(u[i], -top), top)
        SAT[k, i] = 1 if (u[i] > top or u[i] < -top) else 0
    drive_force(UA[k], x, act, coulomb, viscous, tau)


@njit(**_JIT)
def measure(k, x, act, noise, quantum, differencing, rate, lo, hi, Q, V, QM):  # pragma: no cover - compiled
    """Sample k of a tree state ``x`` = (q; v): store it in ``Q[k]``, ``V[k]`` and what the encoders see in ``QM[k]``.

    The measured position is the true one plus ``noise[k, :3]``, rounded to whole ``quantum``
    (m per count) where that is positive; the measured rate is the backward difference of the
    measured positions when ``differencing`` (from the second sample), else the true rate plus
    ``noise[k, 3:]``: the screw path's ``_record``. Returns 0, 1 when an actuated coordinate is
    not finite, or 2 when one is at or beyond its limit ``lo``/``hi`` (3,).
    """
    n = Q.shape[1]
    for i in range(n):
        Q[k, i] = x[i]
        V[k, i] = x[n + i]
    status = 0
    for i in range(act.shape[0]):
        qa, qda = x[act[i]], x[n + act[i]]
        if not (math.isfinite(qa) and math.isfinite(qda)):
            status = 1
        elif status == 0 and (qa <= lo[i] or qa >= hi[i]):
            status = 2
        qm = qa + noise[k, i]
        if quantum[i] > 0.0:
            qm = math.floor(qm / quantum[i] + 0.5) * quantum[i]
        if differencing and k > 0:
            qdm = (qm - QM[k - 1, i]) * rate
        else:
            qdm = qda + noise[k, 3 + i]
        QM[k, i] = qm
        QM[k, 3 + i] = qdm
    return status


@njit(**_JIT)
def pd_command(k, QM, gains, qref, ff, u):  # pragma: no cover - compiled
    """``u = kp (q_ref - q_m) + kd (q_dot_ref - q_dot_m) + ff`` at sample k (PD: ``ff`` zero)."""
    for i in range(u.shape[0]):
        u[i] = gains[0, i] * (qref[k, i] - QM[k, i]) + gains[1, i] * (qref[k, 3 + i] - QM[k, 3 + i]) + ff[k, i]


@njit(**_JIT)
def sample_pd(
    k, x, act, noise, quantum, differencing, rate, lo, hi, Q, V, QM, gains, qref, ff, lim, coulomb, viscous, UC, UA,
    SAT, tau, u,
):  # pragma: no cover - compiled  # fmt: skip
    """:func:`measure`, :func:`pd_command` and :func:`apply` of sample k in one call (PD and FF+PD).

    Returns :func:`measure`'s status; the command is computed only when it is 0.
    """
    status = measure(k, x, act, noise, quantum, differencing, rate, lo, hi, Q, V, QM)
    if status == 0 and k < UC.shape[0]:
        pd_command(k, QM, gains, qref, ff, u)
        apply(k, u, x, act, lim, coulomb, viscous, UC, UA, SAT, tau)
    return status
