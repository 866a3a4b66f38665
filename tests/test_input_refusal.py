"""Inputs numpy would silently convert are refused, and results that overflow raise.

Booleans (True -> 1.0), complex numbers (imaginary part dropped), strings and objects get an
InputError (TrajectoryError for a Trajectory); rates that overflow float64 give an InputError
instead of NaN forces and RuntimeWarnings; parameter files refuse booleans, incomplete inertia
tables and non-path arguments.
"""

import warnings

import numpy as np
import pytest

import pru_upr
from pru_upr.parameters import Parameters, dumps
from pru_upr.trajectory import Trajectory
from tolerances import REF_ETA

PATHS = [("screw", "numpy"), ("screw", "compiled"), ("pinocchio", "auto")]
NOT_REAL = {
    "complex": [0.13 + 0j, 0.05, 0.1],
    "complex array": np.array([0.13, 0.05, 0.1], dtype=complex),
    "bools": [True, False, True],
    "bool array": np.ones((2, 3), dtype=bool),
    "objects": np.array([0.13, 0.05, 0.1], dtype=object),
    "strings": ["0.13", "0.05", "0.1"],
}


@pytest.mark.parametrize("case", list(NOT_REAL), ids=list(NOT_REAL))
def test_not_real_poses_are_refused(robot, case):
    x = NOT_REAL[case]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either: an error, before any conversion
        with pytest.raises(pru_upr.InputError, match="real numbers"):
            robot.inverse_kinematics(x)
        for solver, backend in PATHS:
            with pytest.raises(pru_upr.InputError, match="real numbers"):
                robot.inverse_dynamics(x, np.zeros(3), np.zeros(3), solver=solver, backend=backend)
            with pytest.raises(pru_upr.InputError, match="real numbers"):
                robot.inverse_dynamics(REF_ETA, x, np.zeros(3), solver=solver, backend=backend)
        with pytest.raises(pru_upr.InputError, match="wrench"):
            robot.inverse_dynamics(REF_ETA, np.zeros(3), np.zeros(3), wrench=[1j, 0, 0, 0, 0, 0], solver="screw")


def test_integers_are_still_numbers(robot):
    assert np.allclose(robot.tool_point([0, 0, 0]), robot.tool_point(np.zeros(3)))
    assert robot.tool_point(np.array([1, 0, 0], dtype=np.int32)).dtype == np.float64


@pytest.mark.parametrize("case", ["complex", "bools", "objects"])
def test_trajectory_refuses_not_real(case):
    x = np.array(NOT_REAL[case])
    with pytest.raises(pru_upr.TrajectoryError, match="real numbers"):
        Trajectory([0.0], x[None, :3] if x.ndim == 1 else x[:1], np.zeros((1, 3)), np.zeros((1, 3)))


@pytest.mark.parametrize(("solver", "backend"), PATHS)
def test_overflowing_rates_raise_without_warnings(robot, solver, backend):
    """eta_dot = 1e200 gave NaN forces and 23 RuntimeWarnings."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(pru_upr.InputError, match=r"not finite.*eta_dot\| = 1e\+200"):
            robot.inverse_dynamics(REF_ETA, [1e200, 0, 0], [0, 0, 0], solver=solver, backend=backend)
        with pytest.raises(pru_upr.InputError, match="sample 1"):
            robot.inverse_dynamics(
                [REF_ETA, REF_ETA],
                [[0, 0, 0], [0, 0, 0]],
                [[0, 0, 0], [0, 1e308, 1e308]],
                solver=solver,
                backend=backend,
            )
        # the largest rates that still give finite forces are computed as before
        tau = robot.inverse_dynamics(REF_ETA, [1e100, 0, 0], [0, 0, 0], solver=solver, backend=backend)
        assert np.isfinite(tau).all()


# --- parameter files ---------------------------------------------------------------------------
@pytest.fixture
def text(params):
    return dumps(params)


def _load(tmp_path, text):
    path = tmp_path / "p.toml"
    path.write_text(text)
    return Parameters.from_toml(path)


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("l1 = 0.259", "l1 = true", "geometry.l1"),
        ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, false, -9.81]", "gravity[1]"),
        ("mass = 20.0", "mass = true", "platform.mass"),
        ("actuator_condition = 500.0", "actuator_condition = true", "limits.actuator_condition"),
        ('name = "paper"', "name = true", "name"),
    ],
)
def test_toml_booleans_are_refused(tmp_path, text, old, new, field):
    assert old in text
    with pytest.raises(pru_upr.ParameterError) as e:
        _load(tmp_path, text.replace(old, new, 1))
    assert e.value.field == field


def test_missing_inertia_fields_are_errors(tmp_path, text):
    """A platform without moments or com silently became a point mass."""
    start = text.index("[bodies.platform]")
    block = text[start : text.index("\n\n", start)]
    for key in ("moments", "com", "mass"):
        line = next(x for x in block.splitlines() if x.startswith(key))
        with pytest.raises(pru_upr.ParameterError, match=rf"missing \['{key}'\].*massless = true") as e:
            _load(tmp_path, text.replace(block, block.replace(line + "\n", "").replace(line, "")))
        assert e.value.field == f"bodies.platform.{key}"


def test_massless_flag(tmp_path, text, params):
    assert "[bodies.piston_3]\nmassless = true" in text
    assert params.bodies.piston_3.is_massless
    # a massless body with inertia fields too is contradictory
    with pytest.raises(pru_upr.ParameterError, match="massless = true but also"):
        _load(tmp_path, text.replace("massless = true", "massless = true\nmass = 0.0"))
    with pytest.raises(pru_upr.ParameterError, match="true or false"):
        _load(tmp_path, text.replace("massless = true", "massless = 1"))
    # massless = false needs the fields, like any body
    with pytest.raises(pru_upr.ParameterError, match="missing"):
        _load(tmp_path, text.replace("massless = true", "massless = false"))
    heavy = text.replace(
        "massless = true", "massless = false\nmass = 1.0\ncom = [0.0, 0.0, 0.01]\nmoments = [1e-4, 1e-4, 1e-5]"
    )
    assert _load(tmp_path, heavy).bodies.piston_3.mass == 1.0
    # an old file's mass = 0.0 alone (no com, no moments) names the fix
    with pytest.raises(pru_upr.ParameterError, match="massless = true"):
        _load(tmp_path, text.replace("massless = true", "mass = 0.0"))


@pytest.mark.parametrize("bad", [3, None, 2.5, b"paper.toml", ["p.toml"]])
def test_from_toml_refuses_a_non_path(bad):
    with pytest.raises(pru_upr.ParameterError, match="path of a TOML file"):
        Parameters.from_toml(bad)
