import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import pru_upr
from pru_upr import kinematics as kin
from tolerances import (
    FD_MATCH,
    FD_STEP,
    FK_ROUND_TRIP,
    IK_REFERENCE,
    KIN_FK_Q_CONVERGENCE,
    KIN_FK_Q_ROUND_TRIP,
    KIN_HELIX_Q1_MAX,
    KIN_HELIX_TOOL_POINT,
    KIN_JOINT_ACCELERATION,
    KIN_JOINT_VELOCITY,
    KIN_PAPER_EQ8,
    KIN_RIGID_LINK_RATES,
    KIN_TOOL_ROUND_TRIP,
    KIN_TREE_REBUILD,
    KIN_TWIST_FD,
    REF_ETA,
    REF_Q,
    REF_T,
)


def rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def central(f, x, h=FD_STEP):
    cols = [(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    return np.stack(cols, axis=-1)


def test_reference_pose(params):
    tr = pru_upr.paper_helix([REF_T])
    assert np.abs(tr.eta[0] - REF_ETA).max() < IK_REFERENCE
    q = pru_upr.Robot(params).inverse_kinematics(tr.eta[0])
    assert np.abs(q - REF_Q).max() < IK_REFERENCE


def test_ik_matches_paper_eq8(params, rng):
    g = params.geometry
    eta = np.column_stack([rng.uniform(0.09, 0.2, 50), rng.uniform(-0.4, 0.4, 50), rng.uniform(-0.4, 0.4, 50)])
    z, a, b = eta.T
    l1, a1, a3, b3 = g.l1, g.a1, g.a3, g.b3
    q1 = np.sqrt(l1**2 - (z - a1 * np.sin(a)) ** 2) + a1 * np.cos(a) + z * np.tan(a)
    q2 = np.sqrt(l1**2 - (z + a1 * np.sin(a)) ** 2) + a1 * np.cos(a) - z * np.tan(a)
    q3 = np.sqrt((z / np.cos(a) - a3 * np.sin(b)) ** 2 + (a3 * np.cos(b) - b3) ** 2)
    assert np.abs(kin.inverse_kinematics(g, eta) - np.column_stack([q1, q2, q3])).max() < KIN_PAPER_EQ8


def test_tree_joints_rebuild_the_geometry(params):
    """Compose the tree's joint rotations by hand: each limb must land on its anchor with the platform's axes."""
    g = params.geometry
    eta = np.array(REF_ETA)
    qt = kin.joint_positions(g, eta)
    p, R = kin.platform_pose(eta)
    A = kin.anchors(g, eta)
    q1, th1, u1a, u1b, q2, th2, u2a, u2b, u3a, u3b, q3, pj = qt
    ez = np.array([0, 0, 1.0])
    # limb 1
    B1 = np.array([0, q1, 0])
    assert np.allclose(B1 + g.l1 * rx(th1) @ ez, A[0], atol=KIN_TREE_REBUILD)
    assert np.allclose(rx(th1) @ rx(u1a) @ ry(u1b), R, atol=KIN_TREE_REBUILD)
    # limb 2: slider frame turned by pi about z
    R2 = rz(np.pi)
    B2 = R2 @ np.array([0, q2, 0])
    assert np.allclose(B2 + g.l2 * R2 @ rx(th2) @ ez, A[1], atol=KIN_TREE_REBUILD)
    assert np.allclose(R2 @ rx(th2) @ rx(u2a) @ ry(u2b), R @ rz(np.pi), atol=KIN_TREE_REBUILD)
    # limb 3
    Rc = rx(u3a) @ ry(u3b)
    assert np.allclose(np.array([g.b3, 0, 0]) + q3 * Rc @ ez, A[2], atol=KIN_TREE_REBUILD)
    assert np.allclose(Rc @ ry(pj), R, atol=KIN_TREE_REBUILD)
    assert np.allclose(A[2] - g.a3 * R[:, 0], p, atol=KIN_TREE_REBUILD)


def test_tool_point_round_trip(params, rng):
    g = params.geometry
    eta = np.column_stack([rng.uniform(0.09, 0.2, 40), rng.uniform(-0.5, 0.5, 40), rng.uniform(-0.5, 0.5, 40)])
    assert np.abs(kin.tool_to_eta(g, kin.tool_point(g, eta)) - eta).max() < KIN_TOOL_ROUND_TRIP
    helix = pru_upr.paper_helix()
    o = kin.tool_point(g, helix.eta)
    t = helix.t
    helix_points = np.column_stack([0.015 * np.cos(np.pi * t), 0.015 * np.sin(np.pi * t), 0.15 + 0.03 * np.pi * t])
    assert np.abs(o - helix_points).max() < KIN_HELIX_TOOL_POINT


POSES = [np.array(REF_ETA), np.array([0.11, -0.3, 0.25]), np.array([0.18, 0.2, -0.35])]


@pytest.mark.parametrize("eta", POSES)
def test_jacobians_match_finite_differences(params, eta):
    g = params.geometry
    ed = np.array([0.2, -0.7, 0.9])
    checks = [
        (kin.actuator_jacobian(g, eta), central(lambda e: kin.inverse_kinematics(g, e), eta)),
        (kin.tree_jacobian(g, eta), central(lambda e: kin.joint_positions(g, e), eta)),
        (kin.actuator_jacobian_dot(g, eta, ed), central(lambda e: kin.actuator_jacobian(g, e), eta) @ ed),
        (kin.tree_jacobian_dot(g, eta, ed), central(lambda e: kin.tree_jacobian(g, e), eta) @ ed),
        (kin.twist_jacobian_dot(eta, ed), central(lambda e: kin.twist_jacobian(e), eta) @ ed),
    ]
    for exact, fd in checks:
        assert np.abs(exact - fd).max() <= FD_MATCH * max(1.0, np.abs(exact).max())


@pytest.mark.parametrize("eta", POSES)
def test_twist_jacobian_is_the_platform_motion(params, eta):
    """J_e from finite differences of the platform pose: v_o = dp/dt, [omega]x = dR/dt R^T."""
    g = params.geometry
    ed = np.array([0.3, 0.5, -0.4])
    h = 1e-6
    p1, R1 = kin.platform_pose(eta + h * ed)
    p0, R0 = kin.platform_pose(eta - h * ed)
    _, R = kin.platform_pose(eta)
    v = (p1 - p0) / (2 * h)
    W = (R1 - R0) / (2 * h) @ R.T
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    tw = kin.platform_twist(eta, ed)
    assert np.abs(tw[:3] - w).max() < KIN_TWIST_FD
    assert np.abs(tw[3:] - v).max() < KIN_TWIST_FD
    # and each anchor velocity is consistent with the actuator rates (J_d) through rigid-body motion
    qd = kin.actuator_jacobian(g, eta) @ ed
    A = kin.anchors(g, eta)
    B = kin.base_points(g, kin.inverse_kinematics(g, eta))
    p, _ = kin.platform_pose(eta)
    vA = tw[3:] + np.cross(tw[:3], A - p)
    vB = np.array([[0, qd[0], 0], [0, -qd[1], 0], [0, 0, 0]])
    # rigid links 1 and 2: (A - B) . (vA - vB) = 0 ; limb 3: q3_dot = d . vA
    assert abs((A[0] - B[0]) @ (vA[0] - vB[0])) < KIN_RIGID_LINK_RATES
    assert abs((A[1] - B[1]) @ (vA[1] - vB[1])) < KIN_RIGID_LINK_RATES
    d3 = (A[2] - B[2]) / np.linalg.norm(A[2] - B[2])
    assert abs(d3 @ vA[2] - qd[2]) < KIN_RIGID_LINK_RATES


def test_joint_motion_is_g_times_rates(params, rng):
    g = params.geometry
    helix = pru_upr.paper_helix(samples=61)
    m = kin.joint_motion(g, helix.eta, helix.eta_dot, helix.eta_ddot)
    G = kin.tree_jacobian(g, helix.eta)
    Gd = kin.tree_jacobian_dot(g, helix.eta, helix.eta_dot)
    assert np.abs(m.v - np.einsum("nij,nj->ni", G, helix.eta_dot)).max() < KIN_JOINT_VELOCITY
    expected_a = np.einsum("nij,nj->ni", G, helix.eta_ddot) + np.einsum("nij,nj->ni", Gd, helix.eta_dot)
    assert np.abs(m.a - expected_a).max() < KIN_JOINT_ACCELERATION


def test_batch_equals_single(params):
    g = params.geometry
    batch = np.array(POSES)
    assert kin.inverse_kinematics(g, batch).shape == (3, 3)
    for i, eta in enumerate(POSES):
        assert np.array_equal(kin.inverse_kinematics(g, eta), kin.inverse_kinematics(g, batch)[i])
        assert np.array_equal(kin.tree_jacobian(g, eta), kin.tree_jacobian(g, batch)[i])


def test_inputs_are_not_mutated(params):
    eta = np.array(REF_ETA)
    before = eta.copy()
    kin.joint_motion(params.geometry, eta, eta, eta)
    assert np.array_equal(eta, before)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    z=st.floats(0.08, 0.23),
    alpha=st.floats(-0.6, 0.6),
    beta=st.floats(-0.6, 0.6),
)
def test_fk_inverts_ik(robot, z, alpha, beta):
    eta = np.array([z, alpha, beta])
    rep = robot.check(eta)
    assume(rep.reachable and not rep.singular and rep.actuator_condition < 1e4)
    assume(rep.assembly_mode == rep.paper_mode)
    q = robot.inverse_kinematics(eta)
    back = robot.forward_kinematics(q)
    # FK converges to 1e-12 m in q; near a singularity that is worth ||J_d^-1|| times more in eta
    tol = max(FK_ROUND_TRIP, KIN_FK_Q_CONVERGENCE * np.linalg.norm(np.linalg.inv(robot.actuator_jacobian(eta)), 2))
    assert np.abs(back - eta).max() < tol, f"eta={eta}, fk={back}"


def test_fk_stays_on_the_paper_assembly_mode(robot, params):
    """Beyond the limb-3 singularity (tan(beta) ~ z / b3) a second pose has the same q: FK returns the paper's."""
    other = np.array([0.080078125, 0.0, 0.5])
    rep = robot.check(other)
    assert rep.reachable and rep.assembly_mode == -rep.paper_mode
    q = robot.inverse_kinematics(other)
    back = robot.forward_kinematics(q)
    assert np.abs(robot.inverse_kinematics(back) - q).max() < KIN_FK_Q_ROUND_TRIP
    assert kin.assembly_mode(params.geometry, back) == rep.paper_mode
    assert abs(back[2] - other[2]) > 1e-3
    with pytest.raises(pru_upr.ConvergenceError, match="assembly mode"):
        robot.forward_kinematics(q, eta_guess=other)


def test_fk_batch(robot):
    helix = pru_upr.paper_helix(samples=101)
    q = robot.inverse_kinematics(helix.eta)
    assert np.abs(robot.forward_kinematics(q) - helix.eta).max() < FK_ROUND_TRIP


def test_default_limits_admit_the_helix(robot):
    helix = pru_upr.paper_helix()
    rep = robot.check(helix.eta)
    assert rep.reachable.all() and not rep.singular.any()
    assert robot.inverse_kinematics(helix.eta)[:, 0].max() == pytest.approx(0.31155, abs=KIN_HELIX_Q1_MAX)


# --- bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [[0.13, np.nan, 0.1], [0.13, 0.0, np.inf]])
def test_non_finite_input(robot, bad):
    with pytest.raises(pru_upr.InputError, match="finite"):
        robot.inverse_kinematics(bad)


@pytest.mark.parametrize("bad", [[0.13, 0.1], np.zeros((2, 4)), np.zeros((2, 3, 1)), []])
def test_wrong_shape(robot, bad):
    with pytest.raises(pru_upr.InputError, match="shape"):
        robot.inverse_kinematics(bad)


def test_out_of_reach_names_limb_and_sample(robot):
    poses = np.array([REF_ETA, [0.30, 0.0, 0.0]])  # z above l1 = 0.259: links 1 and 2 cannot reach
    with pytest.raises(pru_upr.WorkspaceError) as e:
        robot.inverse_kinematics(poses)
    assert e.value.index == 1 and e.value.limb == 1 and e.value.condition == "reach"
    assert "sample 1" in str(e.value) and "limb 1" in str(e.value)
    assert isinstance(e.value, ValueError)


def test_outside_actuator_limits(params):
    import dataclasses

    tight = dataclasses.replace(params, limits=pru_upr.Limits((0.03, 0.03, 0.03), (0.30, 0.45, 0.45)))
    r = pru_upr.Robot(tight)
    with pytest.raises(pru_upr.WorkspaceError) as e:
        r.inverse_kinematics(REF_ETA)  # q1 = 0.309 > 0.30
    assert e.value.condition == "actuator_limit" and e.value.limb == 1
    assert e.value.limit == (0.03, 0.30)
    with pytest.raises(pru_upr.WorkspaceError, match="actuator limits"):
        r.forward_kinematics([0.31, 0.29, 0.14])


def test_passive_limits(params):
    import dataclasses

    lim = pru_upr.Limits(passive={"u_3b_joint": (-0.1, 0.1)})
    r = pru_upr.Robot(dataclasses.replace(params, limits=lim))
    with pytest.raises(pru_upr.WorkspaceError) as e:
        r.inverse_kinematics(REF_ETA)
    assert e.value.condition == "passive_limit" and e.value.limb == 3


def test_unreachable_q(robot):
    with pytest.raises(pru_upr.ConvergenceError) as e:
        robot.forward_kinematics([0.44, 0.44, 0.04])  # sliders far out, limb 3 too short
    assert e.value.residual > 1e-6


def test_singularity_report_near_a_vertical_link(params):
    g = params.geometry
    # alpha = beta = 0 and z -> l1: links 1 and 2 become vertical, J_d blows up
    near = np.array([g.l1 * (1 - 1e-14), 0.0, 0.0])
    rep = kin.check(g, near)
    assert rep.reachable and rep.singular and rep.actuator_condition > rep.limit
    regular = kin.check(g, np.array(REF_ETA))
    assert not regular.singular and regular.actuator_condition < 100 and regular.parallel_condition < 100
    with pytest.raises(pru_upr.SingularityError) as e:
        kin.require_regular(g, near[None, :])
    assert e.value.kind == "actuator" and e.value.condition_number > e.value.limit


def test_parallel_singularity_is_detected(params):
    """Links 1 and 2 along the platform's v axis: their forces share one line, the wrenches lose rank."""
    import dataclasses

    # a platform as wide as the base: a1 = a2 = l1 lets each link lie along v at alpha = 0
    g = dataclasses.replace(params.geometry, a1=0.2, a2=0.2, l1=0.2, l2=0.2)
    z = 1e-9
    W = kin.wrench_matrix(g, np.array([[z, 0.0, 0.1]]))
    assert np.linalg.cond(W[0]) > 1e8


def test_report_reads_plainly(robot):
    assert "reachable, q = (0.309442, 0.285872, 0.139231) m" in str(robot.check(REF_ETA))
    assert str(robot.check([0.3, 0.0, 0.0])) == "unreachable: reach (limb 1)"
    assert str(robot.check(np.array([REF_ETA, [0.3, 0, 0]]))).startswith("2 poses: 1 reachable, 0 singular")
