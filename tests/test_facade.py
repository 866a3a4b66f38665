"""The Robot facade: explicit signatures, one default solver, short result summaries, the Mechanism it passes on."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import pru_upr
from pru_upr import planning, sizing
from pru_upr.mechanism import Mechanism

#: Wrappers of the identification code, whose signatures its own developer settles (issue 26).
IDENTIFICATION = {"excitation", "identify"}


def test_robot_methods_have_explicit_signatures():
    hidden = []
    for name, fn in inspect.getmembers(pru_upr.Robot, inspect.isfunction):
        if name.startswith("_") or name in IDENTIFICATION:
            continue
        kinds = {p.kind for p in inspect.signature(fn).parameters.values()}
        if inspect.Parameter.VAR_KEYWORD in kinds or inspect.Parameter.VAR_POSITIONAL in kinds:
            hidden.append(name)
    assert hidden == []


def test_one_default_solver():
    for name in ("inverse_dynamics", "reactions", "reduced_inertia", "simulate", "track", "manipulability", "dme_map",
                 "motor_loads", "size_drives"):
        p = inspect.signature(getattr(pru_upr.Robot, name)).parameters["solver"]
        assert p.default == pru_upr.DEFAULT_SOLVER == "screw", name


def test_simulate_names_what_is_missing_and_refuses_oversized_work_up_front(robot):
    with pytest.raises(TypeError, match=r"Robot\.simulate\(\) missing .*duration"):
        robot.simulate([0.13, 0.0, 0.0])
    with pytest.raises(pru_upr.InputError, match=r"needs 1e\+12 RK4 steps.*max_steps = 1,000,000"):
        robot.simulate([0.13, 0.0, 0.0], duration=1e9)
    with pytest.raises(pru_upr.InputError, match="Pinocchio path"):
        robot.simulate([0.13, 0.0, 0.0], duration=0.01, mu=1e-5)
    with pytest.raises(pru_upr.InputError, match="screw path"):
        robot.simulate([0.13, 0.0, 0.0], duration=0.01, drives=True, solver="pinocchio")


def test_results_print_a_short_summary(robot):
    h = pru_upr.paper_helix()
    for result in (
        robot.reactions(h.eta, h.eta_dot, h.eta_ddot),
        robot.motor_loads(h),
        robot.check(h.eta),
        robot.manipulability(h.eta),
    ):
        text = repr(result)
        assert len(text) < 1500 and "\n" not in text and "array(601" in text, text[:200]
    sizing_text = repr(robot.size_drives(h))  # the sizing says its verdict in one line
    assert len(sizing_text) < 300 and "\n" not in sizing_text, sizing_text
    assert "fails: inertia ratio of q3" in sizing_text and "k = 2.72183 (set by the peak speed of q3)" in sizing_text


def test_analysis_takes_a_mechanism_or_parameters_never_a_robot(robot, params):
    h = pru_upr.paper_helix(samples=41)
    a = sizing.motor_loads(robot.mechanism, h).torque
    b = sizing.motor_loads(params, h).torque
    np.testing.assert_array_equal(a, b)
    assert Mechanism.of(robot.mechanism) is robot.mechanism
    with pytest.raises(pru_upr.InputError, match=r"robot\.mechanism"):
        planning.fit_path(robot, planning.paper_waypoints(params))


def test_the_mechanism_holds_the_one_pinocchio_model(robot):
    assert robot.pinocchio is robot.mechanism.pinocchio
    assert robot.mechanism.model_if("screw") is None
