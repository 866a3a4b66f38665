"""Closed-loop simulation speed (issue 12): simulated time over wall time, 1 kHz control, RK4, in one run.

Run: ``.venv/bin/python bench/control.py`` (``bench/bench.py`` runs it too). The reference is the
paper's helix continued to 1.5 s (inside the workspace), 1500 samples at 1 kHz, one RK4 step per
sample. Each run is a whole ``Robot.track`` call (set-up, loop and result).

Targets:
- screw path, built-in controller: at least 100x real time;
- screw path, a Python callable controller: at least 20x real time;
- Pinocchio path (constraintDynamics, four KKT solves per step): at least 10x real time.

The targets are times on the clock, and they were set on a machine where one constraint solve
took "about 9 us" (the issue's words). This machine's speed drifts by a factor of two within
minutes, so the bench runs in rounds: each round times one ``constraintDynamics`` solve of the
Pinocchio plant (its settings, at a helix state; the best of a few blocks of calls) and then
each case once. Printed per case:

- ``x real time``: the best round (the verdict against the target is on this);
- ``(CPU time)``: the same with the process's CPU time, the best round;
- ``at 9 us/solve``: the median over the rounds of the round's ratio times its own solve time
  over 9 us, i.e. the ratio on a machine whose solve takes the issue's 9 us. It says how far the
  machine's speed explains a miss; it is not the verdict.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from timing import best_of

import pru_upr
from pru_upr import control

#: Simulated span of the reference (s) and the control rate (Hz).
SPAN = 1.5
RATE = 1000.0
#: The constraint solve the issue's targets were set with (s).
ISSUE_SOLVE = 9e-6


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """Wall and CPU time of one call of fn (s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def solve_timer(robot: pru_upr.Robot) -> tuple[Callable[[], float], Callable[[], float]]:
    """Functions timing one constraintDynamics solve and one pin.rnea (s, best of 3 blocks of 500)."""
    import pinocchio as pin

    from pru_upr.drives import DriveArrays
    from pru_upr.pinocchio.track import _Plant

    owner = robot.pinocchio
    plant = _Plant(owner, DriveArrays.of(robot.params.drives).armature)
    h = pru_upr.paper_helix(np.array([0.3]))
    q, v, a = (x[0] for x in owner.tree_motion(h.eta, h.eta_dot, h.eta_ddot))
    tau = np.zeros(plant.model.nv)
    m, d, cms, cds, prox = plant.model, plant.data, plant.cms, plant.cds, plant.prox
    rnea_data = m.createData()

    return (lambda: best_of(lambda: pin.constraintDynamics(m, d, q, v, tau, cms, cds, prox), 3, 500),
            lambda: best_of(lambda: pin.rnea(m, rnea_data, q, v, a), 3, 500))  # fmt: skip


Row = tuple[str, float, float, float, float | None]


def measure(rounds: int = 8) -> tuple[list[Row], float, float]:
    """Rows (name, best ratio, best CPU ratio, median scaled ratio, target), and the median solve and rnea times (s)."""
    robot = pru_upr.Robot()
    ref = pru_upr.paper_helix(np.arange(int(SPAN * RATE) + 1) / RATE)
    kp, kd = control.default_gains(control.PD(), robot.params, ref.eta, RATE)
    q_ref, qd_ref, _ = robot.actuator_motion(ref.eta, ref.eta_dot, ref.eta_ddot)

    def python_pd(t: float, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        k = round(t * RATE)
        return kp * (q_ref[k] - q) + kd * (qd_ref[k] - q_dot)

    cases: list[tuple[str, Callable[[], object], float | None]] = [
        ("screw path, built-in PD", lambda: robot.track(ref, "pd"), 100.0),
        ("screw path, built-in computed torque", lambda: robot.track(ref, "computed-torque"), 100.0),
        ("screw path, Python callable PD", lambda: robot.track(ref, python_pd), 20.0),
        ("Pinocchio path, built-in PD", lambda: robot.track(ref, "pd", solver="pinocchio"), 10.0),
    ]
    for _, fn, _ in cases:
        r = fn()  # warm-up: compiled code loaded, Pinocchio model built
        assert isinstance(r, control.TrackResult) and r.stop_reason == "", r
    solve_time, rnea_time = solve_timer(robot)
    wall = np.empty((rounds, len(cases)))
    cpu = np.empty((rounds, len(cases)))
    solves, rneas = np.empty(rounds), np.empty(rounds)
    for i in range(rounds):
        solves[i], rneas[i] = solve_time(), rnea_time()
        for j, (_, fn, _) in enumerate(cases):
            wall[i, j], cpu[i, j] = timed(fn)
    ratio, cpu_ratio = SPAN / wall, SPAN / cpu
    scaled = ratio * (solves / ISSUE_SOLVE)[:, None]
    rows = [(name, float(ratio[:, j].max()), float(cpu_ratio[:, j].max()), float(np.median(scaled[:, j])), target)
            for j, (name, _, target) in enumerate(cases)]  # fmt: skip
    return rows, float(np.median(solves)), float(np.median(rneas))


def report(measured: tuple[list[Row], float, float]) -> bool:
    """Print the rows; True when every target is met (on wall time, the best round).

    The CPU-time ratio (simulated time over this process's CPU time) is printed beside it: on a
    machine shared with other jobs it shows what the code does when it has a core to itself.
    """
    rows, solve, rnea = measured
    title = f"closed loop, 1 kHz, RK4, {SPAN:g} s of the helix"
    print(f"{title:<52} {'x real time':>12} {'(CPU time)':>11} {'at 9 us/solve':>14} {'target':>10}")
    ok = True
    for name, ratio, cpu_ratio, scaled, target in rows:
        tgt = f">= {target:g}x" if target is not None else ""
        print(f"{name:<52} {ratio:11.1f}x {cpu_ratio:10.1f}x {scaled:13.1f}x {tgt:>10}")
        ok = ok and (target is None or ratio >= target)
    print(f"one constraintDynamics solve {solve * 1e6:.1f} us and one pin.rnea {rnea * 1e6:.2f} us here "
          "(medians over the rounds); the issue's machine: about 9 us a solve")  # fmt: skip
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=8)
    args = parser.parse_args()
    ok = report(measure(args.rounds))
    print("all control targets met" if ok else "SOME CONTROL TARGETS MISSED")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
