"""Closed-loop simulation speed (issue 12): simulated time over wall time, 1 kHz control, RK4, in one run.

Run: ``.venv/bin/python bench/control.py`` (``bench/bench.py`` runs it too). The reference is the
paper's helix continued to 1.5 s (inside the workspace), 1500 samples at 1 kHz, one RK4 step per
sample. Each figure is the best of several repeats of a whole ``Robot.track`` call (set-up,
loop and result), so that a busy machine slows the run less than it slows each number.

Targets:
- screw path, built-in controller: at least 100x real time;
- screw path, a Python callable controller: at least 20x real time;
- Pinocchio path (constraintDynamics, four KKT solves per step): at least 10x real time.

The targets are times on the clock, and they were set on a machine where one constraint solve
took "about 9 us" (the issue's words). So the same run also times one ``constraintDynamics``
solve of the Pinocchio plant (its settings, at a helix state) and one ``pin.rnea`` on the same
tree, and prints each ratio once more scaled to a 9 us solve (ratio x solve time / 9 us). The
verdict is on the clock; the scaled column says how far the machine's speed explains a miss.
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


#: The constraint solve the issue's targets were set with (s).
ISSUE_SOLVE = 9e-6


def calibration(robot: pru_upr.Robot, repeats: int) -> tuple[float, float]:
    """(one constraintDynamics solve, one pin.rnea) in s on the Pinocchio plant's tree, best of ``repeats``."""
    import pinocchio as pin

    from pru_upr.drives import DriveArrays
    from pru_upr.pinocchio.track import _Plant

    owner = robot.pinocchio
    plant = _Plant(owner, DriveArrays.of(robot.params.drives).armature)
    h = pru_upr.paper_helix(np.array([0.3]))
    q, v, a = owner.tree_motion(h.eta, h.eta_dot, h.eta_ddot)
    q, v, a = q[0], v[0], a[0]
    tau = np.zeros(plant.model.nv)
    m, d, cms, cds, prox = plant.model, plant.data, plant.cms, plant.cds, plant.prox

    def per_call(fn: Callable[[], object], inner: int = 2000) -> float:
        def block() -> None:
            for _ in range(inner):
                fn()

        return best_of(block, repeats)[0] / inner

    solve = per_call(lambda: pin.constraintDynamics(m, d, q, v, tau, cms, cds, prox))
    rnea_data = m.createData()
    rnea = per_call(lambda: pin.rnea(m, rnea_data, q, v, a))
    return solve, rnea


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
        # a screw run takes tens of ms: many repeats, so that a busy host slows the best one less
        wall, cpu = best_of(fn, 3 * repeats if "Pinocchio" not in name else max(2, repeats))
        rows.append((name, SPAN / wall, SPAN / cpu, target))
    solve, rnea = calibration(robot, max(3, repeats))
    rows.append((f"calibration: one constraintDynamics solve {solve * 1e6:.1f} us, one pin.rnea {rnea * 1e6:.2f} us",
                 solve, rnea, None))  # fmt: skip
    return rows


def report(rows: list[tuple[str, float, float, float | None]]) -> bool:
    """Print the rows; True when every target is met (on wall time).

    The CPU-time ratio (simulated time over this process's CPU time) is printed beside it: on a
    machine shared with other jobs it shows what the code does when it has a core to itself.
    The last row is the calibration of :func:`calibration`; each ratio is printed once more
    scaled to the issue's 9 us solve.
    """
    *runs, (cal_name, solve, _, _) = rows
    scale = solve / ISSUE_SOLVE
    title = f"closed loop, 1 kHz, RK4, {SPAN:g} s of the helix"
    print(f"{title:<52} {'x real time':>12} {'(CPU time)':>11} {'at 9 us/solve':>14} {'target':>10}")
    ok = True
    for name, ratio, cpu_ratio, target in runs:
        tgt = f">= {target:g}x" if target is not None else ""
        print(f"{name:<52} {ratio:11.1f}x {cpu_ratio:10.1f}x {ratio * scale:13.1f}x {tgt:>10}")
        ok = ok and (target is None or ratio >= target)
    print(f"{cal_name} (the issue: about 9 us a solve; scale {scale:.2f})")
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
