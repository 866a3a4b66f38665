"""The two-solver comparison: the paper's Fig. 2, with Pinocchio standing in for ADAMS.

:func:`compare` runs one trajectory through both inverse-dynamics solvers (the screw-theory
method of the paper and Pinocchio's closed-loop model), times them, and returns a
:class:`Comparison`. :meth:`Comparison.table`, :func:`write_csv` and :func:`plot_forces` give the
table, ``compare.csv`` and ``forces.png``
(the CLI also writes ``compare.html`` with :func:`pru_upr.viewer.export_html`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pru_upr.options import Solver
from pru_upr.robot import Robot
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]

SOLVERS: tuple[Solver, ...] = ("screw", "pinocchio")


@dataclass(frozen=True)
class Comparison:
    """Both solvers' actuator forces along one trajectory.

    Attributes:
        trajectory: The platform motion.
        q: (N, 3) actuated coordinates (m).
        tau_screw: (N, 3) forces from the screw-theory solver (N).
        tau_pinocchio: (N, 3) forces from the Pinocchio closed-loop model (N).
        seconds_screw: Wall time of the screw solver for the whole batch (s).
        seconds_pinocchio: Wall time of the Pinocchio solver for the whole batch (s).
        repeats: The times are the best of this many runs.
    """

    trajectory: Trajectory
    q: Array
    tau_screw: Array
    tau_pinocchio: Array
    seconds_screw: float
    seconds_pinocchio: float
    repeats: int = 1

    @property
    def difference(self) -> Array:
        """tau_screw - tau_pinocchio (N, 3)."""
        return self.tau_screw - self.tau_pinocchio

    @property
    def max_difference(self) -> float:
        """The largest |tau_screw - tau_pinocchio| over samples and actuators (N)."""
        return float(np.abs(self.difference).max())

    def table(self) -> str:
        """A plain-text table: per actuator, each solver's max and RMS force and the max difference."""
        n = len(self.trajectory)
        lines = [
            f"{n} samples over {self.trajectory.duration:.3g} s",
            f"{'actuator':>8} | {'screw max':>11} {'screw RMS':>11} | {'pin max':>11} {'pin RMS':>11} | "
            f"{'max |delta|':>11}",
        ]
        for i in range(3):
            ts, tp = self.tau_screw[:, i], self.tau_pinocchio[:, i]
            lines.append(
                f"{'tau' + str(i + 1):>8} | {np.abs(ts).max():11.6f} {np.sqrt(np.mean(ts**2)):11.6f} | "
                f"{np.abs(tp).max():11.6f} {np.sqrt(np.mean(tp**2)):11.6f} | {np.abs(ts - tp).max():11.3e}"
            )
        lines.append(
            f"time per sample: screw {1e6 * self.seconds_screw / n:.2f} us, "
            f"pinocchio {1e6 * self.seconds_pinocchio / n:.2f} us (best of {self.repeats} runs; forces in N)"
        )
        return "\n".join(lines)


def _timed(fn: Callable[[], Array], repeats: int) -> tuple[Array, float]:
    """The result of fn and its best wall time over ``repeats`` calls (s)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def compare(robot: Robot, trajectory: Trajectory, repeats: int = 3) -> Comparison:
    """Run both solvers on a trajectory (gravity on, no external load).

    Each solver is warmed up once (model building, first-call compilation) and then timed as
    the best of ``repeats`` runs over the whole trajectory.
    """
    robot.check_trajectory(trajectory)
    q = robot.inverse_kinematics(trajectory.eta)
    args = (trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot)
    first = (trajectory.eta[:1], trajectory.eta_dot[:1], trajectory.eta_ddot[:1])
    for solver in SOLVERS:  # warm-up outside the timing
        robot.inverse_dynamics(*first, solver=solver)
    tau_s, t_s = _timed(lambda: robot.inverse_dynamics(*args, solver="screw"), max(1, repeats))
    tau_p, t_p = _timed(lambda: robot.inverse_dynamics(*args, solver="pinocchio"), max(1, repeats))
    return Comparison(trajectory, q, tau_s, tau_p, t_s, t_p, max(1, repeats))


def write_csv(c: Comparison, path: Path) -> Path:
    """Write t, eta, q, both solvers' forces and their difference as CSV."""
    tr = c.trajectory
    cols = np.column_stack([tr.t, tr.eta, c.q, c.tau_screw, c.tau_pinocchio, c.difference])
    header = ",".join(
        ["t", "z", "alpha", "beta", "q1", "q2", "q3"]
        + [f"tau{i}_screw" for i in (1, 2, 3)]
        + [f"tau{i}_pinocchio" for i in (1, 2, 3)]
        + [f"delta_tau{i}" for i in (1, 2, 3)]
    )
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.17g")
    return path


def plot_forces(c: Comparison, path: Path) -> Path:
    """The paper's Fig. 2: tau1..tau3 against t for both solvers, and a panel for their difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = c.trajectory.t
    colours = ("tab:blue", "tab:orange", "tab:green")
    fig, (ax, axd) = plt.subplots(
        2, 1, figsize=(8, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]}, constrained_layout=True
    )
    for i, col in enumerate(colours):
        ax.plot(t, c.tau_pinocchio[:, i], color=col, lw=3.5, alpha=0.35, label=f"tau{i + 1}  Pinocchio")
        ax.plot(t, c.tau_screw[:, i], color=col, lw=1.2, ls="--", label=f"tau{i + 1}  screw theory")
        axd.plot(t, c.difference[:, i], color=col, lw=1.0, label=f"tau{i + 1}")
    ax.set_ylabel("actuator force [N]")
    ax.set_title("Driving forces along the paper's helix (eq. 48): screw theory vs Pinocchio")
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize=8, loc="best")
    axd.set_xlabel("t [s]")
    axd.set_ylabel("screw - Pinocchio [N]")
    axd.set_title(f"difference (max |delta tau| = {c.max_difference:.2e} N)", fontsize=10)
    axd.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
    axd.grid(alpha=0.3)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
