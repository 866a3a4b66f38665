"""The ``pru-upr`` command line.

Run ``pru-upr --help`` for the subcommands. Every subcommand accepts ``--params FILE`` to use a
parameter set of your own (TOML, the layout of ``paper.toml``). Errors from the package's
exception tree are printed as one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pru_upr.errors import PruUprError
from pru_upr.parameters import Parameters
from pru_upr.robot import Robot
from pru_upr.trajectory import Trajectory, paper_helix

log = logging.getLogger("pru_upr")


def _params(args: argparse.Namespace) -> Parameters:
    return Parameters.from_toml(args.params) if args.params else Parameters.paper()


def _helix(robot: Robot, samples: int) -> Trajectory:
    """Eq. (48) for this robot: the tool point of a set with its own H still traces the helix."""
    return paper_helix(samples=samples, H=robot.geometry.H)


def _trajectory(spec: str, samples: int, robot: Robot) -> Trajectory:
    if spec == "paper":
        return _helix(robot, samples)
    return Trajectory.from_csv(spec)


def _floats(text: str, n: int, name: str) -> np.ndarray:
    try:
        values = [float(x) for x in text.replace(",", " ").split()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{name}: expected {n} numbers, got {text!r}") from exc
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{name}: expected {n} numbers, got {len(values)}")
    return np.array(values)


def _print_kinematics(robot: Robot, traj: Trajectory, every: int) -> None:
    q = robot.inverse_kinematics(traj.eta)
    rep = robot.check(traj.eta)
    head = ("t [s]", "z [m]", "alpha", "beta", "q1 [m]", "q2 [m]", "q3 [m]")
    print(f"{head[0]:>7} " + " ".join(f"{h:>10}" for h in head[1:]) + f" {'cond J_d':>9}")
    for i in range(0, len(traj), every):
        z, a, b = traj.eta[i]
        print(
            f"{traj.t[i]:7.3f} {z:10.6f} {a:10.6f} {b:10.6f} {q[i, 0]:10.6f} {q[i, 1]:10.6f} {q[i, 2]:10.6f} "
            f"{rep.actuator_condition[i]:9.2f}"
        )


def cmd_kinematics(args: argparse.Namespace) -> int:
    """Print the inverse kinematics of a trajectory."""
    robot = Robot(_params(args))
    traj = _trajectory(args.trajectory, args.samples, robot)
    robot.check_trajectory(traj)
    _print_kinematics(robot, traj, max(1, len(traj) // max(1, args.rows)))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """The main job: eq. (48) through both solvers; a table, compare.csv, forces.png, compare.html."""
    from pru_upr import compare as cmp

    robot = Robot(_params(args))
    traj = _helix(robot, args.samples)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log.info("solving %d samples with both solvers", len(traj))
    c = cmp.compare(robot, traj)
    print(c.table())
    written = [cmp.write_csv(c, out / "compare.csv"), cmp.plot_forces(c, out / "forces.png")]
    if not args.no_html:
        from pru_upr import viewer

        log.info("writing the animation")
        html = viewer.export_html(
            traj, out / "compare.html", robot.params, forces={"screw": c.tau_screw, "pinocchio": c.tau_pinocchio}
        )
        written.append(html)
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_inverse_dynamics(args: argparse.Namespace) -> int:
    """Actuator forces of a user's trajectory (CSV), with either solver."""
    from pru_upr.errors import SingularityError, WorkspaceError
    from pru_upr.trajectory import read_csv

    robot = Robot(_params(args))
    if args.input == "paper":
        traj = _helix(robot, args.samples)
        lines = list(range(2, len(traj) + 2))
    else:
        traj, lines = read_csv(args.input)
    wrench = _floats(args.wrench, 6, "wrench") if args.wrench else None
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
    print(f"{'t [s]':>7} {'tau1 [N]':>14} {'tau2 [N]':>14} {'tau3 [N]':>14}")
    for i in range(0, len(traj), max(1, len(traj) // 12)):
        print(f"{traj.t[i]:7.3f} {tau[i, 0]:14.7f} {tau[i, 1]:14.7f} {tau[i, 2]:14.7f}")
    if args.output:
        np.savetxt(
            args.output,
            np.column_stack([traj.t, tau]),
            delimiter=",",
            header="t,tau1,tau2,tau3",
            comments="",
            fmt="%.17g",
        )
        print(f"wrote {args.output}")
    return 0


def cmd_mobility(args: argparse.Namespace) -> int:
    """The mobility report of the closed-loop model."""
    robot = Robot(_params(args))
    eta = _floats(args.eta, 3, "eta") if args.eta else None
    print(robot.mobility(eta))
    return 0


def cmd_collisions(args: argparse.Namespace) -> int:
    """Self-collision clearance along a trajectory (Coal)."""
    robot = Robot(_params(args))
    traj = _trajectory(args.trajectory, args.samples, robot)
    robot.check_trajectory(traj)
    c = robot.min_distance(traj)
    print(c)
    return 0 if c.collision_free else 1


def cmd_urdf(args: argparse.Namespace) -> int:
    """Write the URDF and loop-closure sidecar of a parameter set."""
    from pru_upr.description import write_description

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for path in write_description(_params(args), out):
        print(f"wrote {path}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """Show a trajectory in the browser (live), or write it as one offline HTML file (--export)."""
    from pru_upr import viewer

    robot = Robot(_params(args))
    traj = _trajectory(args.trajectory, args.samples, robot)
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
            traj, args.export, robot.params, forces, ellipsoids, loop=args.loop, speed=args.speed, ellipsoid_scale=scale
        )
        print(f"wrote {path}")
        return 0
    viewer.serve(
        traj,
        robot.params,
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


def cmd_ik(args: argparse.Namespace) -> int:
    """Inverse kinematics of one pose."""
    robot = Robot(_params(args))
    eta = _floats(args.eta, 3, "eta")
    q = robot.inverse_kinematics(eta)
    print("q = " + " ".join(f"{x:.10f}" for x in q) + "  [m]")
    return 0


def cmd_fk(args: argparse.Namespace) -> int:
    """Forward kinematics of one actuator vector."""
    robot = Robot(_params(args))
    q = _floats(args.q, 3, "q")
    eta = robot.forward_kinematics(q)
    print("eta = " + " ".join(f"{x:.10f}" for x in eta) + "  [m, rad, rad]")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """Workspace and singularity report of one pose."""
    robot = Robot(_params(args))
    rep = robot.check(_floats(args.eta, 3, "eta"))
    print(f"reachable: {bool(rep.reachable)}" + (f" ({rep.reason})" if not rep.reachable else ""))
    if rep.reachable:
        print("q = " + " ".join(f"{x:.10f}" for x in rep.q) + "  [m]")
        print(f"condition number of J_d: {rep.actuator_condition:.4g}")
        print(f"condition number of the actuation + constraint wrenches: {rep.parallel_condition:.4g}")
        print(f"singular (either above {rep.limit:.0e}): {bool(rep.singular)}")
    return 0 if rep.reachable else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pru-upr``."""
    p = argparse.ArgumentParser(prog="pru-upr", description=__doc__.splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="log progress")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--params", metavar="FILE", help="parameter set (TOML); the paper's by default")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("kinematics", parents=[common], help="inverse kinematics along a trajectory")
    s.add_argument("--trajectory", default="paper", help="'paper' (eq. 48) or a CSV file")
    s.add_argument("--samples", type=int, default=601)
    s.add_argument("--rows", type=int, default=13, help="rows to print")
    s.set_defaults(func=cmd_kinematics)

    s = sub.add_parser("compare", parents=[common], help="eq. 48 through both solvers (the main job)")
    s.add_argument("--samples", type=int, default=601, help="samples over 0.6 s (default 601)")
    s.add_argument("--out", default="out/compare", help="output folder (default out/compare)")
    s.add_argument("--no-html", action="store_true", help="skip the animation (compare.html)")
    s.set_defaults(func=cmd_compare)

    s = sub.add_parser("inverse-dynamics", parents=[common], help="actuator forces of a trajectory CSV")
    s.add_argument("--input", required=True, help="'paper' (eq. 48) or a trajectory CSV (t, z, alpha, beta, rates)")
    s.add_argument("--samples", type=int, default=601, help="samples of eq. 48 with --input paper")
    s.add_argument("--solver", choices=("screw", "pinocchio"), default="pinocchio")
    s.add_argument("--output", help="CSV to write: t, tau1, tau2, tau3 (a short table is printed either way)")
    s.add_argument("--wrench", help="'fx fy fz mx my mz': load on the platform at the tool point (N, N m)")
    s.set_defaults(func=cmd_inverse_dynamics)

    s = sub.add_parser("mobility", parents=[common], help="mobility report of the loop closures")
    s.add_argument("--eta", help="'z alpha beta' (default: a level pose at mid height)")
    s.set_defaults(func=cmd_mobility)

    s = sub.add_parser("view", parents=[common], help="show a trajectory in the browser, or export it as HTML")
    s.add_argument("--trajectory", default="paper", help="'paper' (eq. 48) or a CSV file")
    s.add_argument("--samples", type=int, default=601)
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
    s.set_defaults(func=cmd_view)

    s = sub.add_parser("collisions", parents=[common], help="self-collision clearance along a trajectory")
    s.add_argument("--trajectory", default="paper", help="'paper' (eq. 48) or a CSV file")
    s.add_argument("--samples", type=int, default=601)
    s.set_defaults(func=cmd_collisions)

    s = sub.add_parser("urdf", parents=[common], help="write the URDF and sidecar of a parameter set")
    s.add_argument("--out", required=True, help="output folder")
    s.set_defaults(func=cmd_urdf)

    from pru_upr.manipulability import add_dme_subcommand

    add_dme_subcommand(sub, parents=[common])

    from pru_upr.planning import add_plan_subcommand

    add_plan_subcommand(sub, parents=[common])

    s = sub.add_parser("ik", parents=[common], help="inverse kinematics of one pose")
    s.add_argument("eta", help="'z alpha beta' in m and rad")
    s.set_defaults(func=cmd_ik)

    s = sub.add_parser("fk", parents=[common], help="forward kinematics of one actuator vector")
    s.add_argument("q", help="'q1 q2 q3' in m")
    s.set_defaults(func=cmd_fk)

    s = sub.add_parser("check", parents=[common], help="workspace and singularity report of one pose")
    s.add_argument("eta", help="'z alpha beta' in m and rad")
    s.set_defaults(func=cmd_check)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pru-upr`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    try:
        return int(args.func(args))
    except (PruUprError, argparse.ArgumentTypeError) as exc:
        print(f"pru-upr {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (e.g. `| head`): stop quietly
        sys.stderr.close()
        return 0
    except OSError as exc:  # an output folder or file that cannot be written
        print(f"pru-upr {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
