"""The screw-theory solver: algebra identities, the reference value, J_d, power balance, no Pinocchio.

Every check compares the screw solver with something computed another way: algebraic
identities, the paper's printed formulas (eqs. 8, 13), finite differences, the exact jets of
:mod:`pru_upr.kinematics`, or the energy of the bodies.
"""

from __future__ import annotations

import numpy as np
import pytest

import tolerances as T
from no_pinocchio import run_without_pinocchio
from pru_upr import kinematics as K
from pru_upr import screw
from pru_upr.errors import InputError, SingularityError, WorkspaceError
from pru_upr.parameters import Parameters
from pru_upr.screw import algebra as A
from pru_upr.screw import pru_upr as S
from pru_upr.trajectory import paper_helix


# --- helpers ------------------------------------------------------------------------------------
def helix(t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's eq. (48) with exact first and second derivatives, derived here by hand.

    Tool point x' = r cos(pi t), y' = r sin(pi t), z' = z0 + c t; alpha = atan(y'/z'),
    beta = asin(x'/H), z = z' - H cos(alpha) cos(beta).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    r, z0, c, H, w = 0.015, 0.15, 0.03 * np.pi, 0.049, np.pi
    x, xd, xdd = r * np.cos(w * t), -r * w * np.sin(w * t), -r * w**2 * np.cos(w * t)
    y, yd, ydd = r * np.sin(w * t), r * w * np.cos(w * t), -r * w**2 * np.sin(w * t)
    zt, ztd = z0 + c * t, c + 0 * t
    rho = y / zt
    rhod = (yd * zt - y * ztd) / zt**2
    rhodd = ydd / zt - 2.0 * ztd * rhod / zt
    a = np.arctan(rho)
    ad = rhod / (1 + rho**2)
    add = rhodd / (1 + rho**2) - 2 * rho * rhod**2 / (1 + rho**2) ** 2
    s, sd, sdd = x / H, xd / H, xdd / H
    b = np.arcsin(s)
    bd = sd / np.sqrt(1 - s**2)
    bdd = sdd / np.sqrt(1 - s**2) + s * sd**2 / (1 - s**2) ** 1.5
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    z = zt - H * ca * cb
    zd = ztd + H * (sa * cb * ad + ca * sb * bd)
    zdd = H * (ca * cb * ad**2 - 2 * sa * sb * ad * bd + sa * cb * add + ca * cb * bd**2 + ca * sb * bdd)
    return (np.stack([z, a, b], -1), np.stack([zd, ad, bd], -1), np.stack([zdd, add, bdd], -1))


def paper_eq8(params: Parameters, eta: np.ndarray) -> np.ndarray:
    """Eq. (8) as printed (valid for a1 = a2, l1 = l2, as in the paper's set)."""
    g = params.geometry
    z, a, b = eta[..., 0], eta[..., 1], eta[..., 2]
    q1 = np.sqrt(g.l1**2 - (z - g.a1 * np.sin(a)) ** 2) + g.a1 * np.cos(a) + z * np.tan(a)
    q2 = np.sqrt(g.l1**2 - (z + g.a1 * np.sin(a)) ** 2) + g.a1 * np.cos(a) - z * np.tan(a)
    q3 = np.sqrt((z / np.cos(a) - g.a3 * np.sin(b)) ** 2 + (g.a3 * np.cos(b) - g.b3) ** 2)
    return np.stack([q1, q2, q3], -1)


def random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reachable poses (z, alpha, beta) with random rates and accelerations."""
    eta = np.column_stack([rng.uniform(0.12, 0.21, n), rng.uniform(-0.35, 0.35, n), rng.uniform(-0.45, 0.45, n)])
    return eta, rng.normal(0, 0.5, (n, 3)) * [0.2, 1, 1], rng.normal(0, 2.0, (n, 3)) * [0.2, 1, 1]


def random_screws(rng: np.random.Generator, *shape: int) -> np.ndarray:
    return rng.normal(size=(*shape, 6))


def expm(X: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (reference for exp_twist)."""
    s = max(0, int(np.ceil(np.log2(max(np.abs(X).max(), 1e-300)))) + 4)
    Y = X / 2**s
    out, term = np.eye(X.shape[-1]), np.eye(X.shape[-1])
    for k in range(1, 25):
        term = term @ Y / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def hat(S6: np.ndarray) -> np.ndarray:
    """4x4 matrix of a twist (omega; v)."""
    H = np.zeros((4, 4))
    H[:3, :3] = A.skew(S6[:3])
    H[:3, 3] = S6[3:]
    return H


@pytest.fixture(scope="module")
def reference_state():
    tr = paper_helix(np.array([T.REF_T]))
    return tr.eta[0], tr.eta_dot[0], tr.eta_ddot[0]


# =================================================================================================
# Screw algebra
# =================================================================================================
def test_cross_matches_numpy_on_both_layouts(rng):
    a, b = rng.normal(size=(5, 4, 3)), rng.normal(size=(5, 4, 3))
    np.testing.assert_allclose(A.cross(a, b), np.cross(a, b), atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(A.cross(a.T, b.T, axis=0), np.cross(a, b).T, atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(A.skew(a) @ b[..., None], np.cross(a, b)[..., None], atol=T.SCREW_ALGEBRA)


def test_reciprocal_product_is_symmetric_klein_form(rng):
    a, b = random_screws(rng, 50), random_screws(rng, 50)
    ab = A.reciprocal_product(a, b)
    np.testing.assert_allclose(ab, A.reciprocal_product(b, a), atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(ab, np.einsum("ni,ij,nj->n", a, A.DELTA, b), atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(A.DELTA @ A.DELTA, np.eye(6), atol=0)
    # the samples-last layout gives the same numbers
    np.testing.assert_allclose(A.reciprocal_product(a.T, b.T, axis=0), ab, atol=T.SCREW_ALGEBRA)


def test_lie_bracket_antisymmetric_jacobi_and_ad(rng):
    a, b, c = random_screws(rng, 30), random_screws(rng, 30), random_screws(rng, 30)
    br = A.twist_bracket
    np.testing.assert_allclose(br(a, b), -br(b, a), atol=T.SCREW_ALGEBRA)
    jacobi = br(a, br(b, c)) + br(b, br(c, a)) + br(c, br(a, b))
    np.testing.assert_allclose(jacobi, 0.0, atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", A.ad(a), b), br(a, b), atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(br(a.T, b.T, axis=0), br(a, b).T, atol=T.SCREW_ALGEBRA)
    # the bracket of twists is the commutator of their 4x4 matrices (eq. 6)
    for k in range(3):
        Ha, Hb = hat(a[k]), hat(b[k])
        np.testing.assert_allclose(hat(br(a[k], b[k])), Ha @ Hb - Hb @ Ha, atol=T.SCREW_ALGEBRA)


def test_power_is_invariant_under_the_bracket(rng):
    """F . [V, S] + (d/dt F) . S = 0: the Klein form is ad-invariant (wrench co-adjoint)."""
    V, F, Sx = random_screws(rng, 40), random_screws(rng, 40), random_screws(rng, 40)
    lhs = A.reciprocal_product(F, A.twist_bracket(V, Sx)) + A.reciprocal_product(A.wrench_bracket(V, F), Sx)
    np.testing.assert_allclose(lhs, 0.0, atol=T.SCREW_ALGEBRA)


def test_wrench_bracket_is_the_rate_of_a_carried_force(rng):
    """A force f through a point r, both carried by a body of twist V: d/dt (f; r x f)."""
    V = random_screws(rng)
    f, r = rng.normal(size=3), rng.normal(size=3)
    w, v = V[:3], V[3:]
    fd, rd = np.cross(w, f), v + np.cross(w, r)  # velocity of the body point at r
    expected = np.concatenate([fd, np.cross(rd, f) + np.cross(r, fd)])
    np.testing.assert_allclose(A.wrench_bracket(V, np.concatenate([f, np.cross(r, f)])), expected, atol=T.SCREW_ALGEBRA)


def test_transport_consistency(rng):
    V, F = random_screws(rng, 20), random_screws(rng, 20)
    r1, r2 = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    twice = A.transport_twist(A.transport_twist(V, r1), r2)
    np.testing.assert_allclose(twice, A.transport_twist(V, r1 + r2), atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(A.transport_twist(A.transport_twist(V, r1), -r1), V, atol=T.SCREW_ALGEBRA)
    # velocity of a point: v_P = v_O + omega x (P - O) (eq. 5 corrected), and the power is the
    # same at every reference point
    np.testing.assert_allclose(
        A.transport_twist(V, r1)[:, 3:], V[:, 3:] + np.cross(V[:, :3], r1), atol=T.SCREW_ALGEBRA
    )
    np.testing.assert_allclose(
        A.reciprocal_product(A.transport_wrench(F, r1), A.transport_twist(V, r1)),
        A.reciprocal_product(F, V),
        atol=T.SCREW_ALGEBRA,
    )


def test_pitch(rng):
    s = rng.normal(size=(10, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    r, h = rng.normal(size=(10, 3)), rng.normal(size=10)
    line = A.line_screw(s, r)
    np.testing.assert_allclose(A.pitch(line), 0.0, atol=T.SCREW_ALGEBRA)
    helical = line + np.concatenate([0 * s, h[:, None] * s], axis=1)
    np.testing.assert_allclose(A.pitch(helical), h, atol=T.SCREW_ALGEBRA)
    assert np.isinf(A.pitch(np.array([0, 0, 0, 0, 1.0, 0])))
    with pytest.raises(InputError):
        A.pitch(np.zeros(6))


@pytest.mark.parametrize("scale", [1.0, 1e-6, 0.0])
def test_exp_matches_matrix_exponential_and_composes(rng, scale):
    """exp_twist against a series matrix exponential, for rotations, tiny rotations and translations."""
    for _ in range(5):
        Sx = random_screws(rng)
        Sx[:3] *= scale
        th = rng.uniform(-2, 2)
        np.testing.assert_allclose(A.exp_twist(Sx, th), expm(hat(Sx) * th), atol=T.SCREW_ALGEBRA)
        # exp(S a) exp(S b) = exp(S (a + b)), and many small steps compose to the whole
        a, b = rng.uniform(-1, 1, 2)
        np.testing.assert_allclose(
            A.exp_twist(Sx, a) @ A.exp_twist(Sx, b), A.exp_twist(Sx, a + b), atol=T.SCREW_ALGEBRA
        )
        step = A.exp_twist(Sx, th / 64)
        np.testing.assert_allclose(np.linalg.matrix_power(step, 64), A.exp_twist(Sx, th), atol=T.SCREW_ALGEBRA_COMPOSED)
        np.testing.assert_allclose(
            A.exp_twist(Sx, th) @ A.inverse_pose(A.exp_twist(Sx, th)), np.eye(4), atol=T.SCREW_ALGEBRA
        )


def test_exp_derivative_is_the_space_twist(rng):
    Sx, th, h = random_screws(rng), 0.7, 1e-6
    dT = (A.exp_twist(Sx, th + h) - A.exp_twist(Sx, th - h)) / (2 * h)
    np.testing.assert_allclose(dT @ A.inverse_pose(A.exp_twist(Sx, th)), hat(Sx), atol=T.SCREW_EXP_FD)


def test_adjoint_is_a_lie_algebra_homomorphism(rng):
    Tm = A.exp_twist(random_screws(rng), 0.9)
    a, b = random_screws(rng), random_screws(rng)
    Ad = A.adjoint(Tm)
    np.testing.assert_allclose(Ad @ a, A.adjoint_apply(Tm, a), atol=T.SCREW_ALGEBRA)
    np.testing.assert_allclose(
        Ad @ A.twist_bracket(a, b), A.twist_bracket(Ad @ a, Ad @ b), atol=T.SCREW_ALGEBRA_COMPOSED
    )
    np.testing.assert_allclose(
        A.exp_twist(Ad @ a, 0.4), Tm @ A.exp_twist(a, 0.4) @ A.inverse_pose(Tm), atol=T.SCREW_ALGEBRA
    )


def test_batched_exp_has_no_per_sample_difference(rng):
    Sx, th = random_screws(rng, 7), rng.uniform(-3, 3, 7)
    batch = A.exp_twist(Sx, th)
    for k in range(7):
        np.testing.assert_allclose(batch[k], A.exp_twist(Sx[k], th[k]), atol=0)


# =================================================================================================
# The 2PRU-UPR solver
# =================================================================================================
def test_reference_value(params, reference_state):
    """MECHANISM section 5: tau at t = 0.3 s of the paper's helix, gravity, no load."""
    tau = screw.inverse_dynamics(params, *reference_state)
    np.testing.assert_allclose(tau, T.REF_TAU, rtol=0, atol=T.TAU_REFERENCE)
    # the same from this file's hand-derived helix derivatives
    eta, ed, edd = helix(T.REF_T)
    np.testing.assert_allclose(eta[0], T.REF_ETA, atol=T.IK_REFERENCE)
    np.testing.assert_allclose(screw.inverse_dynamics(params, eta, ed, edd)[0], T.REF_TAU, atol=T.TAU_REFERENCE)


def test_helix_helper_matches_trajectory_module():
    t = np.linspace(0, 0.6, 61)
    tr = paper_helix(t)
    for mine, theirs in zip(helix(t), (tr.eta, tr.eta_dot, tr.eta_ddot), strict=True):
        np.testing.assert_allclose(mine, theirs, atol=T.SCREW_HELIX_HELPER)
    # and the helper's derivatives are derivatives
    h = 1e-5
    e_p, ed_p, _ = helix(t + h)
    e_m, ed_m, _ = helix(t - h)
    _, ed, edd = helix(t)
    np.testing.assert_allclose((e_p - e_m) / (2 * h), ed, atol=T.SCREW_HELIX_FD_RATE)
    np.testing.assert_allclose((ed_p - ed_m) / (2 * h), edd, atol=T.SCREW_HELIX_FD_ACCELERATION)


def test_limb_1_screws_are_eq13(params, rng):
    """The twist system of limb 1 as printed in eq. (13), with y = z tan(alpha)."""
    eta = random_states(rng, 20)[0]
    z, a = eta[:, 0], eta[:, 1]
    y, ca, sa, a1 = z * np.tan(a), np.cos(a), np.sin(a), params.geometry.a1
    q1 = K.inverse_kinematics(params.geometry, eta)[:, 0]
    o, one = np.zeros_like(z), np.ones_like(z)
    eq13 = np.stack(
        [
            np.stack([o, o, o, o, one, o], -1),
            np.stack([one, o, o, o, o, -q1], -1),
            np.stack([one, o, o, o, z - a1 * sa, -y - a1 * ca], -1),
            np.stack([o, ca, -sa, -z * ca - y * sa, o, o], -1),
        ],
        axis=-1,
    )
    J = S.solve(params, eta, np.zeros(3), np.zeros(3)).limb_jacobians
    np.testing.assert_allclose(J[:, 0], eq13, atol=T.SCREW_EQ13)


def test_limb_screws_are_lines_through_the_joint_centres(params, rng):
    """Every revolute screw has pitch 0 and passes through its joint centre; prismatic ones are (0; d)."""
    eta = random_states(rng, 10)[0]
    sol = S.solve(params, eta, np.zeros(3), np.zeros(3))
    Jl = np.swapaxes(sol.limb_jacobians, -1, -2)  # (N, limb, joint, 6)
    A_pts = K.anchors(params.geometry, eta)
    B_pts = K.base_points(params.geometry, sol.q)
    centres = [[None, B_pts[:, 0], A_pts[:, 0], A_pts[:, 0]], [None, B_pts[:, 1], A_pts[:, 1], A_pts[:, 1]],
               [B_pts[:, 2], B_pts[:, 2], None, A_pts[:, 2]]]  # fmt: skip
    for limb in range(3):
        for k in range(4):
            Sk = Jl[:, limb, k]
            if centres[limb][k] is None:
                np.testing.assert_allclose(Sk[:, :3], 0.0, atol=0)
                np.testing.assert_allclose(np.linalg.norm(Sk[:, 3:], axis=1), 1.0, atol=T.SCREW_JOINT_LINES)
            else:
                np.testing.assert_allclose(A.pitch(Sk), 0.0, atol=T.SCREW_JOINT_LINES)
                # the velocity the screw gives its own joint centre is zero
                np.testing.assert_allclose(
                    A.transport_twist(Sk, centres[limb][k])[:, 3:], 0.0, atol=T.SCREW_JOINT_LINES
                )


def test_dual_basis_is_a_left_inverse_and_platform_twist_is_consistent(params, rng):
    eta, ed, edd = random_states(rng, 200)
    sol = S.solve(params, eta, ed, edd, enforce_limits=False)
    LJ = np.einsum("nlki,nlij->nlkj", sol.limb_left_inverses, sol.limb_jacobians)
    np.testing.assert_allclose(LJ, np.broadcast_to(np.eye(4), LJ.shape), atol=T.SCREW_LEFT_INVERSE)
    # J_i theta_dot_i reproduces the platform twist through every limb (eq. 17)
    rates = sol.joint_rates.reshape(-1, 3, 4)
    Vp = np.einsum("nlij,nlj->nli", sol.limb_jacobians, rates)
    np.testing.assert_allclose(Vp, np.broadcast_to(sol.platform_twist[:, None], Vp.shape), atol=T.SCREW_LIMB_TWISTS)
    # and that twist is the kinematics' platform twist carried from o to O
    p, _ = K.platform_pose(eta)
    np.testing.assert_allclose(
        A.transport_twist(sol.platform_twist, p), K.platform_twist(eta, ed), atol=T.SCREW_PLATFORM_TWIST
    )


def test_joint_motion_matches_exact_jets(params, rng):
    """Joint rates (eq. 19) and accelerations (eqs. 29-32) against pru_upr.kinematics' jets."""
    eta, ed, edd = random_states(rng, 300)
    sol = S.solve(params, eta, ed, edd, enforce_limits=False)
    jm = K.joint_motion(params.geometry, eta, ed, edd)
    np.testing.assert_allclose(sol.joint_rates, jm.v, atol=T.SCREW_JETS)
    np.testing.assert_allclose(sol.joint_accelerations, jm.a, atol=T.SCREW_JETS)
    np.testing.assert_allclose(sol.q, K.inverse_kinematics(params.geometry, eta), atol=T.SCREW_IK)


def test_actuator_jacobian_equals_finite_differences_of_eq8(params, rng):
    """J_d from reciprocal screws (eqs. 20-22) against central differences of eq. (8) as printed."""
    eta = random_states(rng, 50)[0]
    Jd = screw.actuator_jacobian(params, eta)
    h = T.FD_STEP
    fd = np.stack([(paper_eq8(params, eta + h * e) - paper_eq8(params, eta - h * e)) / (2 * h) for e in np.eye(3)], -1)
    np.testing.assert_allclose(Jd, fd, rtol=0, atol=T.FD_MATCH * np.abs(fd).max())
    np.testing.assert_allclose(Jd, K.actuator_jacobian(params.geometry, eta), atol=T.SCREW_JETS)
    np.testing.assert_allclose(paper_eq8(params, eta), K.inverse_kinematics(params.geometry, eta), atol=T.KIN_PAPER_EQ8)


def test_actuation_wrenches_are_reciprocal_to_the_passive_joints(params, rng):
    eta = random_states(rng, 20)[0]
    sol = S.solve(params, eta, np.zeros(3), np.zeros(3))
    W = sol.actuation_wrenches  # (N, 3, 6)
    Jl = np.swapaxes(sol.limb_jacobians, -1, -2)
    rp = A.reciprocal_product(W[:, :, None, :], Jl)  # (N, limb, joint)
    actuated = [0, 0, 2]
    for limb in range(3):
        for k in range(4):
            if k != actuated[limb]:
                np.testing.assert_allclose(
                    rp[:, limb, k], 0.0, atol=T.SCREW_RECIPROCAL, err_msg=f"limb {limb + 1} joint {k}"
                )
            else:
                assert np.all(np.abs(rp[:, limb, k]) > 0.1)
    # q_dot_i = $_i Delta V_p / ($_i Delta S_q) (eq. 21)
    ed = rng.normal(size=(20, 3))
    sol = S.solve(params, eta, ed, np.zeros(3))
    qd = A.reciprocal_product(W, sol.platform_twist[:, None]) / rp[:, [0, 1, 2], actuated]
    np.testing.assert_allclose(qd, sol.q_dot, atol=T.SCREW_ACTUATOR_RATES)
    np.testing.assert_allclose(
        sol.q_dot, np.einsum("nij,nj->ni", sol.actuator_jacobian, ed), atol=T.SCREW_ACTUATOR_RATES
    )


def test_influence_coefficients_and_centroid_partial_screws(params, rng):
    """G (eq. 25) maps q_dot to the joint rates; the partial screws (eq. 28) give each centroid's velocity."""
    eta, ed, _ = random_states(rng, 30)
    sol = S.solve(params, eta, ed, np.zeros(3))
    qd = sol.q_dot
    rates = np.einsum("nlkj,nj->nlk", sol.influence, qd).reshape(-1, 12)
    np.testing.assert_allclose(rates, sol.joint_rates, atol=T.SCREW_INFLUENCE)
    Vc = np.einsum("nbij,nj->nbi", sol.centroid_partial_screws, qd)
    tw = sol.body_twists
    np.testing.assert_allclose(Vc[..., :3], tw[..., :3], atol=T.SCREW_INFLUENCE)
    np.testing.assert_allclose(Vc[..., 3:], tw[..., 3:] + np.cross(tw[..., :3], sol.centroids), atol=T.SCREW_INFLUENCE)


def test_body_frames_and_centroids(params):
    """Body frames of MECHANISM section 3 at the reference pose."""
    eta = np.array(T.REF_ETA)
    Rb, c = screw.body_poses(params, eta)
    np.testing.assert_allclose(
        Rb @ np.swapaxes(Rb, -1, -2), np.broadcast_to(np.eye(3), Rb.shape), atol=T.SCREW_BODY_FRAMES
    )
    np.testing.assert_allclose(np.linalg.det(Rb), 1.0, atol=T.SCREW_BODY_FRAMES)
    A_pts = K.anchors(params.geometry, eta)
    B_pts = K.base_points(params.geometry, K.inverse_kinematics(params.geometry, eta))
    p, R = K.platform_pose(eta)
    names = list(screw.BODIES)
    np.testing.assert_allclose(Rb[names.index("slider_1")], np.eye(3), atol=0)
    np.testing.assert_allclose(Rb[names.index("slider_2")], np.diag([-1.0, -1.0, 1.0]), atol=T.SCREW_BODY_FRAME_TURNED)
    d1 = (A_pts[0] - B_pts[0]) / params.geometry.l1
    np.testing.assert_allclose(Rb[names.index("link_1")][:, 2], d1, atol=T.SCREW_BODY_FRAMES)
    np.testing.assert_allclose(Rb[names.index("cylinder_3")][:, 1], R[:, 1], atol=T.SCREW_BODY_FRAMES)
    np.testing.assert_allclose(Rb[names.index("platform")], R, atol=0)
    for name, origin in (("link_2", B_pts[1]), ("piston_3", A_pts[2]), ("platform", p)):
        body = getattr(params.bodies, name)
        np.testing.assert_allclose(
            c[names.index(name)], origin + Rb[names.index(name)] @ body.com, atol=T.SCREW_BODY_FRAMES
        )


def _energy(params: Parameters, t: np.ndarray) -> np.ndarray:
    eta, ed, _ = helix(t)
    Tk, U = screw.mechanical_energy(params, eta, ed)
    return (Tk + U).sum(axis=1)


def test_power_balance_along_the_helix(params):
    """tau . q_dot = dE/dt: the actuators' power is the rate of kinetic + potential energy."""
    t = np.linspace(0.0, 0.6, 61)
    eta, ed, edd = helix(t)
    sol = S.solve(params, eta, ed, edd)
    power = np.einsum("ni,ni->n", sol.tau, sol.q_dot)
    h = T.SCREW_ENERGY_STEP
    dE = (-_energy(params, t + 2 * h) + 8 * _energy(params, t + h) - 8 * _energy(params, t - h)
          + _energy(params, t - 2 * h)) / (12 * h)  # fmt: skip
    np.testing.assert_allclose(power, dE, rtol=0, atol=T.SCREW_POWER * np.abs(power).max())
    assert np.abs(power).max() > 1.0  # the check has something to check


def test_power_balance_with_a_load_and_a_heavy_piston(params, rng):
    """With an external wrench at o' the actuators' power plus the load's equals dE/dt.

    piston_3 is given a mass and inertia so that its (otherwise massless) terms are exercised.
    """
    import dataclasses

    from pru_upr.parameters import BodyInertia

    bodies = dataclasses.replace(
        params.bodies, piston_3=BodyInertia(0.7, (0.003, -0.002, -0.01), (2e-4, 3e-4, 1.5e-4), name="piston_3")
    )
    heavy = dataclasses.replace(params, bodies=bodies)
    wrench = np.array([3.0, -7.0, 11.0, 0.4, -0.9, 0.2])
    t = np.linspace(0.0, 0.6, 31)
    eta, ed, edd = helix(t)
    sol = S.solve(heavy, eta, ed, edd, wrench)
    tool_twist = A.transport_twist(sol.platform_twist, K.tool_point(params.geometry, eta))
    load_power = A.reciprocal_product(np.broadcast_to(wrench, tool_twist.shape), tool_twist)
    power = np.einsum("ni,ni->n", sol.tau, sol.q_dot) + load_power

    def energy(tt):
        e, edt, _ = helix(tt)
        Tk, U = screw.mechanical_energy(heavy, e, edt)
        return (Tk + U).sum(axis=1)

    h = T.SCREW_ENERGY_STEP
    dE = (-energy(t + 2 * h) + 8 * energy(t + h) - 8 * energy(t - h) + energy(t - 2 * h)) / (12 * h)
    np.testing.assert_allclose(power, dE, rtol=0, atol=T.SCREW_POWER * np.abs(power).max())


def test_statics_are_the_gradient_of_potential_energy(params, rng):
    """At rest, tau_eta = dU/deta (virtual work of gravity alone), by finite differences."""
    eta = random_states(rng, 10)[0]
    sol = S.solve(params, eta, np.zeros(3), np.zeros(3))
    h = T.FD_STEP
    zero = np.zeros_like(eta)

    def U(e):
        return screw.mechanical_energy(params, e, zero)[1].sum(axis=1)

    grad = np.stack([(U(eta + h * e) - U(eta - h * e)) / (2 * h) for e in np.eye(3)], -1)
    np.testing.assert_allclose(sol.tau_eta, grad, rtol=0, atol=T.SCREW_STATICS * np.abs(grad).max())
    np.testing.assert_allclose(
        np.einsum("nji,nj->ni", sol.actuator_jacobian, sol.tau), sol.tau_eta, atol=T.SCREW_ACTUATOR_STATICS
    )


def test_external_wrench_statics(params, rng):
    """Without gravity, holding a load (f, m) at o' takes tau_eta = -(J_o'^T f + J_w^T m)."""
    import dataclasses

    weightless = dataclasses.replace(params, gravity=(0.0, 0.0, 0.0))
    eta = random_states(rng, 5)[0]
    f, m = rng.normal(size=3) * 10, rng.normal(size=3)
    tau_eta = S.solve(weightless, eta, np.zeros(3), np.zeros(3), np.concatenate([f, m])).tau_eta
    h = T.FD_STEP
    g = params.geometry
    J_tool = np.stack([(K.tool_point(g, eta + h * e) - K.tool_point(g, eta - h * e)) / (2 * h) for e in np.eye(3)], -1)
    J_w = K.twist_jacobian(eta)[:, :3]
    expected = -(np.einsum("nij,i->nj", J_tool, f) + np.einsum("nij,i->nj", J_w, m))
    np.testing.assert_allclose(tau_eta, expected, rtol=0, atol=T.SCREW_STATICS * np.abs(expected).max())


def test_reduced_inertia(params, rng):
    """M_eta: forces of unit accelerations at zero rates, no gravity; SPD; 2T = eta_dot M eta_dot."""
    import dataclasses

    eta, ed, _ = random_states(rng, 40)
    M = screw.reduced_inertia(params, eta)
    weightless = dataclasses.replace(params, gravity=(0.0, 0.0, 0.0))
    cols = [S.solve(weightless, eta, np.zeros(3), e).tau_eta for e in np.eye(3)]
    np.testing.assert_allclose(M, np.stack(cols, -1), rtol=0, atol=T.SCREW_SAME * np.abs(M).max())
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), atol=T.SCREW_SAME * np.abs(M).max())
    assert np.all(np.linalg.eigvalsh(M) > 0)
    Tk = screw.mechanical_energy(params, eta, ed)[0].sum(axis=1)
    np.testing.assert_allclose(2 * Tk, np.einsum("ni,nij,nj->n", ed, M, ed), rtol=T.SCREW_KINETIC_ENERGY)
    np.testing.assert_allclose(screw.reduced_inertia(params, eta[0]), M[0], atol=0)


def test_mirror_symmetry_of_limbs_1_and_2(params, rng):
    """At alpha = 0 with no alpha motion the mechanism and its loads are mirror symmetric: tau1 = tau2."""
    n = 20
    eta = np.column_stack([rng.uniform(0.12, 0.21, n), np.zeros(n), rng.uniform(-0.4, 0.4, n)])
    ed = np.column_stack([rng.normal(size=n) * 0.1, np.zeros(n), rng.normal(size=n)])
    edd = np.column_stack([rng.normal(size=n), np.zeros(n), rng.normal(size=n)])
    tau = screw.inverse_dynamics(params, eta, ed, edd)
    np.testing.assert_allclose(tau[:, 0], tau[:, 1], rtol=T.SCREW_SAME, atol=T.SCREW_SAME)


def test_shapes_broadcasting_and_read_only_inputs(params, reference_state):
    eta, ed, edd = (np.array(x) for x in reference_state)
    before = [x.copy() for x in (eta, ed, edd)]
    single = screw.inverse_dynamics(params, eta, ed, edd)
    assert single.shape == (3,)
    batch = screw.inverse_dynamics(params, np.tile(eta, (4, 1)), ed, np.tile(edd, (4, 1)))
    assert batch.shape == (4, 3)
    np.testing.assert_allclose(batch, np.broadcast_to(single, (4, 3)), atol=0)
    for x, y in zip((eta, ed, edd), before, strict=True):
        np.testing.assert_array_equal(x, y)
    sol = screw.solve(params, eta, ed, edd)
    assert sol.body_twists.shape == (7, 6) and sol.limb_jacobians.shape == (3, 6, 4)
    assert screw.reduced_inertia(params, np.tile(eta, (2, 1))).shape == (2, 3, 3)


def test_errors(params, reference_state):
    eta, ed, edd = reference_state
    with pytest.raises(InputError):
        screw.inverse_dynamics(params, eta[:2], ed, edd)
    with pytest.raises(InputError):
        screw.inverse_dynamics(params, [eta[0], np.nan, eta[2]], ed, edd)
    with pytest.raises(InputError):
        screw.inverse_dynamics(params, np.tile(eta, (3, 1)), np.tile(ed, (2, 1)), edd)
    with pytest.raises(InputError):
        screw.inverse_dynamics(params, eta, ed, edd, wrench=np.ones(5))
    with pytest.raises(WorkspaceError):
        screw.inverse_dynamics(params, [0.3, 0.0, 0.0], ed, edd)  # link 1 cannot reach
    # J_d loses rank: the check raises with the sample index
    bad = np.zeros((3, 3, 2))
    bad[:, :, 0] = -np.eye(3)  # det -1: the paper's assembly mode
    bad[:, :, 1] = [[1, 0, 0], [0, 1, 0], [1, 1, 0]]
    with pytest.raises(SingularityError) as info:
        S._check_actuator(bad, np.array([[0.13, 0.0, 0.0], [0.13, 0.1, 0.0]]), params)
    assert info.value.index == 1 and info.value.kind == "actuator"
    bad[:, :, 1] = np.eye(3)  # det +1: the other assembly mode, however well conditioned
    with pytest.raises(SingularityError) as info:
        S._check_actuator(bad, np.array([[0.13, 0.0, 0.0], [0.13, 0.1, 0.0]]), params)
    assert info.value.index == 1 and info.value.kind == "crossing"


def test_public_names_exist():
    for name in screw.__all__:
        assert hasattr(screw, name), name
    assert screw.__all__ == sorted(screw.__all__)


def test_screw_package_never_imports_pinocchio():
    """Run the solver in a fresh interpreter where Pinocchio cannot be imported at all."""
    res = run_without_pinocchio(
        """
        import numpy as np
        import pru_upr.screw as screw
        from pru_upr.parameters import Parameters

        p = Parameters.paper()
        state = ([0.1301853648, 0.0679658323, 0.1809196210], [0.1, 0.1, -0.8], [0, -0.8, -1.7])
        tau = screw.inverse_dynamics(p, *state, backend="numpy")
        M = screw.reduced_inertia(p, [0.15, 0.0, 0.0], backend="numpy")
        assert np.all(np.isfinite(tau)) and np.all(np.isfinite(M))
        r = screw.reactions(p, *state)  # weld reactions from the same screws
        assert np.all(np.isfinite(r.wrenches)) and r.residual < 1e-9 and np.allclose(r.tau, tau, rtol=1e-12)
        try:  # the compiled backend too, threaded (N >= 512) and not, when numba is installed
            import numba  # noqa: F401
        except ImportError:
            pass
        else:
            big = np.tile(np.asarray(state), (600, 1, 1)).transpose(1, 0, 2)
            tau_c = screw.inverse_dynamics(p, *state, backend="compiled")
            tau_b = screw.inverse_dynamics(p, *big, backend="compiled")
            M_c = screw.reduced_inertia(p, np.tile([0.15, 0.0, 0.0], (600, 1)), backend="compiled")
            assert "pru_upr.screw._kernel" in sys.modules
            assert np.allclose(tau_c, tau, rtol=1e-13, atol=0) and np.allclose(tau_b, tau, rtol=1e-13, atol=0)
            assert np.allclose(M_c, M, rtol=1e-13, atol=1e-13 * np.abs(M).max())
        """,
        timeout=120,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "blocked [] loaded []" in res.stdout
