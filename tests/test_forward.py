"""Forward dynamics in eta on the screw path: inverse of the inverse dynamics, both backends, energy,
and the same motion as Pinocchio's constrained dynamics."""

import numpy as np
import pytest

import pru_upr
from pru_upr import kinematics as kin
from pru_upr import screw
from pru_upr.errors import InputError, WorkspaceError
from pru_upr.screw import forward as F
from tolerances import (
    FWD_BACKENDS,
    FWD_ENERGY_DRIFT,
    FWD_LOOPS_AGREE,
    FWD_ROUND_TRIP,
    FWD_SOLVERS_AGREE,
    REF_ETA,
)


@pytest.fixture(scope="module")
def helix():
    return pru_upr.paper_helix(samples=61)


@pytest.mark.parametrize("drives", [False, True])
@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_forward_inverts_inverse_dynamics(robot, helix, drives, backend):
    tau = robot.inverse_dynamics(helix.eta, helix.eta_dot, helix.eta_ddot, solver="screw", drives=drives)
    edd = robot.forward_dynamics(helix.eta, helix.eta_dot, tau, drives=drives, backend=backend)
    scale = np.abs(helix.eta_ddot).max()
    assert np.abs(edd - helix.eta_ddot).max() <= FWD_ROUND_TRIP * scale


def test_forward_with_a_load_and_backends_agree(params, helix, rng):
    wrench = np.array([3.0, -2.0, 5.0, 0.1, -0.2, 0.05])
    tau = rng.normal(scale=50.0, size=helix.eta.shape)
    a = F.forward_dynamics(params, helix.eta, helix.eta_dot, tau, wrench, drives=True, backend="compiled")
    b = F.forward_dynamics(params, helix.eta, helix.eta_dot, tau, wrench, drives=True, backend="numpy")
    assert np.abs(a - b).max() <= FWD_BACKENDS * np.abs(b).max()
    back = screw.inverse_dynamics(params, helix.eta, helix.eta_dot, b, wrench)
    d = pru_upr.Robot(params).drive_arrays
    _, qd, qdd = kin.actuator_motion(params.geometry, helix.eta, helix.eta_dot, b)
    assert np.abs(back + d.armature * qdd + d.coulomb * np.sign(qd) + d.viscous * qd - tau).max() <= 1e-9


def test_forward_errors_do_not_depend_on_the_backend(params):
    for backend in ("compiled", "numpy"):
        with pytest.raises(WorkspaceError):
            F.forward_dynamics(params, [0.3, 0.0, 0.0], np.zeros(3), np.zeros(3), backend=backend)
        with pytest.raises(InputError):
            F.forward_dynamics(params, REF_ETA, np.zeros(3), [1.0, np.nan, 0.0], backend=backend)
    with pytest.raises(InputError, match="backend"):
        F.forward_dynamics(params, REF_ETA, np.zeros(3), np.zeros(3), backend="fortran")


def _helix_forces(robot):
    def tau(t):
        h = pru_upr.paper_helix([t])
        return screw.inverse_dynamics(robot.params, h.eta, h.eta_dot, h.eta_ddot)[0]

    return tau


@pytest.mark.slow
def test_screw_and_pinocchio_simulations_agree_on_the_helix(robot):
    """The same ODE through two models: 0.6 s of the helix with its feed-forward forces, 1 ms RK4."""
    h0 = pru_upr.paper_helix([0.0])
    tau = _helix_forces(robot)
    a = robot.simulate(h0.eta[0], h0.eta_dot[0], solver="screw", duration=0.6, tau=tau)
    b = robot.simulate(h0.eta[0], h0.eta_dot[0], solver="pinocchio", duration=0.6, tau=tau)
    assert a.stop_reason == b.stop_reason == "" and a.t.shape == b.t.shape == (601,)
    d = np.linalg.norm(a.tool - b.tool, axis=1)
    assert d.max() <= FWD_SOLVERS_AGREE, d.max()
    assert np.abs(a.eta - b.eta).max() <= FWD_SOLVERS_AGREE * 10
    assert b.closure_position.max() <= 1e-9  # the Pinocchio path reports its drift; the screw path has none
    # the open loop drifts from the reference (RK4 error, amplified): both paths see the same drift
    ref = robot.tool_point(pru_upr.paper_helix(a.t).eta)
    drift = np.linalg.norm(a.tool - ref, axis=1)
    assert drift[-1] > 10 * drift[100] > 0


@pytest.mark.parametrize("drives", [False, True])
def test_free_fall_conserves_energy(params, drives):
    """Gravity alone (and the drives' armature, with no friction): T + V, armature energy included."""
    s = F.simulate(params, REF_ETA, duration=0.3, drives=drives)
    # the fall ends where the actuators could no longer hold the platform: at the workspace's edge
    # or, first, at the singularity limit (limits.actuator_condition)
    assert s.t[-1] > 0.05
    assert "outside the workspace" in s.stop_reason or "limits.actuator_condition" in s.stop_reason
    T, V = screw.mechanical_energy(params, s.eta, s.eta_dot)
    E = T.sum(axis=1) + V.sum(axis=1)
    if drives:
        E = E + 0.5 * np.einsum("k,nk->n", pru_upr.Robot(params).drive_arrays.armature, s.q_dot**2)
    released = V.sum(axis=1)[0] - V.sum(axis=1).min()
    assert released > 0.1
    assert np.abs(E - E[0]).max() <= FWD_ENERGY_DRIFT * released
    assert kin.first_violation(params.geometry, s.eta, params.limits) is None  # every kept sample is valid


def test_compiled_and_python_loops_agree(params):
    """A constant force runs in the compiled loop, a function of time in Python: the same motion."""
    hold = screw.inverse_dynamics(params, REF_ETA, np.zeros(3), np.zeros(3)) + np.array([5.0, -3.0, 2.0])
    a = F.simulate(params, REF_ETA, (0.01, 0.1, -0.1), duration=0.05, tau=hold)
    b = F.simulate(params, REF_ETA, (0.01, 0.1, -0.1), duration=0.05, tau=lambda t: hold)
    c = F.simulate(params, REF_ETA, (0.01, 0.1, -0.1), duration=0.05, tau=hold, backend="numpy")
    assert a.t.shape == b.t.shape == c.t.shape == (51,)
    assert np.abs(a.eta - b.eta).max() <= FWD_LOOPS_AGREE and np.abs(a.eta - c.eta).max() <= FWD_LOOPS_AGREE
    assert np.abs(a.tau - hold).max() == 0.0


def test_simulate_bad_input(params, robot):
    with pytest.raises(InputError):
        F.simulate(params, REF_ETA, duration=0.01, dt=2e-3)
    with pytest.raises(InputError):
        F.simulate(params, REF_ETA, duration=0.01, tau=lambda t: np.zeros(2))
    with pytest.raises(InputError, match="nan"):
        F.simulate(params, REF_ETA, duration=0.01, tau=[0.0, np.nan, 0.0])
    with pytest.raises(InputError):
        F.simulate(params, REF_ETA, duration=0.01, tau=np.zeros(3), controller=lambda t, e, ed: np.zeros(3))
    with pytest.raises(WorkspaceError):
        F.simulate(params, [0.3, 0.0, 0.0], duration=0.01)
    with pytest.raises(InputError, match="solver"):
        robot.simulate(REF_ETA, solver="mujoco", duration=0.01)
    with pytest.raises(InputError, match="mu"):
        robot.simulate(REF_ETA, solver="screw", duration=0.01, mu=1e-4)


def test_screw_controller_stage_feedback(params):
    """A feedback law evaluated at every stage (as the Pinocchio path takes it) settles a pose."""
    target = np.array(REF_ETA)
    hold = screw.inverse_dynamics(params, target, np.zeros(3), np.zeros(3))
    m = np.diagonal(screw.reduced_inertia(params, target))
    kp, kd = m * 30.0**2, 2.0 * m * 30.0

    def controller(t, eta, eta_dot):
        Jd = kin.actuator_jacobian(params.geometry, eta)
        return hold + np.linalg.solve(Jd.T, kp * (target - eta) - kd * eta_dot)

    s = F.simulate(params, target, (0.05, -0.3, 0.4), duration=0.4, controller=controller)
    assert s.stop_reason == "" and np.abs(s.eta[-1] - target).max() <= 1e-4
