"""The core without the extras: import, both solvers and the CSV reader work; the rest names its extra.

Each test runs in a fresh interpreter whose import hook refuses the optional packages (as if
``pip install pru-upr`` had installed the core only), or numba.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

#: The optional packages of the extras planning, identification, mujoco and design.
OPTIONAL = ("toppra", "cvxpy", "clarabel", "pyarrow", "mujoco", "dask", "distributed", "pymoo", "pandas", "plotly")

_PREAMBLE = """
import sys
BLOCKED = {blocked!r}
asked = []

class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            asked.append(name)
            raise ImportError("blocked by the test: " + name)
        return None

sys.meta_path.insert(0, Blocker())
for name in list(sys.modules):
    if name.split(".")[0] in BLOCKED:
        del sys.modules[name]
"""

_EPILOGUE = """
loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
assert not loaded, loaded
print("ok")
"""


def _run(blocked: tuple[str, ...], body: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    code = _PREAMBLE.format(blocked=blocked) + textwrap.dedent(body) + _EPILOGUE
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, check=False)


def test_the_core_works_without_the_extras(tmp_path):
    out = _run(
        OPTIONAL,
        f"""
        import numpy as np
        import pru_upr
        from pru_upr import mjcf
        from pru_upr.errors import MissingDependencyError

        robot = pru_upr.Robot()
        h = pru_upr.paper_helix(samples=21)
        a = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot, solver="screw")
        b = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot, solver="pinocchio")
        assert np.abs(a - b).max() < 1e-9, np.abs(a - b).max()
        robot.size_drives(h)
        path = {str(tmp_path / "h.csv")!r}
        h.to_csv(path)
        back = pru_upr.Trajectory.from_csv(path)  # pyarrow blocked: the csv module reads it
        assert np.array_equal(back.eta, h.eta)

        for call, extra in (
            (lambda: robot.time_optimal(pru_upr.planning.paper_waypoints(robot.mechanism)), "planning"),
            (lambda: mjcf.load_mujoco(), "mujoco"),
        ):
            try:
                call()
            except MissingDependencyError as exc:
                assert exc.extra == extra and f"pru-upr[{{extra}}]" in str(exc), (extra, str(exc))
            else:
                raise AssertionError(extra + ": no MissingDependencyError")
        """,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().endswith("ok")


def test_dme_map_without_numba():
    """The map's chunks run on pru_upr.threads, which needs no numba; the screw solver falls back to numpy."""
    out = _run(
        ("numba",),
        """
        import numpy as np
        import pru_upr

        ang = np.radians(np.linspace(-30, 30, 61))  # 3721 poses: two chunks, on the helper threads
        m = pru_upr.Robot().dme_map(0.18, ang, ang)
        assert m.mask.shape == (61, 61) and np.isfinite(m.omega_t[~m.mask]).all() and (~m.mask).sum() > 100
        """,
    )
    assert out.returncode == 0, out.stderr[-3000:]


def test_the_blocker_blocks():
    """The check can fail: a blocked package's import is refused in the child."""
    out = _run(("numba",), "import numba\n")
    assert out.returncode != 0 and "blocked by the test: numba" in out.stderr
