"""The ``pru-upr`` command line.

Run ``pru-upr --help`` for the subcommands. Every subcommand accepts ``--params FILE`` to use a
parameter set of your own (TOML, the layout of ``paper.toml``). Errors from the package's
exception tree are printed as one line and exit with status 2.

Layout: one module per command group in this package, listed in :data:`COMMANDS` (the order
of ``pru-upr --help``). A command module has

- ``add_parser(subparsers, parents)``: adds its subcommand(s) with
  ``subparsers.add_parser(name, parents=list(parents), help=...)`` (``parents`` adds
  ``--params``), and stores the function to run with ``set_defaults(func=run)``;
- ``run(args) -> int``: does the work and returns the exit status (a module with several
  subcommands has one such function per subcommand, e.g. ``run_ik``, ``run_fk``).

Adding a command is one module and one line: write ``pru_upr/cli/drives.py`` with those two
functions, then append ``"drives"`` to :data:`COMMANDS`. Share code through
:mod:`pru_upr.cli._common` (``load_params``, ``load_robot``, ``helix``, ``load_trajectory``,
``add_trajectory_arguments``, ``floats``); errors need no handling in the command:
:func:`main` turns a :class:`~pru_upr.errors.PruUprError`, a bad number
(``argparse.ArgumentTypeError``) or an unwritable file into one line and status 2. Import
heavy modules (Pinocchio, matplotlib, the viewer) inside ``run``, so that ``pru-upr ik`` stays
fast. Text tables, CSV and Markdown go through :mod:`pru_upr.reports`, figures through
:mod:`pru_upr.plots`; print with ``print`` (this is the one layer that may).
"""

from __future__ import annotations

import argparse
import importlib
import logging
from collections.abc import Sequence

from pru_upr import __version__
from pru_upr.cli._common import run_reporting_errors

__all__ = ["COMMANDS", "build_parser", "main"]

#: The command modules of :mod:`pru_upr.cli`, in the order ``pru-upr --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "kinematics",  # kinematics
    "compare",  # compare
    "dynamics",  # inverse-dynamics, mobility
    "view",  # view
    "collisions",  # collisions
    "urdf",  # urdf
    "dme",  # dme
    "pose",  # ik, fk, check
    "drives",  # drives
    "mjcf",  # mjcf
    "identify",  # identify, excitation
    "plan",  # plan
    "track",  # track
    "calibrate",  # calibration-plan, calibrate
    "design",  # design
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pru-upr``: every module of :data:`COMMANDS` adds its subcommands."""
    p = argparse.ArgumentParser(prog="pru-upr", description=(__doc__ or "").splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="log progress")
    p.add_argument("--version", action="version", version=f"pru-upr {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--params", metavar="FILE", help="parameter set (TOML); the paper's by default")
    sub = p.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub, [common])
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pru-upr`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    return run_reporting_errors(args.command, args.func, args)
