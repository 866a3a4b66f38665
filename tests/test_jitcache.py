"""The compiled modules' on-disk cache goes stale when a file they inline from changes.

Numba keys a cached function on its own source file only, so a loop that inlines a routine from
another file would keep the old routine after that file is edited. ``pru_upr._jitcache`` keys
the cache on those files too. The check below runs in fresh processes on a throw-away pair of
modules: a cached function that inlines a constant from a second file, which is then edited.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("numba")

DEP = """
from numba import njit

@njit(inline="always")
def value():
    return {value}
"""

USER = """
from numba import njit

import dep
from pru_upr._jitcache import key_on_sources

@njit(cache=True)
def twice():
    return 2.0 * dep.value()

{keying}
"""


def _run(where: Path, module: str) -> float:
    code = f"import sys; sys.path.insert(0, {str(where)!r}); import {module}; print({module}.twice())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    return float(out.stdout.split()[-1])


def test_an_edit_of_an_inlined_file_recompiles(tmp_path):
    (tmp_path / "keyed.py").write_text(textwrap.dedent(USER.format(keying="key_on_sources(globals(), dep)")))
    (tmp_path / "dep.py").write_text(textwrap.dedent(DEP.format(value="1.0")))
    assert _run(tmp_path, "keyed") == 2.0
    assert _run(tmp_path, "keyed") == 2.0  # from the cache
    assert list((tmp_path / "__pycache__").glob("keyed.twice-*.nbi"))
    (tmp_path / "dep.py").write_text(textwrap.dedent(DEP.format(value="3.0")))
    assert _run(tmp_path, "keyed") == 6.0  # not the cached 2.0


def test_the_compiled_modules_are_keyed_on_what_they_inline():
    from pru_upr import _jitcache, _rk4, topology
    from pru_upr.screw import _forward, _kernel

    cases = [
        (_kernel.tau_range, (topology,)),
        (_forward.run, (_kernel, topology)),
        (_forward.accelerations, (_kernel, topology)),
        (_rk4.sample_pd, (_forward, _kernel, topology)),
    ]
    for dispatcher, sources in cases:
        stamp = dispatcher._cache._cache_file._source_stamp
        assert stamp[1] == _jitcache.sources_digest(*sources), dispatcher
