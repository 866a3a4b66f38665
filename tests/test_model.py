"""The closed-loop Pinocchio model: closures, constrained kinematics, mobility, inverse dynamics."""

import dataclasses
import time

import numpy as np
import pinocchio as pin
import pytest

from pru_upr import kinematics as kin
from pru_upr.errors import ConvergenceError, InputError, SingularityError, WorkspaceError
from pru_upr.results import MOTION_TOLERANCE
from pru_upr.trajectory import paper_helix
from tolerances import (
    CLOSURE,
    IK_REFERENCE,
    MODEL_BATCH_SINGLE,
    MODEL_CLOSURE_JACOBIAN_SIGN,
    MODEL_CONFIGURATION_MATCH,
    MODEL_FD_MATCH,
    MODEL_FD_STEP,
    MODEL_INERTIA_SYMMETRY,
    MODEL_NULL_SINGULAR_VALUE,
    MODEL_NULL_SPACE,
    MODEL_POSE_MATCH,
    MODEL_POTENTIAL_ENERGY,
    MODEL_POWER_MATCH,
    MODEL_POWER_STEP,
    MODEL_REACTION_RESIDUAL,
    MODEL_REACTION_TAU,
    MODEL_RELATIVE,
    MODEL_ROTATION_ORTHONORMAL,
    MODEL_TREE_VELOCITY_FD,
    REF_ETA,
    REF_T,
    REF_TAU,
    TAU_REFERENCE,
)


@pytest.fixture(scope="module")
def helix():
    return paper_helix()


def random_poses(rng, n=20):
    return np.column_stack([rng.uniform(0.11, 0.2, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n)])


# Model structure ---------------------------------------------------------------------------
def test_joints_mapped_by_name(cl):
    for k, name in enumerate(kin.TREE_JOINT_NAMES):
        joint = cl.model.joints[cl.model.getJointId(name)]
        assert (cl.idx_q[k], cl.idx_v[k]) == (joint.idx_q, joint.idx_v)
    assert [cl.idx_v[kin.ACTUATED_INDICES[i]] for i in range(3)] == list(cl.actuation.idx_v)
    assert cl.nc == 12 and len(cl.constraint_models) == 2
    assert np.allclose(cl.model.gravity.linear, cl.params.gravity)


def test_tree_configuration_places_platform_and_tool(cl, rng):
    """Pinocchio's forward kinematics of the closed form against the closed-form poses."""
    eta = random_poses(rng)
    q = cl.tree_configuration(eta)
    p, R = kin.platform_pose(eta)
    tool = kin.tool_point(cl.geometry, eta)
    A = kin.anchors(cl.geometry, eta)
    d = cl.model.createData()
    fid = {n: cl.model.getFrameId(n) for n in ("platform", "tool", "end_1", "end_2", "platform_a1", "piston_3")}
    for k in range(len(eta)):
        pin.framesForwardKinematics(cl.model, d, q[k])
        assert np.abs(d.oMf[fid["platform"]].translation - p[k]).max() <= MODEL_POSE_MATCH, eta[k]
        assert np.abs(d.oMf[fid["platform"]].rotation - R[k]).max() <= MODEL_POSE_MATCH, eta[k]
        assert np.abs(d.oMf[fid["tool"]].translation - tool[k]).max() <= MODEL_POSE_MATCH, eta[k]
        assert np.abs(d.oMf[fid["end_1"]].translation - A[k, 0]).max() <= MODEL_POSE_MATCH, eta[k]
        assert np.abs(d.oMf[fid["end_2"]].translation - A[k, 1]).max() <= MODEL_POSE_MATCH, eta[k]
        assert np.abs(d.oMf[fid["piston_3"]].translation - A[k, 2]).max() <= MODEL_POSE_MATCH, eta[k]
        assert np.abs(d.oMf[fid["end_1"]].rotation - R[k]).max() <= MODEL_POSE_MATCH, eta[k]


def test_closure_residual_zero_on_the_manifold_only(cl, helix):
    q = cl.tree_configuration(helix.eta[::20])
    r = cl.closure_residual(q)
    assert r.shape == (q.shape[0], 12)
    assert np.abs(r).max() <= CLOSURE
    bent = np.array(q[0])
    bent[cl.idx_q[kin.TREE_JOINT_NAMES.index("u_1b_joint")]] += 1e-3
    r1 = cl.closure_residual(bent)
    assert r1.shape == (12,)
    assert np.abs(r1[:6]).max() > 1e-4  # weld 1 opens by about 1e-3 rad * (arm)
    assert np.abs(r1[6:]).max() <= CLOSURE  # weld 2 unaffected


def test_closure_jacobian_exact(cl, rng):
    """Jlog6-based Jacobian against central differences, off the manifold, and -J_c on it."""
    q0 = np.array(cl.tree_configuration(REF_ETA)) + rng.normal(scale=0.05, size=12)
    J = cl.closure_jacobian(q0)
    fd = np.empty_like(J)
    for j in range(12):
        dq = np.zeros(12)
        dq[j] = MODEL_FD_STEP
        fd[:, j] = (cl.closure_residual(q0 + dq) - cl.closure_residual(q0 - dq)) / (2 * MODEL_FD_STEP)
    assert np.abs(J - fd).max() <= MODEL_FD_MATCH * max(1.0, np.abs(J).max())
    qc = cl.tree_configuration(REF_ETA)
    assert np.abs(cl.closure_jacobian(qc) + cl.constraint_jacobian(qc)).max() <= MODEL_CLOSURE_JACOBIAN_SIGN


# Constrained forward kinematics ----------------------------------------------------------------
def test_configuration_from_actuators_default_guess(cl, rng):
    eta = np.vstack([REF_ETA, random_poses(rng, 15)])
    q_tree = cl.tree_configuration(eta)
    q_act = kin.inverse_kinematics(cl.geometry, eta)
    out = cl.configuration_from_actuators(q_act)
    assert out.shape == (16, 12)
    assert np.abs(out - q_tree).max() <= MODEL_CONFIGURATION_MATCH
    assert np.abs(cl.closure_residual(out)).max() <= CLOSURE
    assert np.array_equal(out[:, list(cl.actuation.idx_q)], q_act)  # actuated joints held


@pytest.mark.parametrize("scale", [0.02, 0.1])
def test_configuration_from_perturbed_guesses(cl, rng, scale):
    eta = random_poses(rng, 8)
    q_tree = cl.tree_configuration(eta)
    q_act = kin.inverse_kinematics(cl.geometry, eta)
    guess = q_tree + rng.normal(scale=scale, size=q_tree.shape)
    out = cl.configuration_from_actuators(q_act, guess=guess)
    assert np.abs(cl.closure_residual(out)).max() <= CLOSURE
    assert np.abs(out - q_tree).max() <= MODEL_CONFIGURATION_MATCH, np.abs(out - q_tree).max(axis=1)
    single = cl.configuration_from_actuators(q_act[0], guess=guess[0])
    assert single.shape == (12,) and np.allclose(single, out[0], atol=MODEL_CONFIGURATION_MATCH)


def test_configuration_from_far_guesses_still_closes(cl, rng):
    """From guesses 0.3 rad off, LM still closes both welds, possibly on another assembly mode."""
    eta = random_poses(rng, 30)
    q_act = kin.inverse_kinematics(cl.geometry, eta)
    guess = cl.tree_configuration(eta) + rng.normal(scale=0.3, size=(30, 12))
    out = cl.configuration_from_actuators(q_act, guess=guess)
    assert np.abs(cl.closure_residual(out)).max() <= CLOSURE
    assert np.array_equal(out[:, list(cl.actuation.idx_q)], q_act)


def test_configuration_that_cannot_close(cl):
    too_long = np.array([0.6, 0.6, 0.05])  # sliders 0.6 m out: the links (0.259 m) cannot reach
    with pytest.raises(ConvergenceError) as info:
        cl.configuration_from_actuators(too_long)
    assert info.value.residual > 1e-3 and info.value.tolerance == pytest.approx(1e-12)
    assert "cannot be closed" in str(info.value)
    with pytest.raises(ConvergenceError) as info:
        cl.configuration_from_actuators(too_long, guess=cl.tree_configuration(REF_ETA))
    assert info.value.residual > 1e-3


# Velocity and acceleration ---------------------------------------------------------------------
def test_motion_satisfies_closures(cl, helix):
    m = cl.motion(helix.eta, helix.eta_dot, helix.eta_ddot)
    assert m.q.shape == m.v.shape == m.a.shape == (601, 12)
    assert m.ok
    assert m.velocity_residual.max() <= MOTION_TOLERANCE
    assert m.acceleration_residual.max() <= MOTION_TOLERANCE
    # tree velocities by central differences of the closed form along the helix
    h = 1e-6
    qp = cl.tree_configuration(paper_helix(helix.t[1:-1] + h).eta)
    qm = cl.tree_configuration(paper_helix(helix.t[1:-1] - h).eta)
    assert np.abs((qp - qm) / (2 * h) - m.v[1:-1]).max() <= MODEL_TREE_VELOCITY_FD


def test_constraint_drift_is_the_derivative_of_the_constraint_velocity(cl, rng):
    """gamma off the manifold: d/dt (J_c(q) v) = J_c a + gamma along q(t) = q + t v + t^2 a / 2."""
    q = np.array(cl.tree_configuration(REF_ETA)) + rng.normal(scale=0.05, size=12)
    v, a = rng.normal(size=12), rng.normal(size=12)

    def phi(t):
        return cl.constraint_jacobian(q + t * v + 0.5 * t * t * a) @ (v + t * a)

    fd = (phi(MODEL_FD_STEP) - phi(-MODEL_FD_STEP)) / (2 * MODEL_FD_STEP)
    exact = cl.constraint_jacobian(q) @ a + cl.constraint_drift(q, v)
    assert np.abs(exact - fd).max() <= MODEL_FD_MATCH * max(1.0, np.abs(exact).max())


def test_motion_check_can_fail(cl):
    """A velocity that is not G eta_dot violates the velocity closure."""
    m = cl.motion(REF_ETA, (0.01, 0.1, -0.2), (0.0, 0.0, 0.0))
    bad = np.array(m.v)
    bad[cl.idx_v[kin.TREE_JOINT_NAMES.index("u_1a_joint")]] += 0.01
    assert np.abs(cl.constraint_jacobian(m.q) @ bad).max() > 1e-4


# Mobility ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("eta", [None, REF_ETA, (0.17, -0.3, 0.35)])
def test_mobility(cl, eta):
    mob = cl.mobility(eta)
    assert (mob.tree_dof, mob.constraint_rows, mob.rank, mob.mobility, mob.redundant) == (12, 12, 9, 3, 3)
    s = mob.singular_values
    assert s[8] > 1e-2 * s[0] and s[9] < MODEL_NULL_SINGULAR_VALUE * s[0]  # a clear gap around the threshold
    e = cl.home_pose() if eta is None else np.asarray(eta)
    Jc = cl.constraint_jacobian(cl.tree_configuration(e))
    assert np.abs(Jc @ mob.motion_basis).max() <= MODEL_NULL_SPACE
    assert np.abs(mob.redundant_wrenches @ Jc).max() <= MODEL_NULL_SPACE
    # the closed-form tree Jacobian spans the same 3D space of closure-respecting motions
    G = np.zeros((12, 3))
    G[cl.idx_v] = kin.tree_jacobian(cl.geometry, e)
    assert np.linalg.matrix_rank(np.hstack([mob.motion_basis, G]), tol=1e-9) == 3
    text = str(mob)
    assert "mobility                 3" in text and "rank of J_c              9" in text
    with pytest.raises(dataclasses.FrozenInstanceError):
        mob.rank = 10  # type: ignore[misc]


def test_mobility_takes_one_pose(cl):
    with pytest.raises(InputError):
        cl.mobility(np.array([REF_ETA, REF_ETA]))


# Inverse dynamics -------------------------------------------------------------------------------
def test_reference_forces(cl):
    h = paper_helix([REF_T])
    assert np.allclose(h.eta[0], REF_ETA, atol=IK_REFERENCE)
    tau = cl.inverse_dynamics(h.eta[0], h.eta_dot[0], h.eta_ddot[0]).tau
    assert tau.shape == (3,)
    assert np.abs(tau - np.array(REF_TAU)).max() <= TAU_REFERENCE, tau


def test_batch_matches_single(cl, helix):
    batch = cl.inverse_dynamics(helix.eta, helix.eta_dot, helix.eta_ddot)
    assert batch.tau.shape == (601, 3) and batch.tree_forces.shape == (601, 12) and batch.power.shape == (601,)
    k = 300
    single = cl.inverse_dynamics(helix.eta[k], helix.eta_dot[k], helix.eta_ddot[k])
    assert np.abs(batch.tau[k] - single.tau).max() <= MODEL_BATCH_SINGLE
    assert np.abs(batch.tau[k] - np.array(REF_TAU)).max() <= TAU_REFERENCE


def test_power_balance_along_helix(cl, helix):
    """tau . q_dot = d(T + V)/dt, energies from Pinocchio's energy routines (no RNEA)."""
    t = helix.t[5:-5:10]
    tau_qdot = cl.inverse_dynamics(*(getattr(paper_helix(t), f) for f in ("eta", "eta_dot", "eta_ddot"))).power

    def energy(tt):
        h = paper_helix(tt)
        return cl.kinetic_energy(h.eta, h.eta_dot) + cl.potential_energy(h.eta)

    dE = (energy(t + MODEL_POWER_STEP) - energy(t - MODEL_POWER_STEP)) / (2 * MODEL_POWER_STEP)
    assert np.abs(tau_qdot - dE).max() <= MODEL_POWER_MATCH, np.abs(tau_qdot - dE).max()
    assert np.abs(tau_qdot).max() > 1.0  # the check is not vacuous


def test_external_wrench_virtual_work(cl, rng):
    """The load's share of tau does the opposite of the load's work, for any platform rate."""
    eta = random_poses(rng, 10)
    w = rng.normal(scale=[50, 50, 50, 5, 5, 5], size=(10, 6))
    zero = np.zeros_like(eta)
    rates = rng.normal(size=(10, 3))
    d_tau = cl.inverse_dynamics(eta, rates, zero, wrench=w).tau - cl.inverse_dynamics(eta, rates, zero).tau
    q_dot = np.einsum("nij,nj->ni", kin.actuator_jacobian(cl.geometry, eta), rates)
    tw = kin.platform_twist(eta, rates)  # (omega; v_o), closed form
    omega, v_o = tw[:, :3], tw[:, 3:]
    _, R = kin.platform_pose(eta)
    v_tool = v_o + np.cross(omega, cl.geometry.H * R[..., 2])
    load_power = np.einsum("ni,ni->n", w[:, :3], v_tool) + np.einsum("ni,ni->n", w[:, 3:], omega)
    gap = np.einsum("ni,ni->n", d_tau, q_dot) + load_power
    assert np.abs(gap).max() <= MODEL_RELATIVE * np.abs(load_power).max()
    # a downward push on the tool at rest is carried like extra weight: same sign as gravity's share
    push = cl.inverse_dynamics(REF_ETA, zero[0], zero[0], wrench=[0, 0, -100.0, 0, 0, 0]).tau
    still = cl.inverse_dynamics(REF_ETA, zero[0], zero[0]).tau
    assert np.all(np.sign(push - still) == np.sign(still))


def test_wrench_shapes(cl, helix):
    args = (helix.eta[:5], helix.eta_dot[:5], helix.eta_ddot[:5])
    a = cl.inverse_dynamics(*args, wrench=[1.0, 2.0, 3.0, 0.1, 0.2, 0.3]).tau
    b = cl.inverse_dynamics(*args, wrench=np.tile([1.0, 2.0, 3.0, 0.1, 0.2, 0.3], (5, 1))).tau
    assert a.shape == (5, 3) and np.array_equal(a, b)
    with pytest.raises(InputError):
        cl.inverse_dynamics(*args, wrench=np.zeros((4, 6)))
    with pytest.raises(InputError):
        cl.inverse_dynamics(*args, wrench=np.zeros(5))


def test_reactions(cl, rng):
    eta = np.vstack([REF_ETA, random_poses(rng, 6)])
    rates, acc = rng.normal(scale=0.3, size=(7, 3)), rng.normal(scale=2.0, size=(7, 3))
    w = rng.normal(scale=20.0, size=(7, 6))
    r = cl.reactions(eta, rates, acc, wrench=w)
    assert r.wrenches.shape == (7, 2, 6) and r.rotations.shape == (7, 2, 3, 3)
    assert r.residual.max() <= MODEL_REACTION_RESIDUAL
    assert np.abs(r.tau - cl.inverse_dynamics(eta, rates, acc, wrench=w).tau).max() <= MODEL_REACTION_TAU
    scale = np.abs(r.wrenches).max()
    assert scale > 10.0
    for k in range(7):
        mob = cl.mobility(eta[k])
        # minimum norm: no component along the undetermined internal wrenches
        assert np.abs(mob.redundant_wrenches @ r.wrenches[k].ravel()).max() <= MODEL_RELATIVE * scale
        # frictionless U joints on massless ends: no moment about end_i's y axis (the u_ib axis)
        assert np.abs(r.wrenches[k, :, 4]).max() <= MODEL_RELATIVE * scale
    assert np.allclose(
        np.einsum("nkij,nkil->nkjl", r.rotations, r.rotations), np.eye(3), atol=MODEL_ROTATION_ORTHONORMAL
    )


def test_reduced_inertia_and_energy(cl, rng):
    eta = random_poses(rng, 10)
    M = cl.reduced_inertia(eta)
    assert M.shape == (10, 3, 3)
    assert np.abs(M - np.swapaxes(M, 1, 2)).max() <= MODEL_INERTIA_SYMMETRY
    assert np.all(np.linalg.eigvalsh(M) > 0)
    rates = rng.normal(size=(10, 3))
    T = 0.5 * np.einsum("ni,nij,nj->n", rates, M, rates)
    assert np.abs(T - cl.kinetic_energy(eta, rates)).max() <= MODEL_RELATIVE * T.max()
    # potential energy: total mass times g times the height of the centre of mass
    d = cl.model.createData()
    q = cl.tree_configuration(eta)
    mass = sum(i.mass for i in cl.model.inertias)
    V = np.array([mass * 9.81 * pin.centerOfMass(cl.model, d, qk)[2] for qk in q])
    assert np.abs(V - cl.potential_energy(eta)).max() <= MODEL_POTENTIAL_ENERGY * np.abs(V).max()
    assert cl.reduced_inertia(eta[0]).shape == (3, 3)


# Bad input --------------------------------------------------------------------------------------
def test_bad_shapes(cl):
    for bad in ([0.1, 0.0], np.zeros((2, 4)), [[0.1, 0.0, np.nan]]):
        with pytest.raises(InputError):
            cl.inverse_dynamics(bad, np.zeros(3), np.zeros(3))
    with pytest.raises(InputError):
        cl.inverse_dynamics(np.tile(REF_ETA, (3, 1)), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError):
        cl.closure_residual(np.zeros(11))
    with pytest.raises(InputError):
        cl.configuration_from_actuators([0.3, 0.3])
    with pytest.raises(InputError):
        cl.configuration_from_actuators(np.full((2, 3), 0.3), guess=np.zeros((3, 12)))


def test_out_of_workspace(cl):
    with pytest.raises(WorkspaceError):
        cl.inverse_dynamics([0.3, 0.0, 0.0], np.zeros(3), np.zeros(3))  # above the links' reach
    with pytest.raises(WorkspaceError):
        cl.tree_configuration([0.1, 1.6, 0.0])


def test_singular_pose_raises(cl):
    """Limb 3 is singular where dq3/dbeta = 0 and J_d loses rank; bisect det J_d to find it."""
    g = cl.geometry

    def det(b):
        return np.linalg.det(kin.actuator_jacobian(g, [0.12, 0.0, b]))

    lo, hi = 0.6, 0.75
    assert det(lo) * det(hi) < 0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if det(lo) * det(mid) > 0 else (lo, mid)
    with pytest.raises(SingularityError) as info:
        cl.inverse_dynamics([0.12, 0.0, 0.5 * (lo + hi)], np.zeros(3), np.zeros(3))
    assert info.value.kind == "actuator" and info.value.condition_number > 1e8


def test_speed_against_one_rnea(cl, helix):
    """Inverse dynamics of 601 samples costs at most 15 RNEA calls per sample (best of 3)."""
    args = (helix.eta, helix.eta_dot, helix.eta_ddot)
    m = cl.motion(*(a[300] for a in args))
    d = cl.model.createData()
    per_sample, per_rnea = np.inf, np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        cl.inverse_dynamics(*args)
        t1 = time.perf_counter()
        for _ in range(1000):
            pin.rnea(cl.model, d, m.q, m.v, m.a)
        t2 = time.perf_counter()
        per_sample, per_rnea = min(per_sample, (t1 - t0) / 601), min(per_rnea, (t2 - t1) / 1000)
    assert per_sample <= 15 * per_rnea, (per_sample, per_rnea)


def test_results_are_read_only(cl):
    r = cl.inverse_dynamics(REF_ETA, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        r.tau[0] = 0.0
    with pytest.raises(ValueError):
        cl.tree_configuration(REF_ETA)[0] = 0.0
