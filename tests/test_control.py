"""Sampled-data control: the computed-torque bound, saturation, encoder quantization, noise, callables,
the default-gain rule, and bad input."""

import dataclasses
import math

import numpy as np
import pytest

import pru_upr
from pru_upr import control as C
from pru_upr import kinematics as kin
from pru_upr.errors import InputError, WorkspaceError
from tolerances import CTRL_CALLABLE_MATCH, CTRL_COMPUTED_TORQUE, CTRL_SOLVERS_AGREE


@pytest.fixture(scope="module")
def helix():
    return pru_upr.paper_helix(np.arange(601) / 1000.0)


def test_computed_torque_exact_model_tracks_to_a_micrometre(robot, helix):
    r = robot.track(helix, "computed-torque", rate=1000.0)
    assert r.stop_reason == "" and r.t.shape == (601,)
    after = r.t >= 0.05
    assert r.tool_error[after].max() <= CTRL_COMPUTED_TORQUE, r.tool_error[after].max()
    assert r.summary.max_tool_error == pytest.approx(r.tool_error.max())
    assert not r.saturated.any() and 0.0 < r.summary.max_torque_use < 1.0
    # the feedback is doing work: PD alone is far worse
    pd = robot.track(helix, "pd", rate=1000.0)
    assert pd.tool_error[after].max() > 10 * r.tool_error[after].max()


def test_model_error_degrades_computed_torque(params, helix):
    """Moments of Table 1 x 10 in the plant but not in the model."""
    bodies = {n: dataclasses.replace(b, moments=tuple(10.0 * m for m in b.moments)) for n, b in params.bodies.items()}
    plant = dataclasses.replace(params, bodies=dataclasses.replace(params.bodies, **bodies))
    exact = C.track(params, helix, "computed-torque")
    wrong = C.track(plant, helix, "computed-torque", model=params)
    assert wrong.summary.max_tool_error > 3 * exact.summary.max_tool_error


def test_recorded_forces_and_measurements(robot, helix):
    r = robot.track(helix, C.FeedForwardPD())
    assert r.force.shape == r.command.shape == r.motor_torque.shape == (600, 3)
    assert np.array_equal(r.force, r.command)  # nothing saturated
    assert np.abs(r.q - kin.inverse_kinematics(robot.geometry, r.eta)).max() <= 1e-12
    assert np.array_equal(r.q_measured, r.q)  # exact sensors
    ref = robot.tool_point(helix.eta)
    assert np.abs(r.tool_reference - ref).max() == 0.0
    assert np.allclose(r.tool_error, np.linalg.norm(r.tool - ref, axis=1), rtol=0, atol=1e-15)


def test_saturation_clips_at_the_peak_torque(params, helix):
    weak = tuple(dataclasses.replace(d, rated_torque=0.05, peak_torque=0.1) for d in params.drives)
    plant = dataclasses.replace(params, drives=weak)
    r = C.track(plant, helix, "computed-torque", model=params)
    lim = C.force_limits(plant)
    assert r.saturated.any()
    qd = r.q_dot[:-1]
    top = np.where(r.command * qd >= 0, lim[0], lim[1])
    assert np.array_equal(r.saturated, np.abs(r.command) > top)
    assert np.allclose(np.abs(r.force[r.saturated]), top[r.saturated], rtol=1e-15, atol=0)
    assert np.array_equal(r.force[~r.saturated], r.command[~r.saturated])
    assert r.summary.saturated_samples == int(r.saturated.any(axis=1).sum())
    free = C.track(plant, helix, "computed-torque", model=params, saturation=False)
    assert not free.saturated.any() and free.summary.max_tool_error < r.summary.max_tool_error


def test_encoder_quantization(robot, helix):
    counts = 2500
    r = robot.track(helix, "pd", sensors=C.Sensors(counts_per_rev=counts))
    quantum = robot.drive_arrays.lead / counts
    steps = r.q_measured / quantum
    assert np.abs(steps - np.round(steps)).max() <= 1e-6
    assert np.all(np.abs(r.q_measured - r.q) <= 0.5 * quantum * (1 + 1e-9))
    assert np.allclose(r.q_dot_measured[1:], np.diff(r.q_measured, axis=0) * 1000.0, rtol=0, atol=1e-9)
    exact = robot.track(helix, "pd")
    assert not np.array_equal(r.eta, exact.eta)


def test_noise_is_seeded(robot, helix):
    s = C.Sensors(position_noise=1e-6, velocity_noise=1e-4, seed=7)
    a = robot.track(helix, "pd", sensors=s)
    b = robot.track(helix, "pd", sensors=s)
    c = robot.track(helix, "pd", sensors=dataclasses.replace(s, seed=8))
    assert np.array_equal(a.q_measured, b.q_measured) and not np.array_equal(a.q_measured, c.q_measured)
    dq = a.q_measured - a.q
    assert 0.7e-6 < dq.std() < 1.3e-6
    assert 0.7e-4 < (a.q_dot_measured - a.q_dot).std() < 1.3e-4


def test_a_python_controller_matches_the_builtin_pd(robot, helix):
    pd = robot.track(helix, "pd")
    kp, kd = C.default_gains(C.PD(), robot.params, helix.eta, 1000.0)
    q_ref, qd_ref, _ = kin.actuator_motion(robot.geometry, helix.eta, helix.eta_dot, helix.eta_ddot)
    seen = []

    def controller(t, q, q_dot):
        k = round(t * 1000.0)
        seen.append(t)
        return kp * (q_ref[k] - q) + kd * (qd_ref[k] - q_dot)

    mine = robot.track(helix, controller)
    assert len(seen) == 600 and mine.controller == "controller"
    for name in ("eta", "q", "force", "tool_error"):
        assert np.abs(getattr(mine, name) - getattr(pd, name)).max() <= CTRL_CALLABLE_MATCH, name


def test_default_gains_follow_the_rule(robot, helix):
    omega = 2 * math.pi * 1000.0 / 20.0
    kp, kd = C.default_gains(C.ComputedTorque(), robot.params, helix.eta, 1000.0)
    assert np.allclose(kp, omega**2) and np.allclose(kd, 2 * omega)
    kp, kd = C.default_gains(C.PD(), robot.params, helix.eta, 1000.0)
    # the actuator-space inertia, drives included, from the Robot's own methods
    e = helix.eta[::25]
    J = robot.actuator_jacobian(e)
    Mq = np.linalg.inv(J).transpose(0, 2, 1) @ robot.reduced_inertia(e, drives=True) @ np.linalg.inv(J)
    m = np.diagonal(Mq, axis1=1, axis2=2).max(axis=0)
    assert np.allclose(kp, m * omega**2, rtol=1e-9) and np.allclose(kd, 2 * m * omega, rtol=1e-9)
    assert np.all(m > robot.drive_arrays.armature)


def test_leaving_the_workspace_stops_and_keeps_the_samples(robot, helix):
    r = robot.track(helix, lambda t, q, qd: np.zeros(3))
    assert r.stop_reason.startswith("stopped before t =")
    # the falling platform first reaches the singularity limit (limits.actuator_condition) or the edge
    assert "outside the workspace" in r.stop_reason or "limits.actuator_condition" in r.stop_reason
    assert 2 < r.t.size < 601 and r.force.shape == (r.t.size - 1, 3)
    assert kin.first_violation(robot.geometry, r.eta, robot.params.limits) is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate": 40.0}, "40.0 Hz"),
        ({"rate": 1000.0, "dt": 3e-4}, "not a multiple"),
        ({"controller": lambda t, q, qd: np.zeros(2)}, r"shape \(2,\)"),
        ({"controller": lambda t, q, qd: [0.0, math.nan, 0.0]}, "nan"),
        ({"controller": lambda t, q, qd: np.array([1j, 0.0, 0.0])}, "real forces"),
        ({"controller": lambda t, q, qd: [True, False, True]}, r"\[True, False, True\]"),
        ({"rate": 2e6}, "needs 1,200,000 control samples, above the budget max_samples = 1,000,000: about"),
        ({"controller": "lqr"}, "'lqr'"),
        ({"sensors": "encoder"}, "Sensors"),
    ],
)
def test_bad_input(robot, helix, kwargs, match):
    args = {"controller": "pd"} | kwargs
    controller = args.pop("controller") if "controller" in args else "pd"
    with pytest.raises(InputError, match=match):
        robot.track(helix, controller, **args)


def test_bad_gains():
    with pytest.raises(InputError, match=r"kp\[0\] = -1.0"):
        C.PD(kp=[-1.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"kd\[1\] = nan"):
        C.ComputedTorque(kd=[1.0, math.nan, 1.0])
    with pytest.raises(InputError, match="3 numbers"):
        C.FeedForwardPD(kp=[1.0, 2.0])
    for value in ("5", True, [True, 1.0, 1.0], 1j):  # refused, not converted
        with pytest.raises(InputError, match="3 real numbers"):
            C.PD(kp=value)
    np.testing.assert_array_equal(C.PD(kp=[1, 2, 3]).kp, [1.0, 2.0, 3.0])  # integers are numbers


def test_a_bad_reference_names_its_own_sample_or_the_time(robot, helix):
    coarse = pru_upr.Trajectory(helix.t[::60], helix.eta[::60], helix.eta_dot[::60], helix.eta_ddot[::60])
    bad = coarse.eta.copy()
    bad[4, 0] += 0.2  # the reference's own sample 4 (t = 0.24 s)
    with pytest.raises(WorkspaceError, match="the reference's sample 4 eta") as info:
        robot.track(pru_upr.Trajectory(coarse.t, bad, coarse.eta_dot, coarse.eta_ddot), "pd")
    assert info.value.index == 4
    # every sample inside, but a wild rate between two of them: refused where it is interpolated
    wild = coarse.eta_dot.copy()
    wild[4, 0] = 40.0
    between = r"reference interpolated at t = 0\.\d+ s \(control sample \d+ at 1000"
    with pytest.raises(WorkspaceError, match=between) as info:
        robot.track(pru_upr.Trajectory(coarse.t, coarse.eta, wild, coarse.eta_ddot), "pd")
    assert info.value.index is None and "sample" not in str(info.value).split("Hz): ", 1)[1]


def test_both_plants_stop_for_the_same_reason(robot, helix):
    """A zero force lets the platform fall: both plants stop at the J_d condition limit, naming the state."""
    reasons = [robot.track(helix, lambda t, q, qd: np.zeros(3), solver=s).stop_reason for s in ("screw", "pinocchio")]
    for reason in reasons:
        assert reason.startswith("stopped before t = 0.167 s: eta = [") and "limits.actuator_condition" in reason
        assert "sample" not in reason, reason


def test_an_initial_error_is_corrected(robot, helix):
    start = helix.eta[0] + np.array([1e-4, 0.0, 0.0])
    r = robot.track(helix, "computed-torque", eta0=start)
    assert r.tool_error[0] > 5e-5 and r.tool_error[r.t >= 0.05].max() <= CTRL_COMPUTED_TORQUE
    with pytest.raises(InputError, match="eta0"):
        robot.track(helix, "pd", eta0=np.tile(start, (2, 1)))


def test_bad_sensors_and_reference(robot, helix):
    with pytest.raises(InputError, match="counts_per_rev"):
        C.Sensors(counts_per_rev=0)
    with pytest.raises(InputError, match="position_noise"):
        C.Sensors(position_noise=-1.0)
    far = pru_upr.Trajectory(helix.t, helix.eta + np.array([0.2, 0.0, 0.0]), helix.eta_dot, helix.eta_ddot)
    with pytest.raises(WorkspaceError, match="sample 0"):
        robot.track(far, "pd")


def test_reference_between_samples_is_interpolated(robot):
    coarse = pru_upr.paper_helix(samples=121)  # 5 ms apart; the controller samples at 1 kHz
    fine = pru_upr.paper_helix(np.arange(601) / 1000.0)
    r = robot.track(coarse, "computed-torque")
    assert r.t.shape == (601,)
    assert np.abs(r.eta_reference - fine.eta).max() <= 1e-7


@pytest.mark.parametrize("name", ["pd", "ff-pd", "computed-torque", "callable"])
def test_pinocchio_plant_agrees_with_the_screw_plant(robot, name):
    """Two plants: the compiled ODE in eta and Pinocchio's constrained tree with the armature on its joints.

    The sensors add seeded noise, so that both loops' measurement paths are compared too.
    """
    ref = pru_upr.paper_helix(np.arange(301) / 1000.0)
    sensors = C.Sensors(position_noise=1e-7, velocity_noise=1e-5, seed=3)
    if name == "callable":
        kp, kd = C.default_gains(C.PD(), robot.params, ref.eta, 1000.0)
        q, qd, _ = robot.actuator_motion(ref.eta, ref.eta_dot, ref.eta_ddot)

        def name(t, qm, qdm):
            k = round(t * 1000.0)
            return kp * (q[k] - qm) + kd * (qd[k] - qdm)

    a = robot.track(ref, name, sensors=sensors)
    b = robot.track(ref, name, sensors=sensors, solver="pinocchio")
    assert a.stop_reason == b.stop_reason == "" and a.t.shape == b.t.shape
    assert np.abs(a.tool - b.tool).max() <= CTRL_SOLVERS_AGREE
    assert np.abs(a.q_measured - b.q_measured).max() <= CTRL_SOLVERS_AGREE
    assert np.abs(a.force - b.force).max() <= 1e-4
    assert b.solver == "pinocchio" and 0 < b.closure_position.max() <= 1e-9
    assert np.all(a.closure_position == 0.0)


def test_pinocchio_plant_frames_are_pinocchios(robot):
    """The compiled tree kinematics of the Pinocchio plant's samples give pinocchio.forwardKinematics' frames."""
    from pru_upr.drives import DriveArrays
    from pru_upr.pinocchio.track import _Plant

    owner = robot.pinocchio
    plant = _Plant(owner, DriveArrays.of(robot.params.drives).armature)
    ref = pru_upr.paper_helix(np.linspace(0.0, 0.6, 61))
    Q, V, _ = owner.tree_motion(ref.eta, ref.eta_dot, np.zeros((61, 3)))
    g = np.random.default_rng(1)
    Q, V = Q + g.normal(0.0, 1e-3, Q.shape), V + g.normal(0.0, 0.1, V.shape)  # off the closure as well
    a, ca = plant.samples(Q, V)
    b, cb = plant.samples(Q, V, compiled=False)
    assert np.abs(a - b).max() <= 1e-14 and np.abs(ca - cb).max() <= 1e-15
    assert 1e-4 < ca.max() < 1e-1  # the perturbed states are open by that much


def test_a_python_controller_skips_numba_dispatch():
    """The callable loop calls the compiled overload's entry point, not the dispatcher (the speed path)."""
    from numba import njit

    add = njit(lambda a, b: a + b)
    assert add(1.0, 2.0) == 3.0
    entry = C._compiled_entry(add, (1.0, 2.0))
    assert entry is not add and entry(2.0, 3.0) == 5.0
    assert C._compiled_entry(add, ("no", "overload")) is add  # no compiled overload: the dispatcher
