"""The J_d condition-number limit and the assembly-mode check, in every solver and command.

Both solvers (numpy and compiled screw backends, Pinocchio), ``Robot.check``,
``Robot.check_trajectory`` and the CLI must refuse the same poses: those whose Frobenius
condition number of J_d exceeds ``limits.actuator_condition``, and those on the other side of
det J_d = 0 (another assembly mode), naming the first such sample.
"""

import dataclasses

import numpy as np
import pytest

import pru_upr
from pru_upr import kinematics as kin
from pru_upr import screw
from pru_upr.cli import main
from pru_upr.errors import SingularityError
from pru_upr.trajectory import Trajectory, paper_helix, quintic
from tolerances import REF_TAU, TAU_REFERENCE

#: Every way to compute actuator forces: (solver, backend).
PATHS = [("screw", "numpy"), ("screw", "compiled"), ("pinocchio", "auto")]


def surface_beta(g: pru_upr.Geometry, z: float, alpha: float, lo: float = 0.2, hi: float = 1.4) -> float:
    """beta in (lo, hi) where det J_d = 0 at (z, alpha), by bisection to 1e-15 rad."""

    def det(b: float) -> float:
        return float(np.linalg.det(kin.actuator_jacobian(g, np.array([z, alpha, b]))))

    dlo = det(lo)
    assert dlo * det(hi) < 0, (z, alpha)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if det(mid) * dlo > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def forces(robot, eta, ed, edd, solver, backend):
    return robot.inverse_dynamics(eta, ed, edd, solver=solver, backend=backend)


# --- the default limit -------------------------------------------------------------------------
@pytest.mark.parametrize(("z", "alpha"), [(0.08, 0.0), (0.13, 0.0), (0.13, 0.3), (0.2, -0.5), (0.22, 0.2)])
def test_default_limit_refuses_a_pose_1e3_rad_from_the_surface(robot, params, z, alpha):
    g = params.geometry
    b = surface_beta(g, z, alpha)
    near = np.array([z, alpha, b - 1e-3])  # the paper's side
    rep = robot.check(near)
    assert rep.reachable and rep.assembly_mode == rep.paper_mode
    assert rep.singular and rep.actuator_condition > params.limits.actuator_condition
    for solver, backend in PATHS:
        with pytest.raises(SingularityError) as e:
            forces(robot, near, np.zeros(3), np.zeros(3), solver, backend)
        assert e.value.kind == "actuator" and e.value.limit == params.limits.actuator_condition


def test_default_limit_accepts_the_whole_helix(robot, params):
    helix = paper_helix(samples=6001)
    robot.check_trajectory(helix)
    rep = robot.check(helix.eta)
    assert rep.ok
    # the margin the default was chosen with: about 11x below the limit
    assert rep.actuator_condition.max() < params.limits.actuator_condition / 10
    tau = {p: forces(robot, helix.eta[::100], helix.eta_dot[::100], helix.eta_ddot[::100], *p) for p in PATHS}
    for p in PATHS[1:]:
        assert np.abs(tau[p] - tau[PATHS[0]]).max() < TAU_REFERENCE


def test_helix_forces_unchanged(robot):
    h = paper_helix(samples=601)
    i = 300  # t = 0.3 s
    for p in PATHS:
        tau = forces(robot, h.eta[i], h.eta_dot[i], h.eta_ddot[i], *p)
        assert np.abs(tau - np.array(REF_TAU)).max() < TAU_REFERENCE, p


def test_one_condition_number_between_the_two_old_definitions(params):
    """A pose whose 2-norm condition number is below the limit and Frobenius one above: all refuse it.

    Before, kinematics used the 2-norm and the screw solver the Frobenius norm: a pose between
    the two was accepted by one and refused by the other.
    """
    g = params.geometry
    eta = np.array([0.13, 0.0, surface_beta(g, 0.13, 0.0) - 2e-3])
    Jd = kin.actuator_jacobian(g, eta)
    c2, cf = np.linalg.cond(Jd, 2), np.linalg.cond(Jd, "fro")
    assert float(kin.actuator_condition(Jd[None])[0]) == pytest.approx(cf, rel=1e-9)
    assert c2 < cf
    limit = 0.5 * (c2 + cf)
    robot = pru_upr.Robot(
        dataclasses.replace(params, limits=dataclasses.replace(params.limits, actuator_condition=limit))
    )
    assert robot.check(eta).singular
    with pytest.raises(SingularityError):
        robot.check_trajectory(Trajectory([0.0], eta[None], np.zeros((1, 3)), np.zeros((1, 3))))
    for p in PATHS:
        with pytest.raises(SingularityError) as e:
            forces(robot, eta, np.zeros(3), np.zeros(3), *p)
        assert e.value.condition_number == pytest.approx(cf, rel=1e-9) and e.value.limit == limit
    with pytest.raises(SingularityError):
        screw.reduced_inertia(robot.params, eta, backend="numpy")
    # a limit just above the Frobenius number lets every path through
    loose = pru_upr.Robot(
        dataclasses.replace(params, limits=dataclasses.replace(params.limits, actuator_condition=cf * 1.01))
    )
    assert not loose.check(eta).singular
    taus = [forces(loose, eta, np.zeros(3), np.zeros(3), *p) for p in PATHS]
    assert np.abs(taus[1] - taus[0]).max() < 1e-6 and np.abs(taus[2] - taus[0]).max() < 1e-6


def test_limit_is_a_parameter(params, tmp_path):
    assert params.limits.actuator_condition == pru_upr.Limits().actuator_condition == 500.0
    with pytest.raises(pru_upr.ParameterError, match="actuator_condition"):
        pru_upr.Limits(actuator_condition=0.5)
    path = tmp_path / "p.toml"
    custom = dataclasses.replace(params, limits=dataclasses.replace(params.limits, actuator_condition=1234.5))
    custom.to_toml(path)
    assert pru_upr.Parameters.from_toml(path).limits.actuator_condition == 1234.5


def test_near_singular_pose_1e6_rad(robot, params):
    """The issue's case: 1e-6 rad from the surface returned 37 MN."""
    b = surface_beta(params.geometry, 0.13, 0.0)
    for p in PATHS:
        with pytest.raises(SingularityError, match="condition number"):
            forces(robot, [0.13, 0.0, b - 1e-6], np.zeros(3), np.zeros(3), *p)


# --- crossings and assembly modes --------------------------------------------------------------
@pytest.mark.parametrize("samples", [2, 3, 5, 11, 201])
def test_crossing_quintic_is_refused_at_its_first_bad_sample(robot, params, samples):
    """The issue's quintic from beta = 0.5 to 1.0 at z = 0.13 crosses det J_d = 0, at any sampling."""
    traj = quintic((0.13, 0.0, 0.5), (0.13, 0.0, 1.0), 1.0, samples=samples)
    rep = robot.check(traj.eta)
    refused = np.asarray(rep.singular) | ~rep.on_paper_mode
    first = int(np.argmax(refused))
    assert refused.any()
    with pytest.raises(SingularityError) as e:
        robot.check_trajectory(traj)
    assert e.value.index == first and f"sample {first}" in str(e.value)
    for p in PATHS:
        with pytest.raises(SingularityError) as ep:
            forces(robot, traj.eta, traj.eta_dot, traj.eta_ddot, *p)
        assert ep.value.index == first and ep.value.kind == e.value.kind, p
    if samples <= 5:  # so coarse that no sample is near the surface: the sign of det J_d tells
        assert e.value.kind == "crossing" and "changes sign between samples" in str(e.value)


def test_jump_over_the_surface_and_back(robot):
    """One sample beyond the surface (beta = 1.2, the issue's CSV case), its neighbours regular."""
    eta = np.array([[0.13, 0.0, 0.5], [0.13, 0.0, 1.2], [0.13, 0.0, 0.5]])
    rep = robot.check(eta)
    assert rep.reachable.all() and not rep.singular.any()  # well conditioned everywhere ...
    assert list(rep.on_paper_mode) == [True, False, True]  # ... but the middle one is the other mode
    traj = Trajectory([0.0, 0.1, 0.2], eta, np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(SingularityError) as e:
        robot.check_trajectory(traj)
    assert e.value.index == 1 and e.value.kind == "crossing"
    for p in PATHS:
        with pytest.raises(SingularityError) as ep:
            forces(robot, eta, np.zeros((3, 3)), np.zeros((3, 3)), *p)
        assert ep.value.index == 1


def test_starting_on_the_other_mode(robot):
    with pytest.raises(SingularityError) as e:
        robot.inverse_dynamics([0.13, 0.0, 1.2], np.zeros(3), np.zeros(3), solver="screw")
    assert e.value.kind == "assembly_mode" and "not on the paper's assembly mode" in str(e.value)


# --- the command line --------------------------------------------------------------------------
@pytest.fixture
def crossing_csv(tmp_path):
    path = tmp_path / "crossing.csv"
    quintic((0.13, 0.0, 0.5), (0.13, 0.0, 1.0), 1.0, samples=5).to_csv(path)
    return path


@pytest.mark.parametrize("solver", ["screw", "pinocchio"])
def test_cli_refuses_a_crossing(crossing_csv, capsys, solver):
    assert main(["inverse-dynamics", "--input", str(crossing_csv), "--solver", solver]) == 2
    err = capsys.readouterr().err
    assert "line 4" in err and "crosses the actuator singularity" in err  # sample 2 is on line 4


def test_cli_refuses_one_sample_beyond_the_surface(tmp_path, capsys):
    """The issue's CSV: one sample jumps to beta = 1.2 rad; it was accepted with about -340 N."""
    h = paper_helix(samples=21)
    eta = np.array(h.eta)
    eta[7, 2] = 1.2
    path = tmp_path / "jump.csv"
    Trajectory(h.t, eta, h.eta_dot, h.eta_ddot).to_csv(path)
    assert main(["inverse-dynamics", "--input", str(path)]) == 2
    assert "line 9" in capsys.readouterr().err
    assert main(["kinematics", "--trajectory", str(path)]) == 2
    assert "sample 7" in capsys.readouterr().err


def test_cli_near_singular_pose(params, capsys):
    b = surface_beta(params.geometry, 0.13, 0.0)
    pose = f"0.13 0 {b - 1e-3}"
    assert main(["ik", pose]) == 2
    assert "condition number" in capsys.readouterr().err
    assert main(["check", pose]) == 1  # one rule: the solvers refuse it
    out = capsys.readouterr().out
    assert "singular: True" in out and "assembly mode: the paper's" in out and "usable: no (singular;" in out


def test_crossing_found_across_chunks(robot, monkeypatch):
    """The check runs in chunks; a crossing at a chunk's first sample is still named as a crossing."""
    monkeypatch.setattr(kin, "SINGULARITY_CHUNK", 4)
    eta = np.tile([0.13, 0.0, 0.5], (10, 1))
    eta[8:, 2] = 1.2  # samples 8 and 9 on the other mode: 8 starts the third chunk
    with pytest.raises(SingularityError) as e:
        robot.check_trajectory(Trajectory(np.arange(10.0), eta, np.zeros((10, 3)), np.zeros((10, 3))))
    assert e.value.index == 8 and e.value.kind == "crossing" and "samples 7 and 8" in str(e.value)


def test_the_one_line_report_marks_the_measure_above_its_limit() -> None:
    """At (0.2, 0, 0.9) cond(J_d) is above its limit (500), the wrench condition far below its own (1e8)."""
    rep = kin.check(pru_upr.Parameters.paper().geometry, [0.2, 0.0, 0.9])
    assert rep.singular and rep.actuator_condition > rep.limit and rep.parallel_condition < rep.parallel_limit
    text = str(rep)
    assert f"(limit {rep.limit:.4g}) (SINGULAR), " in text
    assert text.count("SINGULAR") == 1
    assert "(SINGULAR)" not in str(kin.check(pru_upr.Parameters.paper().geometry, [0.13, 0.05, 0.1]))
