"""``pru-upr urdf``: the URDF and loop-closure sidecar of a parameter set.

Also the maintainers' command ``python -m pru_upr.cli.urdf --write`` (:func:`regenerate_main`),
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
    s = subparsers.add_parser(
        "urdf", parents=list(parents), help="write the URDF, sidecar and meshes of a parameter set"
    )
    s.add_argument("--out", required=True, help="output folder (it loads on its own: the meshes are copied)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the URDF, loop-closure sidecar and meshes of a parameter set (a standalone folder)."""
    from pru_upr.description import write_description

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = write_description(load_params(args), out, meshes=True)
    for path in written[:2]:
        print(f"wrote {path}")
    print(f"wrote {len(written) - 2} meshes in {out / 'meshes'}")
    print(f"load it: pinocchio.buildModelsFromUrdf('{written[0]}', package_dirs=['{out}'])")
    return 0


def regenerate_main(argv: Sequence[str] | None = None) -> int:
    """``python -m pru_upr.cli.urdf --write``: regenerate the packaged files (for maintainers)."""
    from pru_upr import description

    parser = argparse.ArgumentParser(
        prog="python -m pru_upr.cli.urdf", description=(description.__doc__ or "").splitlines()[0]
    )
    parser.add_argument("--write", action="store_true", help="regenerate the packaged URDF, sidecar, MJCF and meshes")
    parser.add_argument("--top-level", metavar="ROOT", help="also copy them into ROOT/urdf and ROOT/meshes "
                        "(a source checkout's top-level description folders)")  # fmt: skip
    args = parser.parse_args(argv)
    if not args.write:
        parser.print_help()
        return 0
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for path in write_packaged(args.top_level):
        logger.info("wrote %s", path)
    return 0


def write_packaged(top_level: str | Path | None = None) -> list[Path]:
    """Regenerate the packaged paper-set URDF, sidecar, MJCF and meshes inside the package folder.

    Args:
        top_level: A source checkout's root: the same files are also written into its
            top-level ``urdf/`` and ``meshes/`` folders (plain copies, no symlinks; a test
            checks they equal the packaged ones).

    Returns:
        The paths written.
    """
    from pru_upr import _meshes, mjcf
    from pru_upr.description import Parameters, packaged_mesh_dir, packaged_urdf_path, write_description

    urdf_path, sidecar_path = write_description(Parameters.paper(), packaged_urdf_path().parent)
    mjcf_path = mjcf.packaged_mjcf_path()
    mjcf_path.write_text(mjcf.packaged_mjcf_text(), encoding="utf-8")
    written = [urdf_path, sidecar_path, mjcf_path, *_meshes.write_meshes(packaged_mesh_dir())]
    if top_level is not None:
        root = Path(top_level)
        for folder in ("urdf", "meshes"):
            target = root / folder
            if target.is_symlink():
                target.unlink()
            target.mkdir(exist_ok=True)
        for path in list(written):
            copy = root / path.parent.name / path.name
            copy.write_bytes(path.read_bytes())
            written.append(copy)
    return written


if __name__ == "__main__":
    raise SystemExit(regenerate_main())
