"""Kinematic calibration (issue 22): identifiability, recovery of simulated builds, compensation, the plan.

Simulated campaigns follow the issue: random compatible builds of 0.5 mm and 0.3 deg
(``Parameters.perturbed``), a tracker 1-2 m away turned at random, 10 um noise per axis, 100
poses. The floor is the rms prediction error the fit's covariance allows on the other poses.
"""

import math

import numpy as np
import pytest

from pru_upr import Parameters, Robot
from pru_upr import calibration as C
from pru_upr.calibration import observability as cj
from tolerances import (
    CALIB_COMPENSATION_EXACT,
    CALIB_EXACT,
    CALIB_FLOOR_RATIO,
    CALIB_JACOBIAN,
    CALIB_REGISTRATION,
    SOLVER_AGREEMENT,
)

SIGMA = 1e-5
BUILD = (5e-4, math.radians(0.3))


@pytest.fixture(scope="module")
def nominal() -> Parameters:
    return Parameters.paper()


@pytest.fixture(scope="module")
def plan(nominal):
    return C.calibration_poses(nominal, 100, seed=0, candidates=600)


@pytest.fixture(scope="module")
def other(nominal):
    return C.candidate_poses(nominal, 150, seed=99)


def _campaign(nominal, plan, seed, sigma=SIGMA):
    truth = nominal.perturbed(*BUILD, seed=seed)
    return truth, C.simulate(truth, plan.eta, sigma, seed=seed)


def _rms(a):
    return float(np.sqrt(np.mean(np.sum(np.asarray(a) ** 2, axis=-1))))


# --- identifiability ----------------------------------------------------------------------------
def test_identifiable_count(nominal):
    ref = C.reference_identifiability(C.error_model(nominal))
    assert len(C.error_model(nominal).names) == 40
    assert ref.count == 22  # 9 tracker and reflector + 13 build-error combinations
    assert ref.build_errors == (
        "encoder_offset[0]", "encoder_offset[1]", "encoder_offset[2]", "ujoint_1[2]", "ujoint_2[2]",
        "anchor_1[1]", "anchor_2[1]", "anchor_3[0]", "ujoint_3[0]", "slider_1[2]", "slider_1_axis[0]",
        "slider_2[2]", "piston_3_axis[0]",
    )  # fmt: skip
    assert {"tool[0]", "tool[1]", "tool[2]"} <= set(ref.unidentified)  # the reflector takes the tool's place
    # the rank decision has a wide gap: identified entries far above the tolerance, the rest far below
    d = np.sort(ref.diagonal)[::-1]
    assert d[12] > 1e3 * cj.RANK_TOLERANCE and d[13] < 1e-3 * cj.RANK_TOLERANCE


def test_unidentified_errors_are_invisible(nominal, plan, other):
    """A build whose errors are all unidentified ones is explained exactly by the identified combinations."""
    model = C.error_model(nominal)
    ref = C.reference_identifiability(model)
    rng = np.random.default_rng(3)
    x = np.zeros(len(model.names))
    for name in ref.unidentified:
        x[model.names.index(name)] = rng.uniform(-5e-4, 5e-4)
    truth = model.params(x)
    camp = C.simulate(truth, plan.eta, 0.0, seed=1)
    cal = C.calibrate(nominal, camp.q, camp.measured)
    assert cal.after.rms < CALIB_EXACT
    co = C.simulate(truth, other, 0.0, seed=1, frame=camp.frame, reflector=camp.reflector)
    assert np.abs(cal.predict(co.q) - co.exact).max() < CALIB_EXACT


def test_jacobian_matches_forward_kinematics(nominal, plan):
    """The implicit-differentiation Jacobian against central differences through the forward kinematics."""
    model = C.error_model(nominal)
    x = model.vector(nominal.perturbed(*BUILD, seed=5))
    q = model.ik(x, plan.eta[:20])
    eta, _, _ = model.platform(x, q)
    frame, r = C.TrackerFrame.random(seed=2), np.array(C.DEMO_REFLECTOR)
    J = cj.jacobian(model, x, frame, r, q, eta)
    h = 1e-6
    for j in range(len(model.names)):
        d = np.zeros_like(x)
        d[j] = h
        _, pp, Rp = model.platform(x + d, q, eta_guess=eta)
        _, pm, Rm = model.platform(x - d, q, eta_guess=eta)
        fd = (C.frames.measure(pp, Rp, r, frame) - C.frames.measure(pm, Rm, r, frame)) / (2 * h)
        col = J[:, :, cj.NUISANCE + j]
        scale = max(np.abs(fd).max(), 1e-3)
        assert np.abs(col - fd).max() < CALIB_JACOBIAN * scale, model.names[j]


def test_registration_recovers_the_frame(nominal, plan):
    model = C.error_model(nominal)
    x0 = np.zeros(len(model.names))
    q = model.readings(x0, plan.eta)
    _, p, R = model.platform(x0, q)
    frame = C.TrackerFrame.random(seed=4)
    r = np.array(C.DEMO_REFLECTOR)
    y = C.frames.measure(p, R, r, frame)
    found, r_found, rms = C.register(p, R, y, np.zeros(3))  # from a wrong reflector guess
    assert rms < CALIB_REGISTRATION
    assert np.abs(found.rotation - frame.rotation).max() < CALIB_REGISTRATION
    assert np.abs(found.translation - frame.translation).max() < CALIB_REGISTRATION
    assert np.abs(r_found - r).max() < CALIB_REGISTRATION


# --- recovery of simulated builds and compensation -------------------------------------------------
#: Seeds of the simulated campaigns (each: its own build, tracker frame and noise).
CAMPAIGNS = (1, 2, 3, 4)


@pytest.fixture(scope="module")
def campaigns(nominal, plan, other):
    out = []
    for seed in CAMPAIGNS:
        truth, camp = _campaign(nominal, plan, seed)
        cal = C.calibrate(nominal, camp.q, camp.measured, sigma=SIGMA)
        co = C.simulate(truth, other, 0.0, seed=seed, frame=camp.frame, reflector=camp.reflector)
        out.append((seed, truth, camp, cal, co))
    return out


def test_recovers_simulated_builds(campaigns):
    """Prediction on other poses within 1.5x the floor the noise allows (pooled over the campaigns).

    The floor is an expectation: one campaign's error scatters about it (over noise draws on one
    build the rms error is 1.02x the floor, and 2 in 25 single campaigns exceed 1.5x; see
    docs/calibration.md), so the bound is checked on the campaigns pooled, and each one within 2.5x.
    """
    errors, floors = [], []
    for seed, _, camp, cal, co in campaigns:
        assert 1.0 <= camp.frame.distance <= 2.0
        assert cal.identifiability.count == 22
        predicted = _rms(cal.predict(co.q) - co.exact)
        uncalibrated = _rms(cal.predict_uncalibrated(co.q) - co.exact)
        floor = cal.floor(co.q)
        assert predicted <= 2.5 * floor, f"seed {seed}: {predicted:.3g} m against the floor {floor:.3g} m"
        assert uncalibrated > 10 * predicted
        errors.append(predicted)
        floors.append(floor)
    pooled, floor = math.sqrt(np.mean(np.square(errors))), math.sqrt(np.mean(np.square(floors)))
    assert pooled <= CALIB_FLOOR_RATIO * floor, f"{pooled:.3g} m > 1.5 x floor {floor:.3g} m"


def test_fit_finds_the_noise_tracker_and_reflector(campaigns):
    for seed, _, camp, cal, _ in campaigns:
        # the residual is the noise, and the noise estimated from it is the one simulated
        assert 0.8 * SIGMA < cal.after.sigma_hat < 1.2 * SIGMA, seed
        np.testing.assert_allclose(cal.predict(camp.q) - camp.measured, cal.after.residual, rtol=0, atol=1e-10)
        # the tracker and reflector the fit found are the true ones up to the unidentified build
        # errors they absorb: a shift of the platform's anchors moves its origin under the
        # reflector (tenths of a mm), a tilt of the sliders turns the base under the tracker
        # (mrad, so mm at 1-2 m)
        assert np.abs(cal.reflector - camp.reflector).max() < 2e-3, seed
        assert np.abs(cal.frame.translation - camp.frame.translation).max() < 1e-2, seed
        assert np.abs(cal.frame.rotation - camp.frame.rotation).max() < 1e-2, seed


def test_compensation(nominal, campaigns, other):
    _, truth, camp, cal, _ = campaigns[0]
    targets = C.simulate(truth, other, 0.0, frame=camp.frame, reflector=camp.reflector).exact
    q = cal.compensate(targets)
    reached = C.readings_to_points(truth, q, frame=camp.frame, reflector=camp.reflector)
    compensated = _rms(reached - targets)
    # what the nominal geometry (with its own tracker frame and reflector) would command instead
    naive = cal.compensate_uncalibrated(targets)
    uncompensated = _rms(C.readings_to_points(truth, naive, frame=camp.frame, reflector=camp.reflector) - targets)
    assert compensated <= 2.5 * cal.floor(q)
    assert uncompensated > 10 * compensated
    # the solve itself is exact: the calibrated model puts its reflector on the targets
    assert np.abs(cal.predict(q) - targets).max() < CALIB_COMPENSATION_EXACT


def test_compensation_is_exact_on_a_noise_free_campaign(nominal, plan, other):
    truth, camp = _campaign(nominal, plan, 2, sigma=0.0)
    cal = C.calibrate(nominal, camp.q, camp.measured, sigma=SIGMA)
    targets = C.simulate(truth, other[:30], 0.0, frame=camp.frame, reflector=camp.reflector).exact
    reached = C.readings_to_points(truth, cal.compensate(targets), frame=camp.frame, reflector=camp.reflector)
    assert np.abs(reached - targets).max() < CALIB_EXACT


def test_bad_start(nominal, plan):
    """A wrong reflector guess and a tracker turned upside down, 2 m away, still converge."""
    truth = nominal.perturbed(*BUILD, seed=7)
    frame = C.TrackerFrame(np.diag([1.0, -1.0, -1.0]), np.array([-1.5, 1.2, 0.4]))
    camp = C.simulate(truth, plan.eta, SIGMA, seed=7, frame=frame, reflector=(-0.05, 0.06, 0.08))
    bad = C.calibrate(nominal, camp.q, camp.measured, reflector=(0.08, -0.08, -0.02))
    good = C.calibrate(nominal, camp.q, camp.measured, reflector=camp.reflector)
    assert bad.after.rms_per_axis < 1.2 * SIGMA
    # the same optimum from both starts: the same predictions, the same build errors
    assert np.abs(bad.predict(camp.q[:20]) - good.predict(camp.q[:20])).max() < CALIB_EXACT
    np.testing.assert_allclose(bad.after.x, good.after.x, rtol=0, atol=1e-8)


# --- the plan ----------------------------------------------------------------------------------------
def test_plan_beats_random_poses(nominal, plan, other):
    assert plan.eta.shape == (100, 3)
    rep = Robot(nominal).check(plan.eta)
    assert rep.reachable.all()
    assert (rep.actuator_condition < 0.2 * nominal.limits.actuator_condition).all()
    assert plan.o1 > 1.2 * plan.random_o1
    assert plan.sigma_min > plan.random_sigma_min
    # and it pays: the same build measured at random poses predicts worse (a higher floor)
    truth = nominal.perturbed(*BUILD, seed=1)
    random_eta = C.candidate_poses(nominal, 100, seed=123)
    floors = []
    for eta in (plan.eta, random_eta):
        camp = C.simulate(truth, eta, SIGMA, seed=1)
        floors.append(C.calibrate(nominal, camp.q, camp.measured).floor(C.simulate(truth, other, 0.0).q))
    assert floors[0] < floors[1]


def test_robot_wrappers(nominal, campaigns):
    robot = Robot(nominal)
    small = robot.calibration_poses(30, seed=0, candidates=300)
    assert small.eta.shape == (30, 3)
    _, _, camp, b, _ = campaigns[0]
    a = robot.calibrate(camp.q, camp.measured, sigma=SIGMA)
    np.testing.assert_array_equal(a.after.x, b.after.x)
    text = a.report()
    assert "| after: calibrated |" in text and "encoder_offset[0]" in text
    fig = a.figure()
    assert len(fig.axes) == 2


def test_calibrated_parameters_run_everywhere(campaigns, plan):
    """The calibrated set in both solvers (which agree on it), the planner, the controllers' Pinocchio plant."""
    params = campaigns[0][3].params
    assert not params.geometry.errors.is_ideal
    robot = Robot(params)
    eta = plan.eta[:4]
    rates = np.full_like(eta, 0.05)
    tau_s = robot.inverse_dynamics(eta, rates, rates, solver="screw", backend="numpy")
    tau_p = robot.inverse_dynamics(eta, rates, rates, solver="pinocchio")
    np.testing.assert_allclose(tau_s, tau_p, rtol=0, atol=SOLVER_AGREEMENT)
    ideal = Robot(Parameters.paper()).inverse_dynamics(eta, rates, rates, solver="screw", backend="numpy")
    assert np.abs(tau_s - ideal).max() > 1e3 * SOLVER_AGREEMENT  # the build errors are in the forces
    timed = robot.time_optimal([[0.0, 0.0, 0.2], [0.01, 0.01, 0.21]], grid=100)
    assert np.isfinite(timed.duration) and timed.duration > 0
    from pru_upr.trajectory import Trajectory, paper_helix

    ref = paper_helix(samples=61, H=params.geometry.H)
    short = Trajectory(ref.t[:11], ref.eta[:11], ref.eta_dot[:11], ref.eta_ddot[:11])
    result = robot.track(short, "computed-torque", rate=1000.0, solver="pinocchio", model=Parameters.paper())
    assert np.isfinite(result.tool_error).all() and result.tool_error.max() < 5e-3
