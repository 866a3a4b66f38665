"""Weld reactions from screw theory: against Pinocchio's closed-loop model, a second solution
method, the null space Pinocchio finds, and the statics of the limbs at rest.
"""

import dataclasses

import numpy as np
import pytest

from pru_upr import kinematics as K
from pru_upr import screw
from pru_upr.errors import InputError
from pru_upr.pinocchio.closures import RANK_TOLERANCE
from pru_upr.screw.reactions import WELD_NAMES, ScrewReactions, reactions
from pru_upr.trajectory import paper_helix
from tolerances import CONSTRAINT_JACOBIAN_MATCH, REACTION_AGREEMENT, REACTION_RESIDUAL

EX = np.array([1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def helix():
    return paper_helix(samples=61)


def loads(rng, n):
    """Random loads at the tool point (N, N m), of the size the robot meets."""
    return rng.normal(scale=[50.0, 50.0, 200.0, 5.0, 5.0, 5.0], size=(n, 6))


def random_poses(rng, n):
    return np.column_stack([rng.uniform(0.11, 0.2, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n)])


def rhs(s: ScrewReactions) -> np.ndarray:
    """f - S_act^T tau (N, 12)."""
    r = s.joint_forces.copy()
    r[:, list(K.ACTUATED_INDICES)] -= s.tau
    return r


def null_wrenches(s: ScrewReactions, eta: np.ndarray) -> np.ndarray:
    """The three undetermined internal wrenches of the module docstring, in lambda coordinates (N, 3, 12)."""
    _, R = K.platform_pose(eta)
    k = np.cross(EX, R[..., 1])
    R1, R2 = s.rotations[:, 0], s.rotations[:, 1]
    N = np.zeros((len(eta), 3, 12))
    N[:, 0, 3:6] = np.einsum("nij,ni->nj", R1, k)  # couple along x cross v through weld 1
    N[:, 1, 9:12] = np.einsum("nij,ni->nj", R2, k)  # the same through weld 2
    N[:, 2, 0:3] = np.einsum("nij,i->nj", R1, EX)  # +x force at A1 ...
    N[:, 2, 6:9] = -np.einsum("nij,i->nj", R2, EX)  # ... and -x force at A2
    return N


# --- against Pinocchio ---------------------------------------------------------------------------
@pytest.mark.parametrize("loaded", [False, True], ids=["gravity", "tool-load"])
def test_helix_against_pinocchio(params, cl, helix, rng, loaded):
    w = loads(rng, 61) if loaded else None
    args = (helix.eta, helix.eta_dot, helix.eta_ddot)
    s = reactions(params, *args, wrench=w)
    p = cl.reactions(*args, wrench=w)
    assert s.wrenches.shape == (61, 2, 6) and s.rotations.shape == (61, 2, 3, 3) and s.residual.shape == (61,)
    assert np.abs(p.wrenches).max() > 100.0  # the reactions are not trivially small
    assert np.abs(s.wrenches - p.wrenches).max() <= REACTION_AGREEMENT
    assert np.abs(s.tau - p.tau).max() <= REACTION_AGREEMENT
    assert np.abs(s.rotations - p.rotations).max() <= CONSTRAINT_JACOBIAN_MATCH
    assert s.residual.max() <= REACTION_RESIDUAL
    assert s.weld_names == p.weld_names == WELD_NAMES


def test_random_motions_against_pinocchio(params, cl, rng):
    """Poses away from the helix (|alpha|, |beta| up to 0.4 rad), random rates, accelerations, loads."""
    eta = random_poses(rng, 15)
    rates, acc, w = rng.normal(scale=0.3, size=(15, 3)), rng.normal(scale=2.0, size=(15, 3)), loads(rng, 15)
    s = reactions(params, eta, rates, acc, wrench=w)
    p = cl.reactions(eta, rates, acc, wrench=w)
    assert np.abs(s.wrenches - p.wrenches).max() <= REACTION_AGREEMENT
    assert s.residual.max() <= REACTION_RESIDUAL


def test_constraint_jacobian_and_joint_forces(params, cl, helix, rng):
    """Steps 1 and 2 separately: J_c from the joint screws is Pinocchio's, f is rnea - J_tool^T w."""
    w = loads(rng, 61)
    args = (helix.eta, helix.eta_dot, helix.eta_ddot)
    s = reactions(params, *args, wrench=w)
    Jp = cl.constraint_jacobian(cl.tree_configuration(helix.eta))[:, :, cl.idx_v]
    assert np.abs(Jp).max() > 0.5
    assert np.abs(s.constraint_jacobian - Jp).max() <= CONSTRAINT_JACOBIAN_MATCH
    f = cl.inverse_dynamics(*args, wrench=w).tree_forces[:, cl.idx_v]
    assert np.abs(s.joint_forces - f).max() <= REACTION_AGREEMENT
    # closure-respecting tree velocities (v = G eta_dot) violate no weld: the reactions do no work on them
    G = K.tree_jacobian(params.geometry, helix.eta)
    assert np.abs(s.constraint_jacobian @ G).max() <= CONSTRAINT_JACOBIAN_MATCH


# --- the minimum-norm choice, without Pinocchio ----------------------------------------------------
def test_closed_form_is_the_minimum_norm_solution(params, cl, helix, rng):
    eta = helix.eta
    s = reactions(params, eta, helix.eta_dot, helix.eta_ddot, wrench=loads(rng, 61))
    lam = s.wrenches.reshape(61, 12)
    # a second way: the SVD pseudo-inverse of the screw-built J_c^T
    JcT = np.swapaxes(s.constraint_jacobian, 1, 2)
    lam_svd = np.einsum("nij,nj->ni", np.linalg.pinv(JcT, rcond=RANK_TOLERANCE), rhs(s))
    assert np.abs(lam - lam_svd).max() <= REACTION_AGREEMENT
    # the three wrenches the docstring names span the null space of J_c^T ...
    N = null_wrenches(s, eta)
    assert np.abs(N @ s.constraint_jacobian).max() <= CONSTRAINT_JACOBIAN_MATCH
    assert np.all(np.linalg.svd(N, compute_uv=False) > 0.5)
    # ... which is the redundant space Pinocchio's mobility analysis finds
    for k in (0, 30, 60):
        U = cl.mobility(eta[k]).redundant_wrenches  # (3, 12), orthonormal rows
        assert U.shape == (3, 12)
        assert np.abs(N[k] - N[k] @ U.T @ U).max() <= CONSTRAINT_JACOBIAN_MATCH
    # and the reactions have no component along them
    assert np.abs(np.einsum("nkj,nj->nk", N, lam)).max() <= REACTION_AGREEMENT
    # any other solution is longer: add a null wrench
    other = lam + 10.0 * N[:, 0]
    assert np.abs(np.einsum("nji,nj->ni", s.constraint_jacobian, other) - rhs(s)).max() <= 1e3 * REACTION_RESIDUAL
    assert np.all(np.linalg.norm(other, axis=1) > np.linalg.norm(lam, axis=1))


# --- statics at rest, in the fixed frame -----------------------------------------------------------
def test_static_equilibrium_of_the_limbs_and_platform(params, rng):
    """At rest under gravity and a tool load, the weld wrenches balance what the joints can carry.

    Built from the parameter set and the closed-form kinematics only (no joint screw, no J_c):
    the welds' wrench on the platform is minus ``R_i lambda_i`` at A_i.

    - Limbs 1 and 2 (slider, link, massless cross and end): the base takes every force but the
      one along y, which is the actuator's: ``tau_1 = -(f_1 + m g) . y``, ``tau_2 = (f_2 + m g) . y``.
    - The platform: limb 3 applies ``Phi_3`` at A3 through the R joint, which carries no moment
      about v; the massless piston passes its component along d3 to the actuator: ``tau_3 = f_3 . d3``.
    """
    assert params.bodies.piston_3.is_massless  # the piston statics below assume it
    n = 12
    eta = random_poses(rng, n)
    zero = np.zeros((n, 3))
    load = loads(rng, n)
    s = reactions(params, eta, zero, zero, wrench=load)
    g = np.asarray(params.gravity)
    geo = params.geometry
    p, R = K.platform_pose(eta)
    A = K.anchors(geo, eta)
    tool = K.tool_point(geo, eta)
    f = np.einsum("nkij,nkj->nki", s.rotations, s.wrenches[..., :3])  # on end_i, fixed frame
    m = np.einsum("nkij,nkj->nki", s.rotations, s.wrenches[..., 3:])  # about A_i
    b = params.bodies
    y = np.array([0.0, 1.0, 0.0])
    assert np.abs(s.tau[:, 0] + (f[:, 0] + (b.slider_1.mass + b.link_1.mass) * g) @ y).max() <= REACTION_AGREEMENT
    assert np.abs(s.tau[:, 1] - (f[:, 1] + (b.slider_2.mass + b.link_2.mass) * g) @ y).max() <= REACTION_AGREEMENT
    # platform: weight at its centroid, the load at the tool, minus the weld wrenches; about A3
    c = p + np.einsum("nij,j->ni", R, b.platform.com)
    weight = b.platform.mass * g
    A3 = A[:, 2]
    force = weight + load[:, :3] - f.sum(axis=1)
    moment = (
        np.cross(c - A3, weight)
        + np.cross(tool - A3, load[:, :3])
        + load[:, 3:]
        - (m + np.cross(A[:, :2] - A3[:, None], f)).sum(axis=1)
    )
    f3, m3 = -force, -moment  # what limb 3 applies
    d3 = A3 - np.array([geo.b3, 0.0, 0.0])
    d3 /= np.linalg.norm(d3, axis=1, keepdims=True)
    assert np.abs(np.einsum("ni,ni->n", m3, R[..., 1])).max() <= REACTION_AGREEMENT
    assert np.abs(np.einsum("ni,ni->n", f3, d3) - s.tau[:, 2]).max() <= REACTION_AGREEMENT
    assert np.abs(s.tau).max() > 10.0 and np.abs(f3).max() > 10.0


# --- API -----------------------------------------------------------------------------------------
def test_single_pose_exports_and_errors(params, helix):
    args = (helix.eta, helix.eta_dot, helix.eta_ddot)
    one = reactions(params, *(a[30] for a in args))
    few = reactions(params, *(a[29:32] for a in args))
    assert one.tau.shape == (3,) and one.wrenches.shape == (2, 6) and one.residual.shape == ()
    assert one.constraint_jacobian.shape == (12, 12) and one.joint_forces.shape == (12,)
    assert np.abs(one.wrenches - few.wrenches[1]).max() <= REACTION_AGREEMENT
    with pytest.raises(ValueError):
        one.wrenches[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        one.tau = one.tau  # type: ignore[misc]
    assert screw.reactions is reactions and screw.ScrewReactions is ScrewReactions
    with pytest.raises(InputError):
        reactions(params, *args, wrench=np.zeros(5))
    with pytest.raises(InputError):
        reactions(params, helix.eta, helix.eta_dot[:3], helix.eta_ddot)
