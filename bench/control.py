"""Closed-loop simulation speed (issue 12): simulated time over wall time, 1 kHz control, RK4, in one run.

Run: ``.venv/bin/python bench/control.py`` (``bench/bench.py`` runs it too). The reference is the
paper's helix continued to 1.5 s (inside the workspace), 1500 samples at 1 kHz, one RK4 step per
sample. Each figure is the best of several repeats of a whole ``Robot.track`` call (set-up,
loop and result), so that a busy machine slows the run less than it slows each number.

Targets:
- screw path, built-in controller: at least 100x real time;
- screw path, a Python callable controller: at least 20x real time;
- Pinocchio path (constraintDynamics, four KKT solves per step): at least 10x real time.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import pru_upr
from pru_upr import control

#: Simulated span of the reference (s) and the control rate (Hz).
SPAN = 1.5
RATE = 1000.0


def best_of(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Smallest wall time and smallest CPU time of one call of fn over ``repeats`` repeats (s)."""
    wall = cpu = float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def measure(repeats: int = 5) -> list[tuple[str, float, float, float | None]]:
    """(name, simulated/wall ratio, simulated/CPU ratio, target) rows, measured now."""
    robot = pru_upr.Robot()
    ref = pru_upr.paper_helix(np.arange(int(SPAN * RATE) + 1) / RATE)
    kp, kd = control.default_gains(control.PD(), robot.params, ref.eta, RATE)
    q_ref, qd_ref, _ = robot.actuator_motion(ref.eta, ref.eta_dot, ref.eta_ddot)

    def python_pd(t: float, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        k = round(t * RATE)
        return kp * (q_ref[k] - q) + kd * (qd_ref[k] - q_dot)

    runs: list[tuple[str, Callable[[], object], float | None]] = [
        ("screw path, built-in PD", lambda: robot.track(ref, "pd"), 100.0),
        ("screw path, built-in computed torque", lambda: robot.track(ref, "computed-torque"), 100.0),
        ("screw path, Python callable PD", lambda: robot.track(ref, python_pd), 20.0),
        ("Pinocchio path, built-in PD", lambda: robot.track(ref, "pd", solver="pinocchio"), 10.0),
    ]
    rows = []
    for name, fn, target in runs:
        r = fn()  # warm-up: compiled code loaded, Pinocchio model built
        assert isinstance(r, control.TrackResult) and r.stop_reason == "", r
        wall, cpu = best_of(fn, repeats if "Pinocchio" not in name else max(2, repeats // 2))
        rows.append((name, SPAN / wall, SPAN / cpu, target))
    return rows


def report(rows: list[tuple[str, float, float, float | None]]) -> bool:
    """Print the rows; True when every target is met (on wall time).

    The CPU-time ratio (simulated time over this process's CPU time) is printed beside it: on a
    machine shared with other jobs it shows what the code does when it has a core to itself.
    """
    title = f"closed loop, 1 kHz, RK4, {SPAN:g} s of the helix"
    print(f"{title:<52} {'x real time':>12} {'(CPU time)':>11} {'target':>10}")
    ok = True
    for name, ratio, cpu_ratio, target in rows:
        tgt = f">= {target:g}x" if target is not None else ""
        print(f"{name:<52} {ratio:11.1f}x {cpu_ratio:10.1f}x {tgt:>10}")
        ok = ok and (target is None or ratio >= target)
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    ok = report(measure(args.repeats))
    print("all control targets met" if ok else "SOME CONTROL TARGETS MISSED")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
