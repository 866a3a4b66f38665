"""Singularities, assembly modes and the pose report of the kinematics."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import SingularityError
from pru_upr.kinematics.checks import as_batch, squeeze
from pru_upr.kinematics.closed_form import (
    actuator_jacobian,
    anchors,
    base_points,
    piston_axis_base,
    platform_pose,
    reach,
    workspace_violations,
)
from pru_upr.parameters import ACTUATOR_CONDITION_LIMIT, Geometry, Limits
from pru_upr.summary import summary_repr

Array = NDArray[np.float64]

#: Condition number (2-norm) of the 6x6 wrench matrix beyond which a pose is called a parallel
#: singularity. J_d has its own limit, :attr:`pru_upr.Limits.actuator_condition`, in the
#: Frobenius norm (:func:`actuator_condition`).
SINGULAR_CONDITION = 1e8


# --------------------------------------------------------------------------------------------
# Singularities
# --------------------------------------------------------------------------------------------
def eta_from_platform(R: Array, p: Array) -> Array:
    """Platform coordinates from the platform pose, R = Rx(-alpha) Ry(beta).

    With R = [[cb, 0, sb], [-sa sb, ca, sa cb], [-ca sb, -sa, ca cb]]:
    z = p_z, alpha = atan2(-R[2, 1], R[1, 1]), beta = atan2(R[0, 2], R[0, 0]).

    Args:
        R: (N, 3, 3) or (3, 3) orientation of the platform frame.
        p: (N, 3) or (3,) position of the platform centre o (m).

    Returns:
        (N, 3) or (3,) eta = (z, alpha, beta).
    """
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    return np.stack(
        [p[..., 2], np.arctan2(-R[..., 2, 1], R[..., 1, 1]), np.arctan2(R[..., 0, 2], R[..., 0, 0])], axis=-1
    )


def eta_dot_from_twist(eta: Array, omega: Array, v_o: Array) -> Array:
    """Rates of eta from the platform twist (omega, v_o) in the fixed frame.

    omega = (-alpha_dot, beta_dot ca, -beta_dot sa) and v_o,z = z_dot (conventions, section 1),
    so alpha_dot = -omega_x, beta_dot = omega_y ca - omega_z sa, z_dot = v_o,z.
    """
    a = eta[..., 1]
    ca, sa = np.cos(a), np.sin(a)
    return np.stack([v_o[..., 2], -omega[..., 0], omega[..., 1] * ca - omega[..., 2] * sa], axis=-1)


def wrench_matrix(geometry: Geometry, eta: ArrayLike) -> Array:
    """Unit actuation and constraint wrenches (N, 6, 6), rows (f; m/L), L = l1.

    Rows 0-2: actuation wrenches, zero-pitch forces along each limb (B1A1, B2A2, B3A3),
    reciprocal to every passive joint of their limb (eq. 20). Rows 3-5: a basis of the
    constraint wrenches: a force along x through the midpoint of A1 A2, a couple along
    x cross v, and a force along v through B3. The platform gains a freedom (parallel
    singularity) exactly when this matrix loses rank.
    """
    e, single = as_batch(eta, "eta")
    A = anchors(geometry, e)
    q = reach(geometry, e, tree=False).q
    B = base_points(geometry, q)
    _, R = platform_pose(e)
    v = R[..., 1]
    L = geometry.l1
    rows = []
    for i in range(3):
        d = A[:, i] - B[:, i]
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        rows.append(np.concatenate([d, np.cross(A[:, i], d) / L], axis=-1))
    x = np.broadcast_to(np.array([1.0, 0.0, 0.0]), v.shape)
    mid = 0.5 * (A[:, 0] + A[:, 1])
    rows.append(np.concatenate([x, np.cross(mid, x) / L], axis=-1))
    c = np.cross(x, v)
    rows.append(np.concatenate([np.zeros_like(c), c], axis=-1))
    f3 = v
    if not geometry.is_ideal:
        # a built robot's limb-3 constraint force: through B3, perpendicular to the piston axis d3
        # and to v x (A3 - B3) (reciprocal to the U joint at B3, the piston and the revolute at A3)
        tree = reach(geometry, e).tree
        assert tree is not None  # reach() fills the tree values by default
        d3 = piston_axis_base(geometry, e, tree[:, 9])
        f3 = np.cross(d3, np.cross(v, A[:, 2] - B[:, 2]))
        f3 = f3 / np.linalg.norm(f3, axis=-1, keepdims=True)
    rows.append(np.concatenate([f3, np.cross(B[:, 2], f3) / L], axis=-1))
    return squeeze(np.stack(rows, axis=1), single)


def inverse_and_condition(Jd: Array) -> tuple[Array, Array, Array]:
    """Inverse, determinant and condition number of 3x3 matrices (N, 3, 3), by the adjugate.

    The condition number is the Frobenius one, ``|J|_F |J^-1|_F``: the one definition both
    solvers (numpy and compiled) use to call J_d singular (:attr:`pru_upr.Limits.actuator_condition`).
    It needs no SVD, so the compiled kernel computes the same number; for 3x3 matrices it lies
    between the 2-norm condition number and 3 times it.

    Returns:
        ``(inv (N, 3, 3), det (N,), cond (N,))``; where det = 0 the inverse is inf or NaN and
        the condition number inf or NaN (both count as singular).
    """
    r0, r1, r2 = Jd[:, 0], Jd[:, 1], Jd[:, 2]
    C = np.stack([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)], axis=-1)  # columns of adj(J)
    det = np.einsum("ni,ni->n", r0, C[:, :, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = C / det[:, None, None]
        cond = np.sqrt(np.einsum("nij,nij->n", Jd, Jd) * np.einsum("nij,nij->n", inv, inv))
    return inv, det, cond


def actuator_condition(Jd: Array) -> Array:
    """Frobenius condition number ``|J_d|_F |J_d^-1|_F`` (N,) of J_d (N, 3, 3); inf where singular."""
    c = inverse_and_condition(Jd)[2]
    return np.where(np.isnan(c), np.inf, c)


@dataclass(frozen=True)
class PoseReport:
    """What :meth:`pru_upr.Robot.check` says of one pose or a batch.

    Attributes:
        reachable: (N,) bool, every workspace condition holds.
        reason: (N,) str, the first failed condition ("" when reachable).
        q: (N, 3) actuated coordinates (NaN where unreachable).
        actuator_condition: (N,) Frobenius condition number of J_d (:func:`actuator_condition`;
            inf where unreachable).
        parallel_condition: (N,) 2-norm condition number of the 6x6 wrench matrix.
        singular: (N,) bool, cond(J_d) above ``limit`` or the wrench matrix's above
            ``parallel_limit``.
        limit: The J_d condition number taken as singular (:attr:`pru_upr.Limits.actuator_condition`).
        assembly_mode: (N,) sign of det J_d; ``paper_mode`` is the paper's (see
            :func:`assembly_mode`); NaN where unreachable.
        paper_mode: The sign of the paper's assembly mode for this geometry.
        parallel_limit: The wrench-matrix condition number taken as singular.
    """

    __repr__ = summary_repr

    reachable: NDArray[np.bool_]
    reason: NDArray[np.object_]
    q: Array
    actuator_condition: Array
    parallel_condition: Array
    singular: NDArray[np.bool_]
    limit: float
    assembly_mode: Array
    paper_mode: float
    parallel_limit: float = SINGULAR_CONDITION

    @property
    def on_paper_mode(self) -> NDArray[np.bool_]:
        """(N,) bool: reachable and on the paper's assembly mode (the only one the solvers accept)."""
        return np.asarray(self.reachable) & (np.asarray(self.assembly_mode) == self.paper_mode)

    @property
    def ok(self) -> bool:
        """True when every pose is reachable, regular and on the paper's assembly mode."""
        return bool(np.all(self.reachable) and not np.any(self.singular) and np.all(self.on_paper_mode))

    def __str__(self) -> str:
        if np.ndim(self.reachable) > 0:
            n = int(np.size(self.reachable))
            other = int(np.sum(np.asarray(self.reachable) & ~self.on_paper_mode))
            return (
                f"{n} poses: {int(np.sum(self.reachable))} reachable, {int(np.sum(self.singular))} singular "
                f"(cond(J_d) above {self.limit:.4g}), {other} not on the paper's assembly mode"
            )
        if not self.reachable:
            return f"unreachable: {self.reason}"
        q = ", ".join(f"{x:.6f}" for x in self.q)
        mode = "the paper's" if self.assembly_mode == self.paper_mode else "NOT the paper's"
        # the mark beside the measure that is above its limit (either makes the pose singular)
        jd = " (SINGULAR)" if self.actuator_condition > self.limit else ""
        pw = " (SINGULAR)" if self.parallel_condition > self.parallel_limit else ""
        return (
            f"reachable, q = ({q}) m; cond(J_d) = {self.actuator_condition:.4g} (limit {self.limit:.4g}){jd}, "
            f"cond(actuation + constraint wrenches) = {self.parallel_condition:.4g}"
            f"{pw}; assembly mode: {mode} (sign of det J_d "
            f"{self.assembly_mode:+.0f}, the paper's {self.paper_mode:+.0f})"
        )


def _condition_limit(limits: Limits | None, limit: float | None) -> float:
    if limit is not None:
        return float(limit)
    return limits.actuator_condition if limits is not None else ACTUATOR_CONDITION_LIMIT


def check(geometry: Geometry, eta: ArrayLike, limits: Limits | None = None, limit: float | None = None) -> PoseReport:
    """Workspace and singularity report (never raises on an unreachable pose).

    Args:
        geometry: The robot's lengths.
        eta: (3,) or (N, 3) poses.
        limits: Limits to enforce (and whose ``actuator_condition`` is the J_d limit).
        limit: J_d condition-number limit overriding ``limits.actuator_condition``.
    """
    e, single = as_batch(eta, "eta")
    n = e.shape[0]
    limit = _condition_limit(limits, limit)
    _, checks = workspace_violations(geometry, e, limits)
    reason = np.full(n, "", dtype=object)
    bad = np.zeros(n, dtype=bool)
    for mask, cond, limb, *_ in checks:
        new = mask & ~bad
        reason[new] = f"{cond}" + (f" (limb {limb})" if limb is not None else "")
        bad |= mask
    ok = ~bad
    q = np.full((n, 3), np.nan)
    cj = np.full(n, np.inf)
    cw = np.full(n, np.inf)
    mode = np.full(n, np.nan)
    if ok.any():
        eo = e[ok]
        q[ok] = reach(geometry, eo, tree=False).q
        _, det, c = inverse_and_condition(actuator_jacobian(geometry, eo))
        cj[ok] = np.where(np.isnan(c), np.inf, c)
        mode[ok] = np.sign(det)
        cw[ok] = np.linalg.cond(wrench_matrix(geometry, eo))
    singular = ok & ((cj > limit) | (cw > SINGULAR_CONDITION))
    rep = PoseReport(
        reachable=ok if not single else ok[0],
        reason=reason if not single else reason[0],
        q=squeeze(q, single),
        actuator_condition=cj if not single else cj[0],
        parallel_condition=cw if not single else cw[0],
        singular=singular if not single else singular[0],
        limit=limit,
        assembly_mode=mode if not single else mode[0],
        paper_mode=paper_assembly_mode(geometry),
    )
    return rep


def actuator_singularity(
    eta: Array,
    cond: Array,
    limit: float = ACTUATOR_CONDITION_LIMIT,
    det: Array | None = None,
    mode: float | None = None,
    *,
    offset: int = 0,
    previous_ok: bool = False,
) -> SingularityError | None:
    """The error for the first refused sample of a batch, or None.

    A sample is refused when its J_d condition number (N,) exceeds ``limit`` (a NaN estimate,
    an exactly singular J_d, counts as infinite), or, when ``det`` (N,) and ``mode`` are given,
    when the sign of det J_d is not ``mode`` (the sample is on the other assembly mode). When
    the sample before it is accepted, det J_d changed sign between the two: the message says
    that a trajectory through them crosses the actuator singularity, however coarse the
    sampling.

    ``offset`` is added to the reported sample index (for a chunk of a longer batch), and
    ``previous_ok`` says whether the sample before the chunk was accepted.
    """
    bad = ~(cond <= limit)
    wrong_mode = np.zeros_like(bad) if det is None or mode is None else (np.sign(det) != mode)
    bad |= wrong_mode
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    where = f"sample {i + offset} eta = {np.array2string(eta[i], precision=6)}"
    c = float(cond[i]) if np.isfinite(cond[i]) else float("inf")
    if not (cond[i] <= limit):
        return SingularityError(
            f"{where}: J_d has condition number {c:.4g} > {limit:.4g} (limits.actuator_condition); "
            "the actuators cannot hold the platform there",
            kind="actuator",
            condition_number=c,
            limit=limit,
            index=i + offset,
        )
    assert det is not None and mode is not None  # wrong_mode is only set when both are given
    crossing = (i > 0 and not bad[i - 1]) or (i == 0 and previous_ok)
    j = i + offset
    text = (
        f"; det J_d changes sign between samples {j - 1} and {j}: the motion crosses the actuator "
        "singularity det J_d = 0"
        if crossing
        else ""
    )
    return SingularityError(
        f"{where} is not on the paper's assembly mode (sign of det J_d {np.sign(det[i]):+.0f}, the paper's "
        f"{mode:+.0f}){text}; the package models only the paper's mode",
        kind="crossing" if crossing else "assembly_mode",
        condition_number=c,
        limit=limit,
        index=j,
    )


#: Samples per chunk of :func:`first_singularity`.
SINGULARITY_CHUNK = 32_768


def first_singularity(
    geometry: Geometry, eta: Array, limit: float = ACTUATOR_CONDITION_LIMIT
) -> SingularityError | None:
    """The error for the first sample (N, 3) with cond(J_d) above ``limit`` or off the paper's mode, or None.

    The poses must be reachable (see :func:`first_violation`). Long batches are checked in
    chunks of :data:`SINGULARITY_CHUNK` samples, so that the memory stays bounded (a million
    samples at once needed about a gigabyte of temporaries).
    """
    mode = paper_assembly_mode(geometry)
    n = eta.shape[0]
    previous_ok = False
    for start in range(0, n, SINGULARITY_CHUNK):
        e = eta[start : start + SINGULARITY_CHUNK]
        _, det, cond = inverse_and_condition(actuator_jacobian(geometry, e))
        err = actuator_singularity(e, cond, limit, det, mode, offset=start, previous_ok=previous_ok)
        if err is not None:
            return err
        previous_ok = True
    return None


def require_regular(geometry: Geometry, eta: Array, limit: float = ACTUATOR_CONDITION_LIMIT) -> Array:
    """Return J_d (N, 3, 3), raising SingularityError at the first refused sample.

    Refused: cond(J_d) above ``limit``, or det J_d of the other assembly mode (see
    :func:`actuator_singularity`).
    """
    Jd = actuator_jacobian(geometry, eta)
    _, det, cond = inverse_and_condition(Jd)
    err = actuator_singularity(eta, cond, limit, det, paper_assembly_mode(geometry))
    if err is not None:
        raise err
    return Jd


def assembly_mode(geometry: Geometry, eta: ArrayLike) -> Array:
    """Sign of det J_d (N,): +1 or -1 on either side of the actuator singularity, 0 on it.

    Poses with the same q but opposite signs are different assembly modes of the forward
    kinematics; the surface det J_d = 0 (for example limb 3 unable to resist a beta rotation,
    near tan(beta) = z / b3 at alpha = 0) separates them.
    """
    e, single = as_batch(eta, "eta")
    return squeeze(np.sign(np.linalg.det(actuator_jacobian(geometry, e))), single)


@functools.lru_cache(maxsize=64)
def paper_assembly_mode(geometry: Geometry) -> float:
    """The sign of det J_d of the paper's assembly mode: that of the level pose at half height."""
    h = 0.5 * min(geometry.l1, geometry.l2)
    return float(assembly_mode(geometry, np.array([h, 0.0, 0.0])))
