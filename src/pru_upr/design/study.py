"""The result of a search: :class:`DesignStudy`, its evaluations and its Pareto front.

``evaluations`` is every evaluated design (one row per evaluation: ``generation``, ``index``, the
free variables by name, the metrics of :class:`~pru_upr.design.DesignMetrics`, ``feasible``,
``reason``, ``seconds`` and ``cpu_seconds``, the evaluation's wall and CPU time). ``front`` is
the non-dominated set of the feasible evaluations over the study's objectives (each design
once), sorted by the first objective. The starting design is generation 0's first evaluation
(:attr:`DesignStudy.start`).
"""

from __future__ import annotations

import logging
import math
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pru_upr._extras import require
from pru_upr.design.metrics import METRICS
from pru_upr.design.space import DesignSpace
from pru_upr.design.task import Task
from pru_upr.errors import InputError
from pru_upr.parameters import Parameters

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

logger = logging.getLogger(__name__)

#: The default objectives: the DME indices (larger is better), the path's time-optimal
#: duration and the moving mass (smaller is better). Coverage and clearance are constraints of
#: the task (``Task.min_coverage``, ``Task.min_clearance``).
DEFAULT_OBJECTIVES: tuple[str, ...] = ("omega_t_mean", "omega_r_mean", "path_duration", "moving_mass")


def check_objectives(objectives: Any) -> tuple[str, ...]:
    """The objectives as a tuple of metric names (two or more, no repeats).

    Raises:
        InputError: An unknown metric, a repeat, or fewer than two.
    """
    if isinstance(objectives, str):
        objectives = tuple(s.strip() for s in objectives.split(",") if s.strip())
    out = tuple(objectives)
    bad = [o for o in out if o not in METRICS]
    if bad:
        raise InputError(f"unknown objective {bad[0]!r}; the metrics are {', '.join(METRICS)}", name="objectives")
    if len(set(out)) != len(out) or len(out) < 2:
        raise InputError(
            f"a multi-objective search needs two or more distinct objectives, got {out}", name="objectives"
        )
    return out


def minimised(frame: pd.DataFrame, objectives: tuple[str, ...]) -> NDArray[np.float64]:
    """(N, k) the objectives of each row as quantities to minimise (larger-is-better ones negated)."""
    cols = [frame[o].to_numpy(dtype=np.float64) * (-1.0 if METRICS[o] == "max" else 1.0) for o in objectives]
    return np.stack(cols, axis=-1) if cols else np.empty((len(frame), 0))


class DesignStudy:
    """A finished (or interrupted and stored) search.

    Args:
        space: The design space searched.
        task: The task.
        objectives: The metrics optimised.
        evaluations: Every evaluation (see the module docstring).
        seed: The search's seed.
        population: Its population size.
        store: The store folder, or None.
    """

    def __init__(
        self,
        space: DesignSpace,
        task: Task,
        objectives: tuple[str, ...],
        evaluations: pd.DataFrame,
        seed: int,
        population: int,
        store: Path | None = None,
    ) -> None:
        self.space = space
        self.task = task
        self.objectives = objectives
        self.evaluations = evaluations
        self.seed = seed
        self.population = population
        self.store = store

    def __repr__(self) -> str:
        return (
            f"DesignStudy({self.generations} generations, {len(self.evaluations)} evaluations, "
            f"{len(self.front)} Pareto designs; objectives {', '.join(self.objectives)})"
        )

    @property
    def generations(self) -> int:
        """Number of complete generations."""
        return int(self.evaluations["generation"].max()) + 1 if len(self.evaluations) else 0

    @cached_property
    def front(self) -> pd.DataFrame:
        """The Pareto designs: one row each, the variables by name and the metrics."""
        nds = require("pymoo.util.nds.non_dominated_sorting", extra="design", package="pymoo")
        ev = self.evaluations
        feas = ev[ev["feasible"]].drop_duplicates(subset=self.space.names, keep="first")
        if feas.empty:
            return feas.reset_index(drop=True)
        F = minimised(feas, self.objectives)
        idx = nds.NonDominatedSorting().do(F, only_non_dominated_front=True)
        front = feas.iloc[np.sort(np.asarray(idx))]
        order = np.lexsort([front[o].to_numpy() * (-1 if METRICS[o] == "max" else 1) for o in self.objectives[::-1]])
        return front.iloc[order].reset_index(drop=True)

    @property
    def start(self) -> pd.Series:
        """The starting design's evaluation (generation 0, index 0)."""
        ev = self.evaluations
        return ev[(ev["generation"] == 0) & (ev["index"] == 0)].iloc[0]

    def beating_start(self) -> pd.DataFrame:
        """The front designs strictly better than the starting design on every objective (index: front row)."""
        F = minimised(self.front, self.objectives)
        s = minimised(self.start.to_frame().T, self.objectives)[0]
        return self.front[np.all(F < s, axis=1)]

    def champions(self) -> pd.DataFrame:
        """Of :meth:`beating_start`, the best design on each objective (each design once).

        Returns:
            Those rows (index: front row) with a column ``best_on``: the objectives each is best on.
        """
        beat = self.beating_start()
        best: dict[int, list[str]] = {}
        for o in self.objectives:
            if beat.empty:
                break
            i = int(beat[o].idxmax() if METRICS[o] == "max" else beat[o].idxmin())
            best.setdefault(i, []).append(o)
        out = beat.loc[list(best)].copy()
        out["best_on"] = [", ".join(v) for v in best.values()]
        return out

    def params(self, i: int) -> Parameters:
        """The parameter set of front design ``i``.

        Raises:
            InputError: ``i`` is not a row of :attr:`front`.
        """
        n = len(self.front)
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not -n <= i < n:
            raise InputError(f"front design {i!r} does not exist: the front has {n} designs", name="i")
        row = self.front.iloc[int(i)]
        return self.space.params(row[self.space.names].to_numpy(dtype=np.float64), name=f"front-{int(i) % n:03d}")

    def table(self, rows: pd.DataFrame | None = None) -> pd.DataFrame:
        """The starting design beside front rows (by default :meth:`champions`): variables and metrics.

        Args:
            rows: Rows of :attr:`front` (their index is the front row), e.g. :meth:`beating_start`.
        """
        pd = require("pandas", extra="design")
        rows = self.champions() if rows is None else rows
        cols = [*self.space.names, *METRICS]
        out = pd.concat([self.start.to_frame().T[cols], rows[cols]], ignore_index=True)
        best = rows["best_on"] if "best_on" in rows else [""] * len(rows)
        labels = [f"front {i}" + (f" (best {b})" if b else "") for i, b in zip(rows.index, best, strict=True)]
        out.insert(0, "design", ["start", *labels])
        return out

    # Presentation (the figures live in pru_upr.plots) ------------------------------------------
    def figure(self) -> Figure:
        """The Pareto figure (matplotlib): every pair of objectives, front, start and the rest."""
        from pru_upr import plots

        return plots.design_front_figure(self)

    def page(self) -> str:
        """An interactive HTML page (plotly) of the front: hovering a point shows its design."""
        from pru_upr import plots

        return plots.design_front_page(self)

    def save(self, out: str | Path) -> list[Path]:
        """Write the front (``front.csv``, ``front.parquet``), its figures and a TOML per front design.

        The figures are ``design_front.png`` (:meth:`figure`) and ``design_front.html`` (:meth:`page`);
        the TOMLs ``designs/front-000.toml``, ... (:meth:`params`), replacing every
        ``front-*.toml`` an earlier save left there.

        Returns:
            The paths written.
        """
        folder = Path(out)
        designs = folder / "designs"
        designs.mkdir(parents=True, exist_ok=True)
        paths = [folder / n for n in ("front.csv", "front.parquet", "design_front.png", "design_front.html")]
        self.front.to_csv(paths[0], index_label="front")
        self.front.to_parquet(paths[1])
        self.figure().savefig(paths[2], dpi=120)
        paths[3].write_text(self.page(), encoding="utf-8")
        for stale in designs.glob("front-*.toml"):  # an earlier save's front (a larger one, say)
            stale.unlink()
        for i in range(len(self.front)):
            p = designs / f"front-{i:03d}.toml"
            self.params(i).to_toml(p)
            paths.append(p)
        return paths


def describe(value: Any) -> str:
    """A metric value for a table: 4 significant digits, NaN as "-"."""
    if isinstance(value, float) and math.isnan(value):
        return "-"
    if isinstance(value, float | np.floating):
        return f"{value:.4g}"
    return str(value)
