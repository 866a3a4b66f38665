"""Deprecated names that moved to another module, served with a warning for one release (PEP 562)."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping
from typing import Any


def moved_names(module: str, moved: Mapping[str, tuple[str, str]]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that serves ``moved[name] = (new_module, new_name)`` with a DeprecationWarning."""

    def __getattr__(name: str) -> Any:
        if name in moved:
            target, new = moved[name]
            warnings.warn(
                f"{module}.{name} moved to {target}.{new}; the old name goes in the next release",
                DeprecationWarning,
                stacklevel=2,
            )
            return getattr(importlib.import_module(target), new)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__
