"""``pru-upr plan``: the time-optimal motion along a tool path, within the drives' limits.

Plans with :meth:`pru_upr.robot.Robot.time_optimal`, prints :func:`pru_upr.reports.plan_table`
(the duration and the binding limits; for ``--path paper`` also the paper's 0.6 s and the best
uniform time scaling of its timing) and writes ``plan.csv`` (a trajectory CSV, which every other
command reads) and ``plan.png`` (:func:`pru_upr.plots.plan_figure`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import announce, helix, load_robot


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``plan``."""
    s = subparsers.add_parser(
        "plan", parents=list(parents), help="time-optimal motion along a tool path within the drives' limits"
    )
    s.add_argument("--path", default="paper", help="'paper' (the eq. 48 helix) or a CSV of waypoints (x, y, z)")
    s.add_argument("--kind", choices=("tool", "eta"), default="tool", help="waypoints are tool points (default) or eta")
    s.add_argument("--feed", type=float, metavar="M_PER_S", help="tool-point speed limit (m/s)")
    s.add_argument("--acceleration", type=float, metavar="M_PER_S2", help="tool-point acceleration limit (m/s^2)")
    s.add_argument("--grid", type=int, default=1000, help="planning grid points (default 1000)")
    s.add_argument(
        "--max-grid", type=int, default=100_000, metavar="N",
        help="budget: most grid points accepted (default 100,000); larger grids are refused with their estimate",
    )  # fmt: skip
    s.add_argument("--out", default="out/plan", help="output folder (default out/plan)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan, print the duration and the binding limits, write plan.csv and plan.png."""
    from pru_upr import budget, planning, plots, reports

    job = f"time_optimal(grid={args.grid})"
    est = budget.check(job, args.grid, planning.GRID_COST, args.max_grid, "--max-grid", "plan on a coarser grid")
    robot = load_robot(args)
    if args.path == "paper":
        waypoints, kind = planning.paper_waypoints(robot.mechanism), "tool"
    else:
        waypoints, kind = planning.read_waypoints(args.path), args.kind
    announce("plan", f"{args.grid:,} grid points", est)
    result = robot.time_optimal(
        waypoints, kind, tool_speed=args.feed, tool_acceleration=args.acceleration, grid=args.grid,
        max_grid=args.max_grid,
    )  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(reports.plan_table(result))
    if args.path == "paper":
        uni = planning.uniform_time_scaling(
            robot.mechanism, helix(robot, 601), tool_speed=args.feed, tool_acceleration=args.acceleration
        )
        print(
            f"eq. 48 helix: paper 0.6 s; best uniform time scaling {uni.duration:.4f} s (x{uni.factor:.3f}, "
            f"bound by {uni.binding}); time-optimal {result.duration:.4f} s ({0.6 / result.duration:.2f}x the paper)"
        )
    csv_path = out / "plan.csv"
    result.to_csv(csv_path)
    png = out / "plan.png"
    plots.plan_figure(result).savefig(png, dpi=120)
    print(f"wrote {csv_path}")
    print(f"wrote {png}")
    return 0
