"""``pru-upr inverse-dynamics`` and ``mobility``: actuator forces of a trajectory, and the closures' mobility."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from pru_upr.cli._common import at_file_line, floats, load_robot, load_trajectory_with_lines
from pru_upr.cli._common import wrench as wrench_arg
from pru_upr.errors import PruUprError
from pru_upr.options import DEFAULT_SOLVER, SOLVERS, Solver
from pru_upr.reports import forces_table, write_forces_csv

if TYPE_CHECKING:
    from pru_upr.robot import Robot
    from pru_upr.trajectory import Trajectory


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


#: Samples per batched call of inverse-dynamics; a progress bar shows above one chunk.
PROGRESS_CHUNK = 20_000


def forces_with_progress(robot: Robot, traj: Trajectory, solver: Solver, wrench: np.ndarray | None) -> np.ndarray:
    """Actuator forces in batched chunks, with a progress bar on a terminal when there are several.

    An error's ``index`` is made relative to the whole trajectory.
    """
    from tqdm import tqdm

    n = len(traj)
    parts = []
    show = n > PROGRESS_CHUNK and sys.stderr.isatty()
    with tqdm(total=n, desc="inverse dynamics", unit="sample", disable=not show, file=sys.stderr) as bar:
        for start in range(0, n, PROGRESS_CHUNK):
            s = slice(start, start + PROGRESS_CHUNK)
            try:
                parts.append(
                    robot.inverse_dynamics(traj.eta[s], traj.eta_dot[s], traj.eta_ddot[s], solver=solver, wrench=wrench)
                )
            except PruUprError as exc:
                if getattr(exc, "index", None) is not None:
                    exc.index += start  # type: ignore[attr-defined]
                raise
            bar.update(min(PROGRESS_CHUNK, n - start))
    return np.concatenate(parts)


def run_inverse_dynamics(args: argparse.Namespace) -> int:
    """Actuator forces of a user's trajectory (CSV) or of eq. (48), with either solver."""
    robot = load_robot(args)
    traj, lines = load_trajectory_with_lines(args.input, args.samples, robot)
    wrench = wrench_arg(args.wrench) if args.wrench else None
    with at_file_line(args.input, lines):
        robot.check_trajectory(traj)
        tau = forces_with_progress(robot, traj, args.solver, wrench)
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
