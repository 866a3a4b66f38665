"""``pru-upr ik``, ``fk`` and ``check``: one pose or one actuator vector."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from pru_upr.cli._common import floats, load_robot, refuse_singular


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
    """Inverse kinematics of one pose; refused, as by the solvers, near det J_d = 0 or on the other mode."""
    robot = load_robot(args)
    eta = floats(args.eta, 3, "eta")
    q = robot.inverse_kinematics(eta)
    refuse_singular(robot, eta)
    print("q = " + " ".join(f"{x:.10f}" for x in q) + "  [m]")
    return 0


def run_fk(args: argparse.Namespace) -> int:
    """Forward kinematics of one actuator vector."""
    robot = load_robot(args)
    eta = robot.forward_kinematics(floats(args.q, 3, "q"))
    refuse_singular(robot, eta)
    print("eta = " + " ".join(f"{x:.10f}" for x in eta) + "  [m, rad, rad]")
    return 0


def run_check(args: argparse.Namespace) -> int:
    """Workspace and singularity report of one pose.

    One rule for the exit status: 0 when the solvers accept the pose (reachable, within the
    limits, regular and on the paper's assembly mode), 1 when they refuse it (the last line says
    why), 2 on bad input.
    """
    robot = load_robot(args)
    rep = robot.check(floats(args.eta, 3, "eta"))
    print(f"reachable: {bool(rep.reachable)}" + (f" ({rep.reason})" if not rep.reachable else ""))
    if rep.reachable:
        print("q = " + " ".join(f"{x:.10f}" for x in rep.q) + "  [m]")
        print(f"condition number of J_d (Frobenius): {rep.actuator_condition:.4g} (limit {rep.limit:.4g})")
        print(
            f"condition number of the actuation + constraint wrenches: {rep.parallel_condition:.4g} "
            f"(limit {rep.parallel_limit:.0e})"
        )
        print(f"singular: {bool(rep.singular)}")
        mode = "the paper's" if rep.assembly_mode == rep.paper_mode else "NOT the paper's (the solvers refuse it)"
        print(f"assembly mode: {mode} (sign of det J_d {rep.assembly_mode:+.0f}, the paper's {rep.paper_mode:+.0f})")
    if rep.ok:
        print("usable: yes (the solvers accept this pose)")
        return 0
    why = (
        "out of reach" if not rep.reachable
        else "singular" if rep.singular else "on the other assembly mode"
    )  # fmt: skip
    print(f"usable: no ({why}; the solvers refuse this pose)")
    return 1
