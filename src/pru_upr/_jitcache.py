"""Numba's on-disk cache, keyed on every source a compiled module inlines, not only its own file.

Numba keys a cached function on the source file that defines it (a hash of its contents). The
compiled modules here inline routines and constants from other files: the control loop
(:mod:`pru_upr.screw._forward`) inlines the kernel (:mod:`pru_upr.screw._kernel`), which
compiles in the index tables of :mod:`pru_upr.topology`, and the Pinocchio plant's helpers
(:mod:`pru_upr._rk4`) inline the control loop's routines. After an edit of the kernel alone (a
checkout of another commit, a patch), numba would load the loop's old machine code, the old
kernel inside it, and give the old numbers without a word.

:func:`key_on_sources` adds a hash of those other files to the stamp numba compares, so any
change to them makes the cached code stale and it is compiled again. It uses numba's cache
internals (``Dispatcher._cache._cache_file._source_stamp``, numba 0.57-0.68); where they are
missing, it logs that and leaves numba's own key.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path
from types import ModuleType
from typing import Any

logger = logging.getLogger(__name__)


def sources_digest(*modules: ModuleType) -> str:
    """SHA-256 of the source files of ``modules``, in order."""
    h = hashlib.sha256()
    for m in modules:
        h.update(Path(str(m.__file__)).read_bytes())
    return h.hexdigest()


def key_on_sources(namespace: dict[str, Any], *modules: ModuleType) -> int:
    """Key the cached dispatchers in ``namespace`` (a module's globals) on ``modules`` too.

    Call it at the end of the module, before any of its functions runs (numba reads its cache
    on a function's first call). Returns the number of dispatchers keyed.
    """
    digest = sources_digest(*modules)
    keyed = 0
    for name, obj in list(namespace.items()):
        if getattr(getattr(obj, "py_func", None), "__module__", None) != namespace.get("__name__"):
            continue  # not a dispatcher, or one imported from another module (keyed there)
        cache_file: Any = getattr(getattr(obj, "_cache", None), "_cache_file", None)
        stamp = getattr(cache_file, "_source_stamp", None)
        if stamp is None:
            continue  # not cached (or numba's internals have moved)
        cache_file._source_stamp = (stamp, digest)
        keyed += 1
        logger.debug("numba cache of %s keyed on %s", name, [m.__name__ for m in modules])
    if keyed == 0:
        logger.info("numba's cache internals not found: the cache of %s is keyed on its own file only",
                    namespace.get("__name__"))  # fmt: skip
    return keyed


def is_cached(dispatcher: Any) -> bool | None:
    """Whether numba holds compiled code of ``dispatcher`` (in memory, or on disk for its current sources).

    Returns None when numba's cache internals are not where this module expects them.
    """
    if getattr(dispatcher, "overloads", None):
        return True
    cache_file: Any = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    load = getattr(cache_file, "_load_index", None)
    if load is None:
        return None
    try:
        return bool(load())  # {} when nothing is cached, or only code of other sources
    except Exception:
        return None


_ANNOUNCED: set[str] = set()


def announce_compile(what: str, seconds: float, *dispatchers: Any) -> bool:
    """Log once (WARNING) that ``what`` is being compiled, when some of ``dispatchers`` has no cached code.

    Call it just before the first call of the dispatchers. ``seconds`` is the measured compile
    time on the README's machine (``bench/first_run.py``). Returns whether it logged.
    """
    if what in _ANNOUNCED:
        return False
    if all(is_cached(d) is not False for d in dispatchers):
        return False
    _ANNOUNCED.add(what)
    logger.warning("compiling %s, once per install, about %.0f s (numba; later runs load it from the cache)",
                   what, seconds)  # fmt: skip
    return True
