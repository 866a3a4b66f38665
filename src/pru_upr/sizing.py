"""Motor-side loads along a trajectory and a servo sizing report (issue 11, ``docs/drives.md``).

:func:`motor_loads` turns the rigid mechanism's actuator forces into what each motor sees:
the friction-loaded linear force, the motor torque, speed and mechanical power (the formulas of
:mod:`pru_upr.drives`). :func:`size_drives` sets them against the drives' ratings: peak and RMS
torque, peak speed, the inertia ratio, each with its margin, and the largest uniform speed-up of
the trajectory that still passes.

The speed-up is exact. Running a trajectory k times faster (t -> t / k) scales the actuator
rates by k and their accelerations by k^2, so the rigid force is ``F(k) = A + B k^2`` with A the
force at rest (gravity and the load wrench) and ``B = F(1) - A``. The friction-loaded force is
``F_total(k) = B k^2 + viscous q_dot k + A + coulomb sign(q_dot)`` and, on each efficiency
branch, the motor torque ``tau(k) = g F_total(k) + J (2 pi / lead) q_ddot k^2`` is a quadratic in
k; the branch changes only where F_total(k) changes sign. The peak-torque limit is then met at a
root of a quadratic per sample, the RMS limit at a root of a quartic between the branch changes
of all samples, the speed limit at ``max_speed / peak speed``. The report takes the smallest k at
which the first limit is reached and checks it by evaluating the loads again at that k.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.drives import DriveArrays, friction_force, motor_speed, motor_torque
from pru_upr.errors import ConvergenceError, InputError
from pru_upr.mechanism import Mechanism
from pru_upr.options import DEFAULT_SOLVER, Backend, Solver, check_backend, check_solver
from pru_upr.parameters import Parameters
from pru_upr.summary import summary_repr
from pru_upr.trajectory import Trajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure


Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: The usual guideline for the ratio of reflected load inertia to rotor inertia.
INERTIA_RATIO_GUIDELINE = 10.0

#: Names of the limits that depend on the time scale, in report order.
TIME_LIMITS: tuple[str, ...] = ("peak torque", "RMS torque", "peak speed")

#: Relative slack accepted when the re-evaluated worst limit use at the speed-up is checked.
_SPEED_UP_CHECK = 1e-9


def _frozen(a: ArrayLike) -> Array:
    """A read-only float array; callers pass arrays they own (no copy is made of a float array)."""
    out = np.asarray(a, dtype=float)
    out.setflags(write=False)
    return out


# --------------------------------------------------------------------------------------------
# Loads
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotorLoads:
    """Motor-side loads of a trajectory, per sample and actuator (section 7 of the contract).

    Attributes:
        t: (N,) times (s).
        q: (N, 3) actuator positions (m).
        q_dot: (N, 3) actuator rates (m/s).
        q_ddot: (N, 3) actuator accelerations (m/s^2).
        force: (N, 3) actuator force F of the rigid mechanism (N), as ``inverse_dynamics``.
        force_total: (N, 3) F + coulomb sign(q_dot) + viscous q_dot (N).
        torque: (N, 3) motor torque (N m), efficiency branch and drive inertia included.
        speed: (N, 3) motor speed 2 pi q_dot / lead (rad/s).
        power: (N, 3) mechanical power at the motor shaft, torque * speed (W); negative when
            the load drives the motor.
        solver: The solver that gave F.
    """

    __repr__ = summary_repr

    t: Array
    q: Array
    q_dot: Array
    q_ddot: Array
    force: Array
    force_total: Array
    torque: Array
    speed: Array
    power: Array
    solver: str

    def __len__(self) -> int:
        return int(self.t.size)

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per sample: t, then F, F_total, torque, speed, power of each actuator."""
        names = ("F", "F_total", "torque", "speed", "power")
        units = ("N", "N", "Nm", "rad_s", "W")
        header = ["t_s"] + [f"{n}{j + 1}_{u}" for j in range(3) for n, u in zip(names, units, strict=True)]
        cols = [self.t] + [
            getattr(self, f)[:, j] for j in range(3) for f in ("force", "force_total", "torque", "speed", "power")
        ]
        data = np.column_stack(cols)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for row in data:
            w.writerow([f"{x:.12g}" for x in row])
        p = Path(path)
        p.write_text(buf.getvalue(), encoding="utf-8")
        return p


def _check_trajectory(trajectory: Any) -> Trajectory:
    if not isinstance(trajectory, Trajectory):
        raise InputError(
            f"trajectory must be a pru_upr.Trajectory (e.g. pru_upr.paper_helix()), got {type(trajectory).__name__}",
            name="trajectory",
        )
    return trajectory


def motor_loads(
    mech: Mechanism | Parameters,
    trajectory: Trajectory,
    *,
    solver: Solver = DEFAULT_SOLVER,
    wrench: ArrayLike | None = None,
    backend: Backend = "auto",
) -> MotorLoads:
    """Motor torque, speed and power of each actuator along a trajectory.

    Args:
        mech: The mechanism (``robot.mechanism``) or parameter set; its ``params.drives`` give the drive figures.
        trajectory: The platform motion.
        solver: ``"screw"`` or ``"pinocchio"`` for the rigid force F; both give the same loads
            (to ~1e-12 N m).
        wrench: Optional load (fx, fy, fz, mx, my, mz) at the tool point, fixed frame (N, N m),
            (6,) or (N, 6), as in :meth:`pru_upr.Robot.inverse_dynamics`.
        backend: Screw solver backend, as in :meth:`pru_upr.Robot.inverse_dynamics`.

    Returns:
        The loads (:class:`MotorLoads`).

    Raises:
        InputError: Not a Trajectory, a bad wrench or an unknown solver.
        WorkspaceError: A sample is outside the workspace or the actuator limits (the first
            bad one is named).
        SingularityError: J_d is singular at a sample.
    """
    mech = Mechanism.of(mech)
    traj = _check_trajectory(trajectory)
    if check_solver(solver) == "screw":  # the forces and the actuator motion from one pass
        from pru_upr.screw.pru_upr import inverse_dynamics_and_motion

        F, q, qd, qdd = inverse_dynamics_and_motion(
            mech.params, traj.eta, traj.eta_dot, traj.eta_ddot, wrench, backend=check_backend(backend)
        )
        return _loads(mech.drive_arrays, traj.t, q, qd, qdd, F, solver)
    # The inverse dynamics validates the motion (workspace, limits, singularity) first.
    F = mech.inverse_dynamics(traj.eta, traj.eta_dot, traj.eta_ddot, solver=solver, wrench=wrench, backend=backend)
    # ... so the actuator motion need not check it again (a third of its cost).
    q, qd, qdd = kin.actuator_motion(mech.geometry, traj.eta, traj.eta_dot, traj.eta_ddot, check=False)
    return _loads(mech.drive_arrays, traj.t, q, qd, qdd, F, solver)


def _loads(d: DriveArrays, t: Array, q: Array, qd: Array, qdd: Array, F: Array, solver: str) -> MotorLoads:
    total = F + friction_force(d, qd)
    torque = motor_torque(d, F, qd, qdd)
    speed = motor_speed(d, qd)
    return MotorLoads(
        t=_frozen(t),
        q=_frozen(q),
        q_dot=_frozen(qd),
        q_ddot=_frozen(qdd),
        force=_frozen(F),
        force_total=_frozen(total),
        torque=_frozen(torque),
        speed=_frozen(speed),
        power=_frozen(torque * speed),
        solver=solver,
    )


def time_scaled(trajectory: Trajectory, k: float) -> Trajectory:
    """The same path run k times faster: t -> t / k, eta_dot -> k eta_dot, eta_ddot -> k^2 eta_ddot.

    Raises:
        InputError: k is not a positive finite number.
    """
    traj = _check_trajectory(trajectory)
    kk = _positive("k", k)
    return Trajectory(traj.t / kk, traj.eta, traj.eta_dot * kk, traj.eta_ddot * kk**2)


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise InputError(f"{name} must be a positive number, got {value!r}", name=name)
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise InputError(f"{name} must be a positive finite number, got {x}", name=name)
    return x


# --------------------------------------------------------------------------------------------
# The sizing report
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LimitCheck:
    """One figure of each actuator against its rating.

    Attributes:
        name: ``"peak torque"``, ``"RMS torque"``, ``"peak speed"`` or ``"inertia ratio"``.
        unit: Unit of ``value`` and ``rating``.
        value: (3,) the figure per actuator.
        rating: (3,) its rating (peak torque, rated torque, max speed, the guideline).
        margin: (3,) ``(rating - value) / rating * 100`` (%); negative when it fails.
        passed: (3,) ``value <= rating``.
    """

    __repr__ = summary_repr

    name: str
    unit: str
    value: Array
    rating: Array
    margin: Array
    passed: NDArray[np.bool_]

    @classmethod
    def of(cls, name: str, unit: str, value: ArrayLike, rating: ArrayLike) -> LimitCheck:
        """Build the check and its margins."""
        v, r = np.asarray(value, dtype=float), np.asarray(rating, dtype=float)
        passed = np.array(v <= r)
        passed.setflags(write=False)
        return cls(name, unit, _frozen(v), _frozen(r), _frozen((r - v) / r * 100.0), passed)

    @property
    def use(self) -> Array:
        """Value / rating (1.0 means exactly at the rating)."""
        return self.value / self.rating


def _triple(a: Array) -> str:
    """Three numbers to 3 significant digits, joined by slashes."""
    return "/".join(f"{x:.3g}" for x in a)


@dataclass(frozen=True)
class DriveSizing:
    """Servo sizing report of a trajectory (:func:`size_drives`).

    Attributes:
        loads: The motor loads along the trajectory.
        peak_torque: (3,) max |torque| (N m).
        rms_torque: (3,) sqrt(integral of torque^2 dt / duration), trapezoid rule on t (N m).
        peak_speed: (3,) max |speed| (rad/s).
        peak_power: (3,) max |power| (W).
        inertia_ratio: (N, 3) reflected load inertia over rotor inertia, per sample.
        inertia_ratio_range: (3, 2) its min and max along the trajectory.
        drive_inertia_ratio: (3,) (screw + coupling inertia) / rotor inertia: what the drive
            itself adds to the load, constant along the trajectory.
        checks: Peak torque, RMS torque, peak speed (against max speed) and inertia ratio (its
            max, against ``inertia_ratio_limit``).
        speed_up: Largest uniform speed-up k (t -> t / k) for which every sample passes the
            peak-torque, RMS-torque and speed limits for all speed-ups up to k; ``inf`` for a
            motion at rest, ``None`` when even a quasi-static run fails.
        speed_up_duration: The trajectory's duration at ``speed_up`` (s), or ``None``.
        speed_up_by_limit: Per limit of :data:`TIME_LIMITS`, (3,) the k at which each
            actuator reaches it.
        limiting: ``(limit, actuator index)`` that sets ``speed_up``, or ``None``.
        duration: The trajectory's duration (s).
        drives: The drive figures used.
    """

    def __repr__(self) -> str:
        failed = [f"{c.name} of q{k + 1}" for c in self.checks for k in range(3) if not bool(c.passed[k])]
        k = "none" if self.speed_up is None else f"{self.speed_up:.6g}"
        by = "" if self.limiting is None else f" (set by the {self.limiting[0]} of q{self.limiting[1] + 1})"
        return (
            f"DriveSizing({self.duration:.4g} s; peak torque {_triple(self.peak_torque)} N m, "
            f"peak speed {_triple(self.peak_speed)} rad/s; "
            f"{'every limit passes' if not failed else 'fails: ' + ', '.join(failed)}; "
            f"uniform speed-up k = {k}{by})"
        )

    loads: MotorLoads
    peak_torque: Array
    rms_torque: Array
    peak_speed: Array
    peak_power: Array
    inertia_ratio: Array
    inertia_ratio_range: Array
    drive_inertia_ratio: Array
    checks: tuple[LimitCheck, ...]
    speed_up: float | None
    speed_up_duration: float | None
    speed_up_by_limit: Mapping[str, Array]
    limiting: tuple[str, int] | None
    duration: float
    drives: DriveArrays

    @property
    def passed(self) -> bool:
        """Whether every check passes for every actuator."""
        return all(bool(c.passed.all()) for c in self.checks)

    def check(self, name: str) -> LimitCheck:
        """The check called ``name``."""
        for c in self.checks:
            if c.name == name:
                return c
        raise InputError(f"no check {name!r}; checks: {[c.name for c in self.checks]}", name="name")

    def table(self) -> str:
        """The report as plain text."""
        lines = [
            f"{len(self.loads)} samples over {self.duration:.4g} s, forces from the {self.loads.solver} solver",
            f"{'check':<15} {'unit':<6} {'actuator':>8} {'value':>11} {'rating':>11} {'margin':>9}  result",
        ]
        for c in self.checks:
            for j in range(3):
                ok = "pass" if c.passed[j] else "FAIL"
                lines.append(
                    f"{c.name:<15} {c.unit:<6} {'q' + str(j + 1):>8} {c.value[j]:11.4g} {c.rating[j]:11.4g} "
                    f"{c.margin[j]:8.1f}%  {ok}"
                )
        lines.append("peak power [W]:  " + "  ".join(f"q{j + 1} {p:.4g}" for j, p in enumerate(self.peak_power)))
        lo, hi = self.inertia_ratio_range[:, 0], self.inertia_ratio_range[:, 1]
        lines.append(
            "inertia ratio (reflected load / rotor), min..max:  "
            + "  ".join(f"q{j + 1} {lo[j]:.3g}..{hi[j]:.3g}" for j in range(3))
        )
        lines.append(
            "screw + coupling inertia / rotor inertia (not in the ratio above):  "
            + "  ".join(f"q{j + 1} {r:.3g}" for j, r in enumerate(self.drive_inertia_ratio))
        )
        failed = [f"{c.name} of q{j + 1}" for c in self.checks for j in range(3) if not c.passed[j]]
        lines.append("result: " + ("every check passes" if not failed else "FAILS: " + ", ".join(failed)))
        for name in TIME_LIMITS:
            ks = self.speed_up_by_limit[name]
            each = "  ".join(f"q{j + 1} {k:.6g}" for j, k in enumerate(ks))
            lines.append(f"speed-up at which {name} is reached: {each}")
        if self.speed_up is None:
            lines.append("largest uniform speed-up: none (the motion fails even when run quasi-statically)")
        elif math.isinf(self.speed_up):
            lines.append("largest uniform speed-up: unbounded (the motion is at rest)")
        else:
            lim, j = self.limiting or ("?", -1)
            lines.append(
                f"largest uniform speed-up (torque and speed limits): k = {self.speed_up:.6g}, "
                f"duration {self.duration / self.speed_up:.6g} s instead of {self.duration:.6g} s; "
                f"set by {lim} of q{j + 1}"
            )
        return "\n".join(lines)

    def to_csv(self, path: str | Path) -> Path:
        """Write the checks: one row per check and actuator (value, rating, margin %, pass)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["check", "unit", "actuator", "value", "rating", "margin_percent", "passed"])
        for c in self.checks:
            for j in range(3):
                w.writerow([c.name, c.unit, f"q{j + 1}", f"{c.value[j]:.12g}", f"{c.rating[j]:.12g}",
                            f"{c.margin[j]:.6g}", bool(c.passed[j])])  # fmt: skip
        for name in TIME_LIMITS:
            for j in range(3):
                w.writerow([f"speed-up at {name}", "1", f"q{j + 1}", f"{self.speed_up_by_limit[name][j]:.12g}",
                            "", "", ""])  # fmt: skip
        w.writerow(["speed-up", "1", "all", "" if self.speed_up is None else f"{self.speed_up:.12g}", "", "", ""])
        p = Path(path)
        p.write_text(buf.getvalue(), encoding="utf-8")
        return p

    def figure(self) -> Figure:
        """Torque and speed per actuator over time against the limits (:func:`pru_upr.plots.plot_drive_sizing`)."""
        from pru_upr.plots import plot_drive_sizing

        return plot_drive_sizing(self)


def size_drives(
    mech: Mechanism | Parameters,
    trajectory: Trajectory,
    *,
    solver: Solver = DEFAULT_SOLVER,
    wrench: ArrayLike | None = None,
    inertia_ratio_limit: float = INERTIA_RATIO_GUIDELINE,
    backend: Backend = "auto",
) -> DriveSizing:
    """Servo sizing report of a trajectory: peaks, RMS, inertia ratio, margins, speed-up.

    Args:
        mech: The mechanism (``robot.mechanism``) or parameter set; its drives give the figures and ratings.
        trajectory: The platform motion (at least 2 samples: the RMS is a time integral).
        solver: ``"screw"`` or ``"pinocchio"`` for the rigid forces and M_eta.
        wrench: Optional load at the tool point, as in :func:`motor_loads`. It is a load per
            sample, so a speed-up leaves it unchanged.
        inertia_ratio_limit: The guideline for the inertia ratio (default 10).
        backend: Screw solver backend.

    Returns:
        The report (:class:`DriveSizing`).

    Raises:
        InputError: Bad arguments, fewer than 2 samples.
        WorkspaceError, SingularityError: As :func:`motor_loads`.
        ConvergenceError: The speed-up found does not reproduce a worst limit use of 1 when
            the loads are evaluated again (it would be a bug).
    """
    mech = Mechanism.of(mech)
    traj = _check_trajectory(trajectory)
    limit = _positive("inertia_ratio_limit", inertia_ratio_limit)
    if len(traj) < 2:
        raise InputError(
            f"the sizing report needs at least 2 samples (RMS over time), got {len(traj)}", name="trajectory"
        )
    loads = motor_loads(mech, traj, solver=solver, wrench=wrench, backend=backend)
    d = mech.drive_arrays
    tq = loads.torque
    duration = traj.duration
    w = _trapezoid_weights(traj.t)
    peak = np.abs(tq).max(axis=0)
    rms = np.sqrt(w @ (tq * tq) / duration)
    speed = np.abs(loads.speed).max(axis=0)
    power = np.abs(loads.power).max(axis=0)

    # reflected load inertia: diag(J_d^-T M_eta J_d^-1) (lead / 2 pi)^2, over the rotor's
    M = mech.reduced_inertia(traj.eta, solver=solver, backend=backend)
    Jinv = np.linalg.inv(mech.actuator_jacobian(traj.eta))
    Mq = np.einsum("nki,nkl,nlj->nij", Jinv, M, Jinv)
    reflected = np.einsum("nii->ni", Mq) / d.ratio**2
    ratio = reflected / d.rotor_inertia
    ratio_range = np.stack([ratio.min(axis=0), ratio.max(axis=0)], axis=-1)

    checks = (
        LimitCheck.of("peak torque", "N m", peak, d.peak_torque),
        LimitCheck.of("RMS torque", "N m", rms, d.rated_torque),
        LimitCheck.of("peak speed", "rad/s", speed, d.max_speed),
        LimitCheck.of("inertia ratio", "1", ratio_range[:, 1], np.full(3, limit)),
    )

    rest = mech.inverse_dynamics(traj.eta, np.zeros_like(traj.eta), np.zeros_like(traj.eta), solver=solver,
                                  wrench=wrench, backend=backend)  # fmt: skip
    model = _ScaleModel(d, loads.force - rest, rest, loads.q_dot, loads.q_ddot, w, duration)
    by_limit = model.first_crossings()
    k_all = np.stack([by_limit[n] for n in TIME_LIMITS])
    speed_up: float | None
    limiting: tuple[str, int] | None = None
    if model.quasi_static_use() >= 1.0:
        speed_up = None
    else:
        speed_up = float(k_all.min())
        if math.isfinite(speed_up):
            i, j = np.unravel_index(int(np.argmin(k_all)), k_all.shape)
            limiting = (TIME_LIMITS[int(i)], int(j))
            use = model.worst_use(speed_up)
            if abs(use - 1.0) > 1e-6:
                raise ConvergenceError(
                    f"speed-up k = {speed_up:.12g} gives a worst limit use of {use:.12g}, not 1",
                    residual=abs(use - 1.0),
                    tolerance=1e-6,
                )
            logger.debug("speed-up %.12g: worst limit use %.15g", speed_up, use)
    return DriveSizing(
        loads=loads,
        peak_torque=_frozen(peak),
        rms_torque=_frozen(rms),
        peak_speed=_frozen(speed),
        peak_power=_frozen(power),
        inertia_ratio=_frozen(ratio),
        inertia_ratio_range=_frozen(ratio_range),
        drive_inertia_ratio=_frozen((d.inertia - d.rotor_inertia) / d.rotor_inertia),
        checks=checks,
        speed_up=speed_up,
        speed_up_duration=None if speed_up is None else duration / speed_up,
        speed_up_by_limit=MappingProxyType({n: _frozen(by_limit[n]) for n in TIME_LIMITS}),
        limiting=limiting,
        duration=duration,
        drives=d,
    )


def _trapezoid_weights(t: Array) -> Array:
    """Weights w with ``w @ f = trapezoid integral of f over t``."""
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += dt / 2.0
    w[1:] += dt / 2.0
    return w


# --------------------------------------------------------------------------------------------
# The speed-up, exactly
# --------------------------------------------------------------------------------------------
class _ScaleModel:
    """Motor torque of each sample as a function of the time scale k (module docstring).

    On branch b (0 motoring, 1 driven) ``tau(k) = c2[b] k^2 + c1[b] k + c0[b]``, each (N, 3);
    ``F_total(k) = B k^2 + viscous q_dot k + f0``.
    """

    def __init__(self, d: DriveArrays, B: Array, A: Array, qd: Array, qdd: Array, w: Array, duration: float) -> None:
        self.d, self.qd, self.w, self.T = d, qd, w, duration
        self.ft2 = B
        self.ft1 = d.viscous * qd
        self.ft0 = A + d.coulomb * np.sign(qd)
        gain = np.stack([1.0 / (d.efficiency * d.ratio), d.back_efficiency / d.ratio])[:, None, :]  # (2, 1, 3)
        inertial = d.inertia * d.ratio * qdd
        self.c2 = gain * self.ft2 + inertial
        self.c1 = gain * self.ft1
        self.c0 = gain * self.ft0
        self.speed = np.abs(qd * d.ratio).max(axis=0)

    def total(self, k: float | Array) -> Array:
        return (self.ft2 * k + self.ft1) * k + self.ft0

    def branch(self, k: float) -> NDArray[np.intp]:
        """0 where the motor drives the load at time scale k, 1 where the load drives it."""
        return np.where(self.total(k) * self.qd >= 0.0, 0, 1)

    def torque(self, k: float) -> Array:
        b = self.branch(k)
        c2, c1, c0 = (np.take_along_axis(c, b[None], 0)[0] for c in (self.c2, self.c1, self.c0))
        return (c2 * k + c1) * k + c0

    def uses(self, k: float) -> dict[str, Array]:
        """Use (value / rating) of each time-dependent limit at k, (3,) each."""
        tq = self.torque(k)
        return {
            "peak torque": np.abs(tq).max(axis=0) / self.d.peak_torque,
            "RMS torque": np.sqrt(self.w @ (tq * tq) / self.T) / self.d.rated_torque,
            "peak speed": k * self.speed / self.d.max_speed,
        }

    def worst_use(self, k: float) -> float:
        return float(max(u.max() for u in self.uses(k).values()))

    def quasi_static_use(self) -> float:
        """Worst use as k -> 0: the torque of the rest force and Coulomb friction alone."""
        motoring = self.ft0 * self.qd >= 0.0
        tq = np.where(motoring, self.c0[0], self.c0[1])
        peak = np.abs(tq).max(axis=0) / self.d.peak_torque
        rms = np.sqrt(self.w @ (tq * tq) / self.T) / self.d.rated_torque
        return float(max(peak.max(), rms.max()))

    def first_crossings(self) -> dict[str, Array]:
        with np.errstate(divide="ignore", invalid="ignore"):
            speed = np.where(self.speed > 0.0, self.d.max_speed / self.speed, np.inf)
        return {"peak torque": self._peak_crossing(), "RMS torque": self._rms_crossing(), "peak speed": speed}

    def _peak_crossing(self) -> Array:
        """Smallest k > 0 with |tau(k)| = peak torque, per actuator (inf if never)."""
        peak = self.d.peak_torque
        best = np.full(3, np.inf)
        for b in (0, 1):
            for sign in (1.0, -1.0):
                for k in _quadratic_roots(self.c2[b], self.c1[b], self.c0[b] - sign * peak):
                    ok = np.isfinite(k) & (k > 0.0)
                    kk = np.where(ok, k, 1.0)
                    # keep a root only where the torque takes branch b at k (or, at a branch
                    # change, where the other branch gives the same torque)
                    ft = (self.ft2 * kk + self.ft1) * kk + self.ft0
                    actual = np.where(ft * self.qd >= 0.0, 0, 1)
                    o = 1 - b
                    other = (self.c2[o] * kk + self.c1[o]) * kk + self.c0[o]
                    ok &= (actual == b) | (np.abs(other - sign * peak) <= 1e-9 * peak)
                    best = np.minimum(best, np.where(ok, k, np.inf).min(axis=0))
        return best

    def _rms_crossing(self) -> Array:
        return np.array([self._rms_crossing_of(j) for j in range(3)])

    def _rms_crossing_of(self, j: int) -> float:
        """Smallest k > 0 with RMS torque(k) = rated torque of actuator j (inf if never).

        Between consecutive branch changes of the samples, sum w tau(k)^2 - T rated^2 is one
        quartic; its coefficients on every interval are a cumulative sum of the changes, and
        the roots of all the quartics come from one batched eigenvalue solve of their
        companion matrices.
        """
        w, target = self.w, self.T * float(self.d.rated_torque[j]) ** 2
        c2, c1, c0 = self.c2[:, :, j], self.c1[:, :, j], self.c0[:, :, j]  # (2, N)
        quartic = np.stack([c2 * c2, 2 * c2 * c1, c1 * c1 + 2 * c2 * c0, 2 * c1 * c0, c0 * c0], axis=1)  # (2, 5, N)
        # the branch changes: simple positive roots of F_total(k) where q_dot != 0
        r1, r2 = _quadratic_roots(self.ft2[:, j], self.ft1[:, j], self.ft0[:, j], simple=True)
        moving = np.concatenate([self.qd[:, j] != 0.0] * 2)
        ks = np.concatenate([r1, r2])
        idx = np.concatenate([np.arange(len(w))] * 2)
        keep = np.isfinite(ks) & (ks > 0.0) & moving
        order = np.argsort(ks[keep], kind="stable")
        events, who = ks[keep][order], idx[keep][order]
        m = events.size
        first = events[0] / 2.0 if m else 1.0
        b0 = np.where(self.total(first)[:, j] * self.qd[:, j] >= 0.0, 0, 1)
        coef0 = np.einsum("n,cn->c", w, np.take_along_axis(quartic, b0[None, None, :], 0)[0])
        coef0[4] -= target
        # the branch of each event's sample just before it: b0, flipped once by an earlier event
        by_sample = np.argsort(who, kind="stable")
        sw = who[by_sample]
        starts = np.r_[True, sw[1:] != sw[:-1]] if m else np.zeros(0, dtype=bool)
        pos = np.arange(m)
        rank = pos - np.maximum.accumulate(np.where(starts, pos, 0)) if m else pos
        prior = np.empty(m, dtype=np.intp)
        prior[by_sample] = rank
        before = b0[who] ^ (prior % 2)
        delta = w[who][:, None] * (quartic[1 - before, :, who] - quartic[before, :, who])
        coefs = np.vstack([coef0, coef0 + np.cumsum(delta, axis=0)])  # (m + 1, 5)
        lo = np.r_[0.0, events]
        hi = np.r_[events, np.inf]
        # the quartic can reach 0 on [lo, hi] only where the sum of each monomial's larger end
        # value is >= 0 (each monomial is monotone for k > 0); solve only those intervals
        powers = np.arange(4, -1, -1)
        with np.errstate(invalid="ignore", over="ignore"):
            ends = np.maximum(coefs * lo[:, None] ** powers, coefs * hi[:, None] ** powers)
        bound = np.where(np.isnan(ends), np.inf, ends).sum(axis=1)
        maybe = np.flatnonzero((bound >= -1e-12 * target) | ~np.isfinite(hi))
        # in order of k, a few intervals at a time: the first crossing is usually in the first
        for start in range(0, maybe.size, 32):
            rows = maybe[start : start + 32]
            roots = _quartic_roots(coefs[rows])  # complex, NaN where absent
            re = roots.real
            lo_m, hi_m = lo[rows, None], hi[rows, None]
            ok = (np.abs(roots.imag) <= 1e-7 * (1.0 + np.abs(re))) & (re > lo_m) & (re <= hi_m) & (re > 0)
            for root in np.sort(re[ok]):
                k, residual = self._polish_rms(j, float(root))
                if residual <= 1e-9 * target:  # not a complex pair grazing the axis
                    return k
        return math.inf

    def _polish_rms(self, j: int, k: float) -> tuple[float, float]:
        """Newton steps on the exact sum w tau(k)^2 - T rated^2 from a root of the piecewise quartic.

        Returns:
            The polished k and |sum w tau(k)^2 - T rated^2| there.
        """
        target = self.T * float(self.d.rated_torque[j]) ** 2

        def residual(k: float) -> tuple[float, float]:
            b = self.branch(k)[:, j]
            c2, c1, c0 = (np.take_along_axis(c[:, :, j], b[None], 0)[0] for c in (self.c2, self.c1, self.c0))
            tq = (c2 * k + c1) * k + c0
            return float(self.w @ (tq * tq)) - target, float(self.w @ (2.0 * tq * (2.0 * c2 * k + c1)))

        f, df = residual(k)
        for _ in range(6):
            if df == 0.0 or f == 0.0:
                break
            step = f / df
            k_new = k - step
            f_new, df_new = residual(k_new)
            if abs(f_new) >= abs(f):
                break
            k, f, df = k_new, f_new, df_new
            if abs(step) <= 1e-15 * abs(k):
                break
        return float(k), abs(f)


def _quadratic_roots(a: Array, b: Array, c: Array, simple: bool = False) -> tuple[Array, Array]:
    """Real roots of a x^2 + b x + c = 0, elementwise (NaN where there is none), stably.

    With ``simple``, double roots (zero discriminant) are dropped: the sign does not change there.
    """
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4.0 * a * c
        sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        qq = -0.5 * (b + np.where(b >= 0.0, sq, -sq))
        quad = a != 0.0
        r1 = np.where(quad, qq / a, np.where(b != 0.0, -c / b, np.nan))
        r2 = np.where(quad, c / qq, np.nan)
        if simple:
            r1 = np.where(quad & (disc <= 0.0), np.nan, r1)
            r2 = np.where(quad & (disc <= 0.0), np.nan, r2)
    return r1, r2


def _quartic_roots(coefs: Array) -> NDArray[np.complex128]:
    """Roots of each polynomial row of ``coefs`` (M, 5), highest power first: (M, 4), NaN-padded."""
    out = np.full((coefs.shape[0], 4), np.nan, dtype=complex)
    a4 = coefs[:, 0]
    scale = np.abs(coefs).max(axis=1)
    full = np.abs(a4) > 1e-14 * scale
    if full.any():
        p = coefs[full, 1:] / a4[full, None]
        C = np.zeros((p.shape[0], 4, 4))
        C[:, 0, :] = -p
        C[:, 1, 0] = C[:, 2, 1] = C[:, 3, 2] = 1.0
        out[full] = np.linalg.eigvals(C)
    for i in np.flatnonzero(~full):  # degenerate rows (no quartic term): rare, one by one
        c = np.trim_zeros(coefs[i], "f")
        if c.size > 1:
            r = np.roots(c)
            out[i, : r.size] = r
    return out


# --------------------------------------------------------------------------------------------
# The command line: pru-upr drives
# --------------------------------------------------------------------------------------------
