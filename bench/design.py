"""Speed of the design search (issue 23): one evaluation, Dask's overhead, 2 workers against 1.

Run: ``.venv/bin/python bench/design.py [--designs N]``. Three figures, each on the same N designs
(the paper's and N - 1 drawn from ``DesignSpace.around(paper)`` with a fixed seed), on
``Task.paper()`` (567 poses, the 61-point helix planned on 200 grid points, clearance at 21 poses):

1. **evaluation cost on one core**: the median wall time of ``evaluate_design`` in this process
   pinned to one CPU (``os.sched_setaffinity``, which also keeps the screw kernel on one thread),
   after a warm-up evaluation. Target: below 0.5 s.
2. **Dask's overhead per evaluation**: the N designs on a ``LocalCluster`` of one worker process
   (one thread), submitted as one batch and gathered in order, after a warm-up on the worker;
   overhead = (wall time - the sum of the evaluations' own times on the worker) / N, as a share
   of the median evaluation. Target: below 5 %.
3. **throughput on 2 workers against 1**: designs per second of the same batch on a
   ``LocalCluster`` of two worker processes over one of one (both warmed up). Target: 1.7x.
   With it, the evaluations' CPU time over their wall time on the workers: the share of a core
   each worker got (100 % on an idle machine), and the machine's own ceiling: the same ratio for
   two plain processes (``multiprocessing``, no Dask, no numpy) on pure-Python work.

The machine is shared: figures taken while others load it are slower and the 2-worker ratio is
lower than on an idle machine (``os.getloadavg()`` is printed with them).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from pru_upr.design import DesignSpace, Task, evaluate_design
from pru_upr.parameters import Parameters

TARGET_EVAL = 0.5  # s
TARGET_OVERHEAD = 0.05  # share of one evaluation
TARGET_SPEEDUP = 1.7


def designs(space: DesignSpace, n: int) -> np.ndarray:
    """The paper's design and n - 1 seeded random designs of the space."""
    rng = np.random.default_rng(23)
    X = space.lower + (space.upper - space.lower) * rng.random((n, len(space.names)))
    X[0] = space.start
    return X


def one_core(space: DesignSpace, task: Task, X: np.ndarray) -> list[float]:
    """Wall time (s) of each evaluation in this process, pinned to one CPU."""
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(before)})
    try:
        evaluate_design(space, task, X[0])  # warm-up: numba's cache, toppra's import, Coal
        out = []
        for x in X:
            t0 = time.perf_counter()
            evaluate_design(space, task, x)
            out.append(time.perf_counter() - t0)
        return out
    finally:
        os.sched_setaffinity(0, before)


def stages(params: Parameters, task: Task, repeats: int = 5) -> dict[str, float]:
    """Median wall time (s) of each stage of one evaluation (the package functions evaluate calls), one core."""
    from pru_upr import kinematics as kin
    from pru_upr.manipulability import manipulability
    from pru_upr.pinocchio import ClosedLoopModel
    from pru_upr.pinocchio.collision import SelfCollision
    from pru_upr.planning import time_optimal

    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(before)})
    grid = task.grid()
    times: dict[str, list[float]] = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        times.setdefault(name, []).append(time.perf_counter() - t0)
        return out

    try:
        for _ in range(repeats + 1):
            timed("coverage (kinematics.check)", lambda: kin.check(params.geometry, grid, params.limits))
            timed("DME (manipulability)", lambda: manipulability(params, grid))
            plan = timed("path (time_optimal)", lambda: time_optimal(
                params, task.waypoints, "tool", grid=task.plan_grid, curves=False))
            sc = timed("collision model (SelfCollision)", lambda: SelfCollision(ClosedLoopModel(params)))
            idx = np.linspace(0, len(plan.t) - 1, task.clearance_samples).astype(int)
            timed("clearance (Coal distances)", lambda: sc.min_distance(np.asarray(plan.eta)[idx]))
    finally:
        os.sched_setaffinity(0, before)
    return {k: statistics.median(v[1:]) for k, v in times.items()}


def on_cluster(space: DesignSpace, task: Task, X: np.ndarray, workers: int) -> tuple[float, list[float], float]:
    """(wall time of the batch, the evaluations' own times, their CPU share) on a LocalCluster of ``workers``."""
    import distributed

    with (
        distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": ":0"},
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        client.wait_for_workers(workers)
        client.run(evaluate_design, space, task, X[0])  # warm-up on every worker
        t0 = time.perf_counter()
        futures = [client.submit(evaluate_design, space, task, x, pure=False) for x in X]
        rows = client.gather(futures)
        wall = time.perf_counter() - t0
    share = sum(r["cpu_seconds"] for r in rows) / sum(r["seconds"] for r in rows)
    return wall, [r["seconds"] for r in rows], share


def _burn(n: int) -> float:
    """Pure-Python work (no numpy, no Dask): its wall time (s)."""
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i
    return time.perf_counter() - t0


def machine_ceiling(tasks: int = 8, n: int = 5_000_000) -> float:
    """Throughput of 2 plain processes against 1 on the same pure-Python tasks: what the machine gives now."""
    import multiprocessing

    walls = []
    for procs in (1, 2):
        with multiprocessing.get_context("spawn").Pool(procs) as pool:
            pool.map(_burn, [1000] * procs)  # start-up
            t0 = time.perf_counter()
            pool.map(_burn, [n] * tasks)
            walls.append(time.perf_counter() - t0)
    return walls[0] / walls[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=40, help="designs per measurement (default 40)")
    args = ap.parse_args()
    space, task = DesignSpace.around(Parameters.paper()), Task.paper()
    X = designs(space, args.designs)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; {len(X)} designs of Task.paper()")
    for name, sec in stages(Parameters.paper(), task).items():
        print(f"  stage: {name:<44} {sec * 1e3:8.1f} ms")
    single = one_core(space, task, X)
    cost = statistics.median(single)
    print(f"{'one evaluation on one core (median)':<48} {cost * 1e3:8.1f} ms  target < {TARGET_EVAL * 1e3:.0f} ms  "
          f"(min {min(single) * 1e3:.1f}, max {max(single) * 1e3:.1f} ms)")
    wall1, own1, cpu1 = on_cluster(space, task, X, 1)
    overhead = (wall1 - sum(own1)) / len(X)
    share = overhead / statistics.median(own1)
    print(f"{'Dask overhead per evaluation (1 worker)':<48} {overhead * 1e3:8.1f} ms  = {100 * share:.1f} % of one "
          f"evaluation on the worker ({statistics.median(own1) * 1e3:.1f} ms); target < {100 * TARGET_OVERHEAD:.0f} %")
    wall2, _, cpu2 = on_cluster(space, task, X, 2)
    speedup = wall1 / wall2
    print(f"{'throughput, 2 workers against 1':<48} {speedup:8.2f} x   ({len(X) / wall1:.2f} vs "
          f"{len(X) / wall2:.2f} designs/s); target >= {TARGET_SPEEDUP}x")
    print(f"  the machine's ceiling now: 2 plain processes against 1 on pure-Python work: {machine_ceiling():.2f} x")
    print(f"  CPU time / wall time of the evaluations: {100 * cpu1:.0f} % on 1 worker, {100 * cpu2:.0f} % per worker "
          "on 2 (below 100 %: other processes share the cores)")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
