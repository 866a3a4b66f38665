"""``pru-upr dme``: dynamic manipulability maps (the paper's Figs. 3 and 4), written to ``--out``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from pru_upr.cli._common import load_robot
from pru_upr.errors import WorkspaceError


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``dme``."""
    add_dme_subcommand(subparsers, parents)


def add_dme_subcommand(
    subparsers: Any,
    parents: Sequence[argparse.ArgumentParser] = (),
    func: Callable[[argparse.Namespace], int] | None = None,
) -> argparse.ArgumentParser:
    """Add ``dme`` to an argparse sub-parser set (``pru-upr dme --z ... --out DIR``).

    Args:
        subparsers: The object returned by ``ArgumentParser.add_subparsers``.
        parents: Parent parsers (e.g. the one adding ``--params``).
        func: The function stored as ``args.func`` (default :func:`run`).

    Returns:
        The new sub-parser.
    """
    from pru_upr.manipulability import PAPER_HEIGHTS, PAPER_RANGE_DEG, PAPER_SAMPLES, SOLVERS

    s = subparsers.add_parser(
        "dme", parents=list(parents), help="dynamic manipulability maps (the paper's Figs. 3 and 4)"
    )
    s.add_argument("--z", type=float, nargs="+", default=list(PAPER_HEIGHTS), metavar="Z",
                   help="heights of the platform centre in m (default: %(default)s)")  # fmt: skip
    s.add_argument("--out", default="out/dme", help="output folder (default: %(default)s)")
    s.add_argument("--samples", type=int, default=PAPER_SAMPLES, help="samples per angle axis (default: %(default)s)")
    s.add_argument("--range", type=float, default=PAPER_RANGE_DEG, metavar="DEG",
                   help="alpha and beta span +-DEG (default: %(default)s)")  # fmt: skip
    s.add_argument("--solver", choices=SOLVERS, default="screw", help="where M_eta comes from (default: %(default)s)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=run if func is None else func)
    return s


def _nothing_reachable(robot: Any, m: Any) -> WorkspaceError:
    """The error of a map with no valid pose: the reasons counted, and the centre pose's own error."""
    import numpy as np

    from pru_upr import kinematics as kin
    from pru_upr.manipulability import PAPER_HEIGHTS

    reasons, counts = np.unique(np.asarray(m.reason), return_counts=True)
    told = ", ".join(f"{c:,} {r or 'valid'}" for r, c in sorted(zip(reasons, counts, strict=True), key=lambda x: -x[1]))
    err = kin.first_violation(robot.geometry, np.array([[m.z, 0.0, 0.0]]), robot.params.limits)
    centre = f"; at alpha = beta = 0: {str(err).removeprefix('sample 0 ')}" if err is not None else ""
    return WorkspaceError(
        f"no pose of the map at z = {m.z:g} m is reachable ({m.alpha.size} x {m.beta.size} poses: {told}){centre}; "
        f"map a height inside the workspace (the paper's maps: z = {min(PAPER_HEIGHTS):g} to {max(PAPER_HEIGHTS):g} m)",
        condition="reach",
        value=m.z,
    )


def run(args: argparse.Namespace) -> int:
    """Maps at the requested heights; figure, CSV and statistics written to ``--out``, the table printed."""
    from pru_upr import manipulability as dme
    from pru_upr import reports

    robot = load_robot(args)
    ang = dme.default_angles(args.samples, args.range)
    model = robot.pinocchio if args.solver == "pinocchio" else None
    maps = dme.dme_maps(
        robot.params, args.z, ang, ang, args.solver, progress=False if args.no_progress else None, model=model
    )
    for m in maps:
        if m.valid_fraction == 0.0:
            raise _nothing_reachable(robot, m)
    paths = reports.write_dme_outputs(maps, args.out)
    sys.stdout.write(reports.statistics_table([dme.dme_statistics(m) for m in maps]))
    for p in paths:
        sys.stdout.write(f"wrote {p}\n")
    return 0
