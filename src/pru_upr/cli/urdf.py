"""``pru-upr urdf``: the URDF and loop-closure sidecar of a parameter set.

Also the maintainers' command ``python -m pru_upr.description --write`` (:func:`regenerate_main`),
which regenerates the packaged paper-set URDF, sidecar, MJCF and meshes (``--top-level .`` also
refreshes the checkout's top-level ``urdf/`` and ``meshes/`` copies).
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import load_params

logger = logging.getLogger("pru_upr.description")


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``urdf``."""
    s = subparsers.add_parser("urdf", parents=list(parents), help="write the URDF and sidecar of a parameter set")
    s.add_argument("--out", required=True, help="output folder")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the URDF and loop-closure sidecar of a parameter set."""
    from pru_upr.description import write_description

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for path in write_description(load_params(args), out):
        print(f"wrote {path}")
    return 0


def regenerate_main(argv: Sequence[str] | None = None) -> int:
    """``python -m pru_upr.description --write``: regenerate the packaged files (for maintainers)."""
    from pru_upr import description

    parser = argparse.ArgumentParser(
        prog="python -m pru_upr.description", description=(description.__doc__ or "").splitlines()[0]
    )
    parser.add_argument("--write", action="store_true", help="regenerate the packaged URDF, sidecar, MJCF and meshes")
    parser.add_argument("--top-level", metavar="ROOT", help="also copy them into ROOT/urdf and ROOT/meshes "
                        "(a source checkout's top-level description folders)")  # fmt: skip
    args = parser.parse_args(argv)
    if not args.write:
        parser.print_help()
        return 0
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for path in description.write_packaged(args.top_level):
        logger.info("wrote %s", path)
    return 0
