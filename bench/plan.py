"""Speed of the time-optimal planner (issue 13): the eq. 48 helix on 1,000 grid points, check included.

Run: ``.venv/bin/python bench/plan.py`` (``bench/bench.py`` calls it). The time is the best of
``--repeats`` plans after one warm-up (numba's cache load, toppra's import); each plan fits the
path through 121 helix points, checks it on 9,991 samples, builds the force coefficients, solves
with toppra (seidel) and checks the result on the 9,991-sample grid with the inverse dynamics and
the motor formula. Target: at most 1 s.
"""

from __future__ import annotations

import argparse
import time

import pru_upr
from pru_upr import planning

TARGET = 1.0  # s


def measure(repeats: int = 3) -> tuple[float, pru_upr.TimeOptimal]:
    """Best wall time (s) of planning the helix on 1,000 grid points, and the last plan."""
    robot = pru_upr.Robot()
    waypoints = planning.paper_waypoints(robot.mechanism)
    result = robot.time_optimal(waypoints, grid=1000, curves=False)  # warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = robot.time_optimal(waypoints, grid=1000, curves=False)
        best = min(best, time.perf_counter() - t0)
    return best, result


def report(repeats: int = 3) -> bool:
    """Print the bench line; True when the target is met."""
    best, r = measure(repeats)
    worst = max(r.max_use.values())
    print(f"{'time-optimal helix, 1,000 grid points + dense check':<52} {best * 1e3:9.1f} ms {best / TARGET:9.2f}x "
          f"{'<= 1x':>10}")
    print(f"  duration {r.duration:.4f} s, {r.rounds} solve(s), largest limit use on the check {worst:.6f}")
    return best <= TARGET


def study() -> None:
    """The figures of the README and docs/planning.md: speed-ups, grids, solvers, toppra's own path."""
    import logging
    import warnings

    import numpy as np
    import toppra as tp
    import toppra.algorithm as ta
    import toppra.constraint as tc

    from pru_upr.drives import motor_torque

    logging.getLogger("toppra").setLevel(logging.CRITICAL)
    robot = pru_upr.Robot()
    wp = planning.paper_waypoints(robot.mechanism)
    r = robot.time_optimal(wp, grid=1000)
    paper = planning.uniform_time_scaling(robot.mechanism, pru_upr.paper_helix())
    rest = planning.uniform_time_scaling(robot.mechanism, r.path.rest_to_rest(1.0))
    print("eq. 48 helix, prototype drives (peak 0.96 N m, 5000 rpm), paper parameters")
    print("  paper timing                               0.6000 s")
    print(f"  paper timing, best uniform scaling         {paper.duration:.4f} s  (x{paper.factor:.3f}, "
          f"{paper.binding})")
    print(f"  rest-to-rest quintic, best uniform scaling {rest.duration:.4f} s  (x{1 / rest.duration:.3f} of 1 s, "
          f"{rest.binding})")
    print(f"  time-optimal (rest to rest)                {r.duration:.4f} s  ({0.6 / r.duration:.2f}x faster than the "
          f"paper, {paper.duration / r.duration:.3f}x than its best uniform scaling)")
    print("  dense-check max use: " + ", ".join(f"{k} {v:.7f}" for k, v in r.max_use.items()))
    print("  time within 2 % of a limit: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in r.binding_share().items()))
    print("\ngrid  solver  duration [s]  solves  max use      time [s]")
    for grid in (101, 201, 401, 1000, 2000):
        for solver in ("seidel", "cvxpy"):
            if solver == "cvxpy" and grid > 201:
                continue
            t0 = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    g = robot.time_optimal(wp, grid=grid, solver=solver, curves=False)
                print(f"{grid:5d} {solver:>7} {g.duration:13.6f} {g.rounds:7d} {max(g.max_use.values()):10.7f} "
                      f"{time.perf_counter() - t0:9.2f}")
            except pru_upr.PruUprError as exc:
                print(f"{grid:5d} {solver:>7}  fails: {str(exc)[:60]}")
    # toppra's own route: JointTorqueConstraint fed with the motor formula, toppra's spline output
    print("\ntoppra's JointTorqueConstraint(inv_dyn = motor torque) on an eta spline through a 61-point tool circle")
    d = robot.drive_arrays
    th = np.linspace(0, 2 * np.pi, 61)
    circle = np.column_stack([0.015 * np.cos(th), 0.015 * np.sin(th), np.full(61, 0.17)])
    eta_w = robot.tool_to_eta(circle)
    ss = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(eta_w, axis=0), axis=1))])
    path = tp.SplineInterpolator(ss, eta_w)

    def inv_dyn(e, ed, edd):  # type: ignore[no-untyped-def]
        e, ed, edd = (np.atleast_2d(v) for v in (e, ed, edd))
        tau = robot.inverse_dynamics(e, ed, edd, solver="screw")
        _, qd, qdd = robot.actuator_motion(e, ed, edd)
        T = motor_torque(d, tau, qd, qdd)
        return T[0] if e.shape[0] == 1 else T

    tl = np.column_stack([-d.peak_torque, d.peak_torque])
    for velocity in (False, True):
        for grid in (101, 201, 401):
            cons = [tc.JointTorqueConstraint(inv_dyn, tl, np.zeros(3), tc.DiscretizationType.Interpolation)]
            if velocity:
                cons.append(tc.JointVelocityConstraint(np.array([[-1.0, 1.0], [-10.0, 10.0], [-10.0, 10.0]])))
            inst = ta.TOPPRA(cons, path, gridpoints=np.linspace(0, ss[-1], grid), solver_wrapper="seidel")
            traj = inst.compute_trajectory(0, 0)
            label = "with an eta-rate bound" if velocity else "torque only"
            if traj is None:
                print(f"  {label:<24} {grid:4d} points: {inst.problem_data.return_code.value}")
                continue
            ts = np.linspace(0, traj.duration, 20 * grid)
            use = np.max(np.abs(inv_dyn(traj(ts), traj(ts, 1), traj(ts, 2))) / d.peak_torque)
            print(f"  {label:<24} {grid:4d} points: {traj.duration:.4f} s, torque use {use:.3f} between samples")
    tool_path = planning.rows.toppra_path(planning.fit_path(robot.mechanism, circle))
    for grid in (101, 201, 401):
        jtc = tc.JointTorqueConstraint(inv_dyn, tl, np.zeros(3), tc.DiscretizationType.Interpolation)
        gp = np.linspace(0, tool_path.path_interval[1], grid)
        inst = ta.TOPPRA([jtc], tool_path, gridpoints=gp, solver_wrapper="seidel")
        K = inst.compute_controllable_sets(0, 0)
        print(f"  {'same, spline in the tool point (m)':<36} {grid:4d} points: backward pass "
              f"{'completes' if np.isfinite(K).all() else 'NaN'}, largest s_dot^2 {np.nanmax(K[:, 1]):.3g}")
    eta_circle = robot.time_optimal(eta_w, kind="eta", grid=401)
    print(f"  this planner, eta waypoints (rescaled parameter), 401 points: {eta_circle.duration:.4f} s, "
          f"max use {max(eta_circle.max_use.values()):.7f}")
    ours = robot.time_optimal(circle, grid=401)
    print(f"  this planner, same circle, 401 points: {ours.duration:.4f} s, max use {max(ours.max_use.values()):.7f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--study", action="store_true", help="also print the README's planning figures")
    args = parser.parse_args()
    report(args.repeats)
    if args.study:
        study()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
