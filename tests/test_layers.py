"""The import layers, from the source (every import, in functions too) and at run time.

The static part reads the import graph of ``src/pru_upr`` (:mod:`import_graph`) and checks it
against the layer table: base -> kinematics -> solvers -> analysis -> the Robot facade ->
presentation, imports only downward or sideways, no cycle at run time, and no module using
another's underscore names. The run-time part: a core module, imported alone in a fresh
interpreter, brings no presentation.

Presentation is the viewer, the command line (``pru_upr.cli``, ``argparse``) and plotting
(``matplotlib``). A core module may import third-party libraries that themselves import one of
those (trimesh imports argparse); the check therefore compares against an interpreter that has
imported the module's allowed third-party dependencies first, and fails only on what the package
adds. The modules above :mod:`pru_upr.pinocchio` must not import Pinocchio either (the viewer
aside, see ``docs/architecture.md``); the screw solver's own no-Pinocchio test, with Pinocchio
made unimportable, is in ``test_screw.py``.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys

import numpy as np
import pytest

import pru_upr
from import_graph import LAYER_NAMES, cycles, layer_of, scan, table, upward
from pru_upr import kinematics

PRESENTATION = ("pru_upr.viewer", "pru_upr.cli", "argparse", "matplotlib")

#: Core modules, and the third-party modules imported first because they may bring presentation
#: modules of their own.
CORE: dict[str, tuple[str, ...]] = {
    "pru_upr": (),
    "pru_upr.topology": (),
    "pru_upr.options": (),
    "pru_upr.results": (),
    "pru_upr.errors": (),
    "pru_upr.parameters": (),
    "pru_upr.drives": (),
    "pru_upr.sizing": (),
    "pru_upr.mjcf": (),
    "pru_upr.kinematics": (),
    "pru_upr.trajectory": (),
    "pru_upr.description": (),
    "pru_upr.robot": (),
    "pru_upr.compare": (),
    "pru_upr.planning": (),
    "pru_upr.screw": (),
    "pru_upr.screw.reactions": (),
    "pru_upr.screw._kernel": ("numba",),
    "pru_upr.screw.forward": (),
    "pru_upr.screw._forward": ("numba",),
    "pru_upr.control": (),
    "pru_upr.pinocchio": ("pinocchio",),
    "pru_upr.pinocchio.loader": ("pinocchio",),
    "pru_upr.pinocchio.model": ("pinocchio",),
    "pru_upr.pinocchio.closures": ("pinocchio",),
    "pru_upr.pinocchio.dynamics": ("pinocchio",),
    "pru_upr.pinocchio.simulate": ("pinocchio",),
    "pru_upr.pinocchio.collision": ("pinocchio", "coal", "trimesh"),
    "pru_upr.pinocchio.regressor": ("pinocchio", "scipy.linalg", "scipy.optimize", "scipy.signal"),
    "pru_upr.identification": ("scipy.linalg", "scipy.optimize", "scipy.signal"),
    "pru_upr.identification._kernel": ("numba", "scipy.linalg", "scipy.optimize", "scipy.signal"),
    "pru_upr.pinocchio.track": ("pinocchio",),
    "pru_upr.mechanism": (),
    "pru_upr.robot_analyses": (),
    "pru_upr.sampled": (),
    "pru_upr.threads": (),
    "pru_upr.summary": (),
    "pru_upr.dme_indices": (),
    "pru_upr.calibration": ("scipy.linalg", "scipy.optimize", "scipy.spatial.transform"),
}
#: Modules that sit above the Pinocchio subpackage and must not import pinocchio.
NO_PINOCCHIO = (
    "pru_upr",
    "pru_upr.topology",
    "pru_upr.options",
    "pru_upr.results",
    "pru_upr.parameters",
    "pru_upr.drives",
    "pru_upr.sizing",
    "pru_upr.mjcf",
    "pru_upr.kinematics",
    "pru_upr.trajectory",
    "pru_upr.description",
    "pru_upr.robot",
    "pru_upr.compare",
    "pru_upr.planning",
    "pru_upr.screw",
    "pru_upr.identification",
    "pru_upr.screw.forward",
    "pru_upr.control",
    "pru_upr.mechanism",
    "pru_upr.robot_analyses",
    "pru_upr.sampled",
    "pru_upr.threads",
    "pru_upr.summary",
    "pru_upr.dme_indices",
    "pru_upr.calibration",
)

_PROBE = """
import importlib, json, sys
first, module, watch = json.loads(sys.argv[1])
for name in first:
    importlib.import_module(name)
before = {w for w in watch if w in sys.modules}
importlib.import_module(module)
print(json.dumps(sorted(w for w in watch if w in sys.modules and w not in before)))
"""


@functools.cache
def _added(module: str, first: tuple[str, ...], watch: tuple[str, ...]) -> list[str]:
    """The watched modules that importing ``module`` adds in a fresh interpreter (one per module)."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps([list(first), module, list(watch)])],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    return list(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("module", sorted(CORE))
def test_core_module_brings_no_presentation(module):
    added = _added(module, CORE[module], (*PRESENTATION, "pinocchio"))
    assert [m for m in added if m in PRESENTATION] == []


def test_manipulability_brings_no_presentation():
    assert _added("pru_upr.manipulability", (), PRESENTATION) == []


@pytest.mark.parametrize("module", NO_PINOCCHIO)
def test_layers_above_pinocchio_do_not_import_it(module):
    assert "pinocchio" not in _added(module, CORE[module], (*PRESENTATION, "pinocchio"))


def test_the_probe_sees_what_a_module_brings():
    """The check can fail: a module that imports argparse is caught."""
    assert _added("pru_upr.cli", (), PRESENTATION) != []


# --------------------------------------------------------------------------------------------
# The static layer check: every import of the source against the layer table
# --------------------------------------------------------------------------------------------
#: Upward imports tolerated, as (source, target): none. An entry must be a real edge
#: (:func:`test_the_known_violations_are_still_there`), so the list cannot go stale.
KNOWN_VIOLATIONS: set[tuple[str, str]] = set()

#: Underscore names tolerated across modules, by (user, owner) and count: none.
KNOWN_PRIVATE: dict[tuple[str, str], int] = {}


@functools.cache
def _graph():
    return scan()


def test_every_module_has_a_layer():
    for name in _graph().modules:
        assert LAYER_NAMES[layer_of(name)]


def test_the_scan_sees_imports_inside_functions_and_type_checking():
    edges = _graph().edges
    assert any(e.function and e.target.startswith("pru_upr.pinocchio") for e in edges)
    assert any(e.type_only for e in edges)
    assert len(edges) > 300


def test_imports_run_downward():
    bad = sorted(
        f"{e.source} -> {e.target} (line {e.line}{', in ' + e.function if e.function else ''}; "
        f"{LAYER_NAMES[layer_of(e.source)]} imports {LAYER_NAMES[layer_of(e.target)]})"
        for e in upward(_graph())
        if (e.source, e.target) not in KNOWN_VIOLATIONS
    )
    assert bad == []


def test_the_known_violations_are_still_there():
    """Each temporary entry is a real edge today: one that goes away must leave the list too."""
    seen = {(e.source, e.target) for e in upward(_graph())}
    assert sorted(KNOWN_VIOLATIONS - seen) == []


def test_no_import_cycles_at_run_time():
    assert cycles(_graph()) == []


def test_the_checks_can_fail(tmp_path, monkeypatch):
    """An analysis module that imports the facade inside a function is caught, and so is its cycle."""
    import import_graph

    pkg = tmp_path / "pru_upr"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "robot.py").write_text("from pru_upr import planning\n")
    (pkg / "planning.py").write_text("def f():\n    from pru_upr.robot import Robot\n    return Robot\n")
    monkeypatch.setattr(import_graph, "SRC", tmp_path)
    g = import_graph.scan()
    assert [(e.source, e.target, e.function) for e in import_graph.upward(g)] == [
        ("pru_upr.planning", "pru_upr.robot", "f")
    ]
    assert import_graph.cycles(g) == [["pru_upr.planning", "pru_upr.robot"]]


def test_no_new_cross_module_underscore_names():
    counts: dict[tuple[str, str], int] = {}
    for source, target, _name, _line in _graph().private:
        counts[(source, target)] = counts.get((source, target), 0) + 1
    over = {k: v for k, v in counts.items() if v > KNOWN_PRIVATE.get(k, 0)}
    assert over == {}, sorted((s, t, n, line) for s, t, n, line in _graph().private if (s, t) in over)


def test_no_analysis_function_takes_a_robot():
    """The analysis layer takes Parameters or a Mechanism: no annotation names Robot there."""
    import ast

    bad = []
    for name, path in _graph().modules.items():
        if LAYER_NAMES[layer_of(name)] != "analysis":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.arg) and node.annotation is not None and "Robot" in ast.unparse(node.annotation):
                bad.append(f"{name}: {node.arg}")
    assert bad == []


def test_architecture_doc_names_every_module():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    missing = [m for m in _graph().modules if f"`{m}`" not in doc]
    assert missing == []
    assert table(_graph()) in doc, "docs/architecture.md's table is out of date: python tests/import_graph.py --write"


def test_the_assembly_check_is_the_closed_form_ik():
    """parameters (base) repeats eq. 8 at alpha = beta = 0 instead of importing kinematics: they agree."""
    p = pru_upr.Parameters.paper()
    g = p.geometry
    z = np.linspace(0.01, 0.9 * min(g.l1, g.l2), 50)
    eta = np.stack([z, np.zeros_like(z), np.zeros_like(z)], axis=-1)
    q = kinematics.reach(g, eta, tree=False).q
    expected = np.stack([g.a1 + np.sqrt(g.l1**2 - z**2), g.a2 + np.sqrt(g.l2**2 - z**2), np.hypot(g.a3 - g.b3, z)], -1)
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------------------------
# Sizes: modules of at most about 800 lines, classes of at most about 350
# --------------------------------------------------------------------------------------------
MODULE_LINES, CLASS_LINES = 800, 350
#: Above the limits today, with their size: the screw solver and its compiled kernel, which the one
#: compiled kinematics of a built robot rewrites, and the Pinocchio model class.
KNOWN_LARGE = {
    "pru_upr.screw.pru_upr": 825,
    "pru_upr.screw._kernel": 840,
}


def test_modules_and_classes_stay_small():
    import ast

    big = []
    for name, path in _graph().modules.items():
        text = path.read_text(encoding="utf-8")
        n = len(text.splitlines())
        if n > KNOWN_LARGE.get(name, MODULE_LINES):
            big.append(f"{name}: {n} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef):
                size = (node.end_lineno or node.lineno) - node.lineno + 1
                if size > KNOWN_LARGE.get(f"{name}.{node.name}", CLASS_LINES):
                    big.append(f"{name}.{node.name}: {size} lines")
    assert big == []
