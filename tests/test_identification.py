"""Dynamic parameter identification (issue 14): regressors, base parameters, estimation."""

import dataclasses

import numpy as np
import pytest

import pru_upr
from no_pinocchio import run_without_pinocchio
from pru_upr.drives import prototype_drive
from pru_upr.errors import ParameterError
from pru_upr.identification import layout as L
from pru_upr.identification.base import base_parameters, find_base, random_states
from pru_upr.identification.regressor import regressor
from pru_upr.parameters import BODY_NAMES, BodyInertia
from tolerances import IDENT_REGRESSOR_AGREEMENT, IDENT_REGRESSOR_FORCES, IDENT_ROUND_TRIP


def _with_friction(params: pru_upr.Parameters) -> pru_upr.Parameters:
    drives = tuple(
        dataclasses.replace(d, coulomb=c, viscous=v, coupling_inertia=1e-6 * (i + 1))
        for i, (d, c, v) in enumerate(zip(params.drives, (12.0, 8.0, 15.0), (150.0, 90.0, 200.0), strict=True))
    )
    return dataclasses.replace(params, drives=drives)


def _unlike_table_1(params: pru_upr.Parameters) -> pru_upr.Parameters:
    """Every body with mass and inertia, com off the axes (the regressor must not rely on zeros)."""
    rng = np.random.default_rng(7)
    bodies = {}
    for name, b in params.bodies.items():
        m = b.mass if b.mass > 0 else 0.8
        s = rng.uniform(1e-4, 3e-3, size=3)  # second moments: any s >= 0 is a rigid body
        moments = (s[1] + s[2], s[0] + s[2], s[0] + s[1])
        com = np.asarray(b.com) + rng.uniform(-0.02, 0.02, size=3)
        bodies[name] = BodyInertia(mass=1.3 * m, com=tuple(com), moments=moments, name=name)
    return dataclasses.replace(params, bodies=pru_upr.parameters.Bodies(**bodies))


@pytest.fixture(scope="module")
def states(params):
    return random_states(params, 40, seed=3)


def test_layout_names_and_units():
    assert L.N_PARAMETERS == 79 == len(L.PARAMETER_NAMES) == len(L.PARAMETER_UNITS)
    assert L.PARAMETER_NAMES[:10] == tuple(f"slider_1.{p}" for p in L.BODY_PARAMETERS)
    assert L.PARAMETER_NAMES[60:70] == tuple(f"platform.{p}" for p in L.BODY_PARAMETERS)
    assert L.PARAMETER_NAMES[70:73] == ("drive_1.armature", "drive_1.viscous", "drive_1.coulomb")
    assert L.body_slice("platform") == slice(60, 70)


def test_body_vector_matches_pinocchio(params):
    pin = pytest.importorskip("pinocchio")
    for _, b in _unlike_table_1(params).bodies.items():
        inertia = pin.Inertia(b.mass, np.asarray(b.com), np.diag(b.moments))
        assert np.allclose(L.body_vector(b), inertia.toDynamicParameters(), atol=1e-15, rtol=0)


def test_parameters_round_trip(params):
    p = _with_friction(_unlike_table_1(params))
    pi = L.parameter_vector(p)
    back = L.parameters_from_vector(pi, p)
    assert np.abs(L.parameter_vector(back) - pi).max() < IDENT_ROUND_TRIP
    for name in BODY_NAMES:
        a, b = getattr(p.bodies, name), getattr(back.bodies, name)
        assert a.mass == pytest.approx(b.mass, abs=IDENT_ROUND_TRIP)
        assert np.allclose(a.com, b.com, atol=IDENT_ROUND_TRIP, rtol=0)
        assert np.allclose(a.moments, b.moments, atol=IDENT_ROUND_TRIP, rtol=0)
    for d0, d1 in zip(p.drives, back.drives, strict=True):
        assert (d1.armature, d1.viscous, d1.coulomb) == pytest.approx((d0.armature, d0.viscous, d0.coulomb), rel=1e-12)


def test_products_of_inertia_are_refused_or_dropped():
    pi10 = L.body_vector(BodyInertia(mass=2.0, com=(0.01, 0.0, 0.02), moments=(0.01, 0.012, 0.015)))
    pi10[5] += 1e-3  # Ixy about the origin, hence about the centroid too
    with pytest.raises(ParameterError, match="products of inertia"):
        L.body_from_vector(pi10, "platform")
    b = L.body_from_vector(pi10, "platform", products="drop")
    assert b.moments == pytest.approx((0.01, 0.012, 0.015), rel=1e-12)


def test_pseudo_inertia_and_frame_change():
    rng = np.random.default_rng(1)
    b = BodyInertia(mass=3.0, com=(0.02, -0.01, 0.05), moments=(0.02, 0.03, 0.04))
    pi10 = L.body_vector(b)
    J = L.pseudo_inertia(pi10)
    assert np.linalg.eigvalsh(J).min() > 0
    assert np.allclose(L.vector_from_pseudo_inertia(J), pi10, atol=1e-15)
    # a frame change moves the centroid like a point and keeps the mass
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    t = rng.normal(size=3)
    moved = L.transform_matrix(Q, t) @ pi10
    assert moved[0] == pytest.approx(3.0)
    assert np.allclose(moved[1:4] / moved[0], Q @ np.asarray(b.com) + t, atol=1e-14)
    _, _, I_c = L.centroidal(moved)
    assert np.allclose(I_c, Q @ np.diag(b.moments) @ Q.T, atol=1e-14)


@pytest.mark.parametrize("friction", [False, True])
def test_regressor_reproduces_inverse_dynamics(params, states, friction):
    p = _unlike_table_1(params)
    p = _with_friction(p) if friction else p
    robot = pru_upr.Robot(p)
    eta, ed, edd = states
    Y = regressor(p, eta, ed, edd)
    assert Y.shape == (40, 3, 79)
    tau = robot.inverse_dynamics(eta, ed, edd, drives=True)
    assert np.abs(Y @ L.parameter_vector(p) - tau).max() < IDENT_REGRESSOR_FORCES
    # the paper set too (piston_3 massless), and one pose without the batch axis
    Yp = regressor(params, eta, ed, edd)
    paper = pru_upr.Robot(params).inverse_dynamics(eta, ed, edd, drives=True)
    assert np.abs(Yp @ L.parameter_vector(params) - paper).max() < IDENT_REGRESSOR_FORCES
    assert np.array_equal(regressor(params, eta[5], ed[5], edd[5]), Yp[5])


def test_regressor_drive_columns_are_the_drive_model(params, states):
    p = _with_friction(params)
    eta, ed, edd = states
    Y = regressor(p, eta, ed, edd)
    pi = L.parameter_vector(p)
    pi[:70] = 0.0
    _, qd, qdd = pru_upr.Robot(p).actuator_motion(eta, ed, edd)
    assert np.allclose(Y @ pi, pru_upr.drives.drive_force(pru_upr.Robot(p).drive_arrays, qd, qdd), atol=1e-12)


def test_screw_and_pinocchio_regressors_agree(params, states, cl):
    from pru_upr.pinocchio.regressor import pinocchio_regressor

    eta, ed, edd = states
    Ys = regressor(params, eta, ed, edd)
    Yp = pinocchio_regressor(cl, eta, ed, edd)
    scale = np.abs(Ys).max(axis=(0, 1))
    live = scale > 1e-12 * scale.max()
    assert live.sum() >= 40  # most columns are not structurally zero
    rel = np.abs(Ys - Yp).max(axis=(0, 1))[live] / scale[live]
    assert rel.max() < IDENT_REGRESSOR_AGREEMENT
    assert np.abs(Yp[:, :, ~live]).max() < 1e-12 * scale.max()
    tau = pru_upr.Robot(params).inverse_dynamics(eta, ed, edd, drives=True, solver="pinocchio")
    assert np.abs(Yp @ L.parameter_vector(params) - tau).max() < IDENT_REGRESSOR_FORCES


def test_urdf_frames_are_the_body_frames(params, states, cl):
    """The Pinocchio tree's body frames (and the platform's placement on its joint) are those of the layout."""
    import pinocchio as pin

    from pru_upr.screw import body_poses

    eta = states[0][:5]
    R, c = body_poses(params, eta)
    com = np.array([b.com for _, b in params.bodies.items()])
    origin = c - np.einsum("nbij,bj->nbi", R, com)
    m, d = cl.model, cl.model.createData()
    for k in range(eta.shape[0]):
        pin.framesForwardKinematics(m, d, cl.tree_configuration(eta[k]))
        for b, name in enumerate(BODY_NAMES):
            M = d.oMf[m.getFrameId(name)]
            assert np.allclose(M.rotation, R[k, b], atol=1e-12), name
            assert np.allclose(M.translation, origin[k, b], atol=1e-12), name


def test_base_parameters(params):
    base = base_parameters(params, efficiency=False)
    assert base.count == 33
    assert base.residual < 1e-12
    # the structure is a property of the robot, not of the draw
    assert base_parameters(params, seed=5, efficiency=False).independent == base.independent
    # efficiency < 1 scales every column but the armature's: it separates limbs 1 and 2's armature
    with_eff = base_parameters(params)
    assert with_eff.count == 35
    # beta = E pi reproduces the forces through the independent columns alone
    p = _with_friction(_unlike_table_1(params))
    eta, ed, edd = random_states(params, 20, seed=11)
    Y = regressor(p, eta, ed, edd)
    pi = L.parameter_vector(p)
    assert np.abs(base.base_regressor(Y) @ base.base_vector(pi) - Y @ pi).max() < 1e-9
    # never-excited parameters show in no base parameter: slider inertias, link Iyy, the fixed-origin
    # cylinder_3 mass (its weight acts through its first moments only)
    absent = {"slider_1.Ixx", "slider_2.Izz", "link_1.Iyy", "link_2.Izz", "cylinder_3.m "}
    assert not any(a in e for a in absent for e in base.expressions)
    assert any("drive_1.armature" in e and "slider_1.m" in e for e in base.expressions)


def test_find_base_rejects_bad_input():
    with pytest.raises(pru_upr.errors.InputError, match="all zero"):
        find_base(np.zeros((10, 79)))
    with pytest.raises(pru_upr.errors.InputError, match="shape"):
        find_base(np.ones((10, 78)))


def test_drive_from_vector_keeps_the_ratio():
    d = prototype_drive()
    new = L.drive_from_vector([0.5, 100.0, 7.0], d)
    assert new.armature == pytest.approx(0.5) and new.lead == d.lead and new.efficiency == d.efficiency


# --- estimation on data the package simulates itself ------------------------------------------
from pru_upr.identification.estimate import MIN_MASS, MIN_SAMPLES  # noqa: E402
from pru_upr.identification.excitation import constraint_margins, excitation  # noqa: E402
from pru_upr.identification.synthetic import demo_truth, motor_side_forces, simulate_measurements  # noqa: E402
from tolerances import IDENT_PREDICTION  # noqa: E402

#: Force noise (N rms) of the simulated measurements; the encoder is 17-bit (38 nm on q).
NOISE = 2.0


@pytest.fixture(scope="module")
def experiment(params):
    ex = excitation(params, duration=10.0, harmonics=5, periods=10, starts=3, iterations=10, seed=0)
    truth = demo_truth(params)
    meas = simulate_measurements(truth, ex.trajectory, force_noise=NOISE, seed=1)
    ident = pru_upr.Robot(params).identify(meas.t, meas.q, meas.tau)
    return ex, truth, meas, ident


def test_excitation_is_a_feasible_rest_to_rest_motion(params, experiment):
    ex = experiment[0]
    tr = ex.trajectory
    assert isinstance(tr, pru_upr.Trajectory) and len(tr) == 10_001 and tr.duration == pytest.approx(10.0)
    for k in (0, 1000, 5000, 10_000):  # every period starts and ends at rest at the centre
        assert np.abs(tr.eta_dot[k]).max() < 1e-12 and np.abs(tr.eta_ddot[k]).max() < 1e-9
    assert constraint_margins(params, tr.eta, tr.eta_dot, tr.eta_ddot).min() >= 0
    assert ex.condition <= ex.initial_condition and ex.condition < 2000
    # exact derivatives: central differences of eta reproduce eta_dot
    fd = (tr.eta[2:] - tr.eta[:-2]) / (tr.t[2:] - tr.t[:-2])[:, None]
    assert np.abs(fd - tr.eta_dot[1:-1]).max() < 1e-3 * np.abs(tr.eta_dot).max()


def test_identification_fits_to_the_noise_level(experiment):
    _, _, _, ident = experiment
    assert ident.base.count == 35
    assert np.all(ident.residual_rms > 0.8 * NOISE) and np.all(ident.residual_rms < 1.3 * NOISE)
    assert np.all(ident.consistent_residual_rms < 1.3 * NOISE)
    assert np.all(ident.params_residual_rms < 1.3 * NOISE)
    assert np.all(np.isfinite(ident.beta_std_percent))


def test_friction_and_armature_are_found(experiment):
    _, truth, _, ident = experiment
    got = L.parameter_vector(ident.params)
    want = L.parameter_vector(truth)
    for i in range(3):
        s = L.drive_slice(i)
        assert got[s] == pytest.approx(want[s], rel=0.05), f"drive {i + 1}: {got[s]} vs {want[s]}"


@pytest.mark.parametrize("estimate", ["least_squares", "consistent", "parameters"])
def test_identified_model_predicts_other_motions(params, experiment, estimate):
    """The issue's criterion: forces of motions other than the excitation within 1 % of their peak."""
    _, truth, _, ident = experiment
    others = {
        "helix": pru_upr.paper_helix(samples=601, H=params.geometry.H),
        "quintic": pru_upr.quintic([0.13, -0.2, 0.1], [0.17, 0.25, -0.2], 1.0, samples=501),
    }
    for name, tr in others.items():
        F = motor_side_forces(truth, tr)
        P = ident.predict(tr.eta, tr.eta_dot, tr.eta_ddot, estimate)
        err = np.abs(P - F).max(axis=0) / np.abs(F).max(axis=0)
        assert err.max() < IDENT_PREDICTION, f"{name} {estimate}: {err}"
    # the nominal set itself (Table 1) does not predict them: the test can fail
    tr = others["helix"]
    F = motor_side_forces(truth, tr)
    nominal = motor_side_forces(params, tr)
    assert (np.abs(nominal - F).max(axis=0) / np.abs(F).max(axis=0)).max() > 10 * IDENT_PREDICTION


def test_consistent_estimate_is_physical_and_usable(params, experiment):
    ident = experiment[3]
    pi = ident.consistent
    for name in BODY_NAMES:
        J = L.pseudo_inertia(pi[L.body_slice(name)])
        assert np.linalg.eigvalsh(J).min() > -1e-9, name
    masses = [pi[L.body_slice(n)][0] for n in BODY_NAMES]
    assert all(m >= MIN_MASS * 0.999 for n, m in zip(BODY_NAMES, masses, strict=True) if getattr(params.bodies, n).mass)
    assert np.all(pi[70:] >= -1e-9)
    # the Parameters form drives the rest of the package: its forces are predict(..., "parameters")
    robot = pru_upr.Robot(ident.params)
    h = pru_upr.paper_helix(samples=61)
    assert np.allclose(motor_side_forces(ident.params, h), ident.predict(h.eta, h.eta_dot, h.eta_ddot, "parameters"))
    dme = robot.manipulability(h.eta[30])
    assert 0 < float(dme.omega_t) <= 1 and 0 < float(dme.omega_r) <= 1
    # and forward dynamics: the identified set's own static forces hold its platform still
    eta0 = np.array([0.15, 0.05, 0.1])
    hold = robot.inverse_dynamics(eta0, np.zeros(3), np.zeros(3))
    sim = robot.simulate(eta0, duration=0.1, tau=hold)
    assert np.abs(sim.eta[-1] - eta0).max() < 1e-6
    for _, b in ident.params.bodies.items():
        if b.mass > 0:
            m = sorted(b.moments)
            assert m[0] + m[1] >= m[2] * (1 - 1e-9)


def test_report_and_figure(experiment):
    ident = experiment[3]
    text = ident.report()
    assert "base parameters: 35" in text and "drive_1.coulomb" in text and "| q3 |" in text
    assert pru_upr.identification.SCALE_STATEMENT in text
    fig = ident.figure()
    # per axis: measured and two predictions (left), the residual beside the noise band (right)
    assert len(fig.axes) == 6 and len(fig.axes[0].lines) == 3
    res = fig.axes[1].lines[0].get_ydata()
    want = np.where(ident.used[:, 0], ident.data.tau[:, 0] - ident.predicted[:, 0], np.nan)
    assert np.allclose(res, want, equal_nan=True) and np.isnan(res).sum() == (~ident.used[:, 0]).sum() > 0
    assert "noise" in fig.axes[1].get_title() and len(fig.axes[1].patches) == 1
    # the legend covers no panel (inside one, it hid force peaks and residuals)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    assert legends and {t.get_text() for t in legends[0].get_texts()} >= {"measured", "measured - predicted"}
    for leg in legends:
        box = leg.get_window_extent()
        assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
    # the noise level beside the residual is measured from the forces alone (no model): the simulated 2 N
    assert np.all(np.abs(ident.noise - NOISE) < 0.1 * NOISE), ident.noise
    assert f"{ident.noise[2]:.4g}" in text


# --- bad input ---------------------------------------------------------------------------------
def test_too_few_samples(robot, experiment):
    meas = experiment[2]
    n = MIN_SAMPLES - 1
    with pytest.raises(pru_upr.InputError, match=f"at least {MIN_SAMPLES} samples, got {n}"):
        robot.identify(meas.t[:n], meas.q[:n], meas.tau[:n])


def test_bad_times(robot, experiment):
    meas = experiment[2]
    t = meas.t[:2000].copy()
    t[700] = t[699]
    with pytest.raises(pru_upr.InputError, match=r"t must increase: t\[700\]"):
        robot.identify(t, meas.q[:2000], meas.tau[:2000])
    t = meas.t[:2000].copy()
    t[1200:] += 0.0004
    with pytest.raises(pru_upr.InputError, match="evenly spaced"):
        robot.identify(t, meas.q[:2000], meas.tau[:2000])


def test_nan_and_shapes(robot, experiment):
    meas = experiment[2]
    q = meas.q[:2000].copy()
    q[5, 1] = np.nan
    with pytest.raises(pru_upr.InputError, match=r"q\[5, 1\] is nan"):
        robot.identify(meas.t[:2000], q, meas.tau[:2000])
    with pytest.raises(pru_upr.InputError, match=r"tau must have shape \(2000, 3\)"):
        robot.identify(meas.t[:2000], meas.q[:2000], meas.tau[:1999])


def test_unreachable_q(robot, experiment):
    meas = experiment[2]
    q = meas.q[:2000].copy()
    q[300] = (0.05, 0.05, 0.44)
    with pytest.raises(pru_upr.WorkspaceError, match="forward kinematics"):
        robot.identify(meas.t[:2000], q, meas.tau[:2000])


def test_poor_excitation_reports_rank_and_names(params, robot):
    """A vertical motion alone cannot separate the base parameters: say which, do not return noise."""
    from pru_upr.identification.excitation import FourierMotion

    x = np.zeros((3, 2, 4))
    x[0, 0] = (0.01, -0.004, 0.002, 0.0)  # z only
    tr = FourierMotion.from_vector(x.ravel(), (0.15, 0.0, 0.0), 2.0, 5).trajectory(500.0, periods=2)
    meas = simulate_measurements(demo_truth(params), tr, force_noise=NOISE, seed=2)
    with pytest.raises(pru_upr.IdentificationError) as info:
        robot.identify(meas.t, meas.q, meas.tau)
    err = info.value
    assert err.expected == 35 and 0 < err.rank < 35
    assert len(err.undetermined) == 35 - err.rank
    assert str(err.rank) in str(err) and err.undetermined[0] in str(err)


def test_csv_round_trip_and_missing_columns(tmp_path, experiment):
    from pru_upr.identification.io import read_csv, write_csv

    meas = experiment[2]
    path = tmp_path / "data.csv"
    write_csv(path, meas.t[:300], meas.q[:300], meas.tau[:300])
    t, q, tau = read_csv(path)
    assert np.array_equal(t, meas.t[:300]) and np.array_equal(q, meas.q[:300]) and np.array_equal(tau, meas.tau[:300])
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1,q2,q3,tau1,tau3\n0,0.2,0.2,0.1,1,2\n", encoding="utf-8")
    with pytest.raises(pru_upr.InputError, match=r"lacks columns \['tau2'\]"):
        read_csv(bad)
    bad.write_text("t,q1,q2,q3,tau1,tau2,tau3\n0,0.2,x,0.1,1,2,3\n", encoding="utf-8")
    with pytest.raises(pru_upr.InputError, match="line 2: column q2 is not a number"):
        read_csv(bad)


def test_cli_identify(tmp_path, experiment, capsys):
    from pru_upr.cli import main

    meas = experiment[2]
    meas.to_csv(str(tmp_path / "data.csv"))
    assert main(["identify", str(tmp_path / "data.csv"), "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out
    assert "35 base parameters" in printed and "q3: residual rms" in printed
    for f in ("report.md", "identified.toml", "forces.png", "base_parameters.csv"):
        assert (tmp_path / "out" / f).stat().st_size > 0
    loaded = pru_upr.Parameters.from_toml(tmp_path / "out" / "identified.toml")
    assert np.allclose(L.parameter_vector(loaded), L.parameter_vector(experiment[3].params), rtol=1e-12, atol=1e-15)
    (tmp_path / "bad.csv").write_text("t,q1\n0,1\n", encoding="utf-8")
    assert main(["identify", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "o2")]) == 2
    assert "lacks columns" in capsys.readouterr().err


def test_robot_regressor_both_solvers(robot, states):
    eta, ed, edd = states
    Ys = robot.regressor(eta[:5], ed[:5], edd[:5])
    Yp = robot.regressor(eta[:5], ed[:5], edd[:5], solver="pinocchio")
    assert np.abs(Ys - Yp).max() < IDENT_REGRESSOR_AGREEMENT * np.abs(Ys).max()


def test_regressor_backends_agree(params, states):
    eta, ed, edd = states
    Yc = regressor(params, eta, ed, edd, backend="compiled")
    Yn = regressor(params, eta, ed, edd, backend="numpy")
    assert np.abs(Yc - Yn).max() < 1e-12 * np.abs(Yn).max()
    with pytest.raises(pru_upr.InputError, match="backend"):
        regressor(params, eta, ed, edd, backend="fast")


def test_screw_regressor_never_imports_pinocchio():
    """The screw regressor, the base parameters and the estimation run where Pinocchio cannot be imported."""
    res = run_without_pinocchio(
        """
        import numpy as np
        import pru_upr
        from pru_upr.identification import base_parameters, parameter_vector, random_states, regressor

        p = pru_upr.Parameters.paper()
        eta, ed, edd = random_states(p, 20, seed=4)
        for backend in ("numpy", "compiled"):
            Y = regressor(p, eta, ed, edd, backend=backend)
            tau = pru_upr.Robot(p).inverse_dynamics(eta, ed, edd, solver="screw", drives=True)
            assert np.abs(Y @ parameter_vector(p) - tau).max() < 1e-9
        assert base_parameters(p).count == 35
        """,
        timeout=300,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "blocked [] loaded []" in res.stdout
