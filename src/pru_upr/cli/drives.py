"""``pru-upr drives``: motor torque, speed and the servo sizing report along a trajectory."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import at_file_line, load_robot, load_trajectory_with_lines
from pru_upr.cli._common import wrench as wrench_arg
from pru_upr.options import DEFAULT_SOLVER, SOLVERS


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``drives``."""
    from pru_upr.sizing import INERTIA_RATIO_GUIDELINE

    s = subparsers.add_parser(
        "drives", parents=list(parents), help="motor torque, speed and a servo sizing report along a trajectory"
    )
    s.add_argument("--trajectory", default="paper", help="'paper' (eq. 48) or a trajectory CSV (default: paper)")
    s.add_argument("--samples", type=int, default=601, help="samples of eq. 48 with --trajectory paper")
    s.add_argument("--solver", choices=SOLVERS, default=DEFAULT_SOLVER, help="default: %(default)s")
    s.add_argument("--inertia-ratio", type=float, default=INERTIA_RATIO_GUIDELINE,
                   help="inertia-ratio guideline (default: %(default)s)")  # fmt: skip
    s.add_argument("--wrench", help="'fx fy fz mx my mz': load on the platform at the tool point (N, N m)")
    s.add_argument("--out", default="out/drives", help="output folder (default: %(default)s)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the sizing report; write drives.csv, drives_report.csv and drives.png."""
    from pru_upr.plots import plot_drive_sizing

    robot = load_robot(args)
    traj, lines = load_trajectory_with_lines(args.trajectory, args.samples, robot)
    wrench = wrench_arg(args.wrench) if args.wrench else None
    with at_file_line(args.trajectory, lines):
        report = robot.size_drives(traj, solver=args.solver, wrench=wrench, inertia_ratio_limit=args.inertia_ratio)
    print(report.table())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = [report.loads.to_csv(out / "drives.csv"), report.to_csv(out / "drives_report.csv")]
    plot_drive_sizing(report).savefig(out / "drives.png", dpi=110)
    written.append(out / "drives.png")
    for path in written:
        print(f"wrote {path}")
    return 0
