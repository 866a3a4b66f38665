"""The limits a plan respects, their use along a trajectory, and the best uniform time scaling."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _jets as J
from pru_upr import kinematics as kin
from pru_upr import options
from pru_upr.drives import DriveArrays, motor_speed, motor_torque
from pru_upr.errors import ConvergenceError, InputError
from pru_upr.mechanism import Mechanism
from pru_upr.parameters import Geometry, Parameters
from pru_upr.planning.path import jet_parts
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# Limits
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlanLimits:
    """The limits a plan respects.

    Attributes:
        peak_torque: (3,) motor torque bound per drive (N m).
        max_speed: (3,) motor speed bound per drive (rad/s).
        tool_speed: Bound on |d o'/dt| (m/s), or None.
        tool_acceleration: Bound on |d^2 o'/dt^2| (m/s^2), or None.
    """

    peak_torque: Array
    max_speed: Array
    tool_speed: float | None = None
    tool_acceleration: float | None = None

    @classmethod
    def of(
        cls,
        drives: DriveArrays,
        peak_torque: ArrayLike | None = None,
        max_speed: ArrayLike | None = None,
        tool_speed: float | None = None,
        tool_acceleration: float | None = None,
    ) -> PlanLimits:
        """The drives' peak torque and maximum speed unless given, each checked > 0 and finite.

        Raises:
            InputError: A limit that is zero, negative, not finite or of the wrong shape.
        """
        arrays = []
        for name, value, default in (
            ("peak_torque", peak_torque, drives.peak_torque),
            ("max_speed", max_speed, drives.max_speed),
        ):
            a = kin.real_array(default if value is None else value, name)  # a boolean is not a limit
            a = np.broadcast_to(a, (3,)).copy() if a.ndim == 0 else a
            if a.shape != (3,):
                raise InputError(
                    f"{name} must be a number or 3 numbers (one per drive), got shape {a.shape}", name=name
                )
            for i in range(3):
                if not (math.isfinite(a[i]) and a[i] > 0):
                    raise InputError(f"{name}[{i}] = {a[i]} must be a positive finite limit", name=name)
            a.setflags(write=False)
            arrays.append(a)
        scalars: list[float | None] = []
        for name, v in (("tool_speed", tool_speed), ("tool_acceleration", tool_acceleration)):
            if v is None:
                scalars.append(None)
                continue
            try:
                x = float(v)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{name} must be a number, got {v!r}", name=name) from exc
            if not (math.isfinite(x) and x > 0):
                raise InputError(f"{name} = {x} must be a positive finite limit (or None for none)", name=name)
            scalars.append(x)
        return cls(arrays[0], arrays[1], scalars[0], scalars[1])

    def names(self) -> list[str]:
        """Names of the limits, as in :attr:`TimeOptimal.max_use`."""
        out = [f"torque_q{i + 1}" for i in range(3)] + [f"speed_q{i + 1}" for i in range(3)]
        if self.tool_speed is not None:
            out.append("tool_speed")
        if self.tool_acceleration is not None:
            out.append("tool_acceleration")
        return out


def tool_motion(eta: Array, eta_dot: Array, eta_ddot: Array, geometry: Geometry) -> tuple[Array, Array, Array]:
    """The tool point's position, velocity and acceleration (N, 3) each, of a platform motion."""
    jets = [J.Jet(eta[:, k], eta_dot[:, k], eta_dot[:, k], eta_ddot[:, k]) for k in range(3)]
    return jet_parts(kin.tool_jets(geometry, *jets), eta.shape[0])


def limit_use(
    mech: Mechanism | Parameters, trajectory: Trajectory, limits: PlanLimits, solver: options.Solver = "screw"
) -> tuple[dict[str, Array], Array, Array]:
    """Use of each limit at each sample of a trajectory (1.0 = at the limit).

    The forces come from :meth:`pru_upr.mechanism.Mechanism.inverse_dynamics` (rigid mechanism) and the motor torque
    from :func:`pru_upr.drives.motor_torque`, which adds friction, armature and efficiency.

    Returns:
        ``use`` by limit name ((N,) each), the motor torques (N, 3) (N m) and speeds (N, 3) (rad/s).
    """
    mech = Mechanism.of(mech)
    drives = mech.drive_arrays
    tau = mech.inverse_dynamics(trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot, solver=solver)
    _, qd, qdd = mech.actuator_motion(trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot)
    T = motor_torque(drives, tau, qd, qdd)
    w = motor_speed(drives, qd)
    use: dict[str, Array] = {}
    for i in range(3):
        use[f"torque_q{i + 1}"] = np.abs(T[:, i]) / limits.peak_torque[i]
    for i in range(3):
        use[f"speed_q{i + 1}"] = np.abs(w[:, i]) / limits.max_speed[i]
    if limits.tool_speed is not None or limits.tool_acceleration is not None:
        _, pd, pdd = tool_motion(trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot, mech.geometry)
        if limits.tool_speed is not None:
            use["tool_speed"] = np.linalg.norm(pd, axis=1) / limits.tool_speed
        if limits.tool_acceleration is not None:
            use["tool_acceleration"] = np.linalg.norm(pdd, axis=1) / limits.tool_acceleration
    return use, T, w



# ---------------------------------------------------------------------------------------------
# The best uniform time scaling, for comparison
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class UniformScaling:
    """The fastest uniform time scaling of a trajectory within the limits.

    Attributes:
        factor: k: the trajectory played k times faster (t -> t / k) just meets the limits.
        duration: Its duration (s): the original duration / k.
        max_use: Per limit, the largest use at that factor.
        binding: The limit that stops a larger k.
    """

    factor: float
    duration: float
    max_use: Mapping[str, float]
    binding: str


def uniform_time_scaling(
    mech: Mechanism | Parameters,
    trajectory: Trajectory,
    *,
    tool_speed: float | None = None,
    tool_acceleration: float | None = None,
    peak_torque: ArrayLike | None = None,
    max_speed: ArrayLike | None = None,
    solver: options.Solver = "screw",
) -> UniformScaling:
    """The largest k such that ``trajectory`` run k times faster stays within the limits (its samples).

    Played k times faster, rates scale by k and accelerations by k^2, so the rigid force is
    exactly ``g + k^2 (tau - g)`` with g the gravity force: two inverse-dynamics calls, then the
    motor formula (friction, armature, efficiency) for each k. The largest k is found by a scan
    of 4,000 factors and a bisection between the last one that passes and the next.

    Raises:
        InputError: Limits as in :func:`time_optimal`.
        ConvergenceError: The drives cannot hold the trajectory even at rest.
    """
    mech = Mechanism.of(mech)
    lim = PlanLimits.of(mech.drive_arrays, peak_torque, max_speed, tool_speed, tool_acceleration)
    d = mech.drive_arrays
    e, ed, edd = trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot
    grav = mech.inverse_dynamics(e, np.zeros_like(e), np.zeros_like(e), solver=solver)
    dyn = mech.inverse_dynamics(e, ed, edd, solver=solver) - grav
    _, qd, qdd = mech.actuator_motion(e, ed, edd)
    if lim.tool_speed is not None or lim.tool_acceleration is not None:
        _, pd, pdd = tool_motion(e, ed, edd, mech.geometry)
        vt, at = np.linalg.norm(pd, axis=1), np.linalg.norm(pdd, axis=1)

    def uses(k: Array) -> Array:
        """(K, n_limits) largest use over the samples of each limit at factors k (K,)."""
        kk = k[:, None, None]
        T = motor_torque(d, grav[None] + kk**2 * dyn[None], kk * qd[None], kk**2 * qdd[None])
        speed = k[:, None] * np.max(np.abs(motor_speed(d, qd)), axis=0) / lim.max_speed
        cols = [np.max(np.abs(T) / lim.peak_torque, axis=1), speed]
        if lim.tool_speed is not None:
            cols.append(k[:, None] * np.max(vt) / lim.tool_speed)
        if lim.tool_acceleration is not None:
            cols.append(k[:, None] ** 2 * np.max(at) / lim.tool_acceleration)
        return np.concatenate(cols, axis=1)

    at_rest = uses(np.zeros(1))[0]
    if at_rest.max() > 1.0:
        raise ConvergenceError(f"the drives cannot hold this trajectory at rest (use {at_rest.max():.3f})")
    speed_max = np.max(np.abs(motor_speed(d, qd)) / lim.max_speed)
    k_hi = 1.0 / speed_max if speed_max > 0 else 1e3
    ks = np.linspace(0.0, k_hi, 4001)
    ok = np.empty(ks.size, dtype=bool)
    for start in range(0, ks.size, 500):
        ok[start : start + 500] = uses(ks[start : start + 500]).max(axis=1) <= 1.0
    j = int(np.flatnonzero(ok)[-1])
    lo = float(ks[j])
    if j < ks.size - 1:
        hi = float(ks[j + 1])
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if uses(np.array([mid]))[0].max() <= 1.0:
                lo = mid
            else:
                hi = mid
    names = lim.names()
    u_lo = uses(np.array([lo]))[0]
    u_next = uses(np.array([lo * (1 + 1e-6)]))[0]
    return UniformScaling(
        factor=lo,
        duration=trajectory.duration / lo,
        max_use=dict(zip(names, (float(v) for v in u_lo), strict=True)),
        binding=names[int(np.argmax(u_next))],
    )

