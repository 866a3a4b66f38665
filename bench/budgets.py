"""The per-item costs behind every budget of :mod:`pru_upr.budget` (issue 24).

Run: ``.venv/bin/python bench/budgets.py [--job plan|simulate|compare]``. For each job it runs two
sizes and prints the marginal cost per item between them: wall time (without tracing) and peak
traced memory (``tracemalloc``, which numpy reports its arrays to). The constants next to each
budget (``planning._GRID_COST``, ``screw.forward._STEP_COST``, ``compare._SAMPLE_COST``) are
these figures rounded up. Timings on a shared machine are noisy: run it on a quiet one.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

import pru_upr
from pru_upr import planning


def _cost(run: Callable[[int], object], small: int, large: int) -> tuple[float, float]:
    """Marginal seconds and peak bytes per item between sizes ``small`` and ``large``."""
    run(small)  # warm-up: numba cache, imports
    secs, peaks = [], []
    for n in (small, large):
        t0 = time.perf_counter()
        run(n)
        secs.append(time.perf_counter() - t0)
        tracemalloc.start()
        run(n)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    return (secs[1] - secs[0]) / (large - small), (peaks[1] - peaks[0]) / (large - small)


def plan(robot: pru_upr.Robot) -> tuple[float, float]:
    """Time-optimal helix, check included (``time_optimal``, curves on as the CLI has them)."""
    waypoints = planning.paper_waypoints(robot)
    return _cost(lambda n: robot.time_optimal(waypoints, grid=n), 1000, 5000)


def simulate(robot: pru_upr.Robot) -> tuple[float, float]:
    """Screw-path simulation held at rest by its gravity forces (runs its whole duration)."""
    eta0 = pru_upr.paper_helix(samples=3).eta[0]
    tau = robot.inverse_dynamics(eta0, np.zeros(3), np.zeros(3))

    def run(n: int) -> object:
        sim = robot.simulate(eta0, solver="screw", tau=tau, duration=n * 1e-3, dt=1e-3)
        assert len(sim.t) == n + 1, sim.stop_reason
        return sim

    return _cost(run, 20_000, 200_000)


def simulate_callable(robot: pru_upr.Robot) -> tuple[float, float]:
    """The same simulation with a Python controller returning those forces (the Python RK4 loop)."""
    eta0 = pru_upr.paper_helix(samples=3).eta[0]
    tau = robot.inverse_dynamics(eta0, np.zeros(3), np.zeros(3))

    def run(n: int) -> object:
        sim = robot.simulate(eta0, solver="screw", controller=lambda t, e, ed: tau, duration=n * 1e-3, dt=1e-3)
        assert len(sim.t) == n + 1, sim.stop_reason
        return sim

    return _cost(run, 2_000, 10_000)


def track(robot: pru_upr.Robot) -> tuple[float, float]:
    """``Robot.track`` with the built-in PD on the screw path, the helix stretched over the run."""

    def run(n: int) -> object:
        t = np.arange(n + 1) / 1000.0
        ref = pru_upr.paper_helix(t * (0.6 / t[-1]))
        ref = pru_upr.Trajectory(t, ref.eta, ref.eta_dot * (0.6 / t[-1]), ref.eta_ddot * (0.6 / t[-1]) ** 2)
        res = robot.track(ref, "pd")
        assert len(res.t) == n + 1, res.stop_reason
        return res

    return _cost(run, 20_000, 100_000)


def compare(robot: pru_upr.Robot) -> tuple[float, float]:
    """``pru-upr compare --samples N`` end to end: both solvers, compare.csv, forces.png, compare.html."""
    from pru_upr.cli import main

    out = tempfile.mkdtemp()

    def run(n: int) -> object:
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["compare", "--samples", str(n), "--out", out]) == 0
        return None

    return _cost(run, 10_000, 60_000)


JOBS = {
    "plan": (plan, "grid point"),
    "simulate": (simulate, "RK4 step"),
    "simulate-callable": (simulate_callable, "RK4 step"),
    "track": (track, "control sample"),
    "compare": (compare, "sample"),
}


def main() -> None:
    """Print the cost per item of each job asked for."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--job", choices=sorted(JOBS), action="append")
    args = parser.parse_args()
    robot = pru_upr.Robot()
    for name in args.job or sorted(JOBS):
        fn, item = JOBS[name]
        secs, peak = fn(robot)
        print(f"{name:<10} {secs * 1e6:10.2f} us and {peak / 1e3:10.2f} kB per {item}", flush=True)


if __name__ == "__main__":
    main()
