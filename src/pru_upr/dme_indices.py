"""The dynamic manipulability indices of a batch of poses, in closed form (paper eqs. 52-55).

The maths of :mod:`pru_upr.manipulability` (whose docstring derives it): the plane of the
rank-2 Jacobians ``J~_R`` and ``J~_T``, the 2x2 singular values within it, the ellipses of
eq. (53), and each pose's status. Pure numpy on (N, ...) arrays; never raises on a bad pose.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pru_upr import kinematics as kin

Array = NDArray[np.float64]

#: sigma_3 / sigma_1 of J~_R or J~_T above this: the matrix is not rank 2 as eq. (54) assumes.
RANK_TOLERANCE: float = 1e-8

#: sigma_2 / sigma_1 of J~_R or J~_T below this: rank 1, the DME degenerates (a singularity).
DEGENERATE_RATIO: float = 1.0 / kin.SINGULAR_CONDITION


def cross(a: Array, b: Array) -> Array:
    """Cross products of (..., 3) arrays (faster than np.cross for large batches)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def plane(J: Array) -> tuple[Array, Array, Array]:
    """The plane spanned by the columns of rank-2 matrices J (N, 3, 3).

    Returns:
        ``(B, rank_defect, degeneracy)``: an orthonormal basis (N, 3, 2) of the plane; the
        out-of-plane part ``|n^T J| / |J|`` (N,) (zero for rank 2, the analogue of
        sigma_3 / sigma_1); and sigma_2 / sigma_1 of J (N,) (zero for rank 1).
    """
    cols = np.swapaxes(J, 1, 2)  # (N, 3 columns, 3)
    c = cross(cols[:, [0, 1, 2]], cols[:, [1, 2, 0]])  # the three column-pair normals
    k = np.argmax(np.einsum("nki,nki->nk", c, c), axis=1)
    n = c[np.arange(J.shape[0]), k]
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = n / nn
        # a unit vector normal to n: n x e_j with e_j the axis least aligned with n
        e = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
        b1 = cross(n, e)
        b1 = b1 / np.linalg.norm(b1, axis=-1, keepdims=True)
        b2 = cross(n, b1)
        B = np.stack([b1, b2], axis=-1)
        norm = np.sqrt(np.einsum("nij,nij->n", J, J))
        rank_defect = np.linalg.norm(np.einsum("ni,nij->nj", n, J), axis=-1) / norm
        K = np.einsum("nia,nij->naj", B, J)  # J = B K (2 x 3), K of full row rank
        s1, s2 = singular_values_2(K[:, 0], K[:, 1])
        degeneracy = s2 / s1
    return B, rank_defect, degeneracy


def singular_values_2(g1: Array, g2: Array) -> tuple[Array, Array]:
    """Singular values (larger, smaller) of the (N, 3, 2) matrices with columns g1, g2 (N, 3).

    From the 2x2 Gram matrix: ``s1^2`` is its larger eigenvalue and ``s1 s2 = |g1 x g2|``
    (Lagrange's identity), which keeps the small one accurate.
    """
    a = np.einsum("ni,ni->n", g1, g1)
    d = np.einsum("ni,ni->n", g2, g2)
    b = np.einsum("ni,ni->n", g1, g2)
    lam1 = 0.5 * (a + d) + np.hypot(0.5 * (a - d), b)
    s1 = np.sqrt(lam1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s2 = np.linalg.norm(cross(g1, g2), axis=-1) / s1
    return s1, s2


def ellipse(Mt: Array, J: Array) -> dict[str, Array]:
    """Index, semi-axes and singular values of ``A = M~ J~^+`` for rank-2 J (eqs. 53-55).

    With the columns of J spanning a plane with orthonormal basis B, ``J = B K`` and
    ``J^+ = K^+ B^T`` (K is 2x3 of full row rank), so ``A = G B^T`` with ``G = M~ K^+`` (3x2):
    the nonzero singular values of A are those of G and its right singular vectors are
    ``B v``, v the eigenvectors of the 2x2 ``G^T G``, all in closed form. The third singular
    value of A is zero by construction (this is the rank-2 truncation of the pseudo-inverse).

    Returns:
        ``omega`` (N,), ``axes`` (N, 3, 3), ``sigma`` (N, 3), ``rank_defect`` (N,),
        ``degeneracy`` (N,).
    """
    B, rank_defect, degeneracy = plane(J)
    K = np.einsum("nia,nij->naj", B, J)  # (N, 2, 3)
    KKt = np.einsum("naj,nbj->nab", K, K)
    det = KKt[:, 0, 0] * KKt[:, 1, 1] - KKt[:, 0, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = (
            np.stack([np.stack([KKt[:, 1, 1], -KKt[:, 0, 1]], -1), np.stack([-KKt[:, 1, 0], KKt[:, 0, 0]], -1)], -2)
            / det[:, None, None]
        )
        G = Mt @ (np.swapaxes(K, 1, 2) @ inv)  # M~ K^+, K^+ = K^T (K K^T)^-1
        g1, g2 = G[..., 0], G[..., 1]
        s1, s2 = singular_values_2(g1, g2)
        # eigenvectors of [[a, b], [b, d]] = G^T G: angle of the larger one
        a = np.einsum("ni,ni->n", g1, g1)
        d = np.einsum("ni,ni->n", g2, g2)
        b = np.einsum("ni,ni->n", g1, g2)
        th = 0.5 * np.arctan2(2.0 * b, a - d)
        c, s = np.cos(th), np.sin(th)
        v1 = B[..., 0] * c[:, None] + B[..., 1] * s[:, None]  # right singular vector of s1
        v2 = B[..., 1] * c[:, None] - B[..., 0] * s[:, None]  # ... of s2
        axes = np.zeros_like(J)
        axes[:, :, 0] = v2 / s2[:, None]  # the longest semi-axis: the smallest singular value
        axes[:, :, 1] = v1 / s1[:, None]
        omega = s2 / s1
    sigma = np.stack([s1, s2, np.zeros_like(s1)], axis=-1)
    return {"omega": omega, "axes": axes, "sigma": sigma, "rank_defect": rank_defect, "degeneracy": degeneracy}


def indices(Jd: Array, Je: Array, M_eta: Array) -> dict[str, Array]:
    """Every DME quantity for (N,) poses from J_d (N,3,3), J_e (N,6,3), M_eta (N,3,3); never raises.

    Returns arrays with NaN where J_d cannot be inverted, plus the status arrays
    ``rank_defect`` (N,): the larger over R, T of the out-of-plane part of J~ (the analogue of
    sigma_3 / sigma_1) and ``degeneracy`` (N,): the smaller over R, T of sigma_2 / sigma_1 of J~.
    """
    n = Jd.shape[0]
    fin: NDArray[np.bool_] = np.all(np.isfinite(Jd), axis=(1, 2)) & np.all(np.isfinite(M_eta), axis=(1, 2))
    Jd0 = np.where(fin[:, None, None], Jd, np.eye(3))
    fin &= np.abs(np.linalg.det(Jd0)) > 0
    Jd_inv = np.linalg.inv(np.where(fin[:, None, None], Jd0, np.eye(3)))
    Mt = np.swapaxes(Jd_inv, 1, 2) @ np.where(fin[:, None, None], M_eta, 0.0) @ Jd_inv  # eq. 52
    Jt = Je @ Jd_inv
    out: dict[str, Array] = {"actuator_inertia": Mt}
    rank_defect = np.zeros(n)
    degeneracy = np.ones(n)
    for key, rows in (("r", slice(0, 3)), ("t", slice(3, 6))):
        e = ellipse(Mt, Jt[:, rows])
        rank_defect = np.fmax(rank_defect, e["rank_defect"])
        degeneracy = np.fmin(degeneracy, e["degeneracy"])
        out[f"omega_{key}"], out[f"axes_{key}"], out[f"sigma_{key}"] = e["omega"], e["axes"], e["sigma"]
    out["rank_defect"] = rank_defect
    out["degeneracy"] = degeneracy
    for name in out:
        out[name][~fin] = np.nan
    return out


def pose_status(ind: dict[str, Array], rank_check: bool = True) -> NDArray[np.object_]:
    """Per-pose reason the indices are not usable ("" when they are), an object array of str.

    ``rank_check=False`` (a robot with build errors) skips the rank test: its platform has a
    small parasitic translation out of the ideal plane, so J~_T has a third singular value;
    the indices are then those of the rank-2 truncation (:func:`ellipse`), and ``rank_defect``
    measures the parasitic part.
    """
    n = ind["omega_r"].shape[0]
    reason = np.full(n, "", dtype=object)
    finite = np.isfinite(ind["omega_r"]) & np.isfinite(ind["omega_t"])
    reason[~finite] = "numerical"
    reason[finite & ~(ind["degeneracy"] >= DEGENERATE_RATIO)] = "degenerate"
    if rank_check:
        reason[finite & (ind["rank_defect"] > RANK_TOLERANCE)] = "rank"
    return reason
