"""Forward dynamics in the platform coordinates eta, from the screw solver (no Pinocchio).

The closed chain has three degrees of freedom, so its motion is the ODE

    (M_eta + J_d^T diag(m_a) J_d) eta_ddot = J_d^T u - h,
    h = tau_eta(eta, eta_dot, 0) + J_d^T (friction(q_dot) + m_a J_d_dot eta_dot),

with ``tau_eta = J_d^T tau`` the generalized force of the screw solver's inverse dynamics
(eqs. 46-47) at zero acceleration (gravity, velocity terms, the load wrench) and ``M_eta`` its
reduced inertia. The drive terms (armature m_a, friction) are included when ``drives=True``;
``u`` is then the force the motor side supplies on the linear side, efficiency aside, exactly
what ``Robot.inverse_dynamics(..., drives=True)`` returns for a motion, so feeding those forces
back reproduces the motion. No constraint is solved and nothing drifts: the twelve tree joints
follow from eta in closed form.

Backends as the inverse dynamics: the compiled one (:mod:`pru_upr.screw._forward`, on the
kernel's scalar routines) and numpy, with the same errors: a state the kernel flags is
evaluated by numpy, which raises :class:`~pru_upr.errors.WorkspaceError` or
:class:`~pru_upr.errors.SingularityError`. :func:`simulate` integrates with RK4; a state that
leaves the workspace stops it with the reason, keeping the samples before.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import budget
from pru_upr import kinematics as K
from pru_upr._jitcache import announce_compile
from pru_upr.drives import DriveArrays, friction_force
from pru_upr.errors import InputError, PruUprError, single_state_message
from pru_upr.parameters import Parameters
from pru_upr.screw import pru_upr as _S
from pru_upr.screw.pose import inertia_table
from pru_upr.summary import summary_repr

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ScrewSimulation:
    """Result of :func:`simulate` (``Robot.simulate(..., solver="screw")``), K samples.

    The fields shared with :class:`pru_upr.results.Simulation` have the same names and meaning;
    the screw path has no tree state and no closure drift (the closures hold by construction).

    Attributes:
        t: (K,) times (s).
        eta: (K, 3) platform coordinates.
        eta_dot: (K, 3) their rates.
        q: (K, 3) actuated coordinates (m).
        q_dot: (K, 3) actuator rates (m/s).
        tau: (K, 3) actuator forces applied at the sample times (N).
        tool: (K, 3) tool point o' (m).
        stop_reason: Empty when the full duration was simulated, otherwise why it stopped.
        dt: The RK4 step (s).
    """

    __repr__ = summary_repr

    t: Array
    eta: Array
    eta_dot: Array
    q: Array
    q_dot: Array
    tau: Array
    tool: Array
    stop_reason: str
    dt: float


# ---------------------------------------------------------------------------------------------
# The compiled backend's argument tuples
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _load() -> ModuleType | None:
    try:
        from pru_upr.screw import _forward
    except (ImportError, OSError) as exc:  # numba missing, or its LLVM cannot load
        logger.info("compiled forward dynamics unavailable, using numpy: %s", exc)
        return None
    return _forward


def compiled_module(backend: str, params: Parameters | None = None) -> ModuleType | None:
    """The compiled module for ``backend`` ("auto", "compiled", "numpy"), or None for numpy.

    None too for a parameter set with build errors (the kernel models the ideal robot only).

    Raises:
        InputError: Unknown backend, or "compiled" without a working numba.
    """
    _S.kernel_for(backend)  # validates the name and numba's availability the same way
    if params is not None and not params.geometry.is_ideal:
        return None
    return None if backend == "numpy" else _load()


def _ro(a: Array) -> Array:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def drive_rows(params: Parameters, drives: bool) -> Array:
    """(3, 3) rows armature (kg), coulomb (N), viscous (N s/m) of the drives, zero without them."""
    if not drives:
        return _ro(np.zeros((3, 3)))
    return _drive_rows(params.drives)


@functools.lru_cache(maxsize=16)
def _drive_rows(drives: tuple[Any, ...]) -> Array:
    d = DriveArrays.of(drives)
    return _ro(np.stack([d.armature, d.coulomb, d.viscous]))


def plant_tuple(
    params: Parameters, *, drives: bool, wrench: ArrayLike | None = None, enforce_limits: bool = True
) -> tuple[Any, ...]:
    """The compiled model tuple ``P`` of :mod:`pru_upr.screw._forward` for a parameter set.

    Raises:
        InputError: A wrench that is not 6 finite numbers.
    """
    mass, com, moments, nb = inertia_table(params)
    lo, hi, has_passive = _S.kernel_limits(params.limits if enforce_limits else None)
    k = _S.kernel_constants(params)
    if wrench is None:
        wr, has_wrench = _ro(np.zeros((1, 6))), False
    else:
        w, single = K.as_batch(wrench, "wrench", width=6)
        if not single:
            raise InputError("a simulation takes one constant wrench of shape (6,)", name="wrench", shape=w.shape)
        wr, has_wrench = _ro(w), True
    return (k, mass, com, moments, int(nb), lo, hi, bool(has_passive), wr, has_wrench, drive_rows(params, drives))


# ---------------------------------------------------------------------------------------------
# Forward dynamics of a batch of states
# ---------------------------------------------------------------------------------------------
def _numpy_terms(
    params: Parameters, e: Array, ed: Array, drives: bool, wrench: ArrayLike | None, enforce_limits: bool
) -> tuple[Array, Array, Array]:
    """M (N, 3, 3), h (N, 3) and J_d (N, 3, 3) of the module docstring, by the numpy solver."""
    M = _S.reduced_inertia(params, e, enforce_limits=enforce_limits, backend="numpy")
    tau0 = _S.inverse_dynamics(params, e, ed, np.zeros(3), wrench, enforce_limits=enforce_limits, backend="numpy")
    J = _S.actuator_jacobian(params, e)
    h = np.einsum("nij,ni->nj", J, tau0)
    if drives:
        d = DriveArrays.of(params.drives)
        qd = np.einsum("nij,nj->ni", J, ed)
        qdd0 = np.einsum("nij,nj->ni", K.actuator_jacobian_dot(params.geometry, e, ed), ed)
        M = M + np.einsum("nki,k,nkj->nij", J, d.armature, J)
        h = h + np.einsum("nij,ni->nj", J, friction_force(d, qd) + d.armature * qdd0)
    return M, h, J


def forward_dynamics(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    tau: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    drives: bool = False,
    enforce_limits: bool = True,
    backend: str = "auto",
) -> Array:
    """Platform accelerations eta_ddot (N, 3) or (3,) under actuator forces tau (module docstring).

    Args:
        params: The robot's parameter set.
        eta: (3,) or (N, 3) poses (m, rad).
        eta_dot: Rates, same shape (or (3,), broadcast).
        tau: Actuator forces (N), same shape (or (3,)): the rigid mechanism's forces, or with
            ``drives=True`` the force the drives deliver on the linear side.
        wrench: Optional (6,) load at o' in the fixed frame (N, N m), as in the inverse dynamics.
        drives: Include the drives' armature and friction (``params.drives``).
        enforce_limits: Check the actuator (and passive) limits.
        backend: "auto", "compiled" or "numpy"; the errors do not depend on it.

    Returns:
        eta_ddot, such that ``inverse_dynamics(eta, eta_dot, eta_ddot) == tau``.

    Raises:
        InputError: Bad shapes or values, or an unknown backend.
        WorkspaceError: A pose is out of reach (or outside the limits).
        SingularityError: J_d is singular at a pose.
    """
    e, single = K.as_batch(eta, "eta")
    n = e.shape[0]
    ed = np.broadcast_to(_S.check_rows(eta_dot, n, "eta_dot"), (n, 3))
    u = np.broadcast_to(_S.check_rows(tau, n, "tau"), (n, 3))
    mod = compiled_module(backend, params)
    if mod is not None and (wrench is None or np.shape(wrench) == (6,)):
        P = plant_tuple(params, drives=drives, wrench=wrench, enforce_limits=enforce_limits)
        announce_compile("the forward dynamics", COMPILE_SECONDS["forward dynamics"], mod.accelerations)
        out = np.empty((n, 3))
        flags = np.empty(n, dtype=np.uint8)
        mod.accelerations(np.ascontiguousarray(np.hstack([e, ed])), np.ascontiguousarray(u), P, out, flags)
        if not flags.any():
            return out[0] if single else out
        logger.debug("compiled forward dynamics flagged %d of %d states; numpy decides", np.count_nonzero(flags), n)
    M, h, J = _numpy_terms(params, e, ed, drives, wrench, enforce_limits)
    edd = np.linalg.solve(M, (np.einsum("nij,ni->nj", J, u) - h)[..., None])[..., 0]
    return edd[0] if single else edd


def why_not(params: Parameters, x: Array, enforce_limits: bool) -> str:
    """Why the compiled loop refused the state ``x`` (6,): the numpy path's error message."""
    e, ed = x[None, :3], x[None, 3:]
    if not np.isfinite(x).all():
        return f"the state (eta, eta_dot) = {np.array2string(x, precision=6)} is not finite"
    try:
        _numpy_terms(params, e, ed, False, None, enforce_limits)
    except PruUprError as exc:
        return single_state_message(exc)  # one state: no sample index
    where = np.array2string(x[:3], precision=6)
    return f"eta = {where} is within 1e-12 of a workspace margin or of the J_d condition limit"


# ---------------------------------------------------------------------------------------------
# Simulation
# ---------------------------------------------------------------------------------------------
def _checked_force(value: ArrayLike, t: float, name: str) -> Array:
    try:
        out = K.real_array(value, name)  # booleans, complex numbers, strings refused
    except InputError as exc:
        raise InputError(f"{name} at t = {t:.6g} s must be 3 finite numbers: {exc}", name=name) from exc
    if out.shape != (3,) or not np.isfinite(out).all():
        raise InputError(
            f"{name} at t = {t:.6g} s must be 3 finite numbers (N), got {value!r}", name=name, shape=out.shape
        )
    return out


#: Seconds numba takes to compile each compiled path on its first call after an install (a cold
#: cache): the CPU time ``bench/first_run.py`` printed (19.1 s, 9.3 s), what the call takes on an
#: idle machine; the one-time message of a first call says it.
COMPILE_SECONDS = {"forward dynamics": 19.0, "control loop": 9.0}

#: Most RK4 steps one ``simulate`` call accepts by default (1000 s at 1 ms), as the Pinocchio path.
MAX_SIMULATION_STEPS = 1_000_000
#: Cost of one RK4 step of the compiled path (the arrays it allocates up front and the loop):
#: measured with ``bench/budgets.py --job simulate`` (between 20,000 and 200,000 steps: 4.8 us and
#: 1.04 kB on a loaded machine), rounded up.
STEP_COST = budget.Cost("RK4 step", bytes_per_item=1.1e3, seconds_per_item=6e-6)
#: Cost of one RK4 step with a Python force or controller (four calls a step): 107 to 123 us on the
#: loaded machine (``bench/budgets.py --job simulate-callable``; 392 us while the test suite ran
#: beside it), rounded up.
PYTHON_STEP_COST = budget.Cost("RK4 step", bytes_per_item=1.1e3, seconds_per_item=130e-6)


def check_step(
    duration: float, dt: float, max_steps: int = MAX_SIMULATION_STEPS, cost: budget.Cost = STEP_COST
) -> int:
    """Number of RK4 steps of ``duration``; raises InputError for a bad duration or step.

    Raises:
        InputError: A bad duration or step.
        BudgetError: More than ``max_steps`` steps (refused before any allocation, with the estimate).
    """
    for name, value in (("duration", duration), ("dt", dt)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise InputError(f"{name} must be a number, got {value!r}", name=name)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be > 0 s, got {duration}", name="duration")
    if not (0 < dt <= 1e-3):
        raise InputError(f"dt must be in (0, 1e-3] s, got {dt}", name="dt")
    steps = duration / dt
    budget.check(
        f"simulate(duration={duration:g} s, dt={dt:g} s, solver='screw')", steps, cost, max_steps, "max_steps",
        "simulate a shorter span (open-loop runs diverge within ~0.5 s anyway)", name="duration",
    )  # fmt: skip
    return math.ceil(steps - 1e-9)


def simulate(
    params: Parameters,
    eta0: ArrayLike,
    eta_dot0: ArrayLike | None = None,
    *,
    duration: float,
    dt: float = 1e-3,
    tau: Callable[[float], ArrayLike] | ArrayLike | None = None,
    controller: Callable[[float, Array, Array], ArrayLike] | None = None,
    wrench: ArrayLike | None = None,
    drives: bool = False,
    stop_at_limits: bool = True,
    backend: str = "auto",
    max_steps: int = MAX_SIMULATION_STEPS,
) -> ScrewSimulation:
    """Forward dynamics in eta (module docstring) with RK4 at the step ``dt``.

    Arguments as :meth:`pru_upr.pinocchio.ClosedLoopModel.simulate` (``tau`` a constant (3,) or a
    function of time evaluated at every RK4 stage; or ``controller(t, eta, eta_dot)`` at every
    stage), plus:

    Args:
        params: The robot's parameter set.
        eta0: (3,) initial pose.
        eta_dot0: (3,) initial rates (zero by default).
        duration: Simulated time (s).
        dt: RK4 step (s), at most 1e-3.
        tau: Actuator forces (N).
        controller: Feedback law instead of ``tau``.
        wrench: A constant (6,) load at o' (fixed frame; N, N m).
        drives: Include the drives (armature, friction); ``tau`` is then what they deliver.
        stop_at_limits: Stop when a state leaves the limits (the geometric workspace always stops it).
        backend: "auto", "compiled" or "numpy".
        max_steps: Most RK4 steps (``duration / dt``) accepted; more are refused up front with
            an estimate of their memory and time (:class:`~pru_upr.errors.BudgetError`).

    Returns:
        A :class:`ScrewSimulation`; a constant force runs entirely in the compiled loop.

    Raises:
        InputError: Bad shapes or settings, both ``tau`` and ``controller``, a force that is
            not 3 finite numbers.
        BudgetError: More than ``max_steps`` RK4 steps.
        WorkspaceError: The initial pose is out of reach or outside the limits.
        SingularityError: J_d is singular at the initial pose.
    """
    e0, ed0 = K.initial_state(eta0, eta_dot0)
    python_loop = controller is not None or callable(tau)
    steps = check_step(duration, dt, max_steps, PYTHON_STEP_COST if python_loop else STEP_COST)
    if tau is not None and controller is not None:
        raise InputError("give either tau or controller, not both", name="controller")
    if controller is not None and not callable(controller):
        raise InputError("controller must be callable(t, eta, eta_dot) -> (3,)", name="controller")
    # the initial state: the numpy path raises its errors here
    forward_dynamics(
        params, e0, ed0, np.zeros(3), wrench, drives=drives, enforce_limits=stop_at_limits, backend="numpy"
    )
    x0 = np.concatenate([e0, ed0])
    mod = compiled_module(backend, params)
    if controller is None and not callable(tau) and mod is not None:
        const = np.zeros(3) if tau is None else _checked_force(tau, 0.0, "tau")
        return _simulate_compiled(mod, params, x0, steps, dt, const, wrench, drives, stop_at_limits)
    if controller is not None:
        ctl = controller

        def force(t: float, x: Array) -> Array:
            return _checked_force(ctl(t, x[:3].copy(), x[3:].copy()), t, "controller")
    elif callable(tau):
        fn = tau

        def force(t: float, x: Array) -> Array:
            return _checked_force(fn(t), t, "tau")
    else:
        const = np.zeros(3) if tau is None else _checked_force(tau, 0.0, "tau")

        def force(t: float, x: Array) -> Array:
            return const

    return _simulate_python(mod, params, x0, steps, dt, force, wrench, drives, stop_at_limits)


def _finish(
    params: Parameters, X: Array, T: Array, TAU: Array, reason: str, dt: float, enforce_limits: bool
) -> ScrewSimulation:
    if reason:
        logger.info("simulation stopped early: %s", reason)
    eta, eta_dot = X[:, :3], X[:, 3:]
    q, q_dot, _ = K.actuator_motion(params.geometry, eta, eta_dot, np.zeros_like(eta))
    tool = K.tool_point(params.geometry, eta)
    arrays = [np.ascontiguousarray(a) for a in (T, eta, eta_dot, q, q_dot, TAU, tool)]
    for a in arrays:
        a.setflags(write=False)
    return ScrewSimulation(*arrays, stop_reason=reason, dt=dt)  # type: ignore[misc, arg-type]


def _simulate_compiled(
    mod: ModuleType,
    params: Parameters,
    x0: Array,
    steps: int,
    dt: float,
    const: Array,
    wrench: ArrayLike | None,
    drives: bool,
    enforce_limits: bool,
) -> ScrewSimulation:
    P = plant_tuple(params, drives=drives, wrench=wrench, enforce_limits=enforce_limits)
    announce_compile("the control loop", COMPILE_SECONDS["control loop"], mod.run)
    n = steps
    U = np.tile(const, (n, 1))
    gains = np.zeros((2, 3))
    empty = np.zeros((n, 9))
    lim = np.full((2, 3), np.inf)
    C = (mod.EXTERNAL, gains, empty, np.zeros((n, 6)), np.zeros((n, 3)), U, lim)
    Sm = (np.zeros(3), np.zeros((n + 1, 6)), False, 1.0 / dt)
    O = loop_outputs(n)
    x, head, est, bad = x0.copy(), np.zeros(21), np.zeros(6), np.zeros(6)
    k, flag = mod.run(0, n, 1, dt, x, head, est, P, P, C, Sm, O, bad)
    reason = ""
    if flag != 0:
        reason = f"stopped before t = {(k + 1) * dt:.6g} s: {why_not(params, bad, enforce_limits)}"
    T = dt * np.arange(k + 1)
    TAU = np.tile(const, (k + 1, 1))
    return _finish(params, O[0][: k + 1], T, TAU, reason, dt, enforce_limits)


def loop_outputs(n: int) -> tuple[Array, ...]:
    """The output arrays ``O`` of :func:`pru_upr.screw._forward.run` for n samples."""
    return (
        np.zeros((n + 1, 6)), np.zeros((n + 1, 6)), np.zeros((n + 1, 6)), np.full((n + 1, 6), np.nan),
        np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3), dtype=np.uint8), np.zeros((n, 3)),
    )  # fmt: skip


def _simulate_python(
    mod: ModuleType | None,
    params: Parameters,
    x0: Array,
    steps: int,
    dt: float,
    force: Callable[[float, Array], Array],
    wrench: ArrayLike | None,
    drives: bool,
    enforce_limits: bool,
) -> ScrewSimulation:
    """RK4 in Python with a force evaluated at every stage; the model compiled when it can be."""
    P = plant_tuple(params, drives=drives, wrench=wrench, enforce_limits=enforce_limits) if mod is not None else None
    if mod is not None:
        announce_compile("the forward dynamics", COMPILE_SECONDS["forward dynamics"], mod.accelerations)
    xs, us = np.zeros((1, 6)), np.zeros((1, 3))
    out, flags = np.zeros((1, 3)), np.zeros(1, dtype=np.uint8)

    def f(t: float, x: Array) -> tuple[Array, Array]:
        u = force(t, x)
        if mod is not None:
            xs[0], us[0] = x, u
            mod.accelerations(xs, us, P, out, flags)
            if flags[0] == 0:
                return np.concatenate([x[3:], out[0]]), u
        a = forward_dynamics(params, x[:3], x[3:], u, wrench, drives=drives, enforce_limits=enforce_limits,
                             backend="numpy")  # fmt: skip
        return np.concatenate([x[3:], a]), u

    X = np.empty((steps + 1, 6))
    TAU = np.empty((steps + 1, 3))
    X[0] = x0
    x = x0.copy()
    reason = ""
    last = 0
    for k in range(steps):
        t = k * dt
        try:
            k1, TAU[k] = f(t, x)
            k2, _ = f(t + 0.5 * dt, x + 0.5 * dt * k1)
            k3, _ = f(t + 0.5 * dt, x + 0.5 * dt * k2)
            k4, _ = f(t + dt, x + dt * k3)
        except PruUprError as exc:
            if isinstance(exc, InputError):
                raise
            reason = f"stopped before t = {(k + 1) * dt:.6g} s: {exc}"
            break
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not np.isfinite(x).all():
            reason = f"non-finite state at t = {(k + 1) * dt:.6g} s"
            break
        X[k + 1] = x
        last = k + 1
    TAU[last] = force(last * dt, X[last])
    T = np.arange(last + 1, dtype=np.float64) * dt
    return _finish(params, X[: last + 1], T, TAU[: last + 1], reason, dt, enforce_limits)
