"""Forward kinematics (q -> eta by damped Newton) and the compiled tree motion of the Pinocchio path."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import topology as T
from pru_upr.errors import ConvergenceError, InputError, WorkspaceError
from pru_upr.kinematics.checks import as_batch, matching, squeeze
from pru_upr.kinematics.closed_form import actuator_jacobian, built_constants, reach
from pru_upr.kinematics.singular import assembly_mode, paper_assembly_mode
from pru_upr.parameters import Geometry, Limits
from pru_upr.topology import ACTUATED_INDICES, TREE_JOINT_NAMES

Array = NDArray[np.float64]

# --------------------------------------------------------------------------------------------
# The compiled tree motion (pru_upr._tree_kernel, numba), loaded on first use
# --------------------------------------------------------------------------------------------
_TREE_TABLES: dict[tuple[int, int], tuple[Geometry, Limits, tuple[Array, Array, Array, bool]]] = {}


@functools.lru_cache(maxsize=1)
def _tree_kernel() -> Any:
    try:
        from pru_upr import _tree_kernel as kernel
    except (ImportError, OSError):  # numba missing, or its LLVM cannot load
        return None
    return kernel


def _tree_tables(geometry: Geometry, limits: Limits) -> tuple[Array, Array, Array, bool]:
    """Constants, lower and upper tree limits, has_passive for the compiled kernel (cached by identity)."""
    key = (id(geometry), id(limits))
    hit = _TREE_TABLES.get(key)
    if hit is not None and hit[0] is geometry and hit[1] is limits:
        return hit[2]
    g = geometry
    if g.is_ideal:
        k = np.array([g.l1, g.l2, g.a1, g.a2, g.a3, g.b3, limits.actuator_condition, paper_assembly_mode(g)])
    else:  # the built robot's constants, in the layout of pru_upr._tree_kernel (BX_PLANE .. BMODE)
        f = built_constants(g)
        rows = [f.S[0], f.P[0], f.s[0], f.ell[0], f.S[1], f.P[1], f.s[1], f.ell[1], *f.anchor, f.B3, f.o3, f.d3]
        k = np.array([f.x_plane, *(x for r in rows for x in r), limits.actuator_condition, paper_assembly_mode(g)])
    lo, hi = np.full(12, -np.inf), np.full(12, np.inf)
    lo[list(ACTUATED_INDICES)], hi[list(ACTUATED_INDICES)] = limits.actuator_lower, limits.actuator_upper
    for name, (a, b) in limits.passive.items():
        j = TREE_JOINT_NAMES.index(name)
        lo[j], hi[j] = a, b
    for arr in (k, lo, hi):
        arr.setflags(write=False)
    tables = (k, lo, hi, bool(limits.passive))
    if len(_TREE_TABLES) >= 16:
        _TREE_TABLES.clear()
    _TREE_TABLES[key] = (geometry, limits, tables)
    return tables


def compiled_tree_motion(
    geometry: Geometry, limits: Limits, eta: Array, eta_dot: ArrayLike, eta_ddot: ArrayLike
) -> tuple[Array, Array, Array, Array, Array] | None:
    """Tree q, v, a (N, 12), G (N, 12, 3) and J_d^-1 (N, 3, 3) from the compiled kernel, or None.

    The same closed form as :func:`joint_motion`, :func:`tree_jacobian` and
    :func:`require_regular`, compiled (:mod:`pru_upr._tree_kernel`; agrees to about 1e-16).
    A geometry with build errors runs the kernel's built closed form (the formulas of
    :mod:`pru_upr._built`, on the same scalar jets). None means the numpy functions must
    decide: numba is missing, or some sample is on or
    near a workspace edge, a limit, the condition-number limit or the other assembly mode, or
    gave a non-finite value; they then raise the errors they always raise.

    Args:
        geometry: The robot's lengths.
        limits: Limits to enforce (actuator, passive, ``actuator_condition``).
        eta: (N, 3) poses from :func:`as_batch`.
        eta_dot: (3,), (1, 3) or (N, 3) rates.
        eta_ddot: (3,), (1, 3) or (N, 3) accelerations.

    Raises:
        InputError: Bad eta_dot or eta_ddot.
    """
    n = eta.shape[0]
    rows = []
    for x, name in ((eta, "eta"), (eta_dot, "eta_dot"), (eta_ddot, "eta_ddot")):
        a, _ = as_batch(x, name)
        if a.shape[0] not in (1, n):
            raise InputError(f"{name} has {a.shape[0]} samples but eta has {n}", name=name, shape=a.shape)
        if not a.flags.c_contiguous:  # one compiled signature: C-contiguous, read-only
            broadcast_row = name != "eta" and a.strides[0] == 0
            a = a[:1] if broadcast_row else np.ascontiguousarray(a)  # the kernel broadcasts one row itself
            a.setflags(write=False)
        rows.append(a)
    kernel = _tree_kernel()
    if kernel is None:
        return None
    k, lo, hi, has_passive = _tree_tables(geometry, limits)
    q, v, a, G, Jinv, flags = kernel.motion_batch(rows[0], rows[1], rows[2], k, lo, hi, has_passive)
    if flags.any():
        return None
    return q, v, a, G, Jinv


# --------------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------------
def _initial_guess(geometry: Geometry, q: Array) -> Array:
    """Starting poses on the paper's assembly mode for Newton's method.

    Level and tilted poses on a coarse grid (z from 20 % to 95 % of the link length, alpha
    from -0.6 to 0.6 rad, beta = 0, all on the paper's side of the actuator singularity) are
    tried for every sample at once, and the one whose q is nearest is kept.
    """
    g = geometry
    lm = min(g.l1, g.l2)
    zs = lm * np.linspace(0.2, 0.95, 8)
    alphas = np.linspace(-0.6, 0.6, 7)
    grid = np.stack(np.meshgrid(zs, alphas, [0.0], indexing="ij"), axis=-1).reshape(-1, 3)
    r = reach(g, grid, tree=False)
    valid = (r.radicands > 0).all(axis=1) & (r.anchor_heights > 0).all(axis=1) & (r.limb3_height > 0)
    valid[valid] &= assembly_mode(g, grid[valid]) == paper_assembly_mode(g)
    grid, gq = grid[valid], r.q[valid]
    if grid.shape[0] == 0:
        return np.tile(np.array([0.5 * lm, 0.0, 0.0]), (q.shape[0], 1))
    dist = np.abs(q[:, None, :] - gq[None, :, :]).max(axis=-1)
    return grid[np.argmin(dist, axis=1)]


def forward_kinematics(
    geometry: Geometry,
    q: ArrayLike,
    limits: Limits | None = None,
    eta_guess: ArrayLike | None = None,
    tol: float = 1e-12,
    max_iter: int = 60,
) -> Array:
    """Platform coordinates eta from actuated coordinates q by damped Newton (eq. 8 inverted).

    Newton's method on ``ik(eta) = q`` with the analytic J_d, with step halving whenever a
    step would leave the workspace, cross the actuator singularity det J_d = 0, or not reduce
    the residual. The iterates stay on the paper's assembly mode (see :func:`assembly_mode`):
    the same q can also be reached by a pose beyond that singularity, which this function
    never returns. Converges to ``max |ik(eta) - q| <= tol``.

    Args:
        geometry: The robot's lengths.
        q: (3,) or (N, 3) actuated coordinates (m).
        limits: When given, q must lie within the actuator limits.
        eta_guess: Optional starting pose(s); by default one is built from q.
        tol: Residual tolerance on q (m).
        max_iter: Newton iterations at most.

    Raises:
        WorkspaceError: q outside the actuator limits.
        ConvergenceError: No pose reproduces q (the error gives the sample and residual).
    """
    qq, single = as_batch(q, "q")
    if limits is not None:
        lo, hi = np.asarray(limits.actuator_lower), np.asarray(limits.actuator_upper)
        bad = (qq < lo) | (qq > hi)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise WorkspaceError(
                f"q{j + 1} = {qq[i, j]:.6g} m (sample {i}) is outside its actuator limits [{lo[j]:.6g}, {hi[j]:.6g}] m",
                limb=int(j) + 1,
                condition=T.ACTUATOR_LIMIT,
                value=float(qq[i, j]),
                limit=(float(lo[j]), float(hi[j])),
                index=int(i),
            )
    if eta_guess is None:
        eta = _initial_guess(geometry, qq)
    else:
        eta = np.array(matching(eta_guess, qq, "eta_guess"))

    mode = paper_assembly_mode(geometry)

    def residual(e: Array, target: Array) -> tuple[Array, Array]:
        r = reach(geometry, e, tree=False)
        ok = (r.radicands > 0).all(axis=1) & (r.anchor_heights > 0).all(axis=1) & (r.limb3_height > 0)
        ok &= (np.abs(e[:, 1]) < 1.5) & (np.abs(e[:, 2]) < 1.5)
        if ok.any():  # never cross the actuator singularity into another assembly mode
            ok[ok] &= assembly_mode(geometry, e[ok]) == mode
        res = np.where(ok[:, None], r.q - target, np.inf)
        return res, np.max(np.abs(res), axis=1)

    res, norm = residual(eta, qq)
    if not np.isfinite(norm).all():
        raise ConvergenceError(
            f"forward kinematics: no valid starting pose for sample {int(np.argmax(~np.isfinite(norm)))}; "
            "pass an eta_guess that is reachable and on the paper's assembly mode",
            residual=float("inf"),
            tolerance=tol,
        )
    it = 0
    for it in range(1, max_iter + 1):
        active = norm > tol
        if not active.any():
            break
        ea = eta[active]
        Jd = actuator_jacobian(geometry, ea)
        try:
            step = -np.linalg.solve(Jd, res[active][..., None])[..., 0]
        except np.linalg.LinAlgError:  # an exactly singular J_d somewhere: least squares, sample by sample
            step = -np.einsum("nij,nj->ni", np.linalg.pinv(Jd), res[active])
        scale = np.ones(ea.shape[0])
        best_e, best_res, best_norm = ea.copy(), res[active], norm[active]
        pending = np.ones(ea.shape[0], dtype=bool)
        for _ in range(30):
            trial = ea + scale[:, None] * step
            r_t, n_t = residual(trial, qq[active])
            improved = pending & (n_t < best_norm)
            best_e[improved], best_res[improved], best_norm[improved] = trial[improved], r_t[improved], n_t[improved]
            pending &= ~improved
            if not pending.any():
                break
            scale[pending] *= 0.5
        eta[active], res[active], norm[active] = best_e, best_res, best_norm
        if pending.all():
            break
    if (norm > tol).any():
        i = int(np.argmax(norm > tol))
        raise ConvergenceError(
            f"forward kinematics: q = {np.array2string(qq[i], precision=6)} (sample {i}) cannot be "
            f"reached; residual {norm[i]:.3g} m after {it} iterations (tolerance {tol:.1g} m)",
            residual=float(norm[i]),
            tolerance=tol,
            iterations=it,
        )
    eta.setflags(write=False)
    return squeeze(eta, single)
