"""The option types of the public API, with one check each (no third-party import).

``Solver`` picks the inverse-dynamics solver: ``"screw"`` (the paper's screw theory and virtual
work, :mod:`pru_upr.screw`, no Pinocchio; the default everywhere, :data:`DEFAULT_SOLVER`) or
``"pinocchio"`` (RNEA on the URDF tree projected through the closures,
:mod:`pru_upr.pinocchio`). Both give the same forces to about 1e-12 N.

``Backend`` picks the implementation of the screw solver: ``"compiled"`` (numba), ``"numpy"``,
or ``"auto"`` (compiled when numba imports). Both give the same forces to about 1e-13 N.
"""

from __future__ import annotations

from typing import Literal, cast, get_args

from pru_upr.errors import InputError

Solver = Literal["screw", "pinocchio"]
Backend = Literal["auto", "compiled", "numpy"]

#: The solvers, and the one every function uses when none is named.
SOLVERS: tuple[Solver, ...] = get_args(Solver)
DEFAULT_SOLVER: Solver = "screw"
#: The screw solver's backends, and the default.
BACKENDS: tuple[Backend, ...] = get_args(Backend)
DEFAULT_BACKEND: Backend = "auto"


def check_solver(solver: object) -> Solver:
    """Return ``solver`` if it names a solver; raise :class:`~pru_upr.errors.InputError` listing them otherwise."""
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise InputError(f"solver must be one of {', '.join(map(repr, SOLVERS))}, got {solver!r}", name="solver")
    return cast(Solver, solver)


def check_backend(backend: object) -> Backend:
    """Return ``backend`` if it names a backend; raise :class:`~pru_upr.errors.InputError` listing them otherwise."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise InputError(
            f"backend must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}", name="backend"
        )
    return cast(Backend, backend)
