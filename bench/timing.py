"""The timing helper the bench scripts share."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeats: int, inner: int = 1) -> float:
    """Smallest wall time of ``inner`` calls of fn, over ``repeats`` repeats, per call (s)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best
