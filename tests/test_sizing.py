"""Motor loads and the servo sizing report (issue 11): formulas, power, speed-up, bad input, CLI."""

import csv
import dataclasses
import math

import numpy as np
import pytest

import pru_upr
from pru_upr import screw
from pru_upr.cli import main
from pru_upr.kinematics import actuator_jacobian_dot
from pru_upr.parameters import Limits
from pru_upr.sizing import TIME_LIMITS, time_scaled
from tolerances import (
    DRIVES_FORMULA,
    DRIVES_MOTION_AGREEMENT,
    DRIVES_POWER_BALANCE,
    DRIVES_POWER_STEP,
    DRIVES_RMS_OVER_TIME,
    DRIVES_SOLVER_AGREEMENT,
    DRIVES_SPEED_UP_STEP,
    DRIVES_SPEED_UP_USE,
)


def lossy_robot(params, **change):
    """The paper's robot with drives that have friction and back_efficiency != efficiency."""
    d = dataclasses.replace(
        params.drives[0], efficiency=0.85, back_efficiency=0.6, coulomb=8.0, viscous=40.0, coupling_inertia=1e-6
    )
    d = dataclasses.replace(d, **change)
    return pru_upr.Robot(dataclasses.replace(params, drives=(d, d, d)))


def random_motion(rng, n):
    eta = np.column_stack([rng.uniform(0.11, 0.2, n), rng.uniform(-0.35, 0.35, n), rng.uniform(-0.35, 0.35, n)])
    ed = rng.normal(scale=[0.1, 0.8, 0.8], size=(n, 3))
    edd = rng.normal(scale=[2.0, 15.0, 15.0], size=(n, 3))
    return pru_upr.Trajectory(np.arange(n) * 0.01, eta, ed, edd)


def by_hand(drive, F, qd, qdd):
    """Section 7, one number at a time, with explicit branches."""
    ratio = 2 * math.pi / drive.lead
    total = F + drive.coulomb * np.sign(qd) + drive.viscous * qd
    if total * qd >= 0:
        tq = total * drive.lead / (2 * math.pi * drive.efficiency)
    else:
        tq = total * drive.lead * drive.back_efficiency / (2 * math.pi)
    tq += (drive.rotor_inertia + drive.screw_inertia + drive.coupling_inertia) * ratio * qdd
    return total, tq, ratio * qd


@pytest.mark.parametrize("solver", ["screw", "pinocchio"])
def test_loads_match_the_formula_on_random_motions(params, rng, solver):
    robot = lossy_robot(params)
    d = robot.params.drives[0]
    traj = random_motion(rng, 60)
    loads = robot.motor_loads(traj, solver=solver)
    F = robot.inverse_dynamics(traj.eta, traj.eta_dot, traj.eta_ddot, solver=solver)
    # q_dot and q_ddot from J_d and its derivative, not from the actuator motion's jets
    Jd = robot.actuator_jacobian(traj.eta)
    qd = np.einsum("nij,nj->ni", Jd, traj.eta_dot)
    qdd = np.einsum("nij,nj->ni", Jd, traj.eta_ddot) + np.einsum(
        "nij,nj->ni", actuator_jacobian_dot(params.geometry, traj.eta, traj.eta_dot), traj.eta_dot
    )
    motoring = 0
    for i in range(len(traj)):
        for j in range(3):
            total, tq, sp = by_hand(d, F[i, j], qd[i, j], qdd[i, j])
            motoring += bool(total * qd[i, j] >= 0)
            assert loads.force[i, j] == pytest.approx(F[i, j], abs=DRIVES_FORMULA)
            assert loads.force_total[i, j] == pytest.approx(total, abs=DRIVES_FORMULA)
            assert loads.torque[i, j] == pytest.approx(tq, abs=DRIVES_FORMULA), (i, j, traj.eta[i])
            assert loads.speed[i, j] == pytest.approx(sp, abs=DRIVES_FORMULA)
            assert loads.power[i, j] == pytest.approx(tq * sp, abs=DRIVES_FORMULA)
    # both efficiency branches were exercised
    assert 0 < motoring < 3 * len(traj)
    np.testing.assert_array_equal(loads.t, traj.t)
    assert loads.solver == solver and len(loads) == len(traj)
    assert not loads.torque.flags.writeable


def test_both_solvers_give_the_same_loads(params, rng):
    robot = lossy_robot(params)
    traj = random_motion(rng, 40)
    a, b = robot.motor_loads(traj, solver="screw"), robot.motor_loads(traj, solver="pinocchio")
    assert np.abs(a.torque - b.torque).max() < DRIVES_SOLVER_AGREEMENT
    assert np.abs(a.power - b.power).max() < DRIVES_SOLVER_AGREEMENT * np.abs(a.speed).max()
    for x, y in ((a.q, b.q), (a.q_dot, b.q_dot), (a.q_ddot, b.q_ddot), (a.speed, b.speed)):
        np.testing.assert_allclose(x, y, rtol=DRIVES_MOTION_AGREEMENT, atol=DRIVES_MOTION_AGREEMENT * np.abs(y).max())


def test_the_screw_backends_give_the_same_loads(params, rng):
    """The compiled backend takes q, q_dot, q_ddot from its own pass, numpy from the closed-form jets."""
    robot = lossy_robot(params)
    traj = random_motion(rng, 600)  # two threads
    a, b = robot.motor_loads(traj, backend="compiled"), robot.motor_loads(traj, backend="numpy")
    for x, y in ((a.q, b.q), (a.q_dot, b.q_dot), (a.q_ddot, b.q_ddot)):
        np.testing.assert_allclose(x, y, rtol=DRIVES_MOTION_AGREEMENT, atol=DRIVES_MOTION_AGREEMENT * np.abs(y).max())
    assert np.abs(a.torque - b.torque).max() < DRIVES_SOLVER_AGREEMENT


@pytest.mark.parametrize("solver", ["screw", "pinocchio"])
def test_motor_loads_with_a_wrench(params, rng, solver):
    robot = lossy_robot(params)
    d = robot.params.drives[0]
    traj = random_motion(rng, 20)
    w = rng.normal(scale=[60, 60, 60, 4, 4, 4], size=(20, 6))
    loads = robot.motor_loads(traj, solver=solver, wrench=w)
    F = robot.inverse_dynamics(traj.eta, traj.eta_dot, traj.eta_ddot, solver=solver, wrench=w)
    free = robot.motor_loads(traj, solver=solver)
    assert np.abs(loads.force - free.force).min() > 1e-3  # the wrench changed every force
    for i in range(20):
        for j in range(3):
            _, tq, _ = by_hand(d, F[i, j], loads.q_dot[i, j], loads.q_ddot[i, j])
            assert loads.torque[i, j] == pytest.approx(tq, abs=DRIVES_FORMULA)
    # one (6,) wrench for every sample
    one = robot.motor_loads(traj, solver=solver, wrench=w[3])
    F3 = robot.inverse_dynamics(traj.eta, traj.eta_dot, traj.eta_ddot, solver=solver, wrench=np.tile(w[3], (20, 1)))
    np.testing.assert_allclose(one.force, F3, atol=1e-12)


def test_power_balance_with_friction_along_the_helix(params):
    """Motor power = d(E_mech + E_drive)/dt + friction power + efficiency losses.

    E_mech from the screw solver's body energies, E_drive = 1/2 m_a q_dot^2 per actuator, both
    differentiated by a central difference in time along the helix.
    """
    robot = lossy_robot(params)
    d = robot.drive_arrays
    h = pru_upr.paper_helix(samples=301)
    t = h.t[2:-2]
    loads = robot.motor_loads(pru_upr.paper_helix(t))

    def energy(tt):
        s = pru_upr.paper_helix(tt)
        T, U = screw.mechanical_energy(params, s.eta, s.eta_dot)
        qd = np.einsum("nij,nj->ni", robot.actuator_jacobian(s.eta), s.eta_dot)
        return T.sum(axis=1) + U.sum(axis=1) + 0.5 * (d.armature * qd * qd).sum(axis=1)

    dE = (energy(t + DRIVES_POWER_STEP) - energy(t - DRIVES_POWER_STEP)) / (2 * DRIVES_POWER_STEP)
    qd, Ft = loads.q_dot, loads.force_total
    friction = d.coulomb * np.abs(qd) + d.viscous * qd * qd
    pt = Ft * qd
    efficiency_loss = np.where(pt >= 0, pt * (1 / d.efficiency - 1), pt * (d.back_efficiency - 1))
    assert (efficiency_loss >= 0).all() and (pt < 0).any() and (pt > 0).any()
    motor = loads.power.sum(axis=1)
    balance = dE + (friction + efficiency_loss).sum(axis=1)
    assert np.abs(motor - balance).max() < DRIVES_POWER_BALANCE * np.abs(motor).max()
    # without the losses it would not balance
    assert np.abs(motor - dE).max() > 1e3 * DRIVES_POWER_BALANCE * np.abs(motor).max()


# --------------------------------------------------------------------------------------------
# The sizing report
# --------------------------------------------------------------------------------------------
def test_rms_of_a_held_pose_is_its_torque(robot):
    """A platform held still: constant torque, so peak = RMS = |torque| whatever the sampling."""
    eta = np.tile([0.14, 0.1, -0.05], (5, 1))
    t = np.array([0.0, 0.01, 0.5, 0.51, 2.0])
    rep = robot.size_drives(pru_upr.Trajectory(t, eta, np.zeros((5, 3)), np.zeros((5, 3))))
    F = robot.inverse_dynamics(eta[0], np.zeros(3), np.zeros(3))
    d = robot.params.drives[0]
    by_hand_torque = np.abs(F) * d.lead / (2 * math.pi * d.efficiency)  # motoring: q_dot = 0
    np.testing.assert_allclose(rep.rms_torque, by_hand_torque, rtol=1e-12)
    np.testing.assert_allclose(rep.peak_torque, by_hand_torque, rtol=1e-12)
    assert rep.peak_speed.max() == 0.0 and rep.speed_up == math.inf and rep.limiting is None


def test_rms_is_over_time_not_samples(robot):
    """Samples crowded into the first 0.1 s must not weigh more than the rest of the helix."""
    t = np.concatenate([np.linspace(0.0, 0.1, 400, endpoint=False), np.linspace(0.1, 0.6, 101)])
    crowded = robot.size_drives(pru_upr.paper_helix(t))
    dense = robot.size_drives(pru_upr.paper_helix(samples=6001))
    np.testing.assert_allclose(crowded.rms_torque, dense.rms_torque, rtol=DRIVES_RMS_OVER_TIME)
    by_samples = np.sqrt((crowded.loads.torque**2).mean(axis=0))
    assert np.abs(by_samples / dense.rms_torque - 1).max() > 100 * DRIVES_RMS_OVER_TIME
    # and the RMS by hand: trapezoid rule over t
    tq = crowded.loads.torque
    manual = []
    for j in range(3):
        integral = sum((t[i + 1] - t[i]) * (tq[i, j] ** 2 + tq[i + 1, j] ** 2) / 2 for i in range(len(t) - 1))
        manual.append(math.sqrt(integral / 0.6))
    np.testing.assert_allclose(crowded.rms_torque, manual, rtol=1e-12)


def test_report_checks_and_margins(robot):
    rep = robot.size_drives(pru_upr.paper_helix(samples=121))
    d = robot.params.drives[0]
    names = [c.name for c in rep.checks]
    assert names == ["peak torque", "RMS torque", "peak speed", "inertia ratio"]
    np.testing.assert_allclose(rep.peak_torque, np.abs(rep.loads.torque).max(axis=0))
    np.testing.assert_allclose(rep.peak_speed, np.abs(rep.loads.speed).max(axis=0))
    np.testing.assert_allclose(rep.peak_power, np.abs(rep.loads.torque * rep.loads.speed).max(axis=0))
    c = rep.check("peak torque")
    np.testing.assert_allclose(c.margin, (d.peak_torque - rep.peak_torque) / d.peak_torque * 100)
    np.testing.assert_array_equal(c.passed, rep.peak_torque <= d.peak_torque)
    assert rep.check("RMS torque").rating[0] == d.rated_torque
    assert rep.check("peak speed").rating[0] == d.max_speed
    assert rep.passed == all(c.passed.all() for c in rep.checks)
    text = rep.table()
    assert "largest uniform speed-up" in text and "inertia ratio" in text


def test_inertia_ratio_by_hand(robot, params):
    """Reflected load inertia: a unit acceleration of actuator j alone, at rest, no gravity."""
    h = pru_upr.paper_helix(samples=7)
    rep = robot.size_drives(h)
    free = pru_upr.Robot(dataclasses.replace(params, gravity=(0.0, 0.0, 0.0)))
    d = params.drives[0]
    for j in range(3):
        qdd = np.zeros(3)
        qdd[j] = 1.0
        for i, eta in enumerate(h.eta):
            # eta_ddot that gives q_ddot = e_j at rest, then the force actuator j must push
            edd = np.linalg.solve(robot.actuator_jacobian(eta), qdd)
            tau = free.inverse_dynamics(eta, np.zeros(3), edd, solver="screw")
            reflected = tau[j] * (d.lead / (2 * math.pi)) ** 2
            assert rep.inertia_ratio[i, j] == pytest.approx(reflected / d.rotor_inertia, rel=1e-9)
    np.testing.assert_allclose(rep.inertia_ratio_range[:, 1], rep.inertia_ratio.max(axis=0))
    np.testing.assert_allclose(rep.drive_inertia_ratio, (d.screw_inertia + d.coupling_inertia) / d.rotor_inertia)


def worst_use(robot, traj, wrench=None):
    rep = robot.size_drives(traj, wrench=wrench)
    return max(float(rep.check(n).use.max()) for n in TIME_LIMITS)


@pytest.mark.parametrize(
    ("change", "limit"),
    [
        ({}, "peak speed"),
        ({"max_speed": 1e5, "rated_speed": 1e4}, "RMS torque"),
        ({"max_speed": 1e5, "rated_speed": 1e4, "rated_torque": 0.96}, "peak torque"),
        ({"max_speed": 1e5, "rated_speed": 1e4, "efficiency": 1.0, "back_efficiency": 1.0,
          "coulomb": 0.0, "viscous": 0.0}, "RMS torque"),
    ],
)  # fmt: skip
def test_speed_up_is_where_the_first_limit_is_reached(params, change, limit):
    robot = lossy_robot(params, **change) if change else pru_upr.Robot(params)
    h = pru_upr.paper_helix(samples=201)
    rep = robot.size_drives(h)
    k = rep.speed_up
    assert k is not None and 1.0 < k < 100.0
    assert rep.limiting is not None and rep.limiting[0] == limit
    assert rep.speed_up_duration == pytest.approx(h.duration / k, rel=1e-15)
    # re-evaluated from scratch on the time-scaled trajectory: at k exactly at a limit ...
    assert abs(worst_use(robot, time_scaled(h, k)) - 1.0) < DRIVES_SPEED_UP_USE
    # ... slightly above it fails, and below it every limit passes
    assert worst_use(robot, time_scaled(h, k * (1 + DRIVES_SPEED_UP_STEP))) > 1.0
    for s in np.linspace(0.05, 0.999, 12):
        assert worst_use(robot, time_scaled(h, s * k)) < 1.0
    # the per-limit speed-ups are where each limit is reached
    for name in TIME_LIMITS:
        for j in range(3):
            kj = float(rep.speed_up_by_limit[name][j])
            if math.isfinite(kj):
                use = robot.size_drives(time_scaled(h, kj)).check(name).use[j]
                assert use == pytest.approx(1.0, abs=DRIVES_SPEED_UP_USE), (name, j)


def test_speed_up_with_a_wrench_and_branch_changes(params):
    """A load against the motion makes the efficiency branch change with k along the helix."""
    robot = lossy_robot(params, max_speed=1e5, rated_speed=1e4)
    h = pru_upr.paper_helix(samples=201)
    w = np.array([0.0, 0.0, 150.0, 0.0, 0.0, 0.0])
    rep = robot.size_drives(h, wrench=w)
    k = rep.speed_up
    assert k is not None and math.isfinite(k)
    scaled = time_scaled(h, k)
    assert abs(worst_use(robot, scaled, w) - 1.0) < DRIVES_SPEED_UP_USE
    assert worst_use(robot, time_scaled(h, k * (1 + DRIVES_SPEED_UP_STEP)), w) > 1.0
    # the branch of some sample differs between k = 1 and the speed-up
    a = robot.motor_loads(h, wrench=w)
    b = robot.motor_loads(scaled, wrench=w)
    assert ((a.force_total * a.q_dot >= 0) != (b.force_total * b.q_dot >= 0)).any()


def test_no_speed_up_when_even_a_slow_run_fails(params):
    d = dataclasses.replace(params.drives[0], rated_torque=0.05, peak_torque=0.1)
    robot = pru_upr.Robot(dataclasses.replace(params, drives=(d, d, d)))
    rep = robot.size_drives(pru_upr.paper_helix(samples=61))
    assert rep.speed_up is None and rep.speed_up_duration is None and not rep.passed
    assert "none" in rep.table()


def test_time_scaled():
    h = pru_upr.paper_helix(samples=11)
    s = time_scaled(h, 2.5)
    np.testing.assert_allclose(s.t, h.t / 2.5)
    np.testing.assert_allclose(s.eta_dot, 2.5 * h.eta_dot)
    np.testing.assert_allclose(s.eta_ddot, 6.25 * h.eta_ddot)
    # the same as evaluating the helix at k t
    ref = pru_upr.paper_helix(2.5 * s.t)
    np.testing.assert_allclose(s.eta_dot, ref.eta_dot * 2.5, atol=1e-15)


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [0.0, -1.0, float("nan"), float("inf"), True, "2"])
def test_bad_time_scale(k):
    with pytest.raises(pru_upr.InputError, match="k must be"):
        time_scaled(pru_upr.paper_helix(samples=5), k)


@pytest.mark.parametrize("limit", [0.0, -3.0, float("nan"), None])
def test_bad_inertia_ratio_limit(robot, limit):
    with pytest.raises(pru_upr.InputError, match="inertia_ratio_limit"):
        robot.size_drives(pru_upr.paper_helix(samples=5), inertia_ratio_limit=limit)


def test_bad_trajectory_arguments(robot):
    h = pru_upr.paper_helix(samples=5)
    with pytest.raises(pru_upr.InputError, match="Trajectory"):
        robot.motor_loads(h.eta)
    with pytest.raises(pru_upr.InputError, match="at least 2 samples"):
        robot.size_drives(h.slice(0, 1))
    with pytest.raises(pru_upr.InputError, match="solver"):
        robot.motor_loads(h, solver="euler")
    with pytest.raises(pru_upr.InputError, match="wrench"):
        robot.motor_loads(h, wrench=np.zeros(5))


@pytest.mark.parametrize("solver", ["screw", "pinocchio"])
def test_trajectory_outside_the_limits_names_the_first_bad_sample(params, solver):
    robot = pru_upr.Robot(dataclasses.replace(params, limits=Limits.prototype_stroke()))
    fwd = pru_upr.paper_helix(samples=121)
    # the helix run backwards: it starts inside the stroke window and leaves it near its end
    h = pru_upr.Trajectory(fwd.t, fwd.eta[::-1], -fwd.eta_dot[::-1], fwd.eta_ddot[::-1])
    q = pru_upr.Robot(params).inverse_kinematics(h.eta)
    first = int(np.argmax((q > 0.31).any(axis=1) | (q < 0.075).any(axis=1)))
    assert first > 10
    for call in (robot.motor_loads, robot.size_drives):
        with pytest.raises(pru_upr.WorkspaceError, match=f"sample {first}") as e:
            call(h, solver=solver)
        assert e.value.index == first


# --------------------------------------------------------------------------------------------
# pru-upr drives
# --------------------------------------------------------------------------------------------
def test_cli_drives_prints_the_report_and_writes_the_files(tmp_path, capsys, robot):
    out = tmp_path / "drv"
    assert main(["drives", "--samples", "121", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    rep = robot.size_drives(pru_upr.paper_helix(samples=121))
    assert rep.table() in text
    assert f"k = {rep.speed_up:.6g}" in text
    with (out / "drives.csv").open() as f:
        rows = list(csv.reader(f))
    assert len(rows) == 122 and rows[0][:4] == ["t_s", "F1_N", "F_total1_N", "torque1_Nm"]
    assert float(rows[61][3]) == pytest.approx(rep.loads.torque[60, 0], rel=1e-11)
    report = (out / "drives_report.csv").read_text()
    assert "peak torque" in report and "speed-up" in report
    png = (out / "drives.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_cli_drives_with_a_file_and_a_bad_one(tmp_path, capsys, params):
    fwd = pru_upr.paper_helix(samples=31)
    h = pru_upr.Trajectory(fwd.t, fwd.eta[::-1], -fwd.eta_dot[::-1], fwd.eta_ddot[::-1])
    path = tmp_path / "h.csv"
    h.to_csv(path)
    assert main(["drives", "--trajectory", str(path), "--solver", "pinocchio", "--out", str(tmp_path / "o")]) == 0
    assert "pinocchio solver" in capsys.readouterr().out
    # the same file under the stroke window: refused, naming the file's line
    p = dataclasses.replace(params, limits=Limits.prototype_stroke())
    toml = tmp_path / "stroke.toml"
    p.to_toml(toml)
    assert main(["drives", "--trajectory", str(path), "--params", str(toml), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    first = int(np.argmax((pru_upr.Robot(params).inverse_kinematics(h.eta) > 0.31).any(axis=1)))
    assert f"line {first + 2}" in err and "Traceback" not in err


def test_cli_drives_wrench(tmp_path, capsys, robot):
    w = "0 0 -50 0 0 0"
    assert main(["drives", "--samples", "41", "--wrench", w, "--out", str(tmp_path)]) == 0
    rep = robot.size_drives(pru_upr.paper_helix(samples=41), wrench=[0, 0, -50, 0, 0, 0])
    assert rep.table() in capsys.readouterr().out
    assert main(["drives", "--samples", "41", "--wrench", "0 0 1", "--out", str(tmp_path)]) == 2
    assert "expected 6 numbers" in capsys.readouterr().err


def test_jets_that_share_da_and_db_give_the_same_numbers(params, rng):
    """The jets skip db's arithmetic when db is da: bit for bit the result of separate copies."""
    from pru_upr import _jets as J
    from pru_upr.kinematics import closed_form as CF

    traj = random_motion(rng, 30)
    e, ed, edd = traj.eta, traj.eta_dot, traj.eta_ddot
    shared = [J.Jet(e[:, k], v, v, edd[:, k]) for k, v in ((k, ed[:, k]) for k in range(3))]
    apart = [J.Jet(e[:, k], ed[:, k].copy(), ed[:, k].copy(), edd[:, k]) for k in range(3)]
    g = params.geometry
    one = CF._tree_from_terms(CF._terms(g, *shared), shared[1], shared[2])
    two = CF._tree_from_terms(CF._terms(g, *apart), apart[1], apart[2])
    for a, b in zip(one, two, strict=True):
        for part in ("x", "da", "db", "dab"):
            x, y = (np.broadcast_to(getattr(j, part), (30,)) for j in (a, b))
            np.testing.assert_array_equal(x, y)


def test_scale_model_first_crossings_against_a_scan(rng):
    """Synthetic loads whose efficiency branch changes twice with k for many samples.

    The first k at which each limit is reached, from the exact per-sample model on a fine grid
    and bisection, against the root finding (quadratics, piecewise quartics).
    """
    from pru_upr.drives import DriveArrays, prototype_drive
    from pru_upr.sizing import _ScaleModel, _trapezoid_weights

    d = dataclasses.replace(prototype_drive(), efficiency=0.8, back_efficiency=0.5, coulomb=5.0, viscous=300.0,
                            max_speed=1e5, rated_speed=1e4)  # fmt: skip
    arrays = DriveArrays.of((d, d, d))
    n = 80
    qd = rng.choice([-1.0, 1.0], size=(n, 3)) * rng.uniform(0.02, 0.2, size=(n, 3))
    # F_total(k) = B k^2 + viscous q_dot k + f0: one sign change where f0 pushes along q_dot and B
    # against it; two where both are against it (then viscous q_dot k crosses them twice)
    s = np.sign(qd)
    twice = rng.uniform(size=(n, 3)) < 0.4
    f0 = np.where(twice, -s * rng.uniform(1.0, 5.0, size=(n, 3)), s * rng.uniform(1.0, 20.0, size=(n, 3)))
    B = np.where(twice, -s * rng.uniform(1.0, 10.0, size=(n, 3)), -s * rng.uniform(1.0, 30.0, size=(n, 3)))
    A = f0 - d.coulomb * s
    qdd = rng.normal(scale=0.5, size=(n, 3))
    t = np.sort(rng.uniform(0, 1, n))
    model = _ScaleModel(arrays, B, A, qd, qdd, _trapezoid_weights(t), t[-1] - t[0])
    changes = np.zeros((n, 3), dtype=int)
    for i in range(n):
        for j in range(3):
            r = np.roots([B[i, j], d.viscous * qd[i, j], A[i, j] + d.coulomb * np.sign(qd[i, j])])
            changes[i, j] = int(((np.abs(r.imag) < 1e-12) & (r.real > 0)).sum())
    # many branch changes, on every actuator some samples with two
    assert changes.sum() > n and ((changes == 2).sum(axis=0) >= 5).all()
    assert model.quasi_static_use() < 1.0
    found = model.first_crossings()
    grid = np.linspace(1e-3, 12.0, 6001)
    assert (found["RMS torque"] < grid[-1]).all() and (found["peak torque"] < grid[-1]).all()
    for name in ("peak torque", "RMS torque"):
        for j in range(3):
            uses = np.array([model.uses(k)[name][j] for k in grid])
            above = np.flatnonzero(uses >= 1.0)
            if above.size == 0:
                assert found[name][j] > grid[-1]
                continue
            lo, hi = grid[above[0] - 1], grid[above[0]]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if model.uses(mid)[name][j] < 1.0 else (lo, mid)
            assert found[name][j] == pytest.approx(hi, rel=1e-9), (name, j)


def test_the_sizing_figures_legends_cover_no_data(robot):
    """The legends sit beside the panels: inside, they hid the peak-torque and max-speed lines."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from pru_upr.plots import plot_drive_sizing

    fig = plot_drive_sizing(robot.size_drives(pru_upr.paper_helix(samples=121)))
    FigureCanvasAgg(fig).draw()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 2
    for leg in legends:
        assert not any(leg.get_window_extent().overlaps(ax.get_window_extent()) for ax in fig.axes)
