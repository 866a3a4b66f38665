"""One budget for every job whose size a caller chooses: refused up front, with its estimate.

A job (a planning grid, a simulation's RK4 steps, a comparison's samples) costs about a fixed
amount of memory and time per item. :class:`Cost` holds those two figures and how they were
measured; :func:`check` compares the number of items with the job's budget and, above it, raises
:class:`~pru_upr.errors.BudgetError` *before anything is allocated*, with the estimate of memory
and time and the option that raises the budget. :func:`estimate` gives the same estimate for a
job that was accepted (the CLI prints it when the job is long, then its progress).

The per-item figures are measured by ``bench/budgets.py`` (peak traced memory with
``tracemalloc``, wall time on the README's machine); the constants next to each job's budget name
the line of that script that prints them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pru_upr.errors import BudgetError, InputError

__all__ = ["Cost", "Estimate", "check", "check_limit", "estimate", "human_bytes", "human_seconds"]


@dataclass(frozen=True)
class Cost:
    """What one item of a job costs.

    Attributes:
        item: Name of one item, singular ("grid point", "RK4 step", "sample").
        bytes_per_item: Peak memory per item (bytes).
        seconds_per_item: Wall time per item (s).
    """

    item: str
    bytes_per_item: float
    seconds_per_item: float


@dataclass(frozen=True)
class Estimate:
    """The estimated memory and time of a job of ``items`` items.

    Attributes:
        items: Number of items.
        bytes: Estimated peak memory (bytes).
        seconds: Estimated wall time (s).
        cost: The per-item cost it is computed from.
    """

    items: float
    bytes: float
    seconds: float
    cost: Cost

    def __str__(self) -> str:
        return f"about {human_bytes(self.bytes)} of memory and {human_seconds(self.seconds)}"


def human_bytes(x: float) -> str:
    """``x`` bytes in kB, MB, GB, ... (powers of 1000, three significant digits)."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if x < 1000:
            return f"{x:.3g} {unit}"
        x /= 1000
    return f"{x:.3g} PB"


def human_seconds(x: float) -> str:
    """``x`` seconds in us, ms, s, min, hours, days or years (three significant digits)."""
    for unit, size in (("years", 3.15576e7), ("days", 86400.0), ("hours", 3600.0), ("min", 60.0), ("s", 1.0),
                       ("ms", 1e-3)):  # fmt: skip
        if x >= size:
            return f"{x / size:.3g} {unit}"
    return f"{x * 1e6:.3g} us"


def estimate(items: float, cost: Cost) -> Estimate:
    """The memory and time of ``items`` items at ``cost`` each."""
    return Estimate(float(items), float(items) * cost.bytes_per_item, float(items) * cost.seconds_per_item, cost)


def check_limit(limit: object, option: str) -> int:
    """``limit`` as a whole number >= 1, or InputError naming ``option``."""
    if isinstance(limit, bool) or not isinstance(limit, int | np.integer) or limit < 1:
        raise InputError(f"{option} must be a whole number >= 1, got {limit!r}", name=option)
    return int(limit)


def check(job: str, items: float, cost: Cost, limit: int, option: str, advice: str, *, name: str = "") -> Estimate:
    """The estimate of a job, or :class:`~pru_upr.errors.BudgetError` when it has more items than ``limit``.

    Args:
        job: What is asked, as the caller wrote it (``"time_optimal(grid=100000000)"``).
        items: Number of items the job needs (may be fractional or huge; never allocated here).
        cost: Cost per item.
        limit: The budget: most items accepted.
        option: The argument or command-line option that raises the budget (``"max_grid"``).
        advice: What to do instead (``"plan on a coarser grid"``), without the budget option.
        name: Name of the argument that is too large (``"grid"``), for the error's ``name``.

    Returns:
        The :class:`Estimate` of an accepted job.

    Raises:
        InputError: ``limit`` is not a whole number >= 1, or ``items`` is not finite.
        BudgetError: ``items > limit``; the message holds the estimate and ``option``.
    """
    limit = check_limit(limit, option)
    if not math.isfinite(items) or items < 0:
        raise InputError(f"{job}: the number of {cost.item}s must be finite, got {items!r}", name=name or option)
    est = estimate(items, cost)
    if items > limit:
        count = f"{items:,.0f}" if items < 1e7 else f"{items:.3g}"
        raise BudgetError(
            f"{job} needs {count} {cost.item}s, above the budget {option} = {limit:,}: {est} "
            f"(at {human_seconds(cost.seconds_per_item)} and {human_bytes(cost.bytes_per_item)} per {cost.item}); "
            f"{advice}, or raise {option}",
            name=name or option,
            items=float(items),
            limit=limit,
            bytes=est.bytes,
            seconds=est.seconds,
            option=option,
        )
    return est
