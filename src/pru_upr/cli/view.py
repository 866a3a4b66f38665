"""``pru-upr view``: a trajectory in the browser (live), or one offline HTML file (``--export``)."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from pru_upr.cli._common import add_trajectory_arguments, load_robot, load_trajectory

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

    robot = load_robot(args)
    traj = load_trajectory(args.trajectory, args.samples, robot)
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
    return 0
