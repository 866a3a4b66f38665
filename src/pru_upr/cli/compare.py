"""``pru-upr compare``: eq. (48) through both solvers, the main job.

Prints the table of :func:`pru_upr.reports.comparison_table` and writes ``compare.csv``,
``forces.png`` and (unless ``--no-html``) the animation ``compare.html``.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import announce, helix, load_robot

log = logging.getLogger("pru_upr")


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``compare``."""
    s = subparsers.add_parser("compare", parents=list(parents), help="eq. 48 through both solvers (the main job)")
    s.add_argument("--samples", type=int, default=601, help="samples over 0.6 s (default 601)")
    s.add_argument(
        "--max-samples", type=int, default=1_000_000, metavar="N",
        help="budget: most samples accepted (default 1,000,000); more are refused with their estimate",
    )  # fmt: skip
    s.add_argument("--out", default="out/compare", help="output folder (default out/compare)")
    s.add_argument("--no-html", action="store_true", help="skip the animation (compare.html)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """The main job: eq. (48) through both solvers; a table, compare.csv, forces.png, compare.html."""
    from pru_upr import compare, plots, reports

    est = compare.check_samples(args.samples, args.max_samples, "--max-samples")
    robot = load_robot(args)
    announce("compare", f"{args.samples:,} samples", est)
    traj = helix(robot, args.samples)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log.info("solving %d samples with both solvers", len(traj))
    c = compare.compare(robot.mechanism, traj, max_samples=args.max_samples)
    print(reports.comparison_table(c))
    written = [reports.write_comparison_csv(c, out / "compare.csv"), plots.plot_forces(c, out / "forces.png")]
    if not args.no_html:
        from pru_upr import viewer

        log.info("writing the animation")
        html = viewer.export_html(
            traj, out / "compare.html", robot, forces={"screw": c.tau_screw, "pinocchio": c.tau_pinocchio}
        )
        written.append(html)
    for path in written:
        print(f"wrote {path}")
    return 0
