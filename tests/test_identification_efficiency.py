"""Identification when the drives' efficiencies are not known (issue 25).

Data from a robot whose ball screws have efficiencies 0.84-0.94, forward and back different per
actuator; identified from nominal sets that take every efficiency as 0.9 (the paper's) or as 1
(lossless, what a user with no figure writes).
"""

import dataclasses

import numpy as np
import pytest

import pru_upr
from pru_upr.identification import SCALE_STATEMENT, PayloadRun, determined_alone, identify
from pru_upr.identification import efficiency as E
from pru_upr.identification.excitation import excitation
from pru_upr.identification.synthetic import demo_truth, motor_side_forces, simulate_measurements
from tolerances import IDENT_PREDICTION

FORWARD = (0.90, 0.84, 0.94)
BACK = (0.85, 0.93, 0.88)
NOISE = 2.0
#: A 2 kg point mass 5 cm above the platform's origin, off its axes.
PAYLOAD = (2.0, (0.01, -0.02, 0.05))


def _with_efficiency(p, forward, back):
    drives = tuple(
        dataclasses.replace(d, efficiency=e, back_efficiency=b) for d, e, b in zip(p.drives, forward, back, strict=True)
    )
    return dataclasses.replace(p, drives=drives)


@pytest.fixture(scope="module")
def runs(params):
    ex = excitation(params, duration=10.0, harmonics=5, periods=10, starts=3, iterations=10, seed=0)
    truth = _with_efficiency(demo_truth(params), FORWARD, BACK)
    meas = simulate_measurements(truth, ex.trajectory, force_noise=NOISE, seed=1)
    loaded = simulate_measurements(truth, ex.trajectory, force_noise=NOISE, seed=2, payload=PAYLOAD)
    return truth, meas, loaded


@pytest.fixture(scope="module")
def lossless(params):
    return _with_efficiency(params, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))


@pytest.fixture(scope="module")
def idents(params, lossless, runs):
    _, meas, _ = runs
    return {name: identify(p, meas.t, meas.q, meas.tau) for name, p in (("0.9", params), ("1.0", lossless))}


def _others(params):
    return {
        "helix": pru_upr.paper_helix(samples=601, H=params.geometry.H),
        "quintic": pru_upr.quintic([0.13, -0.2, 0.1], [0.17, 0.25, -0.2], 1.0, samples=501),
    }


@pytest.mark.slow
@pytest.mark.parametrize("nominal", ["0.9", "1.0"])
@pytest.mark.parametrize("estimate", ["least_squares", "consistent", "parameters"])
def test_prediction_on_other_motions_whichever_nominal_efficiency(params, runs, idents, nominal, estimate):
    """The issue's criterion: within 1 % of peak on motions not in the data, from both nominal sets."""
    truth = runs[0]
    ident = idents[nominal]
    for name, tr in _others(params).items():
        F = motor_side_forces(truth, tr)
        err = np.abs(ident.predict(tr.eta, tr.eta_dot, tr.eta_ddot, estimate) - F).max(axis=0) / np.abs(F).max(axis=0)
        assert err.max() < IDENT_PREDICTION, f"{name}, nominal {nominal}, {estimate}: {err}"
    # the test can fail: taking the nominal set's 0.9 as known for these drives misses by more
    known = pru_upr.Robot(_with_efficiency(truth, (0.9,) * 3, (0.9,) * 3))
    tr = _others(params)["helix"]
    F = motor_side_forces(truth, tr)
    wrong = motor_side_forces(known.params, tr)
    assert (np.abs(wrong - F).max(axis=0) / np.abs(F).max(axis=0)).max() > 2 * IDENT_PREDICTION


@pytest.mark.slow
def test_what_the_data_determine_does_not_depend_on_the_nominal_set(idents):
    a, b = idents["0.9"].efficiency, idents["1.0"].efficiency
    for key in ("forward_gain", "back_gain", "product", "ratio"):
        assert np.allclose(getattr(a, key), getattr(b, key), rtol=1e-6), key
    # the scaled parameters agree far inside their uncertainty (only the nominal prior's pull differs)
    i9, i1 = idents["0.9"], idents["1.0"]
    std = np.where(i9.theta == i9.beta, i9.beta_std, i9.beta_std / a.scale)
    assert np.all(np.abs(i9.theta - i1.theta) < 0.01 * std)
    # forward x back efficiency per actuator and the ratios between actuators, against the truth
    assert a.product == pytest.approx(np.multiply(FORWARD, BACK), rel=0.01)
    kappa = np.prod(FORWARD) ** (1 / 3)
    assert a.ratio == pytest.approx(np.array(FORWARD) / kappa, rel=0.01)
    lo, hi = a.bounds
    assert lo <= kappa <= hi


@pytest.mark.slow
def test_the_scale_is_stated_and_taken_from_the_nominal_set(idents):
    ident = idents["0.9"]
    text = ident.report()
    assert SCALE_STATEMENT in text and "from the nominal set" in text and "not determined by these data" in text
    assert ident.efficiency.scale == pytest.approx(0.9) and ident.efficiency.scale_source == "nominal set"
    # lossless nominal: kappa = 1 would need an efficiency above 1: the nearest the data allow, said so
    e = idents["1.0"].efficiency
    assert e.scale == pytest.approx(e.bounds[1]) and any("nearest the data allow" in n for n in e.notes)
    assert np.all(e.forward <= 1.0) and np.all(e.back <= 1.0)
    assert "nearest the data allow" in idents["1.0"].report()


@pytest.mark.slow
def test_lossless_nominal_set_gives_a_valid_parameter_set(idents):
    """Issue 25's ParameterError: ``ident.params`` is the nearest valid set, floored moments said."""
    ident = idents["1.0"]
    for _, b in ident.params.bodies.items():
        assert b.mass == 0 or min(b.moments) > 0
    for note in ident.notes:
        assert "floored" in note and note in ident.report()
    pru_upr.Robot(ident.params).inverse_dynamics([0.15, 0.05, 0.1], np.zeros(3), np.zeros(3))


@pytest.mark.slow
def test_payload_run_recovers_the_efficiencies(params, lossless, runs):
    truth, meas, loaded = runs
    run = PayloadRun(loaded.t, loaded.q, loaded.tau, *PAYLOAD)
    ident = identify(lossless, meas.t, meas.q, meas.tau, payload=run)
    e = ident.efficiency
    assert e.scale_source == "payload run" and np.isfinite(e.scale_std)
    assert e.forward == pytest.approx(FORWARD, rel=0.01)
    assert e.back == pytest.approx(BACK, rel=0.01)
    # and with it the absolute friction
    for i, d in enumerate(ident.params.drives):
        assert d.viscous == pytest.approx(truth.drives[i].viscous, rel=0.03)
    assert "from the payload run" in ident.report()


def test_scale_ambiguity_is_a_rank_deficiency(params):
    """Scaling the gained parameters by k and the gains by 1/k leaves the forces: one null direction."""
    from pru_upr.identification.base import base_parameters, random_states
    from pru_upr.identification.regressor import regressor
    from pru_upr.identification.result import armature_positions, gained_columns

    base = base_parameters(params)
    cols = gained_columns(base)
    eta, ed, edd = random_states(params, 80, seed=9)
    Y = regressor(params, eta, ed, edd)
    X = Y[:, :, cols]
    qdd = Y[:, [0, 1, 2], [70, 73, 76]]
    rng = np.random.default_rng(3)
    theta = base.base_vector(pru_upr.identification.parameter_vector(demo_truth(params)))[
        np.isin(base.independent, cols)
    ]
    fwd = rng.random((80, 3)) < 0.5
    gains = np.array([[1.05, 0.8], [0.95, 0.85], [1.0, 0.75]])
    # the Gauss-Newton matrix of (theta, armature, six log-gains) has rank one below full
    g = np.where(fwd, gains[:, 0], gains[:, 1])
    J_th = (g[..., None] * X).reshape(240, -1)
    J_a = np.zeros((80, 3, 3))
    for i in range(3):
        J_a[:, i, i] = qdd[:, i]
    J_g = np.zeros((80, 3, 6))
    lin = X @ theta
    for i in range(3):
        J_g[:, i, 2 * i] = np.where(fwd[:, i], g[:, i] * lin[:, i], 0.0)
        J_g[:, i, 2 * i + 1] = np.where(~fwd[:, i], g[:, i] * lin[:, i], 0.0)
    J = np.concatenate([J_th, J_a.reshape(240, 3), J_g.reshape(240, 6)], axis=1)
    J /= np.linalg.norm(J, axis=0)
    s = np.linalg.svd(J, compute_uv=False)
    assert s[-1] < 1e-10 * s[0] < s[-2]
    assert all(k is not None for k in armature_positions(base))
    # the five free log-gains of efficiency.gains_of fix it: the product of the forward gains is 1
    assert np.prod(E.gains_of(np.array([0.1, -0.3, 0.2, 0.0, -0.1]))[:, 0]) == pytest.approx(1.0)


def test_which_parameters_fix_the_scale_on_their_own(params):
    alone = determined_alone(pru_upr.identification.base_parameters(params))
    assert {"drive_1.coulomb", "drive_3.viscous", "platform.mz"} <= set(alone)
    assert not [a for a in alone if a.endswith(".m")]  # no body mass is determined on its own


@pytest.mark.slow
def test_known_values_fix_the_scale_and_bad_ones_are_refused(params, runs, idents):
    truth, meas, _ = runs
    known = {"drive_2.viscous": truth.drives[1].viscous, "drive_3.viscous": truth.drives[2].viscous}
    ident = identify(params, meas.t, meas.q, meas.tau, known=known)
    assert ident.efficiency.scale_source == "known values"
    assert ident.efficiency.forward == pytest.approx(FORWARD, rel=0.02)
    with pytest.raises(pru_upr.InputError, match=r"platform\.m is not determined .*\(no body mass qualifies"):
        identify(params, meas.t, meas.q, meas.tau, known={"platform.m": 3.0})
    with pytest.raises(pru_upr.InputError, match=r"unknown parameter 'platform\.mass'"):
        identify(params, meas.t, meas.q, meas.tau, known={"platform.mass": 3.0})
    with pytest.raises(pru_upr.InputError, match="payload mass must be > 0"):
        identify(params, meas.t, meas.q, meas.tau, payload=PayloadRun(meas.t, meas.q, meas.tau, -1.0, (0, 0, 0)))
