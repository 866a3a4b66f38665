"""Identification in the layers (issue 26): analysis on Parameters, never Robot; the solver regressor below it."""

import ast
import inspect
from pathlib import Path

import pytest

import pru_upr
from pru_upr.identification.estimate import identify, preprocess
from pru_upr.identification.excitation import excitation
from pru_upr.identification.synthetic import simulate_measurements

SRC = Path(pru_upr.__file__).parent
ANALYSIS = sorted((SRC / "identification").glob("*.py"))
#: Modules above analysis that identification must never import (at module level or in a function).
ABOVE = ("pru_upr.robot", "pru_upr.cli", "pru_upr.plots", "pru_upr.viewer", "pru_upr.reports")


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """(module, imported names) of every import statement in a file, anywhere in it."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.append((node.module, [a.name for a in node.names]))
    return out


@pytest.mark.parametrize("path", ANALYSIS, ids=lambda p: p.name)
def test_identification_imports_nothing_above_analysis(path):
    bad = [m for m, _ in _imports(path) if m.startswith(ABOVE)]
    assert bad == [], f"{path.name} imports {bad}"


@pytest.mark.parametrize(
    "path", [*ANALYSIS, SRC / "pinocchio" / "regressor.py", SRC / "inertial_parameters.py"], ids=lambda p: p.name
)
def test_no_private_names_across_modules(path):
    """New code asks for what it needs through public names (screw.pru_upr.body_motion, drive_columns)."""
    own = f"pru_upr.{path.relative_to(SRC).with_suffix('').as_posix().replace('/', '.')}"
    private = [
        (m, n)
        for m, names in _imports(path)
        for n in names
        if m.startswith("pru_upr") and m != own and n.startswith("_")
    ]
    # the compiled kernel is identification's own module, imported by name only
    private = [(m, n) for m, n in private if (m, n) != ("pru_upr.identification", "_kernel")]
    assert private == [], f"{path.name}: {private}"


def test_solver_regressor_does_not_import_analysis():
    mods = [m for m, _ in _imports(SRC / "pinocchio" / "regressor.py")]
    assert not [m for m in mods if m.startswith("pru_upr.identification")], mods
    assert not [m for m, _ in _imports(SRC / "inertial_parameters.py") if m.startswith("pru_upr.identification")]


def test_analysis_takes_parameters_and_robot_wrappers_are_explicit():
    for fn in (identify, preprocess, excitation, simulate_measurements):
        first = next(iter(inspect.signature(fn).parameters.values()))
        assert first.name == "params" and first.annotation in ("Parameters", pru_upr.Parameters), fn.__name__
    robot = pru_upr.Robot()
    for fn in (identify, excitation):
        with pytest.raises(pru_upr.InputError, match=r"takes a Parameters \(e\.g\. robot\.params\), got Robot"):
            fn(robot, *([[0.0]] * 3 if fn is identify else []))
    for name in ("identify", "excitation", "regressor"):
        kinds = [p.kind for p in inspect.signature(getattr(pru_upr.Robot, name)).parameters.values()]
        assert inspect.Parameter.VAR_KEYWORD not in kinds and inspect.Parameter.VAR_POSITIONAL not in kinds, name
