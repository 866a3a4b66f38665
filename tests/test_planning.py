"""Time-optimal motion along a path (pru_upr.planning, issue 13): limits, optimality, bad input."""

import numpy as np
import pytest

import pru_upr
from pru_upr import planning as P
from pru_upr.drives import motor_torque
from pru_upr.errors import ConvergenceError, InputError, SingularityError, WorkspaceError
from tolerances import (
    PLAN_ABC_EXACT,
    PLAN_BINDING,
    PLAN_OVERSHOOT,
    PLAN_RESAMPLE,
    PLAN_ROWS_EXACT,
    PLAN_SIMULATED_TOOL,
    PLAN_TRACKED_FULL,
    PLAN_TRACKED_RESERVE,
)

GRID = 300  # planning grid of the tests (the dense check has 10x more intervals)


def random_paths(robot, rng, count, points=5):
    """Seeded random tool paths whose fitted spline stays in the workspace."""
    paths = []
    while len(paths) < count:
        wp = np.column_stack(
            [rng.uniform(-0.03, 0.03, points), rng.uniform(-0.04, 0.04, points), rng.uniform(0.13, 0.2, points)]
        )
        try:
            P.fit_path(robot.mechanism, wp)
        except (WorkspaceError, SingularityError):
            continue
        paths.append(wp)
    return paths


@pytest.fixture(scope="module")
def helix_plan(robot):
    return robot.time_optimal(P.paper_waypoints(robot.mechanism), grid=1000)


@pytest.fixture(scope="module")
def random_plans(robot):
    """Four seeded random paths in the workspace that the drives can hold at rest, planned."""
    rng = np.random.default_rng(13)
    plans = []
    while len(plans) < 4:
        (wp,) = random_paths(robot, rng, 1)
        try:
            plans.append((wp, robot.time_optimal(wp, grid=GRID)))
        except ConvergenceError as exc:
            assert "cannot hold the path even at rest" in str(exc)
    return plans


def test_plan_is_a_trajectory_at_rest_at_both_ends(helix_plan, tmp_path):
    r = helix_plan
    assert isinstance(r, pru_upr.Trajectory) and isinstance(r, pru_upr.TimeOptimal)
    assert np.all(r.eta_dot[[0, -1]] == 0.0) and r.s_dot[0] == 0.0 and r.s_dot[-1] == 0.0
    assert np.all(np.diff(r.t) > 0) and r.duration == pytest.approx(r.t[-1])
    assert len(r) == (1000 - 1) * P.CHECK_FACTOR + 1
    path = tmp_path / "plan.csv"
    r.to_csv(path)
    back = pru_upr.Trajectory.from_csv(path)
    assert np.array_equal(back.t, r.t) and np.array_equal(back.eta_ddot, r.eta_ddot)


def test_plan_follows_the_helix_geometry(robot, helix_plan):
    """The fitted path through 121 helix points is the helix: tool points on x^2 + y^2 = r^2."""
    tool = robot.tool_point(helix_plan.eta)
    radius = np.hypot(tool[:, 0], tool[:, 1])
    assert np.abs(radius - 0.015).max() < 1e-9
    assert np.abs(tool - helix_plan.tool).max() < 1e-12


def test_helix_limits_and_speed_up(robot, helix_plan):
    r = helix_plan
    worst = r.max_use
    assert max(worst.values()) <= 1.0 + PLAN_OVERSHOOT, worst
    assert max(worst.values()) >= PLAN_BINDING  # some limit binds: not just a slow feasible plan
    uni = P.uniform_time_scaling(robot.mechanism, pru_upr.paper_helix())
    assert max(uni.max_use.values()) <= 1.0 + 1e-9 and max(uni.max_use.values()) >= 1.0 - 1e-6
    assert r.duration < uni.duration < 0.6, (r.duration, uni.duration)
    # issue 11's sizing report finds the same uniform speed-up (it also checks the RMS torque,
    # which binds later on the helix)
    sizing = robot.size_drives(pru_upr.paper_helix())
    assert sizing.limiting == ("peak speed", 2)
    assert uni.factor == pytest.approx(sizing.speed_up, rel=1e-9)


def test_random_paths_respect_every_limit_on_the_dense_check(random_plans):
    for wp, r in random_plans:
        worst = r.max_use
        assert max(worst.values()) <= 1.0 + PLAN_OVERSHOOT, (wp, worst)
        assert max(worst.values()) >= PLAN_BINDING, (wp, worst)


def test_random_paths_checked_again_with_pinocchio(robot, random_plans):
    """The dense check repeated with the other solver: same uses (the solvers agree to ~1e-12 N)."""
    wp, r = random_plans[0]
    use, T, _ = P.limit_use(robot.mechanism, r.trajectory(), r.limits, solver="pinocchio")
    for name, u in use.items():
        assert u.max() <= 1.0 + PLAN_OVERSHOOT, (wp, name, u.max())
    assert np.abs(T - r.motor_torque).max() < 1e-9


def test_random_paths_beat_the_best_uniform_time_scaling(robot, random_plans):
    for wp, r in random_plans:
        base = r.path.rest_to_rest(1.0)
        uni = P.uniform_time_scaling(robot.mechanism, base)
        assert r.duration < uni.duration, (wp, r.duration, uni.duration)


def test_force_coefficients_are_exact(robot, rng):
    """a s_ddot + b s_dot^2 + c equals the inverse dynamics (the other solver) at any rate and acceleration."""
    path = P.fit_path(robot.mechanism, P.paper_waypoints(robot.mechanism))
    p = path.evaluate(rng.uniform(0, path.length, 40))
    a, b, c = P.rows.dynamics_coefficients(robot.mechanism, p, "auto")
    sd, sdd = rng.uniform(0.0, 2.0, 40), rng.uniform(-50.0, 50.0, 40)
    tau = robot.inverse_dynamics(
        p.eta, p.eta_s * sd[:, None], p.eta_s * sdd[:, None] + p.eta_ss * (sd**2)[:, None], solver="pinocchio"
    )
    pred = a * sdd[:, None] + b * (sd**2)[:, None] + c
    assert np.abs(pred - tau).max() <= PLAN_ABC_EXACT * np.abs(tau).max()


def test_rows_bound_the_motor_torque(robot, rng):
    """At random (s_ddot, s_dot^2) the rows never under-estimate |T| / peak, and the largest row equals it
    except where the load pushes along the motion while the armature brakes (the conservative corner)."""
    drives = tuple(
        pru_upr.Drive(**{**dd.to_dict(), "coulomb": 3.0, "back_efficiency": 0.7}, name=dd.name)
        for dd in robot.params.drives
    )
    import dataclasses

    rob = pru_upr.Robot(dataclasses.replace(robot.params, drives=drives))
    d = rob.drive_arrays
    path = P.fit_path(rob.mechanism, P.paper_waypoints(rob.mechanism))
    p = path.evaluate(np.linspace(0.1, 0.9, 30) * path.length)
    lim = P.PlanLimits.of(d)
    abc = P.rows.dynamics_coefficients(rob.mechanism, p, "auto")
    rows = P.rows.build_rows(rob.mechanism, p, lim, abc, np.ones((30, 6)), np.zeros(30))
    _, q1, q2 = rob.actuator_motion(p.eta, p.eta_s, p.eta_ss)
    checked = 0
    for _ in range(20):
        u, x = rng.uniform(-40, 40), rng.uniform(0.0, 0.3)
        tau = abc[0] * u + abc[1] * x + abc[2]
        T = motor_torque(d, tau, q1 * np.sqrt(x), q1 * u + q2 * x)
        vals = rows.alpha * u + rows.beta * x + rows.gamma  # (30, 18): 6 rows per drive
        for i in range(3):
            mine = vals[:, rows.group == i].max(axis=1)
            true = np.abs(T[:, i]) / lim.peak_torque[i]
            assert np.all(mine >= true - PLAN_ROWS_EXACT)
            # exact unless the load pushes along the motion while the armature brakes (F sigma > 0 > A sigma)
            sigma = np.sign(q1[:, i])
            F = tau[:, i] + d.coulomb[i] * sigma
            A = d.inertia[i] * d.ratio[i] * (q1[:, i] * u + q2[:, i] * x)
            exact = (F * sigma <= 0) | (A * sigma >= 0)
            exact[[0, -1]] = False  # treated as the path's ends, where the at-rest rows also hold
            checked += int(exact.sum())
            assert np.abs(mine[exact] - true[exact]).max(initial=0.0) <= PLAN_ROWS_EXACT
    assert checked > 20 * 3 * 28 // 2  # most draws are on the exact side


def test_drives_with_friction_and_lower_back_efficiency(robot):
    """Coulomb friction, viscous friction (through its tangent bound) and e_b != e: still within 0.5 %."""
    import dataclasses

    drives = tuple(
        pru_upr.Drive(**{**d.to_dict(), "coulomb": 20.0, "viscous": 400.0, "back_efficiency": 0.8}, name=d.name)
        for d in robot.params.drives
    )
    rob = pru_upr.Robot(dataclasses.replace(robot.params, drives=drives))
    r = rob.time_optimal(P.paper_waypoints(rob.mechanism), grid=GRID)
    worst = r.max_use
    assert max(worst.values()) <= 1.0 + PLAN_OVERSHOOT and max(worst.values()) >= PLAN_BINDING, worst
    plain = robot.time_optimal(P.paper_waypoints(robot.mechanism), grid=GRID)
    assert r.duration > plain.duration  # friction costs time
    expected = motor_torque(rob.drive_arrays, rob.inverse_dynamics(r.eta, r.eta_dot, r.eta_ddot, solver="screw"),
                            *rob.actuator_motion(r.eta, r.eta_dot, r.eta_ddot)[1:])
    assert np.abs(expected - r.motor_torque).max() < 1e-12
    # the same torques from the force the motor side supplies, inverse_dynamics(..., drives=True)
    d = rob.drive_arrays
    _, qd, qdd = rob.actuator_motion(r.eta, r.eta_dot, r.eta_ddot)
    total = rob.inverse_dynamics(r.eta, r.eta_dot, r.eta_ddot, solver="screw", drives=True) - d.armature * qdd
    gain = np.where(total * qd >= 0, 1 / (d.efficiency * d.ratio), d.back_efficiency / d.ratio)
    assert np.abs(gain * total + d.armature / d.ratio * qdd - r.motor_torque).max() < 1e-9


def test_tool_speed_and_acceleration_limits(robot):
    wp = P.paper_waypoints(robot.mechanism, samples=31)
    r = robot.time_optimal(wp, tool_speed=0.05, tool_acceleration=2.0, grid=GRID)
    assert r.max_use["tool_speed"] <= 1.0 + PLAN_OVERSHOOT and r.max_use["tool_speed"] >= PLAN_BINDING
    assert r.max_use["tool_acceleration"] <= 1.0 + PLAN_OVERSHOOT and r.max_use["tool_acceleration"] >= PLAN_BINDING
    speed = np.linalg.norm(np.gradient(r.tool, r.t, axis=0), axis=1)
    assert speed.max() <= 0.05 * (1 + 2 * PLAN_OVERSHOOT)  # the tool itself, by differences
    fast = robot.time_optimal(wp, grid=GRID)
    assert r.duration > fast.duration  # the feed slows it


def test_a_coarse_grid_is_tightened_until_the_check_passes(robot):
    """On 12 grid points one solve crosses a limit by about 0.3 % between grid points: within the
    default 0.5 %, but a 0.01 % tolerance forces the tightening rounds."""
    wp = P.paper_waypoints(robot.mechanism)
    once = robot.time_optimal(wp, grid=12)
    assert once.rounds == 1 and 1.0 + 1e-4 < max(once.max_use.values()) <= 1.0 + PLAN_OVERSHOOT
    tight = robot.time_optimal(wp, grid=12, tolerance=1e-4)
    assert tight.rounds > 1 and max(tight.max_use.values()) <= 1.0 + 1e-4
    assert tight.duration > once.duration
    with pytest.raises(ConvergenceError, match="still crosses"):
        robot.time_optimal(wp, grid=12, tolerance=1e-4, max_rounds=1)


def test_eta_waypoints(robot):
    eta = robot.tool_to_eta(P.paper_waypoints(robot.mechanism, samples=41))
    r = robot.time_optimal(eta, kind="eta", grid=GRID)
    assert max(r.max_use.values()) <= 1.0 + PLAN_OVERSHOOT
    assert np.abs(robot.tool_point(r.eta) - r.tool).max() < 1e-12


def test_eta_waypoints_of_a_tool_circle(robot):
    """A path parameter in eta's chord length (mostly radians, s_dot^2 up to ~100) made toppra's seidel
    return NaN in its backward pass; each solve now runs in a rescaled parameter."""
    th = np.linspace(0, 2 * np.pi, 61)
    circle = np.column_stack([0.015 * np.cos(th), 0.015 * np.sin(th), np.full(61, 0.17)])
    r = robot.time_optimal(robot.tool_to_eta(circle), kind="eta", grid=201)
    assert max(r.max_use.values()) <= 1.0 + PLAN_OVERSHOOT and max(r.max_use.values()) >= PLAN_BINDING
    assert np.abs(np.hypot(r.tool[:, 0], r.tool[:, 1]) - 0.015).max() < 1e-5  # the eta spline is near the circle


def test_resample_is_the_plan(helix_plan):
    r = helix_plan
    again = r.resample(r.t)
    for name in ("eta", "eta_dot", "eta_ddot"):
        assert np.abs(getattr(again, name) - getattr(r, name)).max() <= PLAN_RESAMPLE, name
    with pytest.raises(InputError):
        r.resample([r.duration + 1.0])


def test_limit_curves_and_binding(helix_plan):
    r = helix_plan
    assert set(r.limit_curves) == {"torque", "speed"}
    on_grid = np.interp(r.grid, r.s, r.s_dot)
    for curve in r.limit_curves.values():
        assert np.all(on_grid <= curve * (1 + PLAN_OVERSHOOT) + 1e-12)
    b = r.binding()
    assert b.shape == r.t.shape and set(b) <= set(r.use)
    from pru_upr.plots import plan_figure

    fig = plan_figure(r)
    assert len(fig.axes) == 2 and len(fig.axes[0].lines) == 3


def test_simulated_forces_reproduce_the_plan(robot, cl, helix_plan):
    """Feed-forward over the first 40 ms (full-torque acceleration): the planned forces move the
    simulated closed chain along the plan (computed-torque tracking is issue 12's)."""
    r = helix_plan

    def tau(t):
        st = r.resample([min(t, r.duration)])
        return cl.inverse_dynamics(st.eta[0], st.eta_dot[0], st.eta_ddot[0]).tau

    sim = cl.simulate(r.eta[0], np.zeros(3), duration=0.04, dt=2e-4, tau=tau)
    assert sim.stop_reason == ""
    ref = r.resample(sim.t)
    err = np.linalg.norm(sim.tool - robot.tool_point(ref.eta), axis=1)
    assert err.max() <= PLAN_SIMULATED_TOOL, err.max()
    assert np.linalg.norm(robot.tool_point(ref.eta[-1]) - robot.tool_point(ref.eta[0])) > 1e-3  # it moved


# --- bad input ----------------------------------------------------------------------------------
def test_bad_waypoints(robot):
    with pytest.raises(InputError, match="at least two"):
        robot.time_optimal([[0.0, 0.0, 0.15]])
    with pytest.raises(InputError, match="shape"):
        robot.time_optimal(np.zeros((4, 2)))
    with pytest.raises(InputError, match=r"waypoints\[1, 2\] is nan"):
        robot.time_optimal([[0.0, 0.0, 0.15], [0.0, 0.01, np.nan], [0.0, 0.02, 0.15]])
    with pytest.raises(InputError, match="waypoints 1 and 2 repeat"):
        robot.time_optimal([[0.0, 0.0, 0.15], [0.0, 0.01, 0.15], [0.0, 0.01, 0.15], [0.0, 0.02, 0.15]])
    with pytest.raises(InputError, match="kind"):
        robot.time_optimal([[0.0, 0.0, 0.15], [0.0, 0.01, 0.15]], kind="q")


def test_out_of_reach_waypoint_is_named(robot):
    with pytest.raises(WorkspaceError, match="waypoint 2") as exc:
        robot.time_optimal([[0.0, 0.0, 0.15], [0.0, 0.01, 0.15], [0.06, 0.02, 0.15]])
    assert exc.value.index == 2


def test_path_leaving_the_workspace_between_waypoints(robot):
    """Every waypoint is reachable; the spline between two of them is not (|x'| >= H there)."""
    wp = [[0.0, 0.0, 0.15], [0.047, 0.0, 0.16], [0.047, 0.0, 0.20]]
    for w in wp:
        robot.tool_to_eta(w)
    with pytest.raises(WorkspaceError, match="between waypoints 1 and 2"):
        robot.time_optimal(wp)


def test_path_through_a_singularity(robot):
    """det J_d changes sign near beta = 0.72 rad at z = 0.13 m (J_d loses rank inside the workspace)."""
    eta = [[0.13, 0.0, 0.60], [0.13, 0.0, 0.80]]
    assert robot.check(eta).reachable.all()
    with pytest.raises(SingularityError, match="singularity"):
        robot.time_optimal(eta, kind="eta")


def test_bad_limits(robot):
    wp = P.paper_waypoints(robot.mechanism, samples=11)
    for kwargs in (
        {"peak_torque": 0.0},
        {"peak_torque": [1.0, -1.0, 1.0]},
        {"peak_torque": "high"},
        {"max_speed": [1.0, 2.0]},
        {"max_speed": np.inf},
        {"tool_speed": 0.0},
        {"tool_acceleration": -2.0},
        {"grid": 3},
        {"solver": "simplex"},
        {"tolerance": 0.0},
    ):
        with pytest.raises(InputError):
            robot.time_optimal(wp, **kwargs)


def test_drives_that_cannot_hold_the_path_at_rest(robot):
    wp = P.paper_waypoints(robot.mechanism, samples=11)
    with pytest.raises(ConvergenceError, match=r"cannot hold the path even at rest: drive \d needs"):
        robot.time_optimal(wp, peak_torque=0.05)


def test_cli_plan_writes_a_loadable_trajectory(tmp_path, robot):
    from pru_upr.cli import main

    wp = P.paper_waypoints(robot.mechanism, samples=21)
    src = tmp_path / "tool.csv"
    src.write_text("x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in wp) + "\n")
    out = tmp_path / "plan"
    assert main(["plan", "--path", str(src), "--feed", "0.2", "--grid", "200", "--out", str(out)]) == 0
    traj = pru_upr.Trajectory.from_csv(out / "plan.csv")
    assert traj.eta_dot[0].tolist() == [0.0, 0.0, 0.0]
    assert (out / "plan.png").stat().st_size > 10_000
    # loadable by the other commands
    assert main(["inverse-dynamics", "--input", str(out / "plan.csv"), "--solver", "screw"]) == 0
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0,0.15\n0,0.01\n")
    assert main(["plan", "--path", str(bad), "--out", str(out)]) == 2


def test_cli_plan_paper_compares_with_the_paper_and_uniform_scaling(tmp_path, capsys):
    from pru_upr.cli import main

    assert main(["plan", "--path", "paper", "--grid", "150", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "eq. 48 helix: paper 0.6 s; best uniform time scaling 0.2204 s" in out
    assert "binding: speed_q3" in out and "torque_q3" in out
    assert pru_upr.Trajectory.from_csv(tmp_path / "plan.csv").duration < 0.2204


def test_computed_torque_tracks_the_time_optimal_helix(robot):
    """Computed torque at 1 kHz follows a time-optimal plan; a torque reserve is what feedback needs.

    At the drives' full limits the plan leaves the controller no torque to correct with, so the
    motors saturate (measured 2.4e-4 m); planned at 90 % of the peak torque the error falls
    tenfold (2.8e-5 m). PD alone is several times worse in both cases.
    """
    peak = np.array([d.peak_torque for d in robot.params.drives])
    errors = []
    for share, bound in ((1.0, PLAN_TRACKED_FULL), (0.9, PLAN_TRACKED_RESERVE)):
        plan = robot.time_optimal(P.paper_waypoints(robot.mechanism), peak_torque=share * peak, grid=GRID)
        ct = robot.track(plan, "computed-torque", rate=1000.0)
        assert ct.stop_reason == "" and ct.t[-1] >= plan.duration - 1e-3
        assert ct.summary.max_tool_error < bound, (share, ct.summary.max_tool_error)
        pd = robot.track(plan, "pd", rate=1000.0)
        assert pd.summary.max_tool_error > 3 * ct.summary.max_tool_error
        errors.append(ct.summary.max_tool_error)
    assert errors[1] < errors[0] / 5  # the reserve is what buys the precision
