"""``pru-upr view``: a trajectory in the browser (live), or one offline HTML file (``--export``)."""

from __future__ import annotations

import argparse
import logging
import signal
from collections.abc import Sequence
from typing import Any

import numpy as np

from pru_upr.cli._common import add_trajectory_arguments, at_file_line, load_robot, load_trajectory_with_lines
from pru_upr.errors import InputError

log = logging.getLogger("pru_upr")


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``view``."""
    s = subparsers.add_parser(
        "view", parents=list(parents), help="show a trajectory in the browser, or export it as HTML"
    )
    add_trajectory_arguments(s)
    s.add_argument("--loop", action="store_true", help="start over at the end, until Ctrl-C")
    s.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default 1)")
    s.add_argument("--port", type=int, help="web port (default: the first free one from 7000)")
    s.add_argument("--open", action="store_true", help="open the system's web browser")
    s.add_argument("--no-wait", action="store_true", help="play at once, without waiting for a browser")
    s.add_argument("--no-forces", action="store_true", help="skip the actuator-force arrows")
    s.add_argument(
        "--dme",
        choices=("translation", "rotation"),
        help="draw the dynamic manipulability ellipse at the platform (largest semi-axis 3 cm)",
    )
    s.add_argument("--export", metavar="FILE", help="write a self-contained HTML animation instead of serving")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Show a trajectory in the browser (live), or write it as one offline HTML file (--export)."""
    from pru_upr import viewer

    lo, hi = viewer.SPEED_RANGE
    if not lo < args.speed < hi:  # refused before any trajectory is solved
        raise InputError(f"--speed must lie in ({lo:g}, {hi:g}) times real time, got {args.speed:g}", name="speed")
    robot = load_robot(args)
    traj, lines = load_trajectory_with_lines(args.trajectory, args.samples, robot)
    with at_file_line(args.trajectory, lines):  # a refused sample by its file line
        robot.check_trajectory(traj)  # refuse a bad trajectory before any server starts
    forces = None
    if not args.no_forces:
        log.info("solving the inverse dynamics with both solvers")
        forces = {
            s: robot.inverse_dynamics(traj.eta, traj.eta_dot, traj.eta_ddot, solver=s) for s in ("screw", "pinocchio")
        }
    ellipsoids, scale = None, 1.0
    if args.dme:
        m = robot.manipulability(traj.eta)
        ellipsoids = m.axes_t if args.dme == "translation" else m.axes_r
        scale = 0.03 / float(np.abs(ellipsoids).max())  # the largest semi-axis drawn 3 cm long
    if args.export:
        path = viewer.export_html(
            traj, args.export, robot, forces, ellipsoids, loop=args.loop, speed=args.speed, ellipsoid_scale=scale
        )
        print(f"wrote {path}")
        return 0
    # serve() stops on Ctrl-C and returns (a library call); the command still ends as interrupted (130)
    interrupted: list[bool] = []
    previous = signal.getsignal(signal.SIGINT)

    def on_sigint(signum: int, frame: object) -> None:
        interrupted.append(True)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    try:
        viewer.serve(
            traj,
            robot,
            forces,
            ellipsoids,
            ellipsoid_scale=scale,
            loop=args.loop,
            speed=args.speed,
            port=args.port,
            open_browser=args.open,
            wait_for_browser=not args.no_wait,
            on_ready=lambda url: print(f"viewer at {url} (Ctrl-C to stop)", flush=True),
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        raise KeyboardInterrupt
    return 0
