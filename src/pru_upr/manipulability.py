"""Dynamic manipulability of the 2PRU-UPR robot (paper section VI, eqs. 49-55).

With velocity and gravity terms dropped, actuator forces F and platform accelerations a are
related through the actuator-space inertia and the actuator-to-twist Jacobian (eqs. 51-53):

- ``M~ = J_d^-T M_eta J_d^-1`` (3x3, kg): the reduced inertia seen by the actuators;
- ``J~ = J_e J_d^-1`` (6x3): platform twist ``(omega; v_o)`` per unit actuator rate, split into
  ``J~_R`` (rows 0-2, rotation) and ``J~_T`` (rows 3-5, translation of the centre o).

The platform can only rotate about axes in the plane spanned by x and v and its centre o only
moves in the y-z plane, so ``J~_R`` and ``J~_T`` have rank 2 and so have ``M~ J~_R^+`` and
``M~ J~_T^+``. The indices are the ratios of their two nonzero singular values (eqs. 54-55):
``omega_R = sigma_R,min / sigma_R,max`` and ``omega_T = sigma_T,min / sigma_T,max``, in (0, 1],
1 for an isotropic ellipsoid.

Rank 2 is checked, not assumed: each pose's ``J~`` is split into its component in the plane
its columns span and the component normal to it; the pseudo-inverse is taken in the plane (the
rank-2 truncation), and a pose whose normal component exceeds :data:`RANK_TOLERANCE` of
``|J~|`` is refused (maps mask it with reason "rank", :func:`manipulability` raises). The
mobility of the mechanism makes that component zero; it measures about 1e-16. Within the
plane everything is 2x2 and in closed form, so no SVD is needed per pose.

The ellipsoids of eq. (53), ``a^T J~^+T M~^T M~ J~^+ a <= 1``, are flat: within the plane of
feasible accelerations they are ellipses with semi-axes ``v_i / sigma_i`` (``v_i`` the right
singular vectors of ``M~ J~^+``). :class:`Manipulability` gives them as 3x3 matrices whose
columns are the semi-axes (longest first, the third column zero), in rad/s^2 (rotation) or m/s^2
(translation) per newton of actuator force, ready to draw at the platform.

Eq. (53) takes the minimum-norm actuator acceleration ``J~^+ a`` for a platform acceleration a,
as the paper does; that is the paper's definition, not the exact image of the unit force ball
(which would use ``(J~ M~^-1)^+``). This module follows the paper.

The reduced inertia ``M_eta`` comes from the screw-theory solver
(:func:`pru_upr.screw.reduced_inertia`) or from the Pinocchio closed-loop model
(``ClosedLoopModel.reduced_inertia``, ``G^T M_tree G``); both are the generalized force
of unit accelerations at zero rates without gravity. This module keeps no model of its own:
the functions that can use Pinocchio take the model as ``model=`` (:class:`pru_upr.Robot`
passes its ``pinocchio``); without one, a call with ``solver="pinocchio"`` builds a model for
that call only.

Maps (:func:`dme_map`, :func:`dme_maps`) cover alpha x beta at fixed heights z like the paper's
Figs. 3 and 4. Poses that are out of reach, outside the actuator limits or singular (as
:func:`pru_upr.kinematics.check` says) are masked with a reason and never raise.

This module is the maths only: the tables, CSV and Markdown are in :mod:`pru_upr.reports`,
the figure in :mod:`pru_upr.plots` and the ``pru-upr dme`` command in :mod:`pru_upr.cli.dme`.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr._moved import moved_names
from pru_upr.errors import InputError, SingularityError, WorkspaceError
from pru_upr.options import SOLVERS as OPTION_SOLVERS
from pru_upr.options import check_solver
from pru_upr.parameters import Parameters

if TYPE_CHECKING:
    # Types only: Pinocchio is imported when its model is used.
    from pru_upr.pinocchio import ClosedLoopModel

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Solvers that can supply the reduced inertia M_eta.
SOLVERS = OPTION_SOLVERS
#: Heights z (m) of the paper's Figs. 3 and 4.
PAPER_HEIGHTS: tuple[float, ...] = (0.10, 0.14, 0.18, 0.22)
#: Half range (deg) of the alpha and beta axes of the paper's maps.
PAPER_RANGE_DEG: float = 40.0
#: Samples per axis of the paper-style maps (0.5 deg steps over +-40 deg).
PAPER_SAMPLES: int = 161
#: sigma_3 / sigma_1 of J~_R or J~_T above this: the matrix is not rank 2 as eq. (54) assumes.
RANK_TOLERANCE: float = 1e-8
#: sigma_2 / sigma_1 of J~_R or J~_T below this: rank 1, the DME degenerates (a singularity).
DEGENERATE_RATIO: float = 1.0 / kin.SINGULAR_CONDITION
#: Index value below which :func:`dme_statistics` says the index has collapsed.
COLLAPSE_THRESHOLD: float = 0.1

#: Poses per chunk of the numpy stages of a map (keeps the per-pose temporaries in cache).
_CHUNK = 2048


def default_angles(samples: int = PAPER_SAMPLES, half_range_deg: float = PAPER_RANGE_DEG) -> Array:
    """Evenly spaced angles over [-half_range_deg, half_range_deg], in rad, shape (samples,).

    Raises:
        InputError: Fewer than 2 samples, or a range that is not in (0, 90) deg.
    """
    if int(samples) != samples or samples < 2:
        raise InputError(f"samples must be an integer >= 2, got {samples!r}", name="samples")
    if not 0.0 < half_range_deg < 90.0:
        raise InputError(f"the half range must lie in (0, 90) deg, got {half_range_deg!r}", name="half_range_deg")
    return np.radians(np.linspace(-half_range_deg, half_range_deg, int(samples)))


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Manipulability:
    """Dynamic manipulability of one pose or a batch (eqs. 52-55).

    Shapes are given for a batch of N poses; a single pose (3,) gives scalars and (3, 3) or (3,)
    arrays. Every array is read-only.

    Attributes:
        omega_r: (N,) rotational index omega_R (eq. 54), in (0, 1].
        omega_t: (N,) translational index omega_T (eq. 55), in (0, 1].
        axes_r: (N, 3, 3) semi-axes of the rotational DME (eq. 53) as columns, longest first,
            the third column zero (the ellipsoid is flat), rad/s^2 per N of actuator force.
        axes_t: (N, 3, 3) semi-axes of the translational DME (acceleration of the platform
            centre o), m/s^2 per N.
        sigma_r: (N, 3) singular values of ``M~ J~_R^+``, descending (N s^2 / rad); the third
            is zero (the pseudo-inverse is taken at rank 2).
        sigma_t: (N, 3) singular values of ``M~ J~_T^+``, descending (N s^2 / m = kg).
        rank_defect: (N,) the rank check: the larger over R and T of ``|n^T J~| / |J~|``, n the
            normal of the plane J~'s columns span (the analogue of sigma_3 / sigma_1 of J~; about
            1e-16 here, at most :data:`RANK_TOLERANCE` or the pose is refused).
        actuator_inertia: (N, 3, 3) ``M~ = J_d^-T M_eta J_d^-1`` (kg).
        reduced_inertia: (N, 3, 3) ``M_eta`` (kg, kg m, kg m^2 by block).
        eta: (N, 3) the poses (m, rad).
        solver: Which solver supplied M_eta ("screw", "pinocchio" or "given").
    """

    omega_r: Any
    omega_t: Any
    axes_r: Array
    axes_t: Array
    sigma_r: Array
    sigma_t: Array
    rank_defect: Any
    actuator_inertia: Array
    reduced_inertia: Array
    eta: Array
    solver: str


@dataclass(frozen=True)
class DmeMap:
    """The two indices over an alpha x beta grid at one height z (the paper's Figs. 3 and 4).

    Grid arrays have shape (K, L) = (len(alpha), len(beta)), indexed ``[i_alpha, i_beta]``.

    Attributes:
        z: Height of the platform centre (m).
        alpha: (K,) alpha values (rad).
        beta: (L,) beta values (rad).
        omega_t: (K, L) masked array of omega_T; masked (and NaN underneath) where ``mask``.
        omega_r: (K, L) masked array of omega_R, same mask.
        mask: (K, L) True where the pose has no index (see ``reason``).
        reachable: (K, L) True where the pose is inside the workspace and the actuator limits.
        reason: (K, L) str: "" where the index exists, else why not: a workspace condition of
            :func:`pru_upr.kinematics.check` (e.g. "reach (limb 1)", "actuator_limit (limb 2)"),
            "singular (actuator)" (cond(J_d) above ``limits.actuator_condition``), "assembly
            mode" (beyond det J_d = 0, on the other assembly mode), "singular (parallel)" (the
            wrench matrix), "singular
            (solver)" (the inertia solver refused the pose), "degenerate" (J~_R or J~_T of
            rank 1) or "rank" (rank above 2).
        solver: Which solver supplied M_eta.
        params_name: Name of the parameter set.
    """

    z: float
    alpha: Array
    beta: Array
    omega_t: np.ma.MaskedArray
    omega_r: np.ma.MaskedArray
    mask: NDArray[np.bool_]
    reachable: NDArray[np.bool_]
    reason: NDArray[np.str_]
    solver: str
    params_name: str

    @property
    def alpha_deg(self) -> Array:
        """(K,) alpha in degrees."""
        return np.degrees(self.alpha)

    @property
    def beta_deg(self) -> Array:
        """(L,) beta in degrees."""
        return np.degrees(self.beta)

    @property
    def valid_fraction(self) -> float:
        """Fraction of grid poses that have an index."""
        return float(np.mean(~self.mask))


# --------------------------------------------------------------------------------------------
# The reduced inertia
# --------------------------------------------------------------------------------------------
def _pinocchio_model(params: Parameters, model: ClosedLoopModel | None) -> ClosedLoopModel:
    """``model`` when given (it must be built from ``params``), else a new one for this call.

    Raises:
        InputError: ``model`` was built from another parameter set.
    """
    if model is not None:
        if model.params is not params and model.params != params:
            raise InputError(
                f"the Pinocchio model was built from the parameter set {model.params.name!r}, "
                f"not from {params.name!r}; pass the model of the same set (e.g. Robot(params).pinocchio)",
                name="model",
            )
        return model
    from pru_upr.pinocchio import ClosedLoopModel

    logger.debug("building a Pinocchio model of %r for this call (pass model= to reuse one)", params.name)
    return ClosedLoopModel(params)


def _check_solver(solver: str) -> None:
    check_solver(solver)


def _raw_reduced_inertia(params: Parameters, eta: Array, solver: str, model: ClosedLoopModel | None) -> Array:
    """M_eta (N, 3, 3) of reachable, regular poses; may raise Workspace/SingularityError."""
    if solver == "screw":
        from pru_upr import screw

        return screw.reduced_inertia(params, eta, enforce_limits=False)
    return np.asarray(_pinocchio_model(params, model).reduced_inertia(eta), dtype=np.float64).reshape(-1, 3, 3)


def _guarded_reduced_inertia(
    params: Parameters, eta: Array, solver: str, model: ClosedLoopModel | None
) -> tuple[Array, NDArray[np.bool_]]:
    """M_eta (N, 3, 3) with NaN where the solver refuses a pose, and the (N,) refused mask.

    The solvers raise at the first bad sample of a batch (with its index); such samples are
    set aside and the rest solved again, so a map never fails because of one pose.
    """
    n = eta.shape[0]
    M = np.full((n, 3, 3), np.nan)
    ok = np.ones(n, dtype=bool)
    for _ in range(n + 1):
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            break
        try:
            M[idx] = _raw_reduced_inertia(params, eta[idx], solver, model)
            break
        except (SingularityError, WorkspaceError) as err:
            bad = err.index if err.index is not None else 0
            logger.debug("%s solver refused eta = %s: %s", solver, eta[idx[bad]], err)
            ok[idx[bad]] = False
    return M, ~ok


def reduced_inertia(
    params: Parameters, eta: ArrayLike, solver: str = "screw", *, model: ClosedLoopModel | None = None
) -> Array:
    """Reduced inertia M_eta (N, 3, 3) or (3, 3): ``tau_eta = M_eta eta_ddot + ...`` (eq. 49).

    Args:
        params: The parameter set.
        eta: (3,) or (N, 3) poses (z, alpha, beta) in m, rad.
        solver: "screw" (:func:`pru_upr.screw.reduced_inertia`) or "pinocchio"
            (:meth:`pru_upr.pinocchio.ClosedLoopModel.reduced_inertia`).
        model: The Pinocchio model of ``params`` for ``solver="pinocchio"`` (e.g.
            ``Robot(params).pinocchio``); ``None`` builds one for this call.

    Raises:
        InputError: Bad shape, non-finite values, an unknown solver, or a model of another set.
        WorkspaceError: A pose is out of reach (the actuator limits are not enforced here).
        SingularityError: The solver cannot resolve a pose.
    """
    _check_solver(solver)
    e, single = kin.as_batch(eta, "eta")
    err = kin.first_violation(params.geometry, e, None)
    if err is not None:
        raise err
    M = _raw_reduced_inertia(params, e, solver, model)
    return M[0] if single else M


# --------------------------------------------------------------------------------------------
# The indices
# --------------------------------------------------------------------------------------------
def _cross(a: Array, b: Array) -> Array:
    """Cross products of (..., 3) arrays (faster than np.cross for large batches)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _plane(J: Array) -> tuple[Array, Array, Array]:
    """The plane spanned by the columns of rank-2 matrices J (N, 3, 3).

    Returns:
        ``(B, rank_defect, degeneracy)``: an orthonormal basis (N, 3, 2) of the plane; the
        out-of-plane part ``|n^T J| / |J|`` (N,) (zero for rank 2, the analogue of
        sigma_3 / sigma_1); and sigma_2 / sigma_1 of J (N,) (zero for rank 1).
    """
    cols = np.swapaxes(J, 1, 2)  # (N, 3 columns, 3)
    c = _cross(cols[:, [0, 1, 2]], cols[:, [1, 2, 0]])  # the three column-pair normals
    k = np.argmax(np.einsum("nki,nki->nk", c, c), axis=1)
    n = c[np.arange(J.shape[0]), k]
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = n / nn
        # a unit vector normal to n: n x e_j with e_j the axis least aligned with n
        e = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
        b1 = _cross(n, e)
        b1 = b1 / np.linalg.norm(b1, axis=-1, keepdims=True)
        b2 = _cross(n, b1)
        B = np.stack([b1, b2], axis=-1)
        norm = np.sqrt(np.einsum("nij,nij->n", J, J))
        rank_defect = np.linalg.norm(np.einsum("ni,nij->nj", n, J), axis=-1) / norm
        K = np.einsum("nia,nij->naj", B, J)  # J = B K (2 x 3), K of full row rank
        s1, s2 = _singular_values_2(K[:, 0], K[:, 1])
        degeneracy = s2 / s1
    return B, rank_defect, degeneracy


def _singular_values_2(g1: Array, g2: Array) -> tuple[Array, Array]:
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
        s2 = np.linalg.norm(_cross(g1, g2), axis=-1) / s1
    return s1, s2


def _ellipse(Mt: Array, J: Array) -> dict[str, Array]:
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
    B, rank_defect, degeneracy = _plane(J)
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
        s1, s2 = _singular_values_2(g1, g2)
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


def _indices(Jd: Array, Je: Array, M_eta: Array) -> dict[str, Array]:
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
        e = _ellipse(Mt, Jt[:, rows])
        rank_defect = np.fmax(rank_defect, e["rank_defect"])
        degeneracy = np.fmin(degeneracy, e["degeneracy"])
        out[f"omega_{key}"], out[f"axes_{key}"], out[f"sigma_{key}"] = e["omega"], e["axes"], e["sigma"]
    out["rank_defect"] = rank_defect
    out["degeneracy"] = degeneracy
    for name in out:
        out[name][~fin] = np.nan
    return out


def _status(ind: dict[str, Array], rank_check: bool = True) -> NDArray[np.object_]:
    """Per-pose reason the indices are not usable ("" when they are), an object array of str.

    ``rank_check=False`` (a robot with build errors) skips the rank test: its platform has a
    small parasitic translation out of the ideal plane, so J~_T has a third singular value;
    the indices are then those of the rank-2 truncation (:func:`_ellipse`), and ``rank_defect``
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


def _empty(n: int) -> dict[str, NDArray[Any]]:
    """The per-pose DME fields of n poses, all NaN."""
    return {
        "omega_r": np.full(n, np.nan), "omega_t": np.full(n, np.nan),
        "axes_r": np.full((n, 3, 3), np.nan), "axes_t": np.full((n, 3, 3), np.nan),
        "sigma_r": np.full((n, 3), np.nan), "sigma_t": np.full((n, 3), np.nan),
        "actuator_inertia": np.full((n, 3, 3), np.nan), "reduced_inertia": np.full((n, 3, 3), np.nan),
        "rank_defect": np.full(n, np.nan), "degeneracy": np.full(n, np.nan),
    }  # fmt: skip


def _workspace(params: Parameters, eta: Array) -> tuple[NDArray[np.bool_], NDArray[np.object_], NDArray[np.bool_]]:
    """Stage 1 of a map: (N,) reachable, (N,) reason so far, (N,) ok (reachable and regular)."""
    n = eta.shape[0]
    rep = kin.check(params.geometry, eta, params.limits)
    reachable = np.asarray(rep.reachable, dtype=bool).reshape(n)
    singular = np.asarray(rep.singular, dtype=bool).reshape(n)
    reason = np.asarray(rep.reason, dtype=object).reshape(n).copy()
    actuator = np.asarray(rep.actuator_condition, dtype=float).reshape(n) > rep.limit
    reason[singular & actuator] = "singular (actuator)"
    reason[singular & ~actuator] = "singular (parallel)"
    other_mode = reachable & ~singular & ~np.asarray(rep.on_paper_mode, dtype=bool).reshape(n)
    reason[other_mode] = "assembly mode"  # beyond det J_d = 0: the solvers refuse it
    return reachable, reason, reachable & ~singular & ~other_mode


def _dme_fields(params: Parameters, eta: Array, M: Array, refused: NDArray[np.bool_]) -> dict[str, NDArray[Any]]:
    """Stage 3 of a map: every :func:`_indices` field of regular poses (N, 3), and their ``status``."""
    Jd, Je = kin.actuator_jacobian(params.geometry, eta), kin.twist_jacobian(eta, params.geometry)
    ind: dict[str, NDArray[Any]] = dict(_indices(Jd, Je, M))
    ind["reduced_inertia"] = M
    status = _status(ind, params.geometry.is_ideal)
    status[refused] = "singular (solver)"
    ind["status"] = status
    return ind


def _parallel(fn: Callable[[int, int], dict[str, NDArray[Any]]], n: int) -> dict[str, NDArray[Any]]:
    """``fn(start, stop)`` over [0, n) in chunks of :data:`_CHUNK`, the results concatenated.

    The chunks are pure numpy (which releases the GIL) and never call the screw kernel, so they
    can share the kernel's helper threads (:mod:`pru_upr.screw._kernel`) without waiting on them:
    the calling thread takes one share of the chunks, the helpers the others. There is no second
    thread pool.
    """
    starts = list(range(0, n, _CHUNK))
    if len(starts) <= 1:
        return fn(0, n)
    from pru_upr.screw import _kernel

    workers = min(_kernel._threads(), len(starts))
    groups = [starts[g::workers] for g in range(workers)]

    def run(group: list[int]) -> list[tuple[int, dict[str, NDArray[Any]]]]:
        return [(i, fn(i, min(i + _CHUNK, n))) for i in group]

    if workers > 1:
        pool = _kernel._pool(_kernel._threads() - 1)
        futures = [pool.submit(run, g) for g in groups[1:]]
        done = run(groups[0])
        for f in futures:
            done += f.result()
    else:
        done = run(groups[0])
    parts = [d for _, d in sorted(done, key=lambda x: x[0])]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _evaluate(
    params: Parameters, eta: Array, solver: str, model: ClosedLoopModel | None = None
) -> dict[str, NDArray[Any]]:
    """Masks and indices of a batch (N, 3) of poses; never raises on a bad pose.

    Three stages: the workspace and singularity checks (numpy, in chunks on the kernel's
    threads), the reduced inertia of the regular poses (one batched solver call, which the
    compiled screw kernel parallelises itself; Pinocchio runs in this thread), then the indices
    (numpy, in chunks on the kernel's threads).

    Returns a dict of (N, ...) arrays: every :func:`_indices` field (NaN where masked),
    ``reachable``, ``mask`` and ``reason``.
    """
    n = eta.shape[0]
    ws = _parallel(lambda i, j: dict(zip(("reachable", "reason", "ok"), _workspace(params, eta[i:j]), strict=True)), n)
    reachable, reason, ok = ws["reachable"], ws["reason"], ws["ok"]
    out = _empty(n)
    idx = np.flatnonzero(ok)
    if idx.size:
        e = eta[idx]
        M, refused = _guarded_reduced_inertia(params, e, solver, model)
        ind = _parallel(lambda i, j: _dme_fields(params, e[i:j], M[i:j], refused[i:j]), idx.size)
        status = ind.pop("status")
        for key, val in ind.items():
            out[key][idx] = val
        reason[idx] = status
    mask = reason != ""
    for key in ("omega_r", "omega_t", "axes_r", "axes_t", "sigma_r", "sigma_t"):
        out[key][mask] = np.nan
    out.update(reachable=reachable, mask=mask, reason=reason.astype(str))
    return out


def _readonly(*arrays: Any) -> None:
    for a in arrays:
        if isinstance(a, np.ma.MaskedArray):
            a.data.setflags(write=False)
            np.ma.getmaskarray(a).setflags(write=False)
        elif isinstance(a, np.ndarray):
            a.setflags(write=False)


def manipulability(
    params: Parameters,
    eta: ArrayLike,
    solver: str = "screw",
    *,
    m_eta: ArrayLike | None = None,
    model: ClosedLoopModel | None = None,
) -> Manipulability:
    """Dynamic manipulability indices and ellipsoids of one pose or a batch (eqs. 52-55).

    Args:
        params: The parameter set (its actuator limits are enforced).
        eta: (3,) or (N, 3) poses (z, alpha, beta) in m, rad.
        solver: "screw" or "pinocchio": which model supplies M_eta.
        m_eta: Optional reduced inertia (3, 3) or (N, 3, 3) to use instead of a solver's
            (then ``solver`` is reported as "given").
        model: The Pinocchio model of ``params`` for ``solver="pinocchio"``; ``None`` builds one
            for this call.

    Returns:
        A :class:`Manipulability`: scalars and (3, 3) arrays for a single pose.

    Raises:
        InputError: Bad shapes, non-finite values or an unknown solver.
        WorkspaceError: A pose is out of reach or outside the actuator limits.
        SingularityError: A pose is singular (J_d or the wrench matrix; ``kind`` says which),
            or its DME degenerates (``kind="dme"``: J~_R or J~_T of rank 1, or of rank 3,
            which the mechanism's mobility rules out).
    """
    _check_solver(solver)
    e, single = kin.as_batch(eta, "eta")
    g = params.geometry
    err = kin.first_violation(g, e, params.limits)
    if err is not None:
        raise err
    rep = kin.check(g, e, params.limits)
    sing = np.atleast_1d(rep.singular)
    if sing.any():
        i = int(np.argmax(sing))
        cj, cw = np.atleast_1d(rep.actuator_condition)[i], np.atleast_1d(rep.parallel_condition)[i]
        kind, cond = ("actuator", cj) if cj > rep.limit else ("parallel", cw)
        raise SingularityError(
            f"sample {i} eta = {np.array2string(e[i], precision=6)} is singular ({kind}: condition number "
            f"{cond:.3g} > {rep.limit:.3g}); the dynamic manipulability is not defined there",
            kind=kind,
            condition_number=float(cond),
            limit=rep.limit,
            index=i if not single else None,
        )
    if m_eta is None:
        M = _raw_reduced_inertia(params, e, solver, model)
        used = solver
    else:
        M = np.array(m_eta, dtype=np.float64)
        M = np.broadcast_to(M, (e.shape[0], 3, 3)).copy() if M.shape == (3, 3) else M
        if M.shape != (e.shape[0], 3, 3) or not np.isfinite(M).all():
            raise InputError(
                f"m_eta must be finite with shape (3, 3) or ({e.shape[0]}, 3, 3), got {np.shape(m_eta)}",
                name="m_eta",
                shape=tuple(np.shape(m_eta)),
            )
        used = "given"
    ind = _indices(kin.actuator_jacobian(g, e), kin.twist_jacobian(e, g), M)
    status = _status(ind, g.is_ideal)
    if (status != "").any():
        i = int(np.argmax(status != ""))
        raise SingularityError(
            f"sample {i} eta = {np.array2string(e[i], precision=6)}: the DME is not defined ({status[i]}: "
            f"sigma_2/sigma_1 of J~ = {ind['degeneracy'][i]:.3g}, sigma_3/sigma_1 = {ind['rank_defect'][i]:.3g})",
            kind="dme",
            condition_number=float(1.0 / ind["degeneracy"][i]) if ind["degeneracy"][i] > 0 else float("inf"),
            limit=1.0 / DEGENERATE_RATIO,
            index=i if not single else None,
        )

    def out(a: Array) -> Any:
        return (float(a[0]) if a.ndim == 1 else a[0]) if single else a

    names = ("omega_r", "omega_t", "axes_r", "axes_t", "sigma_r", "sigma_t", "rank_defect")
    fields = {k: out(ind[k]) for k in names}
    res = Manipulability(
        **fields,
        actuator_inertia=out(ind["actuator_inertia"]),
        reduced_inertia=out(M),
        eta=out(e.copy()),
        solver=used,
    )
    _readonly(res.axes_r, res.axes_t, res.sigma_r, res.sigma_t, res.actuator_inertia, res.reduced_inertia, res.eta)
    return res


# --------------------------------------------------------------------------------------------
# Maps
# --------------------------------------------------------------------------------------------
def _angles(x: ArrayLike, name: str) -> Array:
    try:
        a = np.array(x, dtype=np.float64).reshape(-1) if np.ndim(x) <= 1 else None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a 1-D array of angles in rad, got {x!r}", name=name) from exc
    if a is None or a.size == 0 or not np.isfinite(a).all():
        raise InputError(f"{name} must be a non-empty 1-D array of finite angles in rad", name=name,
                         shape=tuple(np.shape(x)))  # fmt: skip
    return a


def _height(z: Any) -> float:
    try:
        zf = float(z)
    except (TypeError, ValueError) as exc:
        raise InputError(f"z must be a height in m, got {z!r}", name="z") from exc
    if not np.isfinite(zf) or zf <= 0.0:
        raise InputError(f"z must be a finite height above the base (> 0 m), got {z!r}", name="z")
    return zf


def _grid(z: float, alpha: Array, beta: Array) -> Array:
    A, B = np.meshgrid(alpha, beta, indexing="ij")
    return np.stack([np.full(A.size, z), A.ravel(), B.ravel()], axis=-1)


#: Most poses in one map (2001 x 2001): a guard against a typo that would exhaust memory.
MAX_MAP_POSES = 2001 * 2001
#: Peak bytes per pose of a map (tracemalloc, 101 x 101 map: about 5,100) and seconds per pose
#: (161 x 161 in 0.25 s on the README's machine): the estimate a refused map reports.
_BYTES_PER_POSE = 5.1e3
_SECONDS_PER_POSE = 1e-5


def dme_map(
    params: Parameters,
    z: float,
    alpha: ArrayLike | None = None,
    beta: ArrayLike | None = None,
    solver: str = "screw",
    *,
    model: ClosedLoopModel | None = None,
) -> DmeMap:
    """omega_T and omega_R over alpha x beta at height z (the paper's Figs. 3 and 4).

    Args:
        params: The parameter set (its actuator limits bound the workspace).
        z: Height of the platform centre (m).
        alpha: (K,) angles (rad); default 161 values over +-40 deg.
        beta: (L,) angles (rad); default as alpha.
        solver: "screw" or "pinocchio".
        model: The Pinocchio model of ``params`` for ``solver="pinocchio"``; ``None`` builds one
            for this call.

    Returns:
        A :class:`DmeMap`; unreachable, out-of-limit and singular poses are masked with a reason.

    Raises:
        InputError: Bad z, angles or solver (never for a pose out of reach).
    """
    _check_solver(solver)
    zf = _height(z)
    a = _angles(default_angles() if alpha is None else alpha, "alpha")
    b = _angles(default_angles() if beta is None else beta, "beta")
    poses = a.size * b.size
    if poses > MAX_MAP_POSES:
        raise InputError(
            f"a {a.size} x {b.size} map has {poses:,} poses; at most {MAX_MAP_POSES:,} are mapped at once "
            f"(this one would need about {poses * _BYTES_PER_POSE / 1e9:.3g} GB and "
            f"{poses * _SECONDS_PER_POSE:.3g} s); map fewer angles, or several windows",
            name="alpha",
        )
    res = _evaluate(params, _grid(zf, a, b), solver, model)
    shape = (a.size, b.size)
    mask = res["mask"].reshape(shape)
    om_t = np.ma.masked_array(res["omega_t"].reshape(shape), mask=mask.copy())
    om_r = np.ma.masked_array(res["omega_r"].reshape(shape), mask=mask.copy())
    m = DmeMap(
        z=zf,
        alpha=a,
        beta=b,
        omega_t=om_t,
        omega_r=om_r,
        mask=mask,
        reachable=res["reachable"].reshape(shape),
        reason=res["reason"].reshape(shape),
        solver=solver,
        params_name=params.name,
    )
    _readonly(m.alpha, m.beta, m.omega_t, m.omega_r, m.mask, m.reachable, m.reason)
    logger.info("DME map z = %.3f m: %d x %d poses, %.1f %% with an index", zf, a.size, b.size,
                100.0 * m.valid_fraction)  # fmt: skip
    return m


def dme_maps(
    params: Parameters,
    zs: Sequence[float] = PAPER_HEIGHTS,
    alpha: ArrayLike | None = None,
    beta: ArrayLike | None = None,
    solver: str = "screw",
    progress: bool | None = None,
    *,
    model: ClosedLoopModel | None = None,
) -> tuple[DmeMap, ...]:
    """One :func:`dme_map` per height, with a progress bar.

    Args:
        params: The parameter set.
        zs: Heights (m); the paper's four by default.
        alpha: (K,) angles (rad), default 161 values over +-40 deg.
        beta: (L,) angles (rad), default as alpha.
        solver: "screw" or "pinocchio".
        progress: Show a tqdm bar on stderr; ``None`` shows it only when stderr is a terminal.
        model: The Pinocchio model of ``params`` for ``solver="pinocchio"``; ``None`` builds one
            (once for all the heights).

    Raises:
        InputError: Bad heights, angles or solver.
    """
    from tqdm import tqdm  # the text bar: works in a terminal and in a notebook without ipywidgets

    heights = [_height(z) for z in np.atleast_1d(np.asarray(zs, dtype=object))]
    if not heights:
        raise InputError("zs must list at least one height", name="zs")
    show = sys.stderr.isatty() if progress is None else bool(progress)
    bar = tqdm(heights, desc="DME maps", unit="map", disable=not show, file=sys.stderr)
    if solver == "pinocchio":
        model = _pinocchio_model(params, model)
    return tuple(dme_map(params, z, alpha, beta, solver, model=model) for z in bar)


# --------------------------------------------------------------------------------------------
# Statistics against the paper
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class IndexStatistics:
    """Summary of one index over one map.

    Attributes:
        maximum: Largest value over the valid poses (None when none is valid).
        argmax_alpha_deg: alpha (deg) of the maximum.
        argmax_beta_deg: beta (deg) of the maximum.
        alpha_asymmetry: max |omega(alpha, beta) - omega(-alpha, beta)| over pairs where both
            are valid (0 for a map symmetric in alpha); None if the alpha grid is not symmetric.
        beta_asymmetry: The same with beta -> -beta.
        collapsed_fraction: Fraction of the valid poses with omega < ``threshold``.
        collapse_alpha_deg: Smallest |alpha| (deg) with omega < threshold on the line beta = 0
            (the grid line nearest to it); None if the index stays above along that line.
        collapse_beta_deg: (largest negative, smallest positive) beta (deg) with omega <
            threshold on the line alpha = 0; None entries where it stays above.
        threshold: The collapse threshold.
    """

    maximum: float | None
    argmax_alpha_deg: float | None
    argmax_beta_deg: float | None
    alpha_asymmetry: float | None
    beta_asymmetry: float | None
    collapsed_fraction: float | None
    collapse_alpha_deg: float | None
    collapse_beta_deg: tuple[float | None, float | None]
    threshold: float


@dataclass(frozen=True)
class DmeStatistics:
    """What the README table reports for one height.

    Attributes:
        z: Height (m).
        valid_fraction: Fraction of the grid with an index.
        omega_t: Statistics of omega_T.
        omega_r: Statistics of omega_R.
    """

    z: float
    valid_fraction: float
    omega_t: IndexStatistics
    omega_r: IndexStatistics


def _mirror_gap(w: np.ma.MaskedArray, axis_values: Array, axis: int) -> float | None:
    if not np.allclose(axis_values, -axis_values[::-1], rtol=0.0, atol=1e-12):
        return None
    d = np.abs(w - np.flip(w, axis=axis))
    return None if d.count() == 0 else float(d.max())


def _index_statistics(w: np.ma.MaskedArray, m: DmeMap, threshold: float) -> IndexStatistics:
    if w.count() == 0:
        return IndexStatistics(None, None, None, None, None, None, None, (None, None), threshold)
    i, j = np.unravel_index(int(np.ma.argmax(w)), w.shape)
    ad, bd = m.alpha_deg, m.beta_deg
    low = (w < threshold).filled(False)
    j0 = int(np.argmin(np.abs(m.beta)))
    i0 = int(np.argmin(np.abs(m.alpha)))
    row = low[:, j0]
    col = low[i0, :]
    ca = float(np.min(np.abs(ad[row]))) if row.any() else None
    neg = col & (bd < 0)
    pos = col & (bd > 0)
    cb = (float(np.max(bd[neg])) if neg.any() else None, float(np.min(bd[pos])) if pos.any() else None)
    return IndexStatistics(
        maximum=float(w[i, j]),
        argmax_alpha_deg=float(ad[i]),
        argmax_beta_deg=float(bd[j]),
        alpha_asymmetry=_mirror_gap(w, m.alpha, 0),
        beta_asymmetry=_mirror_gap(w, m.beta, 1),
        collapsed_fraction=float(low.sum() / w.count()),
        collapse_alpha_deg=ca,
        collapse_beta_deg=cb,
        threshold=threshold,
    )


def dme_statistics(m: DmeMap, threshold: float = COLLAPSE_THRESHOLD) -> DmeStatistics:
    """Maximum and where, symmetry in alpha and beta, and where the indices collapse, for one map."""
    return DmeStatistics(
        z=m.z,
        valid_fraction=m.valid_fraction,
        omega_t=_index_statistics(m.omega_t, m, threshold),
        omega_r=_index_statistics(m.omega_r, m, threshold),
    )


# --------------------------------------------------------------------------------------------
# Names that moved out (presentation): kept for one release, with a DeprecationWarning
# --------------------------------------------------------------------------------------------
_MOVED: dict[str, tuple[str, str]] = {
    "statistics_table": ("pru_upr.reports", "statistics_table"),
    "write_csv": ("pru_upr.reports", "write_dme_csv"),
    "CSV_COLUMNS": ("pru_upr.reports", "DME_CSV_COLUMNS"),
    "DmeOutputs": ("pru_upr.reports", "DmeOutputs"),
    "write_dme_outputs": ("pru_upr.reports", "write_dme_outputs"),
    "plot_dme_maps": ("pru_upr.plots", "plot_dme_maps"),
    "run_dme": ("pru_upr.cli.dme", "run"),
    "add_dme_subcommand": ("pru_upr.cli.dme", "add_dme_subcommand"),
}


__getattr__ = moved_names(__name__, _MOVED)
