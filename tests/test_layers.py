"""The import layers: a core module, imported alone in a fresh interpreter, brings no presentation.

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

import pytest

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


@pytest.mark.parametrize(
    ("old", "new", "name"),
    [
        ("pru_upr.model", "pru_upr.pinocchio.model", "ClosedLoopModel"),
        ("pru_upr.loader", "pru_upr.pinocchio.loader", "load_pinocchio"),
        ("pru_upr.collision", "pru_upr.pinocchio.collision", "SelfCollision"),
    ],
)
def test_deprecated_aliases_warn_and_re_export(old, new, name):
    probe = (
        "import importlib, warnings\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        f"    old = importlib.import_module({old!r})\n"
        f"new = importlib.import_module({new!r})\n"
        f"assert getattr(old, {name!r}) is getattr(new, {name!r})\n"
        f"assert any(issubclass(x.category, DeprecationWarning) and {new.rsplit('.', 1)[0]!r} in str(x.message) "
        "for x in w), [str(x.message) for x in w]\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr
