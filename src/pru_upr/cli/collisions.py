"""``pru-upr collisions``: self-collision clearance along a trajectory (Coal)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from pru_upr.cli._common import add_trajectory_arguments, at_file_line, load_robot, load_trajectory_with_lines


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``collisions``."""
    s = subparsers.add_parser("collisions", parents=list(parents), help="self-collision clearance along a trajectory")
    add_trajectory_arguments(s)
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the clearance report; exit status 1 when two bodies touch."""
    robot = load_robot(args)
    traj, lines = load_trajectory_with_lines(args.trajectory, args.samples, robot)
    with at_file_line(args.trajectory, lines):  # a refused sample by its file line
        robot.check_trajectory(traj)
    c = robot.min_distance(traj)
    print(c)
    return 0 if c.collision_free else 1
