"""Bad input anywhere in the public API gets an error from the package's own tree, naming the value."""

import numpy as np
import pytest

import pru_upr

BAD_CALLS = {
    "Robot of a string": (lambda r: pru_upr.Robot("paper"), pru_upr.InputError, "Parameters"),
    "tool point out of reach": (lambda r: r.tool_to_eta([0, 0, 5]), pru_upr.WorkspaceError, "limb 1"),
    "NaN collision margin": (lambda r: r.in_collision([0.13, 0, 0], margin=float("nan")), pru_upr.InputError, "margin"),
    "duration not a number": (lambda r: r.simulate([0.13, 0, 0], duration="x"), pru_upr.InputError, "duration"),
    "forces not numbers": (lambda r: r.simulate([0.13, 0, 0], duration=0.01, tau="abc"), pru_upr.InputError, "tau"),
    "gains not numbers": (
        lambda r: r.simulate([0.13, 0, 0], duration=0.01, baumgarte="x", solver="pinocchio"), pru_upr.InputError, "Kp"
    ),
    "negative duration": (lambda r: r.simulate([0.13, 0, 0], duration=-1.0), pru_upr.InputError, "duration"),
    "unknown M_eta solver": (lambda r: r.reduced_inertia([0.13, 0, 0], solver="adams"), pru_upr.InputError, "solver"),
    "huge map": (lambda r: r.dme_map(0.1, np.zeros(3000), np.zeros(3000)), pru_upr.InputError, "at most"),
    "NaN rate": (
        lambda r: r.inverse_dynamics([0.13, 0, 0], [0, np.nan, 0], [0, 0, 0], solver="screw"),
        pru_upr.InputError,
        "finite",
    ),
    "mismatched batch": (
        lambda r: r.inverse_dynamics(np.full((4, 3), 0.13), np.zeros((3, 3)), np.zeros((4, 3))),
        pru_upr.InputError,
        "eta_dot",
    ),
}


@pytest.mark.parametrize("case", list(BAD_CALLS), ids=list(BAD_CALLS))
def test_bad_call(robot, case):
    call, error, words = BAD_CALLS[case]
    with pytest.raises(error, match=words):
        call(robot)


def test_a_restated_workspace_error_keeps_its_numbers():
    e = pru_upr.WorkspaceError("q1 over", limb=1, condition="actuator_limit", value=0.5, limit=(0.03, 0.45), index=7)
    r = e.restated("waypoint 3: q1 over", 3)
    assert (str(r), r.limb, r.condition, r.value, r.limit, r.index) == (
        "waypoint 3: q1 over", 1, "actuator_limit", 0.5, (0.03, 0.45), 3
    )
    assert e.restated("again").index == 7
