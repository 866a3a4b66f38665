"""pru_upr.design without a cluster: the space, the task, one evaluation, the store, bad input."""

import dataclasses
import math

import numpy as np
import pytest

from pru_upr import kinematics as kin
from pru_upr.design import METRICS, DesignSpace, Task, evaluate, evaluate_design, optimise, scaled_bodies
from pru_upr.design.search import _objectives
from pru_upr.design.store import Store, study_identity
from pru_upr.errors import ClusterError, InputError, ParameterError, StoreError
from pru_upr.manipulability import manipulability
from pru_upr.parameters import Parameters

TINY = {"heights": 2, "angles": 3, "path_samples": 11, "plan_grid": 20, "clearance_samples": 3}


@pytest.fixture(scope="module")
def paper():
    return Parameters.paper()


@pytest.fixture(scope="module")
def tiny():
    return Task.paper(**TINY)


# The space ------------------------------------------------------------------------------------
def test_around_bounds_each_length_within_rel(paper):
    sp = DesignSpace.around(paper, rel=0.2)
    assert sp.names == ["l1", "l2", "a1", "a2", "a3", "b3", "H"]
    g = dataclasses.asdict(paper.geometry)
    np.testing.assert_allclose(sp.lower, [0.8 * g[n] for n in sp.names])
    np.testing.assert_allclose(sp.upper, [1.2 * g[n] for n in sp.names])
    np.testing.assert_array_equal(sp.start, [g[n] for n in sp.names])


def test_fixed_variables_leave_names_and_keep_their_value(paper):
    sp = DesignSpace.around(paper, rel=0.1, fixed=["l2", "a2"])
    assert sp.names == ["l1", "a1", "a3", "b3", "H"]
    p = sp.params(sp.upper)
    assert p.geometry.l2 == paper.geometry.l2 and p.geometry.a2 == paper.geometry.a2
    assert p.geometry.l1 == pytest.approx(1.1 * paper.geometry.l1)
    sp2 = DesignSpace(paper, {"l1": (0.25, 0.27)}, fixed={"b3": 0.15})
    assert sp2.names == ["l1"] and sp2.params([0.26]).geometry.b3 == 0.15


def test_stroke_variable_sets_the_upper_limits(paper):
    sp = DesignSpace.around(paper, rel=0.2, stroke=True)
    assert sp.names[-1] == "stroke"
    x = sp.start.copy()
    x[-1] = 0.30
    p = sp.params(x)
    np.testing.assert_allclose(np.subtract(p.limits.actuator_upper, p.limits.actuator_lower), 0.30)


def test_params_round_trip_through_the_vector(paper):
    sp = DesignSpace.around(paper)
    x = sp.lower + 0.37 * (sp.upper - sp.lower)
    np.testing.assert_array_equal(sp.vector(sp.params(x)), x)
    assert sp.params(sp.start).bodies == paper.bodies  # the start keeps the paper's bodies exactly


def test_scaled_bodies_follow_the_bar_and_plate_rule(paper):
    g = dataclasses.replace(paper.geometry, l1=2 * paper.geometry.l1, a3=paper.geometry.a3 / 2)
    b, b0 = scaled_bodies(paper, g), paper.bodies
    # link 1: twice the length, same section: twice the mass, centroid twice as far
    assert b.link_1.mass == pytest.approx(2 * b0.link_1.mass)
    assert b.link_1.com[2] == pytest.approx(2 * b0.link_1.com[2])
    # its axial moment (about z) doubles with the mass; the transverse ones follow the box formula
    assert b.link_1.moments[2] == pytest.approx(2 * b0.link_1.moments[2])
    ix, iy, iz = b0.link_1.moments
    m0 = b0.link_1.mass
    Y2, Z2 = 6 / m0 * (ix + iz - iy), 6 / m0 * (ix + iy - iz)
    assert b.link_1.moments[0] == pytest.approx(2 * m0 / 12 * (Y2 + 4 * Z2))
    assert b.link_2 == b0.link_2 and b.slider_1 == b0.slider_1 and b.cylinder_3 == b0.cylinder_3
    # the platform: a plate of the same thickness, half as wide along u: half the mass
    assert b.platform.mass == pytest.approx(0.5 * b0.platform.mass)
    assert b.platform.com[0] == pytest.approx(0.5 * b0.platform.com[0])


@pytest.mark.parametrize(
    ("bounds", "word"),
    [
        ({"l1": (0.3, 0.2)}, "empty"),
        ({"l1": (0.25, 0.25)}, "empty"),
        ({"l1": (-0.1, 0.3)}, "positive"),
        ({"l1": (0.0, 0.3)}, "positive"),
        ({"l1": (0.2, float("nan"))}, "finite"),
        ({"l9": (0.2, 0.3)}, "unknown"),
        ({"l1": (0.27, 0.3)}, "outside its bounds"),
    ],
)
def test_bad_bounds_are_parameter_errors_naming_the_value(paper, bounds, word):
    with pytest.raises(ParameterError, match=word) as err:
        DesignSpace(paper, bounds)
    assert err.value.field is not None and ("l1" in err.value.field or "l9" in str(err.value))


def test_bad_rel_and_all_fixed(paper):
    for rel in (0.0, 1.0, -0.2, "x"):
        with pytest.raises(ParameterError, match="rel"):
            DesignSpace.around(paper, rel=rel)
    with pytest.raises(ParameterError, match="no free variable"):
        DesignSpace.around(paper, fixed=["l1", "l2", "a1", "a2", "a3", "b3", "H"])


# The task -------------------------------------------------------------------------------------
def test_paper_task_grid_and_path():
    t = Task.paper()
    grid = t.grid()
    assert grid.shape == (7 * 9 * 9, 3)
    assert grid[:, 0].min() == pytest.approx(0.10) and grid[:, 0].max() == pytest.approx(0.22)
    assert np.degrees(np.abs(grid[:, 1:])).max() == pytest.approx(20.0)
    # the eq. 48 helix's tool points: radius 0.015 m about the z axis, z' from 0.15 m
    w = t.waypoints
    np.testing.assert_allclose(np.hypot(w[:, 0], w[:, 1]), 0.015, rtol=1e-12)
    assert w[0, 2] == pytest.approx(0.15) and w[-1, 2] == pytest.approx(0.15 + 0.03 * np.pi * 0.6)
    assert t.min_coverage == 1.0 and t.min_clearance == 0.002 and t.drives is not None


def test_task_bad_input():
    with pytest.raises(InputError, match="waypoints"):
        Task(z=[0.1], alpha=[0.0], beta=[0.0], waypoints=[[0, 0, 0.2]])
    with pytest.raises(InputError, match="heights z"):
        Task(z=[-0.1], alpha=[0.0], beta=[0.0], waypoints=[[0, 0, 0.2], [0, 0, 0.21]])
    with pytest.raises(InputError, match="plan_grid"):
        Task.paper(plan_grid=3)
    with pytest.raises(InputError, match="min_coverage"):
        Task.paper(min_coverage=1.5)


# One evaluation -------------------------------------------------------------------------------
def test_evaluate_paper_matches_the_package_functions(paper, tiny):
    m = evaluate(paper, tiny)
    d = m.as_dict()
    assert set(METRICS) <= set(d) and m.feasible and m.reason == ""
    grid = tiny.grid()
    rep = kin.check(paper.geometry, grid, paper.limits)
    cov = np.asarray(rep.on_paper_mode) & ~np.asarray(rep.singular)
    assert d["coverage"] == pytest.approx(cov.mean())
    dme = manipulability(paper, grid[cov])
    assert d["omega_t_mean"] == pytest.approx(float(np.mean(dme.omega_t)), rel=1e-12)
    assert d["omega_r_min"] == pytest.approx(float(np.min(dme.omega_r)), rel=1e-12)
    assert d["moving_mass"] == pytest.approx(paper.bodies.total_mass)
    assert 0.1 < d["path_duration"] < 0.6  # faster than the paper's 0.6 s, within the drives
    assert 0.0 < d["clearance"] < 0.05 and "/" in m.closest_pair


def test_evaluate_is_pure(paper, tiny):
    sp = DesignSpace.around(paper)
    x = sp.lower + 0.61 * (sp.upper - sp.lower)
    a, b = evaluate_design(sp, tiny, x), evaluate_design(sp, tiny, x)
    for row in (a, b):
        assert 0 < row.pop("seconds") and 0 < row.pop("cpu_seconds")
    assert a == b


def test_a_design_that_cannot_assemble_is_infeasible_with_a_reason(paper, tiny):
    sp = DesignSpace(paper, {"b3": (0.1, 0.7)})
    row = evaluate_design(sp, tiny, [0.6])
    assert row["feasible"] is False and "cannot assemble" in row["reason"]
    assert all(math.isnan(row[k]) for k in METRICS)


def test_a_design_whose_path_leaves_the_workspace_is_infeasible(paper):
    task = Task(z=[0.15], alpha=[0.0], beta=[0.0], waypoints=[[0.0, 0.0, 0.15], [0.0, 0.0, 0.60]])
    m = evaluate(paper, task)
    assert not m.feasible and m.reason.startswith("path: WorkspaceError")
    assert m.coverage == 1.0 and math.isnan(m.path_duration)


def test_constraints_of_the_task_make_a_design_infeasible(paper):
    task = Task.paper(**TINY, min_clearance=0.05)
    m = evaluate(paper, task)
    assert not m.feasible and "clearance" in m.reason and "50.000 mm" in m.reason
    assert math.isfinite(m.clearance)


def test_objectives_and_constraints_for_pymoo(tiny):
    ok = {k: 0.5 for k in METRICS} | {"coverage": 1.0, "clearance": 0.01, "feasible": True}
    bad = {k: math.nan for k in METRICS} | {"feasible": False}
    F, G = _objectives([ok, bad], ("omega_t_mean", "path_duration"), tiny)
    np.testing.assert_array_equal(F[0], [-0.5, 0.5])
    assert (G[0] <= 0).all() and (G[1] > 0).any() and np.isfinite(F).all()


# The store and the search's bad input ----------------------------------------------------------
def test_store_refuses_another_task_and_an_occupied_folder(paper, tiny, tmp_path):
    sp = DesignSpace.around(paper)
    ident = study_identity(sp, tiny, 0, 8, ("omega_t_mean", "path_duration"))
    st = Store(tmp_path, ident, resume=False)
    st.write(0, [{"generation": 0, "index": 0, "l1": 0.259}])
    assert st.generations() == [0]
    other = study_identity(sp, Task.paper(**{**TINY, "plan_grid": 30}), 0, 8, ("omega_t_mean", "path_duration"))
    with pytest.raises(StoreError, match="another task") as err:
        Store(tmp_path, other, resume=True)
    assert err.value.key == "task" and str(tmp_path) in str(err.value)
    with pytest.raises(StoreError, match="another seed"):
        Store(tmp_path, study_identity(sp, tiny, 1, 8, ("omega_t_mean", "path_duration")), resume=True)
    with pytest.raises(StoreError, match="already holds a study"):
        Store(tmp_path, ident, resume=False)
    assert Store(tmp_path, ident, resume=True).generations() == [0]


def test_save_replaces_the_tomls_of_an_earlier_larger_front(paper, tiny, tmp_path):
    """A save after one with a larger front (a resume to fewer generations, say) leaves no stale TOML."""
    import pandas as pd

    from pru_upr.design.study import DesignStudy

    sp = DesignSpace.around(paper)
    xs = [sp.start, sp.lower + 0.4 * (sp.upper - sp.lower)]
    rows = [
        {"generation": 0, "index": i, **dict(zip(sp.names, (float(v) for v in x), strict=True)),
         **evaluate_design(sp, tiny, x)}
        for i, x in enumerate(xs)
    ]  # fmt: skip
    study = DesignStudy(sp, tiny, ("omega_t_mean", "moving_mass"), pd.DataFrame(rows), 0, 2)
    designs = tmp_path / "designs"
    designs.mkdir()
    for i in range(len(study.front), len(study.front) + 3):  # what a save of a larger front wrote
        (designs / f"front-{i:03d}.toml").write_text("# stale\n")
    study.save(tmp_path)
    written = sorted(p.name for p in designs.glob("*.toml"))
    assert written == [f"front-{i:03d}.toml" for i in range(len(study.front))]
    assert Parameters.from_toml(designs / "front-000.toml") == study.params(0)


def test_optimise_refuses_bad_input_before_starting_a_cluster(paper, tiny, tmp_path):
    sp = DesignSpace.around(paper)
    with pytest.raises(InputError, match=r"population must be a whole number >= 4 .*, got 3"):
        optimise(sp, tiny, population=3, generations=2)
    with pytest.raises(InputError, match="generations"):
        optimise(sp, tiny, population=8, generations=0)
    with pytest.raises(InputError, match="unknown objective 'speed'"):
        optimise(sp, tiny, population=8, generations=2, objectives=("speed", "moving_mass"))
    with pytest.raises(InputError, match="resume=True needs the store"):
        optimise(sp, tiny, population=8, generations=2, resume=True)


def test_an_oversized_search_is_refused_up_front_with_its_estimate(paper, tiny, tmp_path, capsys):
    """Population x generations above the budget, or a population whose pairs pymoo could not hold: BudgetError.

    ``client="foo"`` (no address): without the budget the search would fail there, not run for days.
    """
    from pru_upr.errors import BudgetError

    sp = DesignSpace.around(paper)
    with pytest.raises(BudgetError, match=r"needs 1,000,000 design evaluations, above the budget max_evaluations "
                                          r"= 100,000: about .* and 1.7 days") as err:
        optimise(sp, tiny, population=1000, generations=1000, store=tmp_path / "big", client="foo")
    assert err.value.name == "generations" and not (tmp_path / "big").exists()  # before the store and the cluster
    with pytest.raises(BudgetError, match=r"needs 1e\+10 design pairs, .*about 184 GB of memory"):
        optimise(sp, tiny, population=100_000, generations=1, max_evaluations=10**9, client="foo")
    big = ["--population", "100000", "--generations", "1000", "--scheduler", "foo", "--out", str(tmp_path / "d")]
    assert main_design(big) == 2
    assert "184 GB" in capsys.readouterr().err


def main_design(args):
    from pru_upr.cli import main

    return main(["design", *args])


def test_a_scheduler_that_does_not_answer_fails_within_seconds_naming_it(paper, tiny):
    import socket
    import time

    with socket.socket() as s:  # a free port: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    t0 = time.perf_counter()
    with pytest.raises(ClusterError, match=f"scheduler at '{address}' does not answer within 2 s") as err:
        optimise(DesignSpace.around(paper), tiny, population=8, generations=2, client=address, connect_timeout=2.0)
    assert time.perf_counter() - t0 < 10.0
    assert err.value.address == address
    for bad in ("foo", "http://127.0.0.1:8787"):  # Dask's ValueError before: a traceback on the command line
        with pytest.raises(InputError, match=rf"'{bad}' is not a Dask scheduler address .*tcp://HOST:PORT"):
            optimise(DesignSpace.around(paper), tiny, population=8, generations=2, client=bad)


def test_cli_bad_input_is_one_line_naming_the_value(capsys, tmp_path):
    from pru_upr.cli import main

    assert main(["design", "--population", "2", "--generations", "1", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "population must be a whole number >= 4" in err[0] and "got 2" in err[0]
    assert main(["design", "--rel", "1.5", "--out", str(tmp_path / "b")]) == 2
    assert "rel must be a fraction in (0, 1), got 1.5" in capsys.readouterr().err
    with socket_port() as port:
        address = f"tcp://127.0.0.1:{port}"
    args = ["--population", "4", "--generations", "1", "--scheduler", address, "--out", str(tmp_path / "c")]
    code = main(["design", *args])
    assert code == 2
    assert f"the Dask scheduler at '{address}' does not answer within 5 s" in capsys.readouterr().err


def socket_port():
    import contextlib
    import socket

    @contextlib.contextmanager
    def free():
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        yield port

    return free()


# Layers and extras ------------------------------------------------------------------------------
def _fresh(code: str) -> str:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_importing_the_design_layer_brings_no_facade_presentation_or_extra():
    watch = ["pru_upr.robot", "pru_upr.cli", "pru_upr.plots", "pru_upr.viewer", "matplotlib", "pinocchio",
             "pandas", "distributed", "pymoo", "plotly"]
    # what importing the design layer adds to `import pru_upr` (which exports the facade itself)
    code = (
        f"import sys, pru_upr; before = set(sys.modules); import pru_upr.design; "
        f"print(sorted(m for m in {watch!r} if m in sys.modules and m not in before))"
    )
    assert _fresh(code) == "[]"


def test_the_design_modules_import_only_downward():
    import ast
    from pathlib import Path

    import pru_upr.design

    banned = ("pru_upr.robot", "pru_upr.cli", "pru_upr.reports", "pru_upr.viewer", "pru_upr.plots")

    def imports(node, where):
        """(module, enclosing function) of every import under node."""
        for child in ast.iter_child_nodes(node):
            inner = child.name if isinstance(child, ast.FunctionDef) else where
            if isinstance(child, ast.ImportFrom) and child.module:
                yield child.module, where
            elif isinstance(child, ast.Import):
                yield from ((a.name, where) for a in child.names)
            yield from imports(child, inner)

    for path in Path(pru_upr.design.__file__).parent.glob("*.py"):
        for module, where in imports(ast.parse(path.read_text()), None):
            figure_method = module == "pru_upr.plots" and where in ("figure", "page")
            assert not (module.startswith(banned) and not figure_method), f"{path.name}: {where} imports {module}"
        # `from pru_upr import robot` would name the facade as an imported name
        assert "from pru_upr import robot" not in path.read_text()


def test_the_search_without_the_extra_names_it():
    code = (
        "import sys; sys.modules['pymoo'] = None\n"
        "from pru_upr import Parameters\n"
        "from pru_upr.design import DesignSpace, Task, optimise\n"
        "from pru_upr.errors import MissingDependencyError\n"
        "try:\n"
        "    optimise(DesignSpace.around(Parameters.paper()), Task.paper(), population=8, generations=1)\n"
        "except MissingDependencyError as e:\n"
        "    print(e.extra, 'pru-upr[design]' in str(e))\n"
    )
    assert _fresh(code) == "design True"
