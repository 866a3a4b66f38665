"""Poses for a calibration campaign, chosen for observability.

Candidates are drawn uniformly in a box of the workspace and kept when they are reachable,
inside the actuator limits with a margin (the build errors move the real robot by a few tenths
of a millimetre), and away from singularities (cond(J_d) at most a fifth of the limit). The plan
adds, one at a time, the candidate that most increases the determinant of the scaled
identification Jacobian's information matrix (D-optimal greedy selection, the product of its
singular values: the O1 index of Borm and Menq), then reports O1 and the smallest singular value
(O3) against those of random selections of as many candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pru_upr import budget
from pru_upr import kinematics as kin
from pru_upr.calibration import observability as cj
from pru_upr.calibration.checks import check_measure, check_seed, enough_poses
from pru_upr.calibration.frames import TrackerFrame
from pru_upr.calibration.model import error_model
from pru_upr.errors import InputError
from pru_upr.parameters import Parameters
from pru_upr.summary import summary_repr

Array = NDArray[np.float64]

#: Box of the candidates, as fractions of the shorter link (z) and in rad (alpha, beta): for the
#: paper set z from 0.10 to 0.20 m, the box of the identification's random states.
CANDIDATE_BOX = ((0.386, 0.772), (-0.45, 0.45), (-0.4, 0.3))
#: Candidates keep this margin (m) from the actuator limits.
LIMIT_MARGIN = 2e-3
#: Candidates keep cond(J_d) at most this fraction of the parameter set's limit.
CONDITION_FRACTION = 0.2
#: Random selections the plan is compared with.
RANDOM_SETS = 20
#: Most candidates a plan accepts: about 590 MB (5.9 kB a candidate, tracemalloc peak of
#: calibration_poses with 2000 and 8000 candidates; the identification Jacobian of each).
MAX_CANDIDATES = 100_000
#: Wall time per candidate: 0.8 ms, and 13 us for each pose chosen (the greedy pass over the
#: candidates); from calibration_poses at (2000, 60), (2000, 240), (8000, 60) candidates and
#: poses, 8.0, 12.6 and 12.8 s, on a loaded 2-core machine.
SECONDS_PER_CANDIDATE = (8e-4, 1.3e-5)


def candidate_poses(params: Parameters, n: int, seed: int = 0) -> Array:
    """N random poses (n, 3) of the candidate box, reachable, inside the limits with a margin, regular.

    Raises:
        InputError: n < 1, a seed that is not a whole number >= 0, or the box holds too few
            usable poses for this geometry.
    """
    if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 1:
        raise InputError(f"the number of poses must be a positive integer, got {n!r}", name="n")
    check_seed(seed)
    g = params.geometry
    lo, hi = np.array(CANDIDATE_BOX).T
    scale = np.array([min(g.l1, g.l2), 1.0, 1.0])
    rng = np.random.default_rng(seed)
    lo_q = np.asarray(params.limits.actuator_lower) + LIMIT_MARGIN
    hi_q = np.asarray(params.limits.actuator_upper) - LIMIT_MARGIN
    kept: list[Array] = []
    count = 0
    for _ in range(50):
        e = rng.uniform(lo * scale, hi * scale, size=(max(4 * n, 64), 3))
        rep = kin.check(g, e, params.limits)
        ok = rep.reachable & (rep.actuator_condition <= CONDITION_FRACTION * params.limits.actuator_condition)
        q = kin.reach(g, e, tree=False).q
        with np.errstate(invalid="ignore"):
            ok &= np.all((q >= lo_q) & (q <= hi_q), axis=1)
        kept.append(e[ok])
        count += int(ok.sum())
        if count >= n:
            break
    if count < n:
        raise InputError(
            f"only {count} usable poses found for {n} asked in the candidate box {CANDIDATE_BOX}; "
            "this geometry's workspace is too small for it",
            name="n",
        )
    return np.concatenate(kept)[:n]


@dataclass(frozen=True)
class CalibrationPlan:
    """Poses of a campaign and how well they observe the build errors.

    Attributes:
        eta: Poses (n, 3) (z, alpha, beta) in m and rad.
        q: Encoder readings of the nominal robot at those poses (n, 3) (m).
        o1: O1 index of the plan (geometric mean of the singular values of the scaled
            identification Jacobian, over sqrt(rows)), m per mm or mrad.
        sigma_min: Smallest singular value of that Jacobian (O3).
        random_o1: Median O1 of :data:`RANDOM_SETS` random selections of n candidates.
        random_sigma_min: Median smallest singular value of those selections.
        identified: Names of the build errors the plan identifies.
        candidates: Number of candidates the plan chose from.
    """

    __repr__ = summary_repr

    eta: Array
    q: Array
    o1: float
    sigma_min: float
    random_o1: float
    random_sigma_min: float
    identified: tuple[str, ...]
    candidates: int

    def summary(self) -> str:
        """One line: the plan's O1 and O3 against random poses."""
        return (
            f"{len(self.eta)} poses from {self.candidates} candidates: O1 {self.o1:.4g} "
            f"(random {self.random_o1:.4g}, x{self.o1 / self.random_o1:.2f}), smallest singular value "
            f"{self.sigma_min:.4g} (random {self.random_sigma_min:.4g}, "
            f"x{self.sigma_min / self.random_sigma_min:.2f}); "
            f"{len(self.identified)} build errors identified: {', '.join(self.identified)}"
        )


def _indices(blocks: Array, sel: NDArray[np.intp]) -> tuple[float, float]:
    A = blocks[sel].reshape(-1, blocks.shape[-1])
    sv = np.linalg.svd(A, compute_uv=False)
    return float(np.exp(np.mean(np.log(sv))) / np.sqrt(A.shape[0])), float(sv[-1])


def calibration_poses(
    params: Parameters,
    n: int,
    measure: str = "position",
    *,
    candidates: int = 1000,
    seed: int = 0,
    max_candidates: int = MAX_CANDIDATES,
) -> CalibrationPlan:
    """N poses inside the workspace, away from singularities, chosen for observability.

    Args:
        params: The nominal parameter set.
        n: Number of poses; at least as many as the identifiable combinations need.
        measure: ``"position"`` (one reflector).
        candidates: Random candidates to choose from.
        seed: Seed of the candidates and of the random selections.
        max_candidates: The budget: most candidates; more are refused before any is drawn,
            with the estimate of memory and time.

    Raises:
        InputError: n < 1, n > candidates, a seed that is not a whole number >= 0, or an
            unknown ``measure``.
        IdentificationError: n is below what the identifiable combinations need.
        BudgetError: More than ``max_candidates`` candidates.
    """
    check_measure(measure)
    if not isinstance(candidates, int) or candidates < 1:
        raise InputError(f"candidates must be a positive integer, got {candidates!r}", name="candidates")
    per = SECONDS_PER_CANDIDATE[0] + SECONDS_PER_CANDIDATE[1] * (n if isinstance(n, int | np.integer) else 0)
    budget.check(
        f"calibration_poses(n={n!r}, candidates={candidates})", candidates, budget.Cost("candidate pose", 5.9e3, per),
        max_candidates, "max_candidates", "choose from fewer candidates", name="candidates",
    )  # fmt: skip
    eta_c = candidate_poses(params, candidates, seed=seed)
    if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 1 or n > candidates:
        raise InputError(f"n must be an integer from 1 to candidates = {candidates}, got {n!r}", name="n")
    model = error_model(params)
    x0 = np.zeros(len(model.names))
    q_c = model.readings(x0, eta_c)
    r = np.array([0.0, 0.0, params.geometry.H])
    J = cj.jacobian(model, x0, TrackerFrame.identity(), r, q_c, eta_c)
    ident = cj.identifiable(model, J)
    enough_poses(n, ident.count, ident.build_errors)
    blocks = J[:, :, list(ident.identified)] * cj.scales(model)[list(ident.identified)]
    # Greedy D-optimal: the candidate that most increases log det(M) (matrix determinant lemma).
    p = blocks.shape[-1]
    M = 1e-9 * np.eye(p)
    chosen: list[int] = []
    free = np.ones(len(eta_c), dtype=bool)
    for _ in range(n):
        Minv = np.linalg.inv(M)
        S = np.eye(3) + np.einsum("nip,pq,njq->nij", blocks, Minv, blocks)
        gain = np.linalg.slogdet(S)[1]
        gain[~free] = -np.inf
        k = int(np.argmax(gain))
        chosen.append(k)
        free[k] = False
        M = M + blocks[k].T @ blocks[k]
    sel = np.array(chosen, dtype=np.intp)
    o1, smin = _indices(blocks, sel)
    rng = np.random.default_rng(seed + 1)
    rand = np.array([_indices(blocks, rng.choice(len(eta_c), n, replace=False)) for _ in range(RANDOM_SETS)])
    eta = np.array(eta_c[sel])
    q = np.array(q_c[sel])
    eta.setflags(write=False)
    q.setflags(write=False)
    return CalibrationPlan(
        eta=eta,
        q=q,
        o1=o1,
        sigma_min=smin,
        random_o1=float(np.median(rand[:, 0])),
        random_sigma_min=float(np.median(rand[:, 1])),
        identified=ident.build_errors,
        candidates=len(eta_c),
    )
