"""The two-solver comparison: the paper's Fig. 2, with Pinocchio standing in for ADAMS.

:func:`compare` runs one trajectory through both inverse-dynamics solvers (the screw-theory
method of the paper and Pinocchio's closed-loop model), times them, and returns a
:class:`Comparison`. :meth:`Comparison.table` (also :func:`pru_upr.reports.comparison_table`),
:func:`pru_upr.reports.write_comparison_csv` and :func:`pru_upr.plots.plot_forces` give the
table, ``compare.csv`` and ``forces.png`` (the CLI also writes ``compare.html`` with
:func:`pru_upr.viewer.export_html`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pru_upr import budget
from pru_upr.mechanism import Mechanism
from pru_upr.options import Solver
from pru_upr.parameters import Parameters
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]

SOLVERS: tuple[Solver, ...] = ("screw", "pinocchio")

logger = logging.getLogger(__name__)

#: Most samples one comparison accepts by default (``max_samples``, ``--max-samples`` raise it).
MAX_SAMPLES = 1_000_000
#: Cost of one sample of ``pru-upr compare`` end to end (both solvers timed three times, the
#: CSV, the figure and the animation), an upper bound for :func:`compare` alone: measured with
#: ``bench/budgets.py --job compare`` (between 10,000 and 60,000 samples: 60 us and 1.45 kB traced
#: on a loaded machine; 1.8 kB of resident memory a sample at 1,000,000 samples), rounded up.
SAMPLE_COST = budget.Cost("sample", bytes_per_item=2e3, seconds_per_item=60e-6)


def check_samples(samples: int, max_samples: int = MAX_SAMPLES, option: str = "max_samples") -> budget.Estimate:
    """The estimate of comparing ``samples`` samples, or BudgetError above ``max_samples`` (raised by ``option``)."""
    return budget.check(
        "compare", samples, SAMPLE_COST, max_samples, option,
        "compare fewer samples (601 resolve eq. 48 to 1 ms)", name="samples",
    )  # fmt: skip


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

    def __repr__(self) -> str:
        n = len(self.trajectory)
        return (
            f"Comparison({n} samples over {self.trajectory.duration:.3g} s, max |screw - pinocchio| = "
            f"{self.max_difference:.3g} N, {1e6 * self.seconds_screw / n:.3g} vs "
            f"{1e6 * self.seconds_pinocchio / n:.3g} us per sample)"
        )


def _timed(fn: Callable[[], Array], repeats: int) -> tuple[Array, float]:
    """The result of fn and its best wall time over ``repeats`` calls (s)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def compare(
    mech: Mechanism | Parameters, trajectory: Trajectory, repeats: int = 3, *, max_samples: int = MAX_SAMPLES
) -> Comparison:
    """Run both solvers on a trajectory (gravity on, no external load).

    Each solver is warmed up once (model building, first-call compilation) and then timed as
    the best of ``repeats`` runs over the whole trajectory; each stage is logged at INFO.

    Args:
        mech: The mechanism (``robot.mechanism``, whose Pinocchio model is reused) or a parameter set.
        trajectory: The platform motion.
        repeats: Timed runs per solver (the best counts).
        max_samples: The budget: most samples accepted (:data:`MAX_SAMPLES`); more are refused
            before anything is computed, with the estimate of memory and time.

    Raises:
        BudgetError: The trajectory has more than ``max_samples`` samples (with the estimate).
        WorkspaceError, SingularityError: A sample the solvers refuse (the first one named).
    """
    check_samples(len(trajectory), max_samples)
    mech = Mechanism.of(mech)
    mech.check_trajectory(trajectory)
    q = mech.inverse_kinematics(trajectory.eta)
    args = (trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot)
    first = (trajectory.eta[:1], trajectory.eta_dot[:1], trajectory.eta_ddot[:1])
    for solver in SOLVERS:  # warm-up outside the timing
        mech.inverse_dynamics(*first, solver=solver)
    logger.info("screw solver: %d samples, best of %d runs", len(trajectory), max(1, repeats))
    tau_s, t_s = _timed(lambda: mech.inverse_dynamics(*args, solver="screw"), max(1, repeats))
    logger.info("Pinocchio solver: %d samples, best of %d runs", len(trajectory), max(1, repeats))
    tau_p, t_p = _timed(lambda: mech.inverse_dynamics(*args, solver="pinocchio"), max(1, repeats))
    return Comparison(trajectory, q, tau_s, tau_p, t_s, t_p, max(1, repeats))
