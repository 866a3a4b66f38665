"""Helpers every command shares: the parameter set, the trajectory, numbers on the command line, errors."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Callable, Iterator

import numpy as np

from pru_upr.budget import Estimate
from pru_upr.errors import PruUprError, SingularityError, WorkspaceError
from pru_upr.parameters import Parameters
from pru_upr.robot import Robot
from pru_upr.trajectory import Trajectory, paper_helix, read_csv

#: Exit status of a command that failed on bad input or an unwritable file.
EXIT_ERROR = 2
#: Exit status of a command ended by Ctrl-C (128 + SIGINT, as the shell reports it).
EXIT_INTERRUPTED = 130
#: A job estimated to take longer than this (s) is announced on stderr, and its progress shown.
LONG_JOB_SECONDS = 5.0


def announce(command: str, what: str, estimate: Estimate) -> None:
    """Say on stderr what a long job will cost, and show the package's progress lines (INFO) while it runs.

    Jobs estimated under :data:`LONG_JOB_SECONDS` are not announced.
    """
    if estimate.seconds < LONG_JOB_SECONDS:
        return
    print(f"pru-upr {command}: {what}: {estimate}; progress follows", file=sys.stderr, flush=True)
    log = logging.getLogger("pru_upr")
    if log.getEffectiveLevel() > logging.INFO:
        log.setLevel(logging.INFO)


def load_params(args: argparse.Namespace) -> Parameters:
    """The parameter set of ``--params FILE`` (TOML), or the paper's when the option is absent."""
    path = getattr(args, "params", None)
    return Parameters.from_toml(path) if path else Parameters.paper()


def load_robot(args: argparse.Namespace) -> Robot:
    """A :class:`~pru_upr.robot.Robot` of :func:`load_params`."""
    return Robot(load_params(args))


def helix(robot: Robot, samples: int) -> Trajectory:
    """Eq. (48) for this robot: the tool point of a set with its own H still traces the helix."""
    return paper_helix(samples=samples, H=robot.geometry.H)


def load_trajectory(spec: str, samples: int, robot: Robot) -> Trajectory:
    """``"paper"``: eq. (48) with ``samples`` samples; anything else: a trajectory CSV file."""
    if spec == "paper":
        return helix(robot, samples)
    return Trajectory.from_csv(spec)


def load_trajectory_with_lines(spec: str, samples: int, robot: Robot) -> tuple[Trajectory, np.ndarray]:
    """:func:`load_trajectory` and the file line of each sample (the data rows of eq. 48 count from 2)."""
    if spec == "paper":
        traj = helix(robot, samples)
        return traj, np.arange(2, len(traj) + 2)
    return read_csv(spec)


@contextlib.contextmanager
def at_file_line(spec: str, lines: np.ndarray) -> Iterator[None]:
    """Name the file and line of the sample a workspace or singularity error points at."""
    try:
        yield
    except (WorkspaceError, SingularityError) as exc:
        if exc.index is None:
            raise
        where = "eq. 48" if spec == "paper" else spec
        exc.args = (f"{where}: line {lines[exc.index]}: {exc}",)
        raise


def add_trajectory_arguments(parser: argparse.ArgumentParser) -> None:
    """``--trajectory paper|FILE`` and ``--samples N``, for :func:`load_trajectory`."""
    parser.add_argument("--trajectory", default="paper", help="'paper' (eq. 48) or a CSV file")
    parser.add_argument("--samples", type=int, default=601)


def floats(text: str, n: int, name: str) -> np.ndarray:
    """``n`` numbers from ``"a b c"`` or ``"a,b,c"``.

    Raises:
        argparse.ArgumentTypeError: Not numbers, or not ``n`` of them (reported like an input error).
    """
    try:
        values = [float(x) for x in text.replace(",", " ").split()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{name}: expected {n} numbers, got {text!r}") from exc
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{name}: expected {n} numbers, got {len(values)}")
    return np.array(values)


#: Largest load entry the command line accepts (N, N m): a 100-tonne weight. Larger values are
#: typos (``1e300``), whose forces would print as 300-digit numbers.
MAX_WRENCH = 1e6


def wrench(text: str) -> np.ndarray:
    """The load ``"fx fy fz mx my mz"`` (N, N m), each entry at most :data:`MAX_WRENCH` in size.

    Raises:
        argparse.ArgumentTypeError: Not 6 numbers, or an entry above the limit (named with its value).
    """
    w = floats(text, 6, "wrench")
    big = np.flatnonzero(~(np.abs(w) <= MAX_WRENCH))
    if big.size:
        j = int(big[0])
        raise argparse.ArgumentTypeError(
            f"wrench[{j}] = {w[j]:g} is above the limit of {MAX_WRENCH:g} (N or N m); give the load in N and N m"
        )
    return w


def refuse_singular(robot: Robot, eta: np.ndarray) -> None:
    """Raise SingularityError as the solvers would at one pose (3,): cond(J_d) above the limit, or the other mode."""
    from pru_upr import kinematics as kin

    err = kin.first_singularity(robot.geometry, eta[None, :], robot.params.limits.actuator_condition)
    if err is not None:
        err.index = None
        raise err


def run_reporting_errors(command: str, func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run one command; errors of the package, of the arguments and of the file system become one line.

    Returns:
        The command's exit status; :data:`EXIT_ERROR` after an error of the package's exception
        tree, a bad number on the command line or a file that cannot be written;
        :data:`EXIT_INTERRUPTED` (130) after Ctrl-C, with one line on stderr; 0 when the reader
        of stdout went away (``| head``).
    """
    try:
        return int(func(args))
    except KeyboardInterrupt:  # Ctrl-C: one line and the shell's status for SIGINT, no traceback
        print(f"pru-upr {command}: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (PruUprError, argparse.ArgumentTypeError) as exc:
        print(f"pru-upr {command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except BrokenPipeError:  # the reader went away (e.g. `| head`): stop quietly
        sys.stderr.close()
        return 0
    except OSError as exc:  # an output folder or file that cannot be written
        print(f"pru-upr {command}: error: {_os_error_text(exc)}", file=sys.stderr)
        return EXIT_ERROR


def _os_error_text(exc: OSError) -> str:
    """One line for a file-system error; a file where a folder of the path should be is named as such."""
    name = exc.filename
    if isinstance(exc, FileExistsError | NotADirectoryError) and name:
        from pathlib import Path

        for p in (Path(name), *Path(name).parents):
            if p.exists():
                if not p.is_dir():
                    return f"cannot write under {name}: {p} is a file, not a folder"
                break
    return f"{exc.strerror or exc}: {name or ''}"
