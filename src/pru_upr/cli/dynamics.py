"""``pru-upr inverse-dynamics`` and ``mobility``: actuator forces of a trajectory, and the closures' mobility."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from pru_upr.cli._common import floats, helix, load_robot
from pru_upr.options import DEFAULT_SOLVER, SOLVERS
from pru_upr.reports import forces_table, write_forces_csv


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``inverse-dynamics`` and ``mobility``."""
    s = subparsers.add_parser("inverse-dynamics", parents=list(parents), help="actuator forces of a trajectory CSV")
    s.add_argument("--input", required=True, help="'paper' (eq. 48) or a trajectory CSV (t, z, alpha, beta, rates)")
    s.add_argument("--samples", type=int, default=601, help="samples of eq. 48 with --input paper")
    s.add_argument("--solver", choices=SOLVERS, default=DEFAULT_SOLVER)
    s.add_argument("--output", help="CSV to write: t, tau1, tau2, tau3 (a short table is printed either way)")
    s.add_argument("--wrench", help="'fx fy fz mx my mz': load on the platform at the tool point (N, N m)")
    s.set_defaults(func=run_inverse_dynamics)

    s = subparsers.add_parser("mobility", parents=list(parents), help="mobility report of the loop closures")
    s.add_argument("--eta", help="'z alpha beta' (default: a level pose at mid height)")
    s.set_defaults(func=run_mobility)


def run_inverse_dynamics(args: argparse.Namespace) -> int:
    """Actuator forces of a user's trajectory (CSV) or of eq. (48), with either solver."""
    from pru_upr.errors import SingularityError, WorkspaceError
    from pru_upr.trajectory import read_csv

    robot = load_robot(args)
    if args.input == "paper":
        traj = helix(robot, args.samples)
        lines = list(range(2, len(traj) + 2))
    else:
        traj, lines = read_csv(args.input)
    wrench = floats(args.wrench, 6, "wrench") if args.wrench else None
    try:
        robot.check_trajectory(traj)
        tau = robot.inverse_dynamics(traj.eta, traj.eta_dot, traj.eta_ddot, solver=args.solver, wrench=wrench)
    except (WorkspaceError, SingularityError) as exc:
        if exc.index is None:
            raise
        where = "eq. 48" if args.input == "paper" else args.input
        exc.args = (f"{where}: line {lines[exc.index]}: {exc}",)
        raise
    print(f"{len(traj)} samples, solver {args.solver}")
    sys.stdout.write(forces_table(traj.t, tau, max(1, len(traj) // 12)))
    if args.output:
        write_forces_csv(args.output, traj.t, tau)
        print(f"wrote {args.output}")
    return 0


def run_mobility(args: argparse.Namespace) -> int:
    """The mobility report of the closed-loop model."""
    robot = load_robot(args)
    eta = floats(args.eta, 3, "eta") if args.eta else None
    print(robot.mobility(eta))
    return 0
