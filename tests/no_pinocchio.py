"""Run test code in a fresh interpreter where Pinocchio and its companions cannot be imported."""

from __future__ import annotations

import subprocess
import sys
import textwrap

#: Top-level packages the blocker refuses.
BLOCKED = ("pinocchio", "coal", "hppfcl", "eigenpy")

_PREAMBLE = f"""
import sys
blocked = []

class NoPinocchio:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            blocked.append(name)
            raise ImportError("blocked by the test: " + name)
        return None

sys.meta_path.insert(0, NoPinocchio())
"""

_EPILOGUE = f"""
loaded = sorted(m for m in sys.modules if m.split(".")[0] in {BLOCKED!r})
print("blocked", blocked, "loaded", loaded)
assert not blocked and not loaded, (blocked, loaded)
"""


def run_without_pinocchio(body: str, timeout: float) -> subprocess.CompletedProcess[str]:
    """Run ``body`` after an import hook that refuses :data:`BLOCKED`, then assert none was asked for.

    The child prints ``blocked [...] loaded [...]`` and exits non-zero when either list is not
    empty or ``body`` fails.
    """
    code = _PREAMBLE + textwrap.dedent(body) + _EPILOGUE
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
