"""``pru-upr mjcf``: the MJCF (MuJoCo) description of a parameter set, meshes beside it."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import load_params


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``mjcf``."""
    s = subparsers.add_parser(
        "mjcf", parents=list(parents), help="write the MJCF (MuJoCo) of a parameter set, meshes beside it"
    )
    s.add_argument("--out", required=True, help="output folder")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write ``pru_upr.xml`` and its ``meshes/`` into the output folder."""
    from pru_upr.description import ROBOT_NAME
    from pru_upr.mjcf import export_mjcf

    path = export_mjcf(load_params(args), Path(args.out) / f"{ROBOT_NAME}.xml")
    print(f"wrote {path} and {path.parent / 'meshes'}")
    return 0
