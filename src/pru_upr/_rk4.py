"""Small compiled (numba) helpers for RK4 loops driven from Python (the Pinocchio plant).

On this machine one numpy operation on a 24-vector costs about 1-3 us of overhead, which made
the arithmetic of an RK4 step cost more than its four ``constraintDynamics`` solves; these
helpers do each stage's arithmetic in one call. The encoders, the PD law, the saturation and
the friction sign are the compiled screw loop's own scalar routines (``pru_upr.screw._forward``),
so that the two plants measure and command alike.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from pru_upr import topology as _topology
from pru_upr._jitcache import key_on_sources
from pru_upr.screw import _forward as _forward_module
from pru_upr.screw import _kernel as _kernel_module
from pru_upr.screw._forward import clip_force, pd_law, read_encoder, sign_of

_JIT: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def finish(x, x2, x3, x4, a1, a2, a3, a4, dt):  # pragma: no cover - compiled
    """``x += dt / 6 (k1 + 2 k2 + 2 k3 + k4)`` with ``k_i = (v_i; a_i)``, v_i the stages' velocities."""
    n = a1.shape[0]
    h6 = dt / 6.0
    for i in range(n):
        x[i] += h6 * (x[n + i] + 2.0 * (x2[n + i] + x3[n + i]) + x4[n + i])
        x[n + i] += h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])


@njit(**_JIT)
def drive_force(u, x, act, coulomb, viscous, tau):  # pragma: no cover - compiled
    """``tau[act] = u - friction`` at the rates of the state ``x`` = (q; v) (drives.friction_force)."""
    n = x.shape[0] // 2
    for i in range(act.shape[0]):
        qd = x[n + act[i]]
        tau[act[i]] = u[i] - (coulomb[i] * sign_of(qd) + viscous[i] * qd)


@njit(**_JIT)
def stage_force(x, v, a, h, out, u, act, coulomb, viscous, tau):  # pragma: no cover - compiled
    """``out = x + h (v; a)``, then :func:`drive_force` at ``out``: one call per RK4 stage.

    ``out`` is the state (q; v) of a stage, ``v`` and ``a`` the previous stage's velocity and
    acceleration.
    """
    n = a.shape[0]
    for i in range(n):
        out[i] = x[i] + h * v[i]
        out[n + i] = x[n + i] + h * a[i]
    drive_force(u, out, act, coulomb, viscous, tau)


@njit(**_JIT)
def apply(k, u, x, act, lim, coulomb, viscous, UC, UA, SAT, tau):  # pragma: no cover - compiled
    """Sample k's command ``u``: into ``UC[k]``, saturated into ``UA[k]`` and ``SAT[k]``, and the first stage's force.

    The saturation is the screw loop's (``_forward.clip_force``) at the true rates of ``x``; ``tau`` gets
    :func:`drive_force` of the applied force at ``x``.
    """
    n = x.shape[0] // 2
    for i in range(u.shape[0]):
        UC[k, i] = u[i]
        UA[k, i], SAT[k, i] = clip_force(u[i], x[n + act[i]], lim[0, i], lim[1, i])
    drive_force(UA[k], x, act, coulomb, viscous, tau)


@njit(**_JIT)
def measure(k, x, act, noise, quantum, differencing, rate, lo, hi, Q, V, QM):  # pragma: no cover - compiled
    """Sample k of a tree state ``x`` = (q; v): store it in ``Q[k]``, ``V[k]`` and what the encoders see in ``QM[k]``.

    The encoders are the screw loop's (``_forward.read_encoder``). Returns 0, 1 when an actuated
    coordinate is not finite, or 2 when one is at or beyond its limit ``lo``/``hi`` (3,).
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
        QM[k, i], QM[k, 3 + i] = read_encoder(k, i, qa, qda, noise, quantum, differencing, rate, QM)
    return status


@njit(**_JIT)
def pd_command(k, QM, gains, qref, ff, u):  # pragma: no cover - compiled
    """``u = kp (q_ref - q_m) + kd (q_dot_ref - q_dot_m) + ff`` at sample k (PD: ``ff`` zero).

    The PD part is the screw loop's ``_forward.pd_law``.
    """
    p0, p1, p2 = pd_law(k, QM, gains, qref)
    u[0], u[1], u[2] = p0 + ff[k, 0], p1 + ff[k, 1], p2 + ff[k, 2]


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


# the cached code inlines routines of the screw loop: key it on the files it draws from too
key_on_sources(globals(), _forward_module, _kernel_module, _topology)
