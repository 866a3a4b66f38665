"""The compiled tree motion of the Pinocchio path equals the numpy closed form, and defers to it at the edges."""

import dataclasses

import numpy as np
import pytest

import pru_upr
from pru_upr import kinematics as kin

pytest.importorskip("numba")


def test_compiled_motion_equals_the_jets(params):
    h = pru_upr.paper_helix(samples=301)
    e, _ = kin.as_batch(h.eta, "eta")
    out = kin.compiled_tree_motion(params.geometry, params.limits, e, h.eta_dot, h.eta_ddot)
    assert out is not None
    q, v, a, G, Jinv = out
    m = kin.joint_motion(params.geometry, h.eta, h.eta_dot, h.eta_ddot)
    assert np.abs(q - m.q).max() < 1e-14
    assert np.abs(v - m.v).max() < 1e-14 * np.abs(m.v).max()
    assert np.abs(a - m.a).max() < 1e-13 * np.abs(m.a).max()
    assert np.abs(G - kin.tree_jacobian(params.geometry, h.eta)).max() < 1e-14
    Jd = kin.actuator_jacobian(params.geometry, h.eta)
    assert np.abs(np.einsum("nij,njk->nik", Jinv, Jd) - np.eye(3)).max() < 1e-12
    # one row of rates broadcast over the batch
    one = kin.compiled_tree_motion(params.geometry, params.limits, e, h.eta_dot[:1], h.eta_ddot[0])
    assert one is not None
    ref = kin.joint_motion(params.geometry, h.eta, np.tile(h.eta_dot[0], (301, 1)), np.tile(h.eta_ddot[0], (301, 1)))
    assert np.abs(one[2] - ref.a).max() < 1e-13 * np.abs(ref.a).max()


@pytest.mark.parametrize(
    "eta",
    [
        [0.30, 0.0, 0.0],  # out of reach
        [0.13, 0.0, 1.2],  # the other assembly mode
        [0.13, 0.0, 0.7207],  # cond(J_d) far above the limit
    ],
)
def test_edges_are_left_to_numpy(params, eta):
    e, _ = kin.as_batch(np.array([[0.13, 0.05, 0.1], eta]), "eta")
    assert kin.compiled_tree_motion(params.geometry, params.limits, e, np.zeros(3), np.zeros(3)) is None


def test_limits_are_left_to_numpy(params):
    h = pru_upr.paper_helix(samples=21)
    e, _ = kin.as_batch(h.eta, "eta")
    tight = dataclasses.replace(params.limits, actuator_upper=(0.30, 0.45, 0.45))  # the helix reaches q1 = 0.3115
    assert kin.compiled_tree_motion(params.geometry, tight, e, h.eta_dot, h.eta_ddot) is None
    passive = dataclasses.replace(params.limits, passive={"u_3b_joint": (-0.1, 0.1)})
    assert kin.compiled_tree_motion(params.geometry, passive, e, h.eta_dot, h.eta_ddot) is None
    with pytest.raises(pru_upr.WorkspaceError):
        pru_upr.Robot(dataclasses.replace(params, limits=tight)).inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot)


def test_bad_rates_are_input_errors(params):
    e, _ = kin.as_batch(np.tile([0.13, 0.0, 0.0], (2, 1)), "eta")
    with pytest.raises(pru_upr.InputError, match="eta_dot has 3 samples"):
        kin.compiled_tree_motion(params.geometry, params.limits, e, np.zeros((3, 3)), np.zeros(3))
