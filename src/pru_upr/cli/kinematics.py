"""``pru-upr kinematics``: the inverse kinematics along a trajectory, as a table."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from pru_upr.cli._common import add_trajectory_arguments, load_robot, load_trajectory
from pru_upr.reports import kinematics_table


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``kinematics``."""
    s = subparsers.add_parser("kinematics", parents=list(parents), help="inverse kinematics along a trajectory")
    add_trajectory_arguments(s)
    s.add_argument("--rows", type=int, default=13, help="rows to print")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the inverse kinematics of a trajectory."""
    robot = load_robot(args)
    traj = load_trajectory(args.trajectory, args.samples, robot)
    robot.check_trajectory(traj)
    q = robot.inverse_kinematics(traj.eta)
    rep = robot.check(traj.eta)
    every = max(1, len(traj) // max(1, args.rows))
    sys.stdout.write(kinematics_table(traj.t, traj.eta, q, rep.actuator_condition, every))
    return 0
