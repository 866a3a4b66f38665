"""``pru-upr kinematics``: the inverse kinematics along a trajectory, as a table."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from pru_upr.cli._common import add_trajectory_arguments, at_file_line, load_robot, load_trajectory_with_lines
from pru_upr.errors import InputError
from pru_upr.reports import kinematics_table


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``kinematics``."""
    s = subparsers.add_parser("kinematics", parents=list(parents), help="inverse kinematics along a trajectory")
    add_trajectory_arguments(s)
    s.add_argument("--rows", type=int, default=13, help="rows to print, first sample to last (default 13)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the inverse kinematics of a trajectory."""
    robot = load_robot(args)
    if args.rows < 1:
        raise InputError(f"--rows must be at least 1, got {args.rows}", name="rows")
    traj, lines = load_trajectory_with_lines(args.trajectory, args.samples, robot)
    with at_file_line(args.trajectory, lines):  # a refused sample by its file line
        robot.check_trajectory(traj)
    q = robot.inverse_kinematics(traj.eta)
    rep = robot.check(traj.eta)
    sys.stdout.write(kinematics_table(traj.t, traj.eta, q, rep.actuator_condition, rows=args.rows))
    return 0
