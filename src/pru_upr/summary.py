"""One-line summaries of result objects: what ``repr(result)`` prints instead of array dumps.

A result dataclass sets ``__repr__ = summary_repr``: arrays show as their shape and, when small
and numeric, their range; nested results, mappings and long sequences as their size.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Longest text of one field in a summary (characters).
FIELD_WIDTH = 60


def describe(value: Any) -> str:
    """A short description of one field's value: shape and range for arrays, size for containers."""
    if isinstance(value, np.ndarray):
        shape = "x".join(str(n) for n in value.shape) or "scalar"
        if value.size and np.issubdtype(value.dtype, np.number) and np.isfinite(value).any():
            finite = value[np.isfinite(value)]
            return f"array({shape}, {finite.min():.4g} .. {finite.max():.4g})"
        return f"array({shape})"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return f"{type(value).__name__}(...)"
    if isinstance(value, Mapping):
        return f"{{{len(value)} entries}}"
    if isinstance(value, list | tuple) and len(value) > 6:
        return f"{type(value).__name__}({len(value)} items)"
    text = repr(value)
    return text if len(text) <= FIELD_WIDTH else text[: FIELD_WIDTH - 3] + "..."


def summary_repr(self: Any) -> str:
    """``ClassName(field=summary, ...)`` over the dataclass fields shown in its repr."""
    parts = [
        f"{f.name}={describe(getattr(self, f.name))}" for f in dataclasses.fields(self) if f.repr
    ]
    return f"{type(self).__name__}({', '.join(parts)})"
