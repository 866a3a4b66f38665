"""The physically consistent estimate and its Parameters form (steps 6-7 of :mod:`.estimate`).

6. **Physically consistent estimate** (cvxpy, Clarabel): the 79 standard parameters that fit
   the same weighted data, with every body's 4x4 pseudo-inertia positive semidefinite (the
   exact condition for a rigid body to exist: Wensing, Kim and Slotine 2017), masses >= 0
   (>= :data:`MIN_MASS` for the bodies that have mass in the nominal set), friction and
   armature >= 0. The standard parameters the data do not determine are pulled towards the
   nominal set by a small regulariser (weight :data:`PRIOR_WEIGHT` on unit-norm columns).
7. **A full Parameters**: a :class:`~pru_upr.parameters.BodyInertia` holds principal moments
   along the body axes, so the consistent estimate is mapped onto that form by a bounded
   nonlinear least squares (``scipy.optimize.least_squares``) on (mass, centroid, second
   moments s >= 0) per body, started from the SDP solution and fitting the same objective.
   Any s >= 0 is a rigid body; a ``BodyInertia`` needs its moments > 0, so second moments are
   then floored at :data:`SECOND_MOMENT_FLOOR` times the largest (the nearest valid set: each
   floored body is listed in the result, and :func:`to_parameters` never raises on a fit).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from pru_upr.errors import ConvergenceError
from pru_upr.identification import layout as L
from pru_upr.parameters import BODY_NAMES, Parameters

Array = NDArray[np.float64]

#: Smallest mass (kg) of a body that has mass in the nominal set.
MIN_MASS = 1e-3
#: Evaluations at most of the nonlinear fit that maps the SDP estimate onto Parameters (step 7).
NLS_EVALUATIONS = 100
#: Weight of the pull towards the nominal set, per unit-norm column (see module docstring).
PRIOR_WEIGHT = 1e-6
#: Floor of a body's second moments about its centroid, relative to the largest of all bodies.
SECOND_MOMENT_FLOOR = 1e-6


def gram(A: Array, y: Array) -> tuple[Array, Array]:
    """A^T A and A^T y, the normal equations the fits below work on.

    Forming them is one pass over the tall (3N x r) matrix, while a QR of it was many times
    slower on a loaded machine; with unit-norm columns and the condition numbers an excitation
    has (< 1e5), the squared condition stays far from double precision's limit. numpy's own
    einsum loop is used rather than BLAS: on a machine whose cores are busy, a multithreaded
    BLAS call on these shapes was measured 10-30 times slower than a single-threaded one.
    """
    return np.einsum("ij,ik->jk", A, A), np.einsum("ij,i->j", A, y)


def root(G: Array, b: Array) -> tuple[Array, Array]:
    """(R, z) with ``R^T R = G`` and ``R^T z = b`` (where G is regular).

    So ``|R x - z|^2 = x^T G x - 2 b^T x + const``.
    """
    lam, V = np.linalg.eigh(G)
    lam = np.clip(lam, 0.0, None)
    root = np.sqrt(lam)
    R = root[:, None] * V.T
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(root > 1e-12 * root.max(), (V.T @ b) / root, 0.0)
    return R, z


def must_have_mass(nominal: Parameters) -> list[bool]:
    """Per body of BODY_NAMES: whether it has mass in the nominal set (then its mass >= MIN_MASS)."""
    return [getattr(nominal.bodies, b).mass > 0 for b in BODY_NAMES]


#: Typical magnitude of each kind of standard parameter, the unit the fits work in: masses
#: 1 kg, first moments 0.1 kg m, inertias 0.01 kg m^2, armature 10 kg, viscous 100 N s/m,
#: Coulomb 10 N (so that the solver sees numbers near 1).
TYPICAL = np.concatenate(
    [np.tile([1.0, 0.1, 0.1, 0.1, *([0.01] * 6)], len(BODY_NAMES)), np.tile([10.0, 100.0, 10.0], 3)]
)


def reduced_system(full: Array, y: Array, w: Array) -> tuple[Array, Array, Array]:
    """(R, z, D): ``|R x - z|^2 = |W (full pi - y)|^2 / M + const`` for x = pi / TYPICAL.

    R (79, 79) is a square root of the weighted, rescaled normal matrix (the data in 79
    numbers, :func:`root`); D (79,) the column norms that weight the prior, floored at 1e-3 of
    the largest so that parameters the data never see are still pulled towards the nominal set.
    """
    m = full.shape[0]
    A = full * (w / np.sqrt(m))[:, None] * TYPICAL
    G, b = gram(A, y * w / np.sqrt(m))
    R, z = root(G, b)
    D = np.sqrt(np.diag(G))
    return R, z, np.maximum(D, 1e-3 * D.max())


def consistent_fit(reduced: tuple[Array, Array, Array], nominal: Parameters, solver: str) -> tuple[Array, str]:
    """The SDP of the module docstring, step 6: (79,) standard parameters and cvxpy's status."""
    import cvxpy as cp

    R, z, D = reduced
    x0 = L.parameter_vector(nominal) / TYPICAL
    # one 4x4 PSD variable per body, its pseudo-inertia; pi_b is a fixed linear map of vec(J_b)
    basis = np.zeros((16, 4, 4))
    for i in range(4):
        for j in range(4):
            basis[i + 4 * j, i, j] = 1.0  # cvxpy's vec is column-major
    vec_to_pi = L.vector_from_pseudo_inertia(basis).T  # (10, 16)
    massive = must_have_mass(nominal)
    Js = [cp.Variable((4, 4), PSD=True) for _ in BODY_NAMES]
    drives = cp.Variable(L.N_PARAMETERS - L.N_BODY_PARAMETERS, nonneg=True)
    pi = cp.hstack([vec_to_pi @ cp.vec(J, order="F") for J in Js] + [drives])
    x = cp.multiply(1.0 / TYPICAL, pi)
    cons = [J[3, 3] >= (MIN_MASS if massive[k] else 0.0) for k, J in enumerate(Js)]
    obj = cp.sum_squares(R @ x - z) + PRIOR_WEIGHT * cp.sum_squares(cp.multiply(D, x - x0))
    prob = cp.Problem(cp.Minimize(obj), cons)
    try:
        prob.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise ConvergenceError(f"the consistent (SDP) fit failed in {solver}: {exc}") from exc
    if pi.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise ConvergenceError(f"the consistent (SDP) fit ended with status {prob.status!r} in {solver}")
    return np.asarray(pi.value, dtype=np.float64), str(prob.status)


def _theta_of(pi: Array, nominal: Parameters) -> Array:
    """(m, c, s) per body and the nine drive numbers from standard parameters (start of step 7)."""
    out = []
    for name in BODY_NAMES:
        p = pi[L.body_slice(name)]
        m = max(float(p[0]), 0.0)
        if m <= 1e-9:
            out += [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            continue
        _, c, I_c = L.centroidal(p)
        S = 0.5 * np.trace(I_c) * np.eye(3) - I_c  # second moments about the centroid
        out += [m, *c, *np.clip(np.diag(S), 0.0, None)]
    out += list(np.clip(pi[L.N_BODY_PARAMETERS :], 0.0, None))
    return np.array(out)


_EYE = np.eye(3)
_SYM_I = np.array([0, 0, 1, 0, 1, 2])
_SYM_J = np.array([0, 1, 1, 2, 2, 2])
#: d moments / d s: moment i is the sum of the two second moments other than i
_DMOM = 1.0 - np.eye(3)


def _pi_of(theta: Array) -> tuple[Array, Array]:
    """Standard parameters (79,) of theta and their Jacobian (79, len(theta)), all bodies at once."""
    nb = len(BODY_NAMES)
    T = theta[: 7 * nb].reshape(nb, 7)
    m, c, s = T[:, 0], T[:, 1:4], T[:, 4:7]
    moments = s @ _DMOM  # (nb, 3)
    cc = np.einsum("bi,bi->b", c, c)
    shift = cc[:, None, None] * _EYE - c[:, :, None] * c[:, None, :]  # (nb, 3, 3)
    I_o = moments[:, :, None] * _EYE + m[:, None, None] * shift
    body = np.concatenate([m[:, None], m[:, None] * c, I_o[:, _SYM_I, _SYM_J]], axis=1)  # (nb, 10)
    pi = np.concatenate([body.ravel(), theta[7 * nb :]])
    Jb = np.zeros((nb, 10, 7))
    Jb[:, 0, 0] = 1.0
    Jb[:, 1:4, 0] = c
    Jb[:, 4:, 0] = shift[:, _SYM_I, _SYM_J]
    Jb[:, 1:4, 1:4] = m[:, None, None] * _EYE
    # d shift / d c_j = 2 c_j 1 - e_j c^T - c e_j^T
    dshift = (
        2.0 * c[:, :, None, None] * _EYE
        - _EYE[None, :, :, None] * c[:, None, None, :]
        - c[:, None, :, None] * _EYE[None, :, None, :]
    )  # (nb, j, 3, 3)
    Jb[:, 4:, 1:4] = m[:, None, None] * np.swapaxes(dshift[:, :, _SYM_I, _SYM_J], 1, 2)
    Jb[:, 4:, 4:7] = (_DMOM[:, :, None] * _EYE)[:, _SYM_I, _SYM_J].T[None]  # d I / d s_j: diag(_DMOM[j])
    jac = np.zeros((L.N_PARAMETERS, theta.size))
    for k in range(nb):
        jac[10 * k : 10 * k + 10, 7 * k : 7 * k + 7] = Jb[k]
    nd = L.N_PARAMETERS - L.N_BODY_PARAMETERS
    jac[L.N_BODY_PARAMETERS :, 7 * nb :] = np.eye(nd)
    return pi, jac


def to_parameters(
    reduced: tuple[Array, Array, Array],
    consistent: Array,
    nominal: Parameters,
    efficiency: Array,
    back_efficiency: Array,
) -> tuple[Parameters, tuple[str, ...]]:
    """Step 7 of the module docstring: a Parameters fitting the data as the SDP does."""
    R, z, D = reduced
    x0 = L.parameter_vector(nominal) / TYPICAL
    pull = np.sqrt(PRIOR_WEIGHT) * D
    A = np.concatenate([R, np.diag(pull)]) / TYPICAL
    b = np.concatenate([z, pull * x0])

    def residual(theta: Array) -> Array:
        return A @ _pi_of(theta)[0] - b

    def jacobian(theta: Array) -> Array:
        return A @ _pi_of(theta)[1]

    theta0 = _theta_of(consistent, nominal)
    massive = must_have_mass(nominal)
    lo = np.full(theta0.size, -np.inf)
    hi = np.full(theta0.size, np.inf)
    for k in range(len(BODY_NAMES)):
        lo[7 * k] = MIN_MASS if massive[k] else 0.0
        lo[7 * k + 4 : 7 * k + 7] = 0.0
        lo[7 * k + 1 : 7 * k + 4] = -1.0  # centroids within a metre of the body origin
        hi[7 * k + 1 : 7 * k + 4] = 1.0
    lo[7 * len(BODY_NAMES) :] = 0.0
    theta0 = np.clip(theta0, lo, hi)
    theta0[lo == hi] = lo[lo == hi]
    sol = scipy.optimize.least_squares(
        residual, theta0, jac=jacobian, bounds=(lo, hi), x_scale="jac", max_nfev=NLS_EVALUATIONS, tr_solver="lsmr"
    )
    theta = sol.x.copy()
    # the nearest valid set: a BodyInertia with mass has moments > 0, so floor the second moments
    floor = SECOND_MOMENT_FLOOR * max(
        float(theta[[7 * k + j for k in range(len(BODY_NAMES)) for j in (4, 5, 6)]].max()), 1e-12
    )
    notes = []
    for k, name in enumerate(BODY_NAMES):
        s = theta[7 * k + 4 : 7 * k + 7]
        if theta[7 * k] > 1e-9 and (s < floor).any():
            notes.append(
                f"{name}: second moments about the centroid {np.array2string(s, precision=3)} kg m^2 floored at "
                f"{floor:.3g} kg m^2 (a body's principal moments must be > 0)"
            )
            theta[7 * k + 4 : 7 * k + 7] = np.maximum(s, floor)
    pi = _pi_of(theta)[0]
    for k, name in enumerate(BODY_NAMES):  # a body without mass carries nothing
        if theta[7 * k] <= 1e-9 and not massive[k]:
            pi[L.body_slice(name)] = 0.0
    params = L.parameters_from_vector(pi, nominal, products="drop", name=f"{nominal.name} identified")
    d0, d1, d2 = (
        dataclasses.replace(d, efficiency=float(e), back_efficiency=float(b))
        for d, e, b in zip(params.drives, efficiency, back_efficiency, strict=True)
    )
    return dataclasses.replace(params, drives=(d0, d1, d2)), tuple(notes)
