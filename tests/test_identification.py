"""Dynamic parameter identification (issue 14): regressors, base parameters, estimation."""

import dataclasses

import numpy as np
import pytest

import pru_upr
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
    from pru_upr.identification.pinocchio_regressor import pinocchio_regressor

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
    assert base.count == 34
    assert base.residual < 1e-12
    # the structure is a property of the robot, not of the draw
    assert base_parameters(params, seed=5, efficiency=False).independent == base.independent
    # efficiency < 1 scales every column but the armature's: it separates limbs 1 and 2's armature
    with_eff = base_parameters(params)
    assert with_eff.count == 36
    # beta = E pi reproduces the forces through the independent columns alone
    p = _with_friction(_unlike_table_1(params))
    eta, ed, edd = random_states(params, 20, seed=11)
    Y = regressor(p, eta, ed, edd)
    pi = L.parameter_vector(p)
    assert np.abs(base.base_regressor(Y) @ base.base_vector(pi) - Y @ pi).max() < 1e-9
    # never-excited parameters show in no base parameter: slider inertias, link Iyy
    absent = {"slider_1.Ixx", "slider_2.Izz", "link_1.Iyy", "link_2.Izz"}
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
