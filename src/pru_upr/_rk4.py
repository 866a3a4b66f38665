"""Small compiled (numba) helpers for RK4 loops driven from Python (the Pinocchio plant).

On this machine one numpy operation on a 24-vector costs about 1-3 us of overhead, which made
the arithmetic of an RK4 step cost more than its four ``constraintDynamics`` solves; these
helpers do each stage's arithmetic in one call.
"""

from __future__ import annotations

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
