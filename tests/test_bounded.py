"""Issue 24: long jobs refused above their budget with an estimate; arguments checked early; faults named in place."""

from __future__ import annotations

import logging
import time

import numpy as np
import pytest

import pru_upr
from pru_upr import budget, planning
from pru_upr.cli import main

HELIX = pru_upr.paper_helix(samples=61)


# --- the budget mechanism ------------------------------------------------------------------------
def test_budget_check_refuses_with_the_estimate_and_the_option():
    cost = budget.Cost("widget", bytes_per_item=1e3, seconds_per_item=1e-3)
    est = budget.check("make(10)", 10, cost, 100, "max_widgets", "make fewer")
    assert est.bytes == pytest.approx(1e4) and est.seconds == pytest.approx(1e-2)
    words = r"make\(1000\) needs 1,000 widgets, above the budget max_widgets = 100: about 1 MB of memory and 1 s "
    with pytest.raises(pru_upr.BudgetError, match=words + r".*make fewer, or raise max_widgets") as info:
        budget.check("make(1000)", 1000, cost, 100, "max_widgets", "make fewer")
    assert info.value.items == 1000 and info.value.limit == 100 and info.value.option == "max_widgets"
    assert isinstance(info.value, pru_upr.InputError)
    for bad in (0, -1, True, 2.5, "100"):
        with pytest.raises(pru_upr.InputError, match="max_widgets must be a whole number"):
            budget.check("make(1)", 1, cost, bad, "max_widgets", "make fewer")  # type: ignore[arg-type]


def test_time_optimal_grid_over_budget_is_refused_before_any_work(robot):
    waypoints = planning.paper_waypoints(robot.mechanism)
    t0 = time.perf_counter()
    with pytest.raises(pru_upr.BudgetError, match=r"grid=100000000\) needs 1e\+08 grid points, above the budget "
                       r"max_grid = 100,000: about 1\.4 TB of memory and 5\.56 hours") as info:
        robot.time_optimal(waypoints, grid=10**8)
    assert time.perf_counter() - t0 < 1.0
    assert info.value.bytes == pytest.approx(1e8 * planning.GRID_COST.bytes_per_item)
    with pytest.raises(pru_upr.BudgetError, match="max_grid = 50"):
        robot.time_optimal(waypoints, grid=60, max_grid=50)


def test_screw_simulation_over_budget_is_refused_like_the_pinocchio_one(robot):
    t0 = time.perf_counter()
    with pytest.raises(pru_upr.BudgetError, match=r"solver='screw'\) needs 1e\+12 RK4 steps, above the budget "
                       r"max_steps = 1,000,000: about 1\.1 PB of memory"):
        robot.simulate(HELIX.eta[0], HELIX.eta_dot[0], duration=1e9, solver="screw")
    with pytest.raises(pru_upr.BudgetError, match=r"needs 2,000 RK4 steps.*max_steps = 1,000"):
        robot.simulate(HELIX.eta[0], duration=2.0, solver="screw", max_steps=1000)
    with pytest.raises(pru_upr.BudgetError, match=r"at 130 us and"):  # a Python controller costs more a step
        robot.simulate(HELIX.eta[0], duration=2.0, solver="screw", max_steps=1000, controller=lambda t, e, ed: e)
    assert time.perf_counter() - t0 < 2.0
    sim = robot.simulate(HELIX.eta[0], duration=0.002, solver="screw", max_steps=2)  # at the budget: accepted
    assert len(sim.t) == 3


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["plan", "--grid", "10000000"], r"needs 1e\+07 grid points, above the budget --max-grid = 100,000: about 140"),
        (["plan", "--grid", "2000", "--max-grid", "1000"], r"needs 2,000 grid points.*--max-grid = 1,000"),
        (["track", "--rate", "2e6"], r"track\(rate=2e\+06 Hz\) of the 0\.6 s helix needs 1,200,000 control samples, "
         r"above the budget --max-samples = 1,000,000: about 1\.2 GB of memory and 36 s"),
        (["compare", "--samples", "10000000"], r"needs 1e\+07 samples, above the budget --max-samples = 1,000,000: "
         r"about 20 GB of memory and 10 min"),
    ],
)
def test_long_commands_over_budget_exit_2_with_the_estimate(tmp_path, capsys, argv, words):
    t0 = time.perf_counter()
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 5.0
    assert pytest.importorskip("re").search(words, err), err
    assert not (tmp_path / "out").exists()  # refused before any output


def test_a_long_accepted_job_is_announced_with_its_estimate(tmp_path, capsys, monkeypatch, package_log_level):
    from pru_upr.cli import _common

    monkeypatch.setattr(_common, "LONG_JOB_SECONDS", 0.0)  # every job counts as long
    assert main(["compare", "--samples", "61", "--no-html", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "pru-upr compare: 61 samples: about 122 kB of memory and 3.66 ms; progress follows" in err


@pytest.fixture
def package_log_level():
    """Restore the level of the package's logger, which a long job's announcement raises to INFO."""
    log = logging.getLogger("pru_upr")
    level = log.level
    yield
    log.setLevel(level)


def test_a_long_accepted_plan_shows_its_rounds(tmp_path, capsys, caplog, monkeypatch, package_log_level):
    from pru_upr.cli import _common

    monkeypatch.setattr(_common, "LONG_JOB_SECONDS", 0.0)
    assert main(["plan", "--grid", "150", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "pru-upr plan: 150 grid points: about 2.1 MB of memory and 30 ms; progress follows" in err
    assert any(r.getMessage().startswith("planning round 1 of at most 8: duration ") for r in caplog.records)


# --- arguments -------------------------------------------------------------------------------------
@pytest.mark.parametrize("eta", [[0.13, False, False], (0.13, 0.0, np.True_), [[0.13, 0.0, 0.0], [0.13, True, 0.0]]])
def test_a_boolean_inside_a_list_is_refused(robot, eta):
    with pytest.raises(pru_upr.InputError, match="got a boolean"):
        robot.inverse_kinematics(eta)


def test_a_huge_wrench_is_refused_on_the_command_line(capsys):
    assert main(["drives", "--samples", "11", "--wrench", "1e300 0 0 0 0 0"]) == 2
    assert "wrench[0] = 1e+300 is above the limit of 1e+06" in capsys.readouterr().err
    assert main(["inverse-dynamics", "--input", "paper", "--samples", "11", "--wrench", "0 0 0 0 nan 0"]) == 2
    assert "wrench[4] = nan" in capsys.readouterr().err


def test_a_map_with_no_reachable_pose_is_an_error(tmp_path, capsys):
    assert main(["dme", "--z", "10", "--samples", "11", "--no-progress", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no pose of the map at z = 10 m is reachable (11 x 11 poses: 121 reach (limb 1))" in err
    assert "|z_A1| < l1 fails (value 10, limit 0.259)" in err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("eta", "status", "words"),
    [
        ("0.14 0 0", 0, "usable: yes"),
        ("0.14 0 0.7338", 1, "usable: no (singular;"),
        ("0.3 0 0", 1, "usable: no (out of reach;"),
        ("0.14 0 nan", 2, "finite"),
    ],
)
def test_check_has_one_rule_for_its_status(capsys, eta, status, words):
    assert main(["check", eta]) == status
    out = capsys.readouterr()
    assert words in out.out + out.err


def test_kinematics_prints_the_rows_asked_for(capsys):
    for rows in (1, 3, 13, 1000):
        assert main(["kinematics", "--rows", str(rows)]) == 0
        lines = capsys.readouterr().out.splitlines()
        assert len(lines) - 1 == min(rows, 601)
        if rows > 1:
            assert lines[1].split()[0] == "0.000" and lines[-1].split()[0] == "0.600"
    assert main(["kinematics", "--rows", "0"]) == 2


# --- a trajectory that crosses the singular surface: one line, every command ----------------------
@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    path = tmp_path_factory.mktemp("crossing") / "crossing.csv"
    pru_upr.quintic([0.14, 0.0, 0.0], [0.14, 0.0, 0.8], 0.5, samples=101).to_csv(path)  # 200 Hz, not the 1 kHz of track
    return str(path)


@pytest.mark.parametrize(
    "argv",
    [
        ["inverse-dynamics", "--input"],
        ["kinematics", "--trajectory"],
        ["drives", "--trajectory"],
        ["view", "--export", "{out}/v.html", "--trajectory"],
        ["collisions", "--trajectory"],
        ["track", "--controller", "pd", "--no-html", "--out", "{out}", "--trajectory"],
    ],
)
def test_a_crossing_is_reported_at_the_same_line_by_every_command(crossing, tmp_path, capsys, argv):
    argv = [a.replace("{out}", str(tmp_path)) for a in argv]
    assert main([*argv, crossing]) == 2
    err = capsys.readouterr().err
    assert f"{crossing}: line 79: " in err and "sample 77 eta = [0.14     0.       0.733155]" in err, err
    assert "condition number 521.3 > 500" in err


def test_track_api_names_the_references_own_sample(robot, crossing):
    ref = pru_upr.Trajectory.from_csv(crossing)
    with pytest.raises(pru_upr.SingularityError, match="the reference's sample 77 ") as info:
        robot.track(ref, "pd")
    assert info.value.index == 77


# --- small output faults ------------------------------------------------------------------------------
def test_track_csv_loads_with_loadtxt_and_the_page_names_its_controller(tmp_path, capsys):
    out = tmp_path / "trk"
    assert main(["track", "--controller", "pd", "--controller", "computed-torque", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out / 'track.html'} (the computed-torque run)" in text
    table = np.loadtxt(out / "track_pd.csv", delimiter=",", skiprows=1)
    assert table.shape == (601, 20) and np.isnan(table[-1, 11:]).all() and np.isfinite(table[:-1]).all()
    page = (out / "track.html").read_text(encoding="utf-8")
    title = "pru-upr track: the computed-torque run (the last of pd, computed-torque; --controller picks one)"
    assert f"<title>{title}</title>" in page


def test_the_live_viewer_page_has_the_legend():
    import urllib.request

    from pru_upr._meshcat_server import MeshcatServer

    key = '<div id="pru-upr-legend">the key</div>'
    with MeshcatServer(banner=key) as server:
        for url in (server.web_url, f"{server.web_url}index.html"):
            page = urllib.request.urlopen(url, timeout=10).read().decode()
            assert page.count(key) == 1 and page.index(key) == page.index("<body>") + len("<body>")
        assert len(urllib.request.urlopen(f"{server.web_url}main.min.js", timeout=10).read()) > 100_000


def test_serve_gives_the_live_page_the_exported_pages_legend(monkeypatch):
    from pru_upr.viewer import transport

    seen = {}

    class Stop(Exception):
        pass

    def session(port, banner=""):
        seen["banner"] = banner
        raise Stop

    monkeypatch.setattr(transport, "_session", session)
    with pytest.raises(Stop):
        transport.serve(HELIX, forces={"screw": np.zeros((61, 3))})
    assert seen["banner"].startswith('<div id="pru-upr-legend"') and "screw actuator forces" in seen["banner"]


def test_plan_names_the_actuators_q1_to_q3(robot):
    lim = planning.PlanLimits.of(robot.drive_arrays, None, None, 0.2, None)
    assert lim.names() == ["torque_q1", "torque_q2", "torque_q3", "speed_q1", "speed_q2", "speed_q3", "tool_speed"]


def test_a_file_in_the_way_of_a_folder_is_named(params, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(pru_upr.DescriptionError, match=f"{blocker} is a file, not a folder"):
        pru_upr.export_mjcf(params, blocker / "sub" / "x.xml")
    assert main(["compare", "--samples", "11", "--out", str(blocker / "out")]) == 2
    assert f"cannot write under {blocker / 'out'}: {blocker} is a file, not a folder" in capsys.readouterr().err


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out == f"pru-upr {pru_upr.__version__}\n"


# --- first run: the one-time compile message ----------------------------------------------------------
def test_announce_compile_speaks_once_and_only_without_cached_code(tmp_path):
    import subprocess
    import sys

    mod = tmp_path / "tiny_jit.py"
    mod.write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    code = (
        "import logging, sys; sys.path.insert(0, sys.argv[1])\n"
        "logging.basicConfig(level=logging.WARNING, format='%(message)s')\n"
        "import tiny_jit\nfrom pru_upr._jitcache import announce_compile, is_cached\n"
        "print('cached', is_cached(tiny_jit.f))\n"
        "announce_compile('the tiny loop', 3.0, tiny_jit.f)\n"
        "tiny_jit.f(1)\n"
        "announce_compile('the tiny loop', 3.0, tiny_jit.f)\n"
        "print('cached', is_cached(tiny_jit.f))\n"
    )
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, env=env)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split("\n")[:2] == ["cached False", "cached True"]
    assert first.stderr.count("compiling the tiny loop, once per install, about 3 s") == 1
    again = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, env=env)
    assert again.stdout.startswith("cached True") and "compiling" not in again.stderr  # loaded from the cache


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda r: r.forward_dynamics(HELIX.eta[0], HELIX.eta_dot[0], np.zeros(3)), "the forward dynamics"),
        (lambda r: r.simulate(HELIX.eta[0], solver="screw", duration=0.002), "the control loop"),
        (lambda r: r.track(pru_upr.paper_helix(np.arange(21) / 1000.0), "pd"), "the control loop"),
        (lambda r: r.inverse_dynamics(HELIX.eta, HELIX.eta_dot, HELIX.eta_ddot), "the screw solver's kernel"),
    ],
)
def test_first_calls_say_what_they_compile(robot, monkeypatch, caplog, call, words):
    from pru_upr import _jitcache

    monkeypatch.setattr(_jitcache, "is_cached", lambda d: False)  # as on a fresh install
    monkeypatch.setattr(_jitcache, "_ANNOUNCED", set())
    with caplog.at_level(logging.WARNING, logger="pru_upr"):
        call(robot)
        call(robot)
    said = [r.getMessage() for r in caplog.records if r.getMessage().startswith(f"compiling {words}, ")]
    assert len(said) == 1 and "once per install, about " in said[0], said


def test_one_maps_title_fits_its_figure(params):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from pru_upr import manipulability as mm
    from pru_upr import plots

    ang = mm.default_angles(11, 40.0)
    fig = plots.plot_dme_maps([mm.dme_map(params, 0.14, ang, ang)])
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    box = fig._suptitle.get_window_extent(canvas.get_renderer())
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox.width)


@pytest.mark.parametrize(
    "call",
    [
        lambda r: r.simulate(HELIX.eta[0], solver="screw", tau=[100.0, True, 0.0], duration=0.002),
        lambda r: r.simulate(HELIX.eta[0], tau=[100.0, True, 0.0], duration=0.002),
        lambda r: r.simulate(HELIX.eta[0], solver="screw", duration=0.002,
                             controller=lambda t, e, ed: np.array([True, False, True])),
        lambda r: r.time_optimal([[0.0, 0.0, 0.15], [0.01, False, 0.15]], grid=20),
        lambda r: r.time_optimal(planning.paper_waypoints(r.mechanism), grid=20, peak_torque=[1.0, True, 1.0]),
        lambda r: pru_upr.quintic([0.14, 0.0, 0.0], [0.14, False, 0.1], 0.5),
        lambda r: pru_upr.Trajectory([0, 1], [[0.14, 0, 0], [0.14, 0, True]], [[0, 0, 0]] * 2, [[0, 0, 0]] * 2),
    ],
)
def test_booleans_are_refused_everywhere_the_readme_says(robot, call):
    with pytest.raises(pru_upr.PruUprError, match="boolean"):
        call(robot)
