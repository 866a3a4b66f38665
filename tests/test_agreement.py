"""The headline: the paper's screw-theory method and Pinocchio's closed-loop model agree."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import pru_upr
from pru_upr.trajectory import Trajectory
from tolerances import (
    LOAD_VIRTUAL_POWER,
    POWER_BALANCE,
    REACTION_AGREEMENT,
    REF_T,
    REF_TAU,
    SOLVER_AGREEMENT,
    TAU_REFERENCE,
)


@pytest.mark.parametrize("solver", ["screw", "pinocchio"])
def test_reference_forces(robot, solver):
    tr = pru_upr.paper_helix([REF_T])
    tau = robot.inverse_dynamics(tr.eta[0], tr.eta_dot[0], tr.eta_ddot[0], solver=solver)
    assert tau.shape == (3,)
    assert np.abs(tau - REF_TAU).max() < TAU_REFERENCE, tau


def test_paper_helix_601_samples(robot):
    h = pru_upr.paper_helix()
    args = (h.eta, h.eta_dot, h.eta_ddot)
    ts = robot.inverse_dynamics(*args, solver="screw")
    tp = robot.inverse_dynamics(*args, solver="pinocchio")
    assert ts.shape == tp.shape == (601, 3)
    assert np.abs(ts - tp).max() < SOLVER_AGREEMENT


def test_external_wrench_at_the_tool(robot, rng):
    h = pru_upr.paper_helix(samples=41)
    w = rng.normal(scale=[50, 50, 200, 5, 5, 5], size=(41, 6))
    args = (h.eta, h.eta_dot, h.eta_ddot)
    ts = robot.inverse_dynamics(*args, solver="screw", wrench=w)
    tp = robot.inverse_dynamics(*args, solver="pinocchio", wrench=w)
    assert np.abs(ts - tp).max() < SOLVER_AGREEMENT
    # a static load is balanced by the actuators: virtual power of the load = -actuator power
    eta = h.eta[20]
    zero = np.zeros(3)
    f = np.array([10.0, -20.0, -300.0, 1.0, 2.0, -3.0])
    tau_w = robot.inverse_dynamics(eta, zero, zero, wrench=f) - robot.inverse_dynamics(eta, zero, zero)
    for k in range(3):
        ed = np.eye(3)[k]
        qd = robot.actuator_jacobian(eta) @ ed
        tw = pru_upr.kinematics.platform_twist(eta, ed)
        o = robot.tool_point(eta)
        p, _ = pru_upr.kinematics.platform_pose(eta)
        v_tool = tw[3:] + np.cross(tw[:3], o - p)
        assert tau_w @ qd == pytest.approx(-(f[:3] @ v_tool + f[3:] @ tw[:3]), abs=LOAD_VIRTUAL_POWER)


def _smooth(e0, e1, amp, freq, duration=0.4, n=41):
    """A quintic from e0 to e1 plus a sinusoid: exact derivatives, inside the workspace if small."""
    base = pru_upr.quintic(e0, e1, duration, samples=n)
    t = base.t
    w = 2 * np.pi * np.asarray(freq)
    s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    return Trajectory(t, base.eta + amp * s, base.eta_dot + amp * w * c, base.eta_ddot - amp * w**2 * s)


pose = st.tuples(st.floats(0.10, 0.20), st.floats(-0.45, 0.45), st.floats(-0.4, 0.3))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    e0=pose,
    e1=pose,
    amp=st.tuples(st.floats(0, 0.01), st.floats(0, 0.1), st.floats(0, 0.1)),
    freq=st.tuples(st.floats(0.5, 4), st.floats(0.5, 4), st.floats(0.5, 4)),
)
def test_random_smooth_trajectories(robot, e0, e1, amp, freq):
    tr = _smooth(np.array(e0), np.array(e1), np.array(amp), np.array(freq))
    rep = robot.check(tr.eta)
    assume(rep.reachable.all() and (rep.actuator_condition < 1e3).all())
    args = (tr.eta, tr.eta_dot, tr.eta_ddot)
    ts = robot.inverse_dynamics(*args, solver="screw")
    tp = robot.inverse_dynamics(*args, solver="pinocchio")
    scale = max(1.0, np.abs(tp).max() / 1e3)  # forces reach kN near the workspace boundary
    assert np.abs(ts - tp).max() < SOLVER_AGREEMENT * scale, f"e0={e0} e1={e1} amp={amp} freq={freq}"


def test_power_balance_along_the_helix(robot):
    """tau . q_dot = dE/dt, with E the kinetic + potential energy of the Pinocchio tree.

    dE/dt is the derivative of E along the state's own motion, (eta, eta_dot) + h (eta_dot, eta_ddot),
    by a central difference with h = 1e-6 s: its error is O(h^2) plus rounding (~1e-9 W here).
    """
    h = pru_upr.paper_helix(samples=601)
    tau = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot, solver="screw")
    qd = np.einsum("nij,nj->ni", robot.actuator_jacobian(h.eta), h.eta_dot)
    cl = robot.pinocchio

    def energy(sign: float) -> np.ndarray:
        eta, rate = h.eta + sign * 1e-6 * h.eta_dot, h.eta_dot + sign * 1e-6 * h.eta_ddot
        return cl.kinetic_energy(eta, rate) + cl.potential_energy(eta)

    dE = (energy(1.0) - energy(-1.0)) / 2e-6
    power = np.einsum("ni,ni->n", tau, qd)
    assert np.abs(power - dE).max() < POWER_BALANCE * np.abs(power).max()


def test_reactions_from_both_solvers(robot):
    h = pru_upr.paper_helix(samples=21)
    args = (h.eta, h.eta_dot, h.eta_ddot)
    rs, rp = robot.reactions(*args, solver="screw"), robot.reactions(*args, solver="pinocchio")
    assert rs.wrenches.shape == rp.wrenches.shape == (21, 2, 6)
    assert np.abs(rs.wrenches - rp.wrenches).max() < REACTION_AGREEMENT
    assert np.abs(rs.tau - rp.tau).max() < SOLVER_AGREEMENT


def test_solver_name_is_checked(robot):
    with pytest.raises(pru_upr.InputError, match="solver"):
        robot.inverse_dynamics([0.13, 0, 0], [0, 0, 0], [0, 0, 0], solver="adams")
