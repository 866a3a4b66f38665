"""The package's one pool of helper threads, shared by the compiled screw kernel and the map code.

It needs no numba: :func:`pru_upr.manipulability.dme_map` runs its numpy chunks on it whether or
not the compiled kernel can be imported. Created on first use, and again in a forked child
(where the parent's threads are gone).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

_state: dict[str, ThreadPoolExecutor | int | None] = {"pool": None, "pid": 0}
_lock = threading.Lock()


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def helper_pool(workers: int) -> ThreadPoolExecutor:
    """The helper threads (``workers`` of them when first created in this process)."""
    with _lock:
        pool = _state["pool"]
        if not isinstance(pool, ThreadPoolExecutor) or _state["pid"] != os.getpid():
            pool = ThreadPoolExecutor(max_workers=max(1, workers), thread_name_prefix="pru_upr-screw")
            _state["pool"], _state["pid"] = pool, os.getpid()
        return pool
