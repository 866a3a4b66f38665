"""The README is a user's document that tells the truth about the code.

Every fenced Python block runs (the one that opens a browser aside), the numbers a script prints
are recomputed here and must appear in the README as printed, and the file stays short, with no
development history in it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import pru_upr
from pru_upr import planning

README = Path(__file__).resolve().parents[1] / "README.md"
TEXT = README.read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)

#: What the README's blocks may not do in a test run, and why.
NOT_RUN = {"viewer.serve(": "opens a browser and serves until stopped"}
#: Blocks that run compiled loops or the planner: slow on a cold numba cache.
SLOW = ("simulate(", "track(", "time_optimal(")


def test_readme_is_short_and_has_no_history():
    lines = TEXT.splitlines()
    assert len(lines) <= 250, len(lines)
    history = (r"\blanding\b", r"\b20\d\d-\d\d-\d\d\b", r"\bissue \d+", "this session", r"\bat the (first|second)\b")
    for pattern in history:
        assert not re.search(pattern, TEXT, flags=re.I), pattern


def test_there_are_blocks():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize(
    "code",
    [
        pytest.param(b, marks=[pytest.mark.slow] if any(s in b for s in SLOW) else [], id=f"block{i}")
        for i, b in enumerate(BLOCKS)
    ],
)
def test_readme_block_runs(code, tmp_path, monkeypatch):
    for needle, reason in NOT_RUN.items():
        if needle in code:
            pytest.skip(reason)
    monkeypatch.chdir(tmp_path)  # a block that writes files writes them here
    exec(compile(code, str(README), "exec"), {"__name__": "readme"})


def test_every_skipped_block_is_said_so_in_the_readme():
    for b in BLOCKS:
        for needle in NOT_RUN:
            if needle in b:
                before = TEXT[: TEXT.index(b)].rsplit("```", 1)[0][-200:]
                assert "not run by the tests" in before


# --------------------------------------------------------------------------------------------
# The README's numbers, as the scripts beside them print them
# --------------------------------------------------------------------------------------------
def test_solver_agreement_as_bench_accuracy_prints_it(robot):
    ref = pru_upr.paper_helix([0.3])
    tau = robot.inverse_dynamics(ref.eta[0], ref.eta_dot[0], ref.eta_ddot[0])
    assert ", ".join(f"{x:.7f}" for x in tau) + " N" in TEXT
    h = pru_upr.paper_helix()
    args = (h.eta, h.eta_dot, h.eta_ddot)
    diff = np.abs(robot.inverse_dynamics(*args) - robot.inverse_dynamics(*args, solver="pinocchio")).max()
    assert diff < 1e-12 and "max \\|delta tau\\| below 1e-12 N" in TEXT
    rs, rp = robot.reactions(*args), robot.reactions(*args, solver="pinocchio")
    assert np.abs(rs.wrenches - rp.wrenches).max() < 1e-11 and "below 1e-11 N and N m" in TEXT


def test_mobility_and_condition_as_the_cli_prints_them(robot):
    m = robot.mobility()
    assert f"{m.tree_dof} tree dof, {m.constraint_rows} constraint rows of rank {m.rank}: mobility {m.mobility}" in TEXT
    h = pru_upr.paper_helix()
    rep = robot.check(h.eta)
    assert f"{rep.actuator_condition.max():.2f}, against the refusal limit {rep.limit:g}" in TEXT


def test_drive_figures_as_pru_upr_drives_prints_them(robot):
    rep = robot.size_drives(pru_upr.paper_helix())
    d = robot.drive_arrays
    assert f"k = {rep.speed_up:.6g}" in TEXT
    assert f"({rep.speed_up_duration:.3f} s instead of {rep.duration:g} s)" in TEXT
    assert f"reflected inertia ratio ({rep.inertia_ratio[:, 2].max():.4g} against the usual 10)" in TEXT
    assert (rep.peak_torque / d.peak_torque).max() < 0.20 and "below 20 % of the peak" in TEXT
    assert (rep.peak_speed / d.max_speed).max() < 0.37 and "below 37 % of the maximum" in TEXT


@pytest.mark.slow
def test_time_optimal_helix_as_bench_plan_prints_it(robot):
    plan = robot.time_optimal(planning.paper_waypoints(robot.mechanism), grid=1000)
    rep = robot.size_drives(pru_upr.paper_helix())
    assert f"rest to rest in {plan.duration:.4f} s, {rep.speed_up_duration / plan.duration:.2f} times faster" in TEXT
