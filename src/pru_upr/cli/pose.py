"""``pru-upr ik``, ``fk`` and ``check``: one pose or one actuator vector."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from pru_upr.cli._common import floats, load_robot


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``ik``, ``fk`` and ``check``."""
    s = subparsers.add_parser("ik", parents=list(parents), help="inverse kinematics of one pose")
    s.add_argument("eta", help="'z alpha beta' in m and rad")
    s.set_defaults(func=run_ik)

    s = subparsers.add_parser("fk", parents=list(parents), help="forward kinematics of one actuator vector")
    s.add_argument("q", help="'q1 q2 q3' in m")
    s.set_defaults(func=run_fk)

    s = subparsers.add_parser("check", parents=list(parents), help="workspace and singularity report of one pose")
    s.add_argument("eta", help="'z alpha beta' in m and rad")
    s.set_defaults(func=run_check)


def run_ik(args: argparse.Namespace) -> int:
    """Inverse kinematics of one pose."""
    robot = load_robot(args)
    q = robot.inverse_kinematics(floats(args.eta, 3, "eta"))
    print("q = " + " ".join(f"{x:.10f}" for x in q) + "  [m]")
    return 0


def run_fk(args: argparse.Namespace) -> int:
    """Forward kinematics of one actuator vector."""
    robot = load_robot(args)
    eta = robot.forward_kinematics(floats(args.q, 3, "q"))
    print("eta = " + " ".join(f"{x:.10f}" for x in eta) + "  [m, rad, rad]")
    return 0


def run_check(args: argparse.Namespace) -> int:
    """Workspace and singularity report of one pose; exit status 1 when it is out of reach."""
    robot = load_robot(args)
    rep = robot.check(floats(args.eta, 3, "eta"))
    print(f"reachable: {bool(rep.reachable)}" + (f" ({rep.reason})" if not rep.reachable else ""))
    if rep.reachable:
        print("q = " + " ".join(f"{x:.10f}" for x in rep.q) + "  [m]")
        print(f"condition number of J_d: {rep.actuator_condition:.4g}")
        print(f"condition number of the actuation + constraint wrenches: {rep.parallel_condition:.4g}")
        print(f"singular (either above {rep.limit:.0e}): {bool(rep.singular)}")
    return 0 if rep.reachable else 1
