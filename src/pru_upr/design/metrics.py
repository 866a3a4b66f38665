"""One design against one task: :func:`evaluate` and its :class:`DesignMetrics`.

Each metric comes from the package's own analysis, on the design's :class:`Parameters`:

- ``coverage``: the share of the task grid that :func:`pru_upr.kinematics.check` (what
  ``Robot.check`` runs) finds reachable, regular and on the paper's assembly mode;
- ``omega_t_*``, ``omega_r_*``: the mean and the least DME indices
  (:func:`pru_upr.manipulability.manipulability`, screw solver) over the covered poses;
- ``path_duration``: the time-optimal duration of the task path within the drives' limits
  (:func:`pru_upr.planning.time_optimal` on ``task.plan_grid`` points);
- ``moving_mass``: the total mass of the bodies (kg; every body of the mechanism moves), which
  follow the lengths by the rule of :mod:`pru_upr.design.space`;
- ``clearance``: the smallest self-collision distance (Coal, :mod:`pru_upr.pinocchio.collision`)
  at ``task.clearance_samples`` poses along the planned path (m).

A design that cannot assemble, leaves the workspace on the task path, cannot be timed or fails a
constraint of the task is returned with ``feasible=False`` and the ``reason``, never raised: the
package's errors (:class:`~pru_upr.errors.PruUprError`) of each stage become the reason, and the
metrics that stage could not compute stay NaN.

:func:`evaluate_design` is the function a search sends to its workers: a design vector in, a
plain dict out, a pure function of (space, task, vector).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.design.space import DesignSpace
from pru_upr.design.task import Task
from pru_upr.errors import InputError, PruUprError, SingularityError
from pru_upr.parameters import Parameters
from pru_upr.summary import summary_repr

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: The metrics of :meth:`DesignMetrics.as_dict`, in order, and which way is better.
METRICS: dict[str, str] = {
    "coverage": "max",
    "omega_t_mean": "max",
    "omega_r_mean": "max",
    "omega_t_min": "max",
    "omega_r_min": "max",
    "path_duration": "min",
    "moving_mass": "min",
    "clearance": "max",
}


@dataclass(frozen=True)
class DesignMetrics:
    """What one design achieves on a task.

    Attributes:
        coverage: Share of the task grid reachable, regular and on the paper's mode, in [0, 1].
        omega_t_mean: Mean omega_T over the covered poses.
        omega_r_mean: Mean omega_R over the covered poses.
        omega_t_min: Least omega_T over the covered poses.
        omega_r_min: Least omega_R over the covered poses.
        path_duration: Time-optimal duration of the task path (s).
        moving_mass: Total mass of the bodies (kg).
        clearance: Smallest self-collision distance along the path (m).
        closest_pair: The pair of collision geometries at that distance ("a/b").
        feasible: The design assembles, does the path and meets the task's constraints.
        reason: Why it is not feasible ("" when it is).
    """

    __repr__ = summary_repr

    coverage: float = math.nan
    omega_t_mean: float = math.nan
    omega_r_mean: float = math.nan
    omega_t_min: float = math.nan
    omega_r_min: float = math.nan
    path_duration: float = math.nan
    moving_mass: float = math.nan
    clearance: float = math.nan
    closest_pair: str = ""
    feasible: bool = False
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        """Every field by name (floats, the pair, ``feasible`` and ``reason``)."""
        return dataclasses.asdict(self)

    def __str__(self) -> str:
        parts = [f"{k} {getattr(self, k):.4g}" for k in METRICS]
        head = "feasible" if self.feasible else f"infeasible ({self.reason})"
        return f"{head}: " + ", ".join(parts)


def _reason(stage: str, exc: Exception) -> str:
    return f"{stage}: {type(exc).__name__}: {exc}"


def _dme(params: Parameters, eta: Array) -> tuple[Array, Array]:
    """omega_T and omega_R of the covered poses, dropping any where the DME degenerates."""
    from pru_upr.manipulability import manipulability

    keep = np.ones(eta.shape[0], dtype=bool)
    while keep.any():
        idx = np.flatnonzero(keep)
        try:
            m = manipulability(params, eta[idx])
        except SingularityError as exc:
            if exc.index is None:
                raise
            keep[idx[exc.index]] = False
            continue
        return np.atleast_1d(m.omega_t), np.atleast_1d(m.omega_r)
    return np.empty(0), np.empty(0)


def evaluate(params: Parameters, task: Task) -> DesignMetrics:
    """The metrics of one design on a task (see the module docstring); never raises on a bad design.

    Args:
        params: The design (with ``task.drives`` when the task gives drives).
        task: What it must do.

    Returns:
        The :class:`DesignMetrics`; ``feasible=False`` with a ``reason`` when a stage fails or a
        constraint of the task is not met.

    Raises:
        InputError: ``params`` is not a :class:`Parameters` or ``task`` not a :class:`Task`.
    """
    if not isinstance(params, Parameters):
        raise InputError(f"params must be a pru_upr.Parameters, got {type(params).__name__}", name="params")
    if not isinstance(task, Task):
        raise InputError(f"task must be a pru_upr.design.Task, got {type(task).__name__}", name="task")
    if task.drives is not None:
        params = dataclasses.replace(params, drives=task.drives)
    out: dict[str, Any] = {"moving_mass": params.bodies.total_mass}
    g = params.geometry
    grid = task.grid()
    rep = kin.check(g, grid, params.limits)
    covered = np.asarray(rep.on_paper_mode) & ~np.asarray(rep.singular)
    out["coverage"] = float(np.count_nonzero(covered)) / grid.shape[0]
    if not covered.any():
        return DesignMetrics(**out, reason="coverage: no pose of the task grid is reachable and regular")
    try:
        wt, wr = _dme(params, grid[covered])
    except PruUprError as exc:
        return DesignMetrics(**out, reason=_reason("dme", exc))
    if wt.size == 0:
        return DesignMetrics(**out, reason="dme: the DME degenerates at every covered pose")
    out.update(
        omega_t_mean=float(np.mean(wt)),
        omega_r_mean=float(np.mean(wr)),
        omega_t_min=float(np.min(wt)),
        omega_r_min=float(np.min(wr)),
    )
    from pru_upr.planning import time_optimal

    try:
        plan = time_optimal(params, task.waypoints, "tool", grid=task.plan_grid, curves=False)
    except PruUprError as exc:
        return DesignMetrics(**out, reason=_reason("path", exc))
    out["path_duration"] = float(plan.duration)
    s = np.asarray(plan.s)
    idx = np.unique(np.searchsorted(s, np.linspace(s[0], s[-1], task.clearance_samples)).clip(0, s.size - 1))
    try:
        from pru_upr.pinocchio import ClosedLoopModel
        from pru_upr.pinocchio.collision import SelfCollision

        clear = SelfCollision(ClosedLoopModel(params)).min_distance(np.asarray(plan.eta)[idx])
    except PruUprError as exc:
        return DesignMetrics(**out, reason=_reason("clearance", exc))
    out["clearance"] = clear.minimum
    out["closest_pair"] = "/".join(clear.closest_pair)
    reasons = []
    if out["coverage"] < task.min_coverage:
        reasons.append(f"coverage {out['coverage']:.4g} below the task's {task.min_coverage:.4g}")
    if not out["clearance"] > task.min_clearance:
        reasons.append(
            f"clearance {1e3 * out['clearance']:.3f} mm ({out['closest_pair']}) not above the task's "
            f"{1e3 * task.min_clearance:.3f} mm"
        )
    return DesignMetrics(**out, feasible=not reasons, reason="; ".join(reasons))


def evaluate_design(space: DesignSpace, task: Task, x: ArrayLike) -> dict[str, Any]:
    """The metrics of a design vector as a plain dict, plus ``seconds`` and ``cpu_seconds``.

    ``seconds`` is the evaluation's wall time, ``cpu_seconds`` the CPU time its process spent
    meanwhile (below ``seconds`` when other work shares the cores). The function a search sends
    to its workers: pure in (space, task, x) apart from those two.
    A vector whose parameter set cannot be built (a design that cannot assemble) is infeasible
    with the reason.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        params = space.params(x)
    except PruUprError as exc:
        metrics = DesignMetrics(reason=_reason("parameters", exc))
    else:
        metrics = evaluate(params, task)
    row = metrics.as_dict()
    row["seconds"] = time.perf_counter() - t0
    row["cpu_seconds"] = time.process_time() - c0
    return row
