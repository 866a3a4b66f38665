"""Forward dynamics of the closed chain: constraintDynamics + RK4 against inverse dynamics and energy."""

import numpy as np
import pinocchio as pin
import pytest

from pru_upr import kinematics as kin
from pru_upr.errors import InputError, WorkspaceError
from pru_upr.kinematics import eta_dot_from_twist, eta_from_platform
from pru_upr.trajectory import paper_helix
from tolerances import (
    REF_ETA,
    SIM_CONSTRAINT_ACCELERATION,
    SIM_DRIFT_POSITION,
    SIM_DRIFT_VELOCITY,
    SIM_ENERGY_DRIFT,
    SIM_EQUIVALENT,
    SIM_ETA_DOT_FROM_TWIST,
    SIM_ETA_FROM_PLATFORM,
    SIM_FD_ID_MATCH,
    SIM_FEEDBACK_SETTLED,
    SIM_INITIAL_POSE,
    SIM_RECORDED_TAU,
    SIM_ROUND_TRIP_TOOL,
    SIM_SINGULAR_EIGENVALUE,
    SIM_STATIC_HOLD_POSITION,
    SIM_STATIC_HOLD_VELOCITY,
)


def helix_forces(cl):
    def tau(t):
        h = paper_helix([t])
        return cl.inverse_dynamics(h.eta[0], h.eta_dot[0], h.eta_ddot[0]).tau

    return tau


@pytest.fixture(scope="module")
def round_trip(cl):
    h0 = paper_helix([0.0])
    return cl.simulate(h0.eta[0], h0.eta_dot[0], duration=0.6, dt=1e-3, tau=helix_forces(cl))


def test_round_trip_follows_the_helix(cl, round_trip):
    s = round_trip
    assert s.stop_reason == "" and s.t.shape == (601,) and s.t[-1] == pytest.approx(0.6)
    ref = paper_helix(s.t)
    err = np.linalg.norm(s.tool - kin.tool_point(cl.geometry, ref.eta), axis=1)
    assert err.max() <= SIM_ROUND_TRIP_TOOL, err.max()
    # the tool point is also where the recovered eta says it is (to the closure drift)
    assert np.abs(kin.tool_point(cl.geometry, s.eta) - s.tool).max() <= SIM_DRIFT_POSITION
    assert np.abs(s.q - kin.inverse_kinematics(cl.geometry, ref.eta)).max() <= SIM_ROUND_TRIP_TOOL
    assert np.abs(s.tau[300] - helix_forces(cl)(0.3)).max() <= SIM_RECORDED_TAU


def test_round_trip_keeps_the_closures(round_trip):
    s = round_trip
    assert s.closure_position.max() <= SIM_DRIFT_POSITION
    assert s.closure_velocity.max() <= SIM_DRIFT_VELOCITY
    assert s.constraint_acceleration.shape == (600,)
    assert s.constraint_acceleration.max() <= SIM_CONSTRAINT_ACCELERATION


def test_free_fall_conserves_energy(cl):
    s = cl.simulate(REF_ETA, duration=0.3, dt=1e-3)
    T, V = cl.tree_energy(s.q_tree, s.v_tree)
    released = V[0] - V.min()
    assert released > 1.0  # it falls
    assert s.t[-1] > 0.05
    drift = np.abs(T + V - (T[0] + V[0])).max()
    assert drift <= SIM_ENERGY_DRIFT * released, (drift, released, s.stop_reason)
    if s.t[-1] < 0.3 - 1e-9:
        assert "outside the workspace" in s.stop_reason  # stopped at a limit, not by a failure
    assert s.closure_position.max() <= SIM_DRIFT_POSITION


def test_static_hold_with_inverse_dynamics_forces(cl):
    """The gravity forces of a pose hold it: the pose does not move."""
    tau = cl.inverse_dynamics(REF_ETA, np.zeros(3), np.zeros(3)).tau
    s = cl.simulate(REF_ETA, duration=0.05, tau=tau)
    assert np.abs(s.eta - np.array(REF_ETA)).max() <= SIM_STATIC_HOLD_POSITION
    assert np.abs(s.eta_dot).max() <= SIM_STATIC_HOLD_VELOCITY


def test_feedback_controller_recovers_a_pose(cl):
    """Gravity compensation plus PD in eta, mapped through J_d^-T, from a moving start."""
    target = np.array(REF_ETA)
    hold = cl.inverse_dynamics(target, np.zeros(3), np.zeros(3)).tau
    m_diag = np.diagonal(cl.reduced_inertia(target))  # critically damped, 30 rad/s per coordinate
    kp, kd = m_diag * 30.0**2, 2.0 * m_diag * 30.0
    calls = []

    def controller(t, eta, eta_dot):
        calls.append(t)
        Jd = kin.actuator_jacobian(cl.geometry, eta)
        return hold + np.linalg.solve(Jd.T, kp * (target - eta) - kd * eta_dot)

    s = cl.simulate(target, (0.05, -0.3, 0.4), duration=0.4, controller=controller)
    assert len(calls) >= 4 * 400
    assert np.abs(s.eta[-1] - target).max() <= SIM_FEEDBACK_SETTLED
    assert np.abs(s.eta - target).max() > 1e-3  # it did move away first
    assert np.abs(s.eta[0] - target).max() <= SIM_INITIAL_POSE and np.allclose(s.eta_dot[0], (0.05, -0.3, 0.4))


def test_eta_recovery_from_platform_pose(rng):
    eta = np.column_stack([rng.uniform(0.1, 0.2, 50), rng.uniform(-1.2, 1.2, 50), rng.uniform(-1.2, 1.2, 50)])
    p, R = kin.platform_pose(eta)
    assert np.abs(eta_from_platform(R, p) - eta).max() <= SIM_ETA_FROM_PLATFORM
    rates = rng.normal(size=(50, 3))
    tw = kin.platform_twist(eta, rates)
    assert np.abs(eta_dot_from_twist(eta, tw[:, :3], tw[:, 3:]) - rates).max() <= SIM_ETA_DOT_FROM_TWIST


def test_massless_bodies_and_the_exact_remedy(cl):
    """The URDF tree's mass matrix is singular (massless crosses and ends): constraintDynamics fails
    on it. The simulation tree shares platform inertia onto end_i: positive definite, and on the
    closed manifold the same reduced inertia, the same projected RNEA, the same motion."""
    h = paper_helix([0.3])
    m = cl.motion(h.eta, h.eta_dot, h.eta_ddot)
    q, v, a = m.q[0], m.v[0], m.a[0]
    sim = cl.simulation_model()
    M0 = pin.crba(cl.model, cl.model.createData(), q)
    M1 = pin.crba(sim, sim.createData(), q)
    assert np.linalg.eigvalsh(np.triu(M0) + np.triu(M0, 1).T)[0] <= SIM_SINGULAR_EIGENVALUE
    assert np.linalg.eigvalsh(np.triu(M1) + np.triu(M1, 1).T)[0] > 1e-4
    G = np.zeros((12, 3))
    G[cl.idx_v] = kin.tree_jacobian(cl.geometry, h.eta[0])
    sym = [np.triu(M) + np.triu(M, 1).T for M in (M0, M1)]
    assert np.abs(G.T @ (sym[1] - sym[0]) @ G).max() <= SIM_EQUIVALENT * np.abs(G.T @ sym[0] @ G).max()
    f0 = pin.rnea(cl.model, cl.model.createData(), q, v, a)
    f1 = pin.rnea(sim, sim.createData(), q, v, a)
    assert np.abs(G.T @ (f1 - f0)).max() <= SIM_EQUIVALENT * np.abs(G.T @ f0).max()
    # forward dynamics with the inverse-dynamics forces returns the motion's acceleration
    tau_tree = np.zeros(12)
    tau_tree[list(cl.actuation.idx_v)] = cl.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot).tau[0]
    results = []
    for model in (cl.model, sim):
        cms = pin.StdVec_RigidConstraintModel()
        for c in cl.constraint_models:
            cms.append(
                pin.RigidConstraintModel(
                    c.type, model, c.joint1_id, c.joint1_placement, c.joint2_id, c.joint2_placement, c.reference_frame
                )
            )
        cds = pin.StdVec_RigidConstraintData([c.createData() for c in cms])
        data = model.createData()
        pin.initConstraintDynamics(model, data, cms, cds)
        prox = pin.ProximalSettings(1e-14, 1e-5, 20)
        results.append(pin.constraintDynamics(model, data, q, v, tau_tree, cms, cds, prox))
    assert not np.isfinite(results[0]).all()  # the URDF tree: singular KKT
    assert np.abs(results[1] - a).max() <= SIM_FD_ID_MATCH


def test_simulation_stops_at_a_limit(cl):
    s = cl.simulate(REF_ETA, duration=2.0)  # falls out of the workspace well before 2 s
    assert s.stop_reason and s.t[-1] < 2.0
    assert kin.first_violation(cl.geometry, s.eta, cl.params.limits) is None  # every kept sample valid


def test_bad_settings(cl):
    with pytest.raises(InputError):
        cl.simulate(REF_ETA, duration=0.01, dt=2e-3)
    with pytest.raises(InputError):
        cl.simulate(REF_ETA, duration=0.01, tau=np.zeros(3), controller=lambda t, e, ed: np.zeros(3))
    with pytest.raises(InputError):
        cl.simulate(REF_ETA, duration=0.01, tau=lambda t: np.zeros(2))
    with pytest.raises(InputError):
        cl.simulate(np.tile(REF_ETA, (2, 1)), duration=0.01)
    with pytest.raises(InputError):
        cl.simulate(REF_ETA, duration=-1.0)
    with pytest.raises(WorkspaceError):
        cl.simulate([0.3, 0.0, 0.0], duration=0.01)
