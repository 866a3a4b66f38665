"""Optional dependencies: import one, or raise an error that names the extra to install.

The core (``pip install pru-upr``) is what both solvers, the viewer and the description need;
the rest comes with an extra (``pip install 'pru-upr[design]'``). A module that needs an optional
package imports it through :func:`require` at call time, so that ``import pru_upr`` never fails
on a missing extra and the user is told what to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from pru_upr.errors import MissingDependencyError


def require(module: str, *, extra: str, package: str | None = None) -> ModuleType:
    """Import ``module``, or raise :class:`MissingDependencyError` naming ``extra``.

    Args:
        module: The importable name (``"dask.distributed"``).
        extra: The pru-upr extra that installs it (``"design"``).
        package: The distribution's name on the package index, when it differs from the
            module's top-level name (``"dask[distributed]"`` for ``distributed``).

    Returns:
        The imported module.

    Raises:
        MissingDependencyError: ``module`` cannot be imported.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        dist = package or module.split(".")[0]
        raise MissingDependencyError(
            f"this needs the optional dependency {dist} ({module} could not be imported: {exc}); "
            f"install it with: pip install 'pru-upr[{extra}]'",
            package=dist,
            extra=extra,
        ) from exc
