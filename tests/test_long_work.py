"""Long work: budgets refused up front with an estimate, progress, Ctrl-C, early stops, viewer limits."""

import dataclasses
import logging
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import pru_upr
from pru_upr import viewer
from pru_upr.cli import dynamics as cli_dynamics
from pru_upr.cli import kinematics as cli_kinematics
from pru_upr.cli import main

HELIX = pru_upr.paper_helix(samples=61)


# --- simulate ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"duration": 1e9}, r"needs 1e\+12 RK4 steps.*max_steps = 1,000,000: about 700 TB of memory and 22\.2 years"),
        ({"duration": 2.0, "max_steps": 1000}, r"needs 2,000 RK4 steps.*max_steps = 1,000"),
        ({"duration": float("inf")}, "finite"),
        ({"duration": 0.1, "max_steps": 0}, "max_steps"),
        ({"duration": 0.1, "max_steps": True}, "max_steps"),
    ],
)
def test_simulation_budget_is_refused_up_front(robot, kwargs, words):
    t0 = time.perf_counter()
    with pytest.raises(pru_upr.InputError, match=words):
        robot.simulate(HELIX.eta[0], HELIX.eta_dot[0], solver="pinocchio", **kwargs)
    assert time.perf_counter() - t0 < 5.0  # refused before any allocation or step


def test_interrupted_simulation_returns_what_it_computed(robot, caplog):
    def controller(t, eta, eta_dot):
        if t >= 0.0045:
            raise KeyboardInterrupt  # what Ctrl-C raises in the main thread
        return np.zeros(3)

    with caplog.at_level(logging.WARNING, logger="pru_upr"):
        sim = robot.simulate(HELIX.eta[0], HELIX.eta_dot[0], duration=0.05, controller=controller, solver="pinocchio")
    assert sim.stop_reason.startswith("interrupted (KeyboardInterrupt) at t = 0.004")
    assert len(sim.t) == 5 and sim.t[-1] == pytest.approx(0.004)
    assert np.isfinite(sim.eta).all() and sim.eta.shape == (5, 3)
    assert any("stopped early after 4 of 50 steps" in r.message for r in caplog.records)


def test_early_stop_logs_a_warning(params, caplog):
    q0 = pru_upr.Robot(params).inverse_kinematics(HELIX.eta[0])
    tight = dataclasses.replace(params.limits, actuator_upper=(q0[0] + 1e-4, 0.45, 0.45))
    robot = pru_upr.Robot(dataclasses.replace(params, limits=tight))
    with caplog.at_level(logging.WARNING, logger="pru_upr"):
        sim = robot.simulate(HELIX.eta[0], HELIX.eta_dot[0], duration=0.2, solver="pinocchio")  # falls under gravity
    assert "actuator_limit" in sim.stop_reason or "actuator limits" in sim.stop_reason
    assert sim.t[-1] < 0.2
    assert any("stopped early" in r.message and r.levelno == logging.WARNING for r in caplog.records)


# --- maps ----------------------------------------------------------------------------------------
def test_map_budget_reports_the_estimate(params):
    from pru_upr import manipulability as mm

    with pytest.raises(pru_upr.InputError, match=r"9,000,000 poses; at most 4,004,001.*about 45\.9 GB and 90 s"):
        mm.dme_map(params, 0.14, np.zeros(3000), np.zeros(3000))


# --- the viewer ---------------------------------------------------------------------------------
@pytest.mark.parametrize("speed", [1e-9, 1e-5, 1e-3, 1e3, 1e6])
def test_viewer_speed_outside_its_range_is_refused(tmp_path, speed):
    t0 = time.perf_counter()
    with pytest.raises(pru_upr.InputError, match=r"speed must lie in \(0\.001, 1000\)"):
        viewer.export_html(HELIX, tmp_path / "v.html", speed=speed)
    assert time.perf_counter() - t0 < 10.0 and not (tmp_path / "v.html").exists()


def test_viewer_speed_inside_its_range(tmp_path):
    path = viewer.export_html(HELIX.slice(0, 10), tmp_path / "v.html", speed=2e-3)
    assert path.stat().st_size > 1000


def test_view_on_a_port_it_may_not_bind(tmp_path):
    """`view --port 1` without the right to bind reported "in use"."""
    import shutil

    with open("/proc/sys/net/ipv4/ip_unprivileged_port_start") as fh:
        if int(fh.read()) <= 1:
            pytest.skip("any user may bind port 1 here")
    prefix: list[str] = []
    if os.geteuid() == 0:  # root may bind it: drop that one capability for the child
        if shutil.which("setpriv") is None:
            pytest.skip("needs setpriv to run without CAP_NET_BIND_SERVICE")
        prefix = ["setpriv", "--bounding-set=-net_bind_service"]
    code = "import sys; from pru_upr.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [*prefix, sys.executable, "-c", code, "view", "--port", "1", "--no-wait", "--no-forces", "--samples", "11"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "no permission to bind web port 1" in r.stderr and "in use" not in r.stderr


# --- the command line ---------------------------------------------------------------------------
def test_ctrl_c_in_any_command_is_one_line_and_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_kinematics, "run", interrupted)
    assert main(["kinematics"]) == 130
    err = capsys.readouterr().err
    assert err == "pru-upr kinematics: interrupted (Ctrl-C)\n"


def test_ctrl_c_during_dme(tmp_path):
    code = "import sys; from pru_upr.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", code, "-v", "dme", "--samples", "401", "--no-progress", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        seen = ""
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            seen += line
            if "DME map z = 0.100" in line or not line:
                break
        assert "DME map z = 0.100" in seen, seen
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 130
        rest = proc.stderr.read()
        assert "Traceback" not in rest and rest.strip().splitlines()[-1] == "pru-upr dme: interrupted (Ctrl-C)"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_inverse_dynamics_in_chunks_with_progress(robot, monkeypatch, capsys):
    monkeypatch.setattr(cli_dynamics, "PROGRESS_CHUNK", 25)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    tau = cli_dynamics.forces_with_progress(robot, HELIX, "screw", None)
    assert np.array_equal(tau, robot.inverse_dynamics(HELIX.eta, HELIX.eta_dot, HELIX.eta_ddot, solver="screw"))
    assert "inverse dynamics" in capsys.readouterr().err and tau.shape == (61, 3)
    bad = np.array(HELIX.eta)
    bad[40, 2] = 1.2  # the other assembly mode, in the second chunk
    traj = pru_upr.Trajectory(HELIX.t, bad, HELIX.eta_dot, HELIX.eta_ddot)
    with pytest.raises(pru_upr.SingularityError) as e:
        cli_dynamics.forces_with_progress(robot, traj, "pinocchio", None)
    assert e.value.index == 40


def test_cli_check_prints_the_mode_and_condition_number(capsys):
    assert main(["check", "0.13 0.05 0.1"]) == 0
    out = capsys.readouterr().out
    assert "condition number of J_d (Frobenius): " in out and "(limit 500)" in out
    assert "assembly mode: the paper's (sign of det J_d -1, the paper's -1)" in out
    assert main(["check", "0.13 0 1.2"]) == 1  # on the other mode: refused by the solvers
    assert "assembly mode: NOT the paper's" in capsys.readouterr().out


def test_cli_urdf_writes_a_standalone_folder(tmp_path, capsys):
    import pinocchio as pin

    assert main(["urdf", "--out", str(tmp_path / "d")]) == 0
    assert "meshes" in capsys.readouterr().out
    model, _, visual = pin.buildModelsFromUrdf(str(tmp_path / "d" / "pru_upr.urdf"), package_dirs=[str(tmp_path / "d")])
    assert model.nq == 12 and all(g.meshPath.startswith(str(tmp_path / "d")) for g in visual.geometryObjects)


def test_viewer_refuses_what_the_solvers_refuse(tmp_path):
    eta = np.array(HELIX.eta)
    eta[30, 2] = 1.2  # one sample on the other assembly mode
    traj = pru_upr.Trajectory(HELIX.t, eta, HELIX.eta_dot, HELIX.eta_ddot)
    with pytest.raises(pru_upr.SingularityError, match=r"sample 30 \(t = 0\.3 s\)") as e:
        viewer.export_html(traj, tmp_path / "v.html")
    assert e.value.index == 30 and e.value.kind == "crossing"


@pytest.mark.parametrize("speed", ["1e-9", "1e-5", "5000"])
def test_cli_view_refuses_a_speed_at_once(capsys, speed):
    t0 = time.perf_counter()
    assert main(["view", "--speed", speed, "--no-wait", "--samples", "11"]) == 2
    assert "--speed must lie in (0.001, 1000)" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 30.0
