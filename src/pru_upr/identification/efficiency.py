"""The drives' efficiencies as unknowns of the fit: what motor-side forces determine (issue 25).

The motor side of actuator i supplies (:func:`pru_upr.drives.motor_torque` times 2 pi / lead)

    f_i = g_i L_i + m_a,i q_ddot_i,   L_i = Y_i pi_lin (rigid forces and friction),

with ``g_i = 1 / e_i`` while the motor drives the load (``L_i q_dot_i >= 0``) and
``g_i = b_i`` while the load drives the motor (e_i, b_i the forward and back efficiencies).
Scaling every mass, first moment, inertia and friction by k, every e_i by k and every b_i by
1 / k leaves every f_i unchanged (the armature m_a, on the motor side, is not scaled): the data
determine the inertial parameters only up to one scale shared with the forward efficiencies.
What they do determine is written with the scale ``kappa = (e_1 e_2 e_3)^(1/3)``, the geometric
mean of the forward efficiencies:

- the **scaled** parameters ``theta = pi_lin / kappa`` (base combinations, friction included);
- the **forward gains** ``u_i = kappa / e_i`` (their product is 1: only the ratios
  ``e_i / e_j`` between actuators are determined) and the **back gains** ``w_i = kappa b_i``;
  so ``e_i b_i = w_i / u_i``, forward times back efficiency per actuator, is determined;
- the armatures m_a,i, absolutely.

The branch of a sample depends on the sign of ``L_i q_dot_i`` only, which the scale does not
change, so given theta the model is linear in (theta, m_a) once the six gains are fixed, and
linear in the gains once theta is fixed. :func:`fit_gains` solves it by variable projection:
the five free log-gains are found by L-BFGS-B (``scipy.optimize.minimize``, exact gradient) on the
residual of the linear least squares in (theta, m_a) that they leave, which is formed from
per-axis, per-branch normal-equation blocks computed once per branch pattern; then the branches
are re-decided from the fitted L and the fit repeated until none changes.

The scale kappa is fixed by what the user knows: a **payload run** (the same kind of motion with
a known mass at a known point of the platform adds ``g_i Y_i pi_payload`` with pi_payload
known, i.e. a column whose coefficient is ``1 / kappa``, found by the same fit), a **known
combination** of standard parameters that the data determine on their own (see
:func:`determined_alone`), or else the nominal set's forward efficiencies (said in the report).
Efficiencies <= 1 bound kappa by the data alone: ``max_i w_i <= kappa <= min_i u_i``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: The sentence every report and docs page states about the scale.
SCALE_STATEMENT = (
    "Motor-side forces determine the inertial parameters only up to a common scale shared with the "
    "forward efficiencies: scaling every mass, moment and friction by k, each forward efficiency by k "
    "and each back efficiency by 1/k leaves every motor-side force unchanged."
)
logger = logging.getLogger(__name__)

#: Weight of the pull of (theta, m_a) towards their nominal values, per squared column norm: it
#: only decides directions the data leave free (an armature and the mass moving with its slider
#: when forward and back gains coincide, i.e. a lossless drive).
RIDGE = 1e-9
#: Largest |log gain| the search may reach (efficiency 0.05 to 1 / 0.05 x kappa).
MAX_LOG_GAIN = 3.0
#: An actuator whose forward x back efficiency is within this many standard deviations of 1 is
#: taken as lossless (its back gain tied to its forward gain, :func:`fit_gains`).
TIE_SIGMAS = 3.0
#: BFGS iterations at most per branch pattern.
GAIN_ITERATIONS = 200
#: Fits at most while the branches settle.
BRANCH_FITS = 6
#: The gains of the start (a typical ball screw, 0.9 forward and back) when the nominal set's
#: drives are lossless, which would merge the armature with the slider masses in the start.
START_EFFICIENCY = 0.9


def design_gains(forward: Array, back: Array) -> Array:
    """(3, 2) gains (1 / e_i, b_i) of a drive set, a (nearly) lossless drive taken as :data:`START_EFFICIENCY`.

    The start of the fit and the excitation's design use them: equal forward and back gains
    would merge each armature with the masses moving with its slider.
    """
    e = np.asarray(forward, dtype=np.float64).copy()
    b = np.asarray(back, dtype=np.float64).copy()
    lossless = e * b > 0.98
    e[lossless] = b[lossless] = START_EFFICIENCY
    return np.stack([1.0 / e, b], axis=1)


@dataclass(frozen=True)
class Blocks:
    """Normal-equation blocks per axis i and branch k (0 forward, 1 back) of one branch pattern.

    Attributes:
        A: (3, 2, p, p) X^T X of the gained columns X over the rows of (i, k).
        B: (3, 2, p) X^T q_ddot_i.
        C: (3, 2) q_ddot_i . q_ddot_i.
        bx: (3, 2, p) X^T y.
        ba: (3, 2) q_ddot_i . y.
        yy: (3, 2) y . y.
        count: (3, 2) rows of each block.
    """

    A: Array
    B: Array
    C: Array
    bx: Array
    ba: Array
    yy: Array
    count: NDArray[np.int64]


def blocks(X: Array, qdd: Array, y: Array, used: NDArray[np.bool_], forward: NDArray[np.bool_]) -> Blocks:
    """The :class:`Blocks` of gained columns X (n, 3, p), armature columns qdd (n, 3), forces y (n, 3)."""
    p = X.shape[2]
    A = np.zeros((3, 2, p, p))
    B = np.zeros((3, 2, p))
    bx = np.zeros((3, 2, p))
    C, ba, yy = np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2))
    count = np.zeros((3, 2), dtype=np.int64)
    for i in range(3):
        for k, mask in enumerate((forward[:, i], ~forward[:, i])):
            rows = used[:, i] & mask
            Xi = np.ascontiguousarray(X[rows, i])
            qi, yi = qdd[rows, i], y[rows, i]
            A[i, k] = np.einsum("ij,ik->jk", Xi, Xi)
            B[i, k] = np.einsum("ij,i->j", Xi, qi)
            bx[i, k] = np.einsum("ij,i->j", Xi, yi)
            C[i, k], ba[i, k], yy[i, k] = qi @ qi, qi @ yi, yi @ yi
            count[i, k] = int(rows.sum())
    return Blocks(A, B, C, bx, ba, yy, count)


#: d log g (3, 2, flattened) / d z (5,).
DLOG = np.zeros((6, 5))
DLOG[0, 0] = DLOG[2, 1] = 1.0
DLOG[4, 0] = DLOG[4, 1] = -1.0
DLOG[1, 2] = DLOG[3, 3] = DLOG[5, 4] = 1.0


def dlog(tied: NDArray[np.bool_] | None = None) -> Array:
    """D log g / d z (6, 5); a tied actuator's back gain is its forward gain (w_i = u_i)."""
    D = DLOG.copy()
    if tied is not None:
        for i in np.flatnonzero(tied):
            D[2 * i + 1] = D[2 * i]
    return D


def gains_of(z: Array, tied: NDArray[np.bool_] | None = None) -> Array:
    """(3, 2) gains (u_i, w_i) of the five free log-gains z: log u_3 = -log u_1 - log u_2."""
    return np.exp(dlog(tied) @ z).reshape(3, 2)


def z_of(gains: Array) -> Array:
    """The five free log-gains of (3, 2) gains, after normalising the product of the u_i to 1."""
    lg = np.log(np.asarray(gains, dtype=np.float64))
    shift = lg[:, 0].mean()
    return np.array([lg[0, 0] - shift, lg[1, 0] - shift, *(lg[:, 1] - shift)])


def system(bl: Blocks, gains: Array, weight: Array) -> tuple[Array, Array, float]:
    """Weighted normal equations (G, r, y^T W y) in x = (theta (p), m_a (3)) for fixed gains."""
    p = bl.A.shape[2]
    sg = weight[:, None] * gains  # (3, 2)
    G = np.zeros((p + 3, p + 3))
    G[:p, :p] = np.einsum("ik,ikab->ab", sg * gains, bl.A)
    G[:p, p:] = np.einsum("ik,ika->ai", sg, bl.B)
    G[p:, :p] = G[:p, p:].T
    G[p:, p:] = np.diag(weight * bl.C.sum(axis=1))
    r = np.concatenate([np.einsum("ik,ika->a", sg, bl.bx), weight * bl.ba.sum(axis=1)])
    return G, r, float(np.sum(weight[:, None] * bl.yy))


@dataclass(frozen=True)
class GainFit:
    """The result of :func:`fit_gains` for one branch pattern and one set of weights.

    Attributes:
        x: (p + 3,) theta then the three armatures.
        gains: (3, 2) u_i (forward) and w_i (back); the product of the u_i is 1.
        cost: The weighted residual sum of squares (with the ridge).
        axis_sse: (3,) unweighted residual sum of squares per axis.
        iterations: BFGS iterations.
    """

    x: Array
    gains: Array
    cost: float
    axis_sse: Array
    iterations: int


def _solve(bl: Blocks, gains: Array, weight: Array, prior: Array, ridge: Array) -> tuple[Array, float]:
    G, r, yy = system(bl, gains, weight)
    R = np.diag(ridge * np.maximum(np.diag(G), 1e-300))
    x = np.asarray(np.linalg.solve(G + R, r + R @ prior), dtype=np.float64)
    cost = yy - 2.0 * r @ x + x @ G @ x + (x - prior) @ R @ (x - prior)
    return x, float(cost)


def axis_sse(bl: Blocks, gains: Array, x: Array) -> Array:
    """(3,) residual sum of squares per axis of the model (gains, x) on the blocks' rows."""
    p = bl.A.shape[2]
    th, a = x[:p], x[p:]
    out = np.zeros(3)
    for i in range(3):
        for k in range(2):
            g = gains[i, k]
            out[i] += (
                bl.yy[i, k]
                - 2.0 * g * th @ bl.bx[i, k]
                - 2.0 * a[i] * bl.ba[i, k]
                + g * g * th @ bl.A[i, k] @ th
                + 2.0 * g * a[i] * th @ bl.B[i, k]
                + a[i] ** 2 * bl.C[i, k]
            )
    return np.maximum(out, 0.0)


def fit_gains(
    bl: Blocks,
    start: Array,
    weight: Array,
    prior: Array,
    ridge: float = RIDGE,
    tied: NDArray[np.bool_] | None = None,
) -> GainFit:
    """Variable projection (module docstring): the gains minimising the linear fit's residual.

    Args:
        bl: Blocks of the branch pattern.
        start: (3, 2) starting gains.
        weight: (3,) weight of each axis (1 / sigma_i^2).
        prior: (p + 3,) values x is pulled towards by the ridge.
        ridge: Ridge weight per squared column norm (:data:`RIDGE`).
        tied: (3,) actuators whose back gain is held equal to the forward one (a drive the data
            cannot tell from lossless: its armature and the masses moving with its slider then
            merge, and the ridge keeps the nominal split).
    """
    D = dlog(tied)
    p = bl.A.shape[2]
    rid = np.full(p + 3, ridge)
    scale = max(float(np.sum(weight[:, None] * bl.yy)), 1e-300)

    def objective(z: Array) -> tuple[float, Array]:
        g = gains_of(z, tied)
        x, cost = _solve(bl, g, weight, prior, rid)
        th, a = x[:p], x[p:]
        # envelope theorem: d cost / d g_ik with x held at its optimum
        tAt = np.einsum("a,ikab,b->ik", th, bl.A, th)
        dg = 2.0 * weight[:, None] * (g * tAt + a[:, None] * np.einsum("a,ika->ik", th, bl.B) - bl.bx @ th)
        grad = D.T @ (dg * g).ravel()
        return cost / scale, grad / scale

    z0 = z_of(start)
    bounds = [(-MAX_LOG_GAIN, MAX_LOG_GAIN)] * 5
    res = scipy.optimize.minimize(
        objective, z0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": GAIN_ITERATIONS, "ftol": 1e-15}
    )
    g = gains_of(res.x, tied)
    x, cost = _solve(bl, g, weight, prior, rid)
    return GainFit(x=x, gains=g, cost=cost, axis_sse=axis_sse(bl, g, x), iterations=int(res.nit))


def covariance(bl: Blocks, gains: Array, x: Array, weight: Array, tied: NDArray[np.bool_] | None = None) -> Array:
    """Covariance (p + 8, p + 8) of (theta, m_a, z) from the weighted Gauss-Newton matrix.

    z are the five free log-gains (:func:`gains_of`). Directions the data leave free get a
    pseudo-inverse (their variance is then not meaningful and is reported as such by the caller).
    """
    p = bl.A.shape[2]
    th = x[:p]
    G, _, _ = system(bl, gains, weight)
    # d f / d log g_ik = g_ik X theta on the rows of (i, k)
    Jlin_lg = np.zeros((p, 6))
    Ja_lg = np.zeros((3, 6))
    Jlg = np.zeros(6)
    for i in range(3):
        for k in range(2):
            c = 2 * i + k
            g = gains[i, k]
            Jlin_lg[:, c] = weight[i] * g * g * (bl.A[i, k] @ th)
            Ja_lg[i, c] = weight[i] * g * (bl.B[i, k] @ th)
            Jlg[c] = weight[i] * g * g * (th @ bl.A[i, k] @ th)
    F = np.zeros((p + 8, p + 8))
    F[: p + 3, : p + 3] = G
    D = dlog(tied)
    cross = np.concatenate([Jlin_lg, Ja_lg]) @ D  # (p + 3, 5)
    F[: p + 3, p + 3 :] = cross
    F[p + 3 :, : p + 3] = cross.T
    F[p + 3 :, p + 3 :] = D.T @ np.diag(Jlg) @ D
    d = np.sqrt(np.maximum(np.diag(F), 1e-300))
    return np.linalg.pinv(F / np.outer(d, d), rcond=1e-12) / np.outer(d, d)
