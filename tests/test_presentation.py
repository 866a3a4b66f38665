"""The presentation layer: what each module pulls in, the CLI's registry, the scene alone.

Imports are checked in a fresh interpreter (``sys.modules`` of this test session already holds
everything). The scene is computed there too, without meshcat, and checked against the
closed-form kinematics.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import pru_upr
from pru_upr import cli, kinematics, manipulability
from pru_upr.errors import InputError
from tolerances import VIEWER_POSE_MATCH


def _fresh(code: str) -> dict:
    """Run ``code`` in a new interpreter; it prints one JSON object as its last line."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _loaded_after_import(module: str, watched: tuple[str, ...]) -> list[str]:
    code = (
        f"import json, sys, {module}\n"
        f"print(json.dumps([m for m in {list(watched)!r} if m in sys.modules]))"
    )
    return _fresh(code)  # type: ignore[return-value]


PRESENTATION = ("matplotlib", "matplotlib.pyplot", "argparse", "meshcat", "zmq", "pru_upr.cli", "pru_upr.viewer")


@pytest.mark.parametrize(
    ("module", "forbidden"),
    [
        ("pru_upr.manipulability", PRESENTATION),
        ("pru_upr.reports", PRESENTATION),
        ("pru_upr.compare", PRESENTATION),
        # (matplotlib itself imports argparse)
        ("pru_upr.plots", ("matplotlib.pyplot", "meshcat", "pru_upr.cli", "pru_upr.viewer")),
        ("pru_upr.viewer.scene", ("meshcat", "zmq", "matplotlib", "argparse", "pru_upr.cli", "pinocchio")),
        ("pru_upr.viewer", ("meshcat", "zmq", "matplotlib", "argparse", "pru_upr.cli")),
    ],
)
def test_module_does_not_pull_in_the_layers_above(module, forbidden):
    assert _loaded_after_import(module, forbidden) == []


def test_the_watch_list_would_see_an_import():
    # the check above is not vacuous: a module that does import them is caught
    assert _loaded_after_import("pru_upr.viewer.transport", ("meshcat", "zmq")) == ["meshcat", "zmq"]
    assert "argparse" in _loaded_after_import("pru_upr.cli", ("argparse",))


def test_figures_leave_pyplot_alone(tmp_path):
    code = f"""
import json, sys
import numpy as np
import pru_upr
from pru_upr import compare, manipulability as dme, plots
robot = pru_upr.Robot()
c = compare.compare(robot.mechanism, pru_upr.paper_helix(samples=21), repeats=1)
png = plots.plot_forces(c, {str(tmp_path / "forces.png")!r})
ang = np.radians(np.linspace(-30, 30, 9))
fig = plots.plot_dme_maps(dme.dme_maps(robot.params, (0.12, 0.2), ang, ang, progress=False))
fig.savefig({str(tmp_path / "maps.png")!r})
print(json.dumps({{"pyplot": "matplotlib.pyplot" in sys.modules, "axes": len(fig.axes),
                  "size": png.stat().st_size}}))
"""
    out = _fresh(code)
    assert out["pyplot"] is False
    assert out["axes"] >= 4 and out["size"] > 10_000
    assert (tmp_path / "maps.png").stat().st_size > 10_000


def test_scene_is_computed_without_meshcat_and_follows_the_kinematics():
    code = """
import json, sys
import numpy as np
import pru_upr
from pru_upr.viewer import scene
robot = pru_upr.Robot()
traj = pru_upr.paper_helix(samples=61)
tau = {"screw": np.tile([-200.0, -180.0, 65.0], (61, 1))}
s = scene.build_scene(traj, robot, tau, None, speed=1.0, fps=30.0, force_scale=None, ellipsoid_scale=1.0)
tracks = {t.path: t for t in s.tracks}
print(json.dumps({
    "meshcat": "meshcat" in sys.modules or "zmq" in sys.modules,
    "same_model": s.model is robot.pinocchio.model,
    "samples": s.samples.tolist(),
    "platform": tracks["pru_upr/platform_frame"].position.tolist(),
    "tool": tracks["pru_upr/tool_marker"].position.tolist(),
    "shaft_1": tracks["pru_upr/forces/screw/actuator_1/shaft"].position.tolist(),
    "kinds": sorted({o.kind for _, o in s.objects}),
}))
"""
    out = _fresh(code)
    assert out["meshcat"] is False
    assert out["same_model"] is True  # the Robot's model, not one of the viewer's own
    g = pru_upr.Parameters.paper().geometry
    eta = pru_upr.paper_helix(samples=61).eta[out["samples"]]
    p, _ = kinematics.platform_pose(eta)
    np.testing.assert_allclose(out["platform"], p, atol=VIEWER_POSE_MATCH)
    np.testing.assert_allclose(out["tool"], kinematics.tool_point(g, eta), atol=VIEWER_POSE_MATCH)
    # slider 1's arrow starts at B1 and points along -y (tau1 < 0), the shaft centred half its length on
    B1 = kinematics.base_points(g, kinematics.inverse_kinematics(g, eta))[:, 0]
    shaft = np.asarray(out["shaft_1"])
    assert np.all(shaft[:, 1] < B1[:, 1])
    assert out["kinds"] == ["cone", "cylinder", "line", "sphere", "triad"]


def test_viewer_refuses_something_that_is_not_a_robot():
    from pru_upr.viewer import scene

    with pytest.raises(InputError, match=r"must be a pru_upr\.Robot or a pru_upr\.Parameters"):
        scene._robot("paper")


# --------------------------------------------------------------------------------------------
# The command registry
# --------------------------------------------------------------------------------------------
def test_every_command_module_registers_what_it_runs():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    names = list(sub.choices)
    expected = [
        "kinematics", "compare", "inverse-dynamics", "mobility", "view", "collisions", "urdf", "dme", "ik", "fk",
        "check", "drives", "mjcf", "identify", "excitation", "plan",
    ]  # fmt: skip
    # every command is there, in COMMANDS order (later features append theirs)
    assert [n for n in names if n in expected] == expected
    for name, p in sub.choices.items():
        func = p.get_default("func")
        assert callable(func), name
        assert func.__module__.startswith("pru_upr.cli."), (name, func.__module__)
        assert any(a.dest == "params" for a in p._actions), name  # the shared --params
    for module in cli.COMMANDS:
        mod = importlib.import_module(f"pru_upr.cli.{module}")
        assert callable(mod.add_parser)


def test_a_new_command_is_one_module_and_one_line(monkeypatch, capsys):
    import types

    mod = types.ModuleType("pru_upr.cli.hello")

    def add_parser(subparsers, parents):
        s = subparsers.add_parser("hello", parents=list(parents), help="say hello")
        s.set_defaults(func=run)

    def run(args):
        print(f"hello from {pru_upr.Parameters.from_toml(args.params).name if args.params else 'paper'}")
        return 0

    mod.add_parser, mod.run = add_parser, run
    monkeypatch.setitem(sys.modules, "pru_upr.cli.hello", mod)
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "hello"))
    assert cli.main(["hello"]) == 0
    assert capsys.readouterr().out == "hello from paper\n"


def test_description_regenerate_prints_help_without_write(capsys):
    from pru_upr.cli.urdf import regenerate_main

    assert regenerate_main([]) == 0
    assert "--write" in capsys.readouterr().out


# --------------------------------------------------------------------------------------------
# One Pinocchio model per parameter set: the caller's
# --------------------------------------------------------------------------------------------
def test_manipulability_uses_the_model_it_is_given(robot, cl):
    eta = np.array([[0.14, 0.1, -0.1], [0.16, -0.2, 0.05]])
    calls = []

    class Counting:
        params = cl.params

        def reduced_inertia(self, e):
            calls.append(len(e))
            return cl.reduced_inertia(e)

    m = manipulability.manipulability(robot.params, eta, "pinocchio", model=Counting())
    assert calls == [2] and m.solver == "pinocchio"
    s = manipulability.manipulability(robot.params, eta, "screw")
    np.testing.assert_allclose(m.omega_t, s.omega_t, atol=1e-9)
    assert not hasattr(manipulability, "_PIN_CACHE")


def test_a_model_of_another_parameter_set_is_refused(cl):
    import dataclasses

    p = pru_upr.Parameters.paper()
    other = dataclasses.replace(p, name="other", gravity=(0.0, 0.0, -9.7))
    with pytest.raises(InputError, match="built from the parameter set"):
        manipulability.reduced_inertia(other, [0.14, 0.0, 0.0], "pinocchio", model=cl)
