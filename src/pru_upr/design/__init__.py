"""Design optimisation over the robot's dimensions, on Dask (issue 23).

- :class:`DesignSpace`: the variables (the seven lengths, optionally the stroke) and their bounds;
- :class:`Task`: the task workspace (a grid of poses) and the task path (a tool path), with the drives;
- :func:`evaluate`: one design's :class:`DesignMetrics` (coverage, DME, time-optimal duration,
  moving mass, self-collision clearance; ``feasible`` and ``reason``);
- :func:`optimise`: a multi-objective search (pymoo's NSGA-II) whose evaluations run on a Dask
  cluster, stored per generation in Parquet and resumable; its :class:`DesignStudy` holds the
  Pareto front.

The search needs the ``design`` extra (``pip install 'pru-upr[design]'``: dask[distributed],
pymoo, pandas, pyarrow, plotly); :class:`DesignSpace`, :class:`Task` and :func:`evaluate` do not.
See ``docs/design.md``.
"""

from __future__ import annotations

from pru_upr.design.metrics import METRICS, DesignMetrics, evaluate, evaluate_design
from pru_upr.design.search import MIN_POPULATION, connect, optimise
from pru_upr.design.space import LENGTHS, STROKE, VARIABLES, DesignSpace, Variable, scaled_bodies
from pru_upr.design.study import DEFAULT_OBJECTIVES, DesignStudy
from pru_upr.design.task import Task

__all__ = [
    "DEFAULT_OBJECTIVES",
    "LENGTHS",
    "METRICS",
    "MIN_POPULATION",
    "STROKE",
    "VARIABLES",
    "DesignMetrics",
    "DesignSpace",
    "DesignStudy",
    "Task",
    "Variable",
    "connect",
    "evaluate",
    "evaluate_design",
    "optimise",
    "scaled_bodies",
]
