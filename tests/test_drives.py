import dataclasses
import math

import numpy as np
import pytest

import pru_upr
from pru_upr import drives as dr
from pru_upr.parameters import Limits, Parameters


def test_prototype_drive_figures(params):
    assert len(params.drives) == 3
    d = params.drives[0]
    assert d == params.drives[1] == params.drives[2]
    assert d.lead == 0.005
    assert (d.rated_torque, d.peak_torque) == (0.32, 0.96)
    assert d.rated_speed == pytest.approx(3000 * 2 * math.pi / 60)
    assert d.max_speed == pytest.approx(5000 * 2 * math.pi / 60)
    assert d.rotor_inertia == pytest.approx(3.7e-6)
    # pi rho L d^4 / 32 for a 16 mm x 400 mm steel rod, by hand: 2.0203e-5 kg m^2
    assert d.screw_inertia == pytest.approx(math.pi * 7850 * 0.4 * 0.016**4 / 32)
    assert d.screw_inertia == pytest.approx(2.0203e-5, rel=1e-4)
    assert d.efficiency == d.back_efficiency == 0.9
    assert (d.coulomb, d.viscous, d.coupling_inertia) == (0.0, 0.0, 0.0)
    assert d.armature == pytest.approx((3.7e-6 + d.screw_inertia) * (2 * math.pi / 0.005) ** 2)
    assert [x.name for x in params.drives] == ["drives[0]", "drives[1]", "drives[2]"]


def test_drives_round_trip_toml(params, tmp_path):
    custom = dataclasses.replace(
        params.drives[1], coulomb=12.0, viscous=40.0, back_efficiency=0.7, coupling_inertia=1e-6
    )
    p = dataclasses.replace(params, drives=(params.drives[0], custom, params.drives[2]))
    path = tmp_path / "p.toml"
    p.to_toml(path)
    again = Parameters.from_toml(path)
    assert again == p
    assert again.drives[1].back_efficiency == 0.7
    assert "[[drives]]" in path.read_text()


def test_missing_drives_table_gives_the_prototype(params, tmp_path):
    d = params.to_dict()
    del d["drives"]
    assert Parameters.from_dict(d).drives == dr.prototype_drives()


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"lead": 0.0}, "drives[0].lead"),
        ({"efficiency": 0.0}, "drives[0].efficiency"),
        ({"efficiency": 1.2}, "drives[0].efficiency"),
        ({"back_efficiency": -0.1}, "drives[0].back_efficiency"),
        ({"rotor_inertia": -1e-6}, "drives[0].rotor_inertia"),
        ({"screw_inertia": -1e-6}, "drives[0].screw_inertia"),
        ({"coupling_inertia": -1.0}, "drives[0].coupling_inertia"),
        ({"coulomb": -1.0}, "drives[0].coulomb"),
        ({"viscous": -1.0}, "drives[0].viscous"),
        ({"rated_torque": 0.0}, "drives[0].rated_torque"),
        ({"peak_torque": 0.1}, "drives[0].peak_torque"),
        ({"rated_speed": -5.0}, "drives[0].rated_speed"),
        ({"max_speed": 100.0}, "drives[0].max_speed"),
        ({"lead": float("nan")}, "drives[0].lead"),
        ({"lead": True}, "drives[0].lead"),
    ],
)
def test_bad_drive_names_the_field(params, change, field):
    with pytest.raises(pru_upr.ParameterError) as e:
        dataclasses.replace(params.drives[0], **change)
    assert e.value.field == field


def test_bad_drive_in_toml_names_the_field(params, tmp_path):
    text = pru_upr.parameters.dumps(params).replace("lead = 0.005", "lead = -0.005", 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(pru_upr.ParameterError) as e:
        Parameters.from_toml(path)
    assert e.value.field == "drives[0].lead"
    text = pru_upr.parameters.dumps(params).replace("viscous = 0.0", "viscous = 0.0\nbacklash = 1.0", 1)
    path.write_text(text)
    with pytest.raises(pru_upr.ParameterError, match="backlash"):
        Parameters.from_toml(path)


def test_drives_must_be_three(params):
    with pytest.raises(pru_upr.ParameterError, match="3 Drive"):
        dataclasses.replace(params, drives=params.drives[:2])
    with pytest.raises(pru_upr.ParameterError, match=r"drives\[2\]"):
        dataclasses.replace(params, drives=(*params.drives[:2], "fast"))


def test_motor_torque_formula_by_hand():
    d = dataclasses.replace(dr.prototype_drive(), coulomb=5.0, viscous=20.0, back_efficiency=0.6)
    a = dr.DriveArrays.of((d, d, d))
    F = np.array([[100.0, -100.0, 100.0]])
    qd = np.array([[0.1, 0.1, -0.1]])
    qdd = np.array([[2.0, 0.0, -1.0]])
    tq = dr.motor_torque(a, F, qd, qdd)
    k = d.lead / (2 * math.pi)
    J = d.rotor_inertia + d.screw_inertia
    # motoring: 100 + 5 + 2 = 107 N pushed along +q_dot
    assert tq[0, 0] == pytest.approx(107.0 * k / 0.9 + J * 2 * math.pi / d.lead * 2.0)
    # driven: -100 + 5 + 2 = -93 N against +q_dot, back efficiency
    assert tq[0, 1] == pytest.approx(-93.0 * k * 0.6)
    # q_dot < 0: 100 - 5 - 2 = 93 N against the motion, back efficiency
    assert tq[0, 2] == pytest.approx(93.0 * k * 0.6 - J * 2 * math.pi / d.lead)
    assert dr.motor_speed(a, qd)[0, 0] == pytest.approx(2 * math.pi * 0.1 / 0.005)
    assert dr.motor_side_force(a, tq)[0, 0] == pytest.approx(tq[0, 0] * 2 * math.pi / 0.005)


def test_stroke_limits_window_and_helix(params, robot):
    lim = Limits.prototype_stroke()
    assert lim.actuator_lower == (0.075, 0.075, 0.075)
    assert lim.actuator_upper == (0.31, 0.31, 0.31)
    q = robot.inverse_kinematics(pru_upr.paper_helix().eta)
    # The paper's helix leaves the window (q1 reaches 0.3115 m), as docs/drives.md says.
    assert q[:, 0].max() == pytest.approx(0.3115, abs=5e-5)
    stroke = pru_upr.Robot(dataclasses.replace(params, limits=lim))
    with pytest.raises(pru_upr.WorkspaceError):
        stroke.inverse_kinematics(pru_upr.paper_helix().eta)
    shifted = Limits.prototype_stroke(offset=(0.01, 0.01, 0.0))
    assert shifted.actuator_upper == pytest.approx((0.32, 0.32, 0.31))
    pru_upr.Robot(dataclasses.replace(params, limits=shifted)).inverse_kinematics(pru_upr.paper_helix().eta)


@pytest.mark.parametrize("solver", ["screw", "pinocchio"])
def test_inverse_dynamics_with_drives_adds_armature_and_friction(params, solver, rng):
    d = dataclasses.replace(params.drives[0], coulomb=7.0, viscous=30.0)
    robot = pru_upr.Robot(dataclasses.replace(params, drives=(d, d, d)))
    h = pru_upr.paper_helix(samples=41)
    rigid = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot, solver=solver)
    with_drives = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot, solver=solver, drives=True)
    Jd = robot.actuator_jacobian(h.eta)
    Jd_dot = pru_upr.kinematics.actuator_jacobian_dot(params.geometry, h.eta, h.eta_dot)
    qd = np.einsum("nij,nj->ni", Jd, h.eta_dot)
    qdd = np.einsum("nij,nj->ni", Jd, h.eta_ddot) + np.einsum("nij,nj->ni", Jd_dot, h.eta_dot)
    expected = rigid + d.armature * qdd + 7.0 * np.sign(qd) + 30.0 * qd
    np.testing.assert_allclose(with_drives, expected, rtol=0, atol=1e-9)
    _, qd2, qdd2 = robot.actuator_motion(h.eta, h.eta_dot, h.eta_ddot)
    np.testing.assert_allclose(qd2, qd, atol=1e-12)
    np.testing.assert_allclose(qdd2, qdd, atol=1e-10)


def test_reduced_inertia_with_drives_gains_reflected_armature(robot, params):
    eta = pru_upr.paper_helix(samples=11).eta
    M = robot.reduced_inertia(eta)
    Md = robot.reduced_inertia(eta, drives=True)
    Jd = robot.actuator_jacobian(eta)
    ma = params.drives[0].armature
    np.testing.assert_allclose(Md - M, ma * np.einsum("nki,nkj->nij", Jd, Jd), atol=1e-9)
    # and it is the inertia the drive forces see: unit eta acceleration at rest, no gravity
    free = pru_upr.Robot(dataclasses.replace(params, gravity=(0.0, 0.0, 0.0)))
    z = np.zeros((len(eta), 3))
    for k in range(3):
        acc = np.zeros_like(z)
        acc[:, k] = 1.0
        tau = free.inverse_dynamics(eta, z, acc, solver="screw", drives=True)
        col = np.einsum("nji,nj->ni", Jd, tau)  # J_d^T tau: the generalised force in eta
        np.testing.assert_allclose(col, Md[:, :, k], rtol=1e-9, atol=1e-9)
