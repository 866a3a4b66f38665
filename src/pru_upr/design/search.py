"""The search: :func:`optimise`, pymoo's NSGA-II whose evaluations run on a Dask cluster.

Determinism. pymoo's algorithm is seeded (its own ``numpy.random.Generator``), the initial
population is a seeded Latin hypercube with the starting design as its first member, and each
generation is evaluated as one batch: every design is submitted, and the results are gathered in
submission order. :func:`~pru_upr.design.metrics.evaluate_design` is a pure function of
(space, task, vector), so the front does not depend on how many workers run the batch, in which
order they finish, or whether a killed worker's designs were run again elsewhere (Dask reschedules
the tasks of a worker that dies).

Resume. Each complete generation is written to the store (:mod:`pru_upr.design.store`). A resumed
study runs the seeded algorithm again from the start and, for every stored generation, reads the
evaluations back instead of computing them (checking that the replayed designs are the stored
ones, bit for bit); from the first missing generation on it evaluates on the cluster. The front is
therefore the one an uninterrupted run gives.

Ctrl-C (``KeyboardInterrupt``) cancels the running generation's tasks and propagates; the
generations already written stay in the store, and ``resume=True`` continues from them.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pru_upr import budget
from pru_upr._extras import require
from pru_upr.design.metrics import METRICS, evaluate_design
from pru_upr.design.space import DesignSpace
from pru_upr.design.store import Store, study_identity
from pru_upr.design.study import DEFAULT_OBJECTIVES, DesignStudy, check_objectives
from pru_upr.design.task import Task
from pru_upr.errors import ClusterError, InputError, StoreError

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Smallest population: NSGA-II's binary tournaments and two-parent crossover need four.
MIN_POPULATION = 4
#: Seconds to wait for a scheduler address to answer.
CONNECT_TIMEOUT = 5.0
#: One design evaluation of ``Task.paper()``: 146.5 ms on one core (median, ``bench/design.py``,
#: docs/design.md), and about 1.6 kB for its row (the dict and the DataFrame, tracemalloc over
#: 20 000 rows of a stored study).
EVALUATION_COST = budget.Cost("design evaluation", 1.6e3, 0.1465)
#: Most evaluations (population x generations) a search accepts: about 4 hours on one core.
MAX_EVALUATIONS = 100_000
#: pymoo's duplicate elimination holds population x population arrays: 18.4 B per design pair (peak
#: traced memory over three generations' ask and tell, populations 1000 and 2000, pymoo 0.6).
PAIR_COST = budget.Cost("design pair", 18.4, 0.0)
#: Most such pairs (population squared) accepted: population 10 000, about 1.8 GB.
MAX_PAIRS = 10**8
#: What an objective the evaluation could not compute counts as (the design is infeasible, so
#: NSGA-II ranks it by its constraint violation; this only keeps pymoo's arrays finite).
UNCOMPUTED = 1e6

#: Called after each evaluated design: (generation, designs done, designs in the generation).
Progress = Callable[[int, int, int], None]


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InputError(f"{name} must be a whole number >= {minimum}, got {value!r}", name=name)
    return int(value)


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def connect(client: Any = None, workers: int | None = None, timeout: float = CONNECT_TIMEOUT) -> Iterator[Any]:
    """A ``distributed.Client`` for a search, closed at the end when this function made it.

    Args:
        client: ``None``: a new ``distributed.LocalCluster`` with ``workers`` worker processes
            (one per core by default), one thread each; a ``distributed.Client``: used as it
            is; a scheduler address (``"tcp://host:8786"``): a client of that scheduler; a
            cluster object (``dask_jobqueue.SLURMCluster``, ...): a client of it.
        workers: Worker processes of the local cluster; with an address or a cluster, wait
            (up to ``timeout``) until that many workers have joined.
        timeout: Seconds to wait for an address to answer.

    Raises:
        ClusterError: The address does not answer within ``timeout`` s, or the workers do not join.
        InputError: ``client`` is a string that is no scheduler address (no port, an unknown scheme).
        InputError: ``client`` is none of the above, or ``workers`` is not a whole number >= 1.
    """
    distributed = require("distributed", extra="design", package="dask[distributed]")
    if workers is not None:
        workers = _count("workers", workers, 1)
    if client is None:
        n = workers or _cpu_count()
        logger.info("starting a local Dask cluster of %d worker processes", n)
        # no dashboard, and the scheduler's HTTP routes (health, metrics) on a free port, not 8787
        cluster = distributed.LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": ":0"},
        )
        own = distributed.Client(cluster)
        try:
            yield own
        finally:
            own.close()
            cluster.close()
        return
    if isinstance(client, distributed.Client):
        _wait_for(client, workers, timeout, str(client.scheduler.address if client.scheduler else client))
        yield client
        return
    if isinstance(client, str):
        try:
            own = distributed.Client(client, timeout=f"{timeout}s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(
                f"the Dask scheduler at {client!r} does not answer within {timeout:g} s ({exc}); start one with "
                "`dask scheduler` and give its address (tcp://HOST:PORT)",
                address=client,
                timeout=timeout,
            ) from exc
        except ValueError as exc:  # no port, an unknown scheme: Dask's parser, before any connection
            raise InputError(
                f"{client!r} is not a Dask scheduler address ({exc}); give tcp://HOST:PORT (`dask scheduler` "
                "prints it)",
                name="client",
            ) from exc
    elif hasattr(client, "scheduler_address"):
        own = distributed.Client(client)
    else:
        raise InputError(
            f"client must be None, a distributed.Client, a scheduler address or a Dask cluster, got "
            f"{type(client).__name__}",
            name="client",
        )
    try:
        _wait_for(own, workers, timeout, str(client if isinstance(client, str) else client.scheduler_address))
        yield own
    finally:
        own.close()


def _wait_for(client: Any, workers: int | None, timeout: float, address: str) -> None:
    if not workers:
        return
    try:
        client.wait_for_workers(workers, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        have = len(client.scheduler_info().get("workers", {}))
        raise ClusterError(
            f"the Dask cluster at {address} has {have} workers; {workers} did not join within {timeout:g} s",
            address=address,
            timeout=timeout,
        ) from exc


def _initial(space: DesignSpace, population: int, seed: int) -> Array:
    """The first population: the starting design, then a seeded Latin hypercube in the bounds."""
    lhs = require("pymoo.operators.sampling.lhs", extra="design", package="pymoo")
    unit = lhs.sampling_lhs_unit(population, len(space.names), random_state=np.random.default_rng(seed))
    X = space.lower + (space.upper - space.lower) * np.asarray(unit, dtype=np.float64)
    X[0] = space.start
    return X


def _objectives(rows: list[dict[str, Any]], objectives: tuple[str, ...], task: Task) -> tuple[Array, Array]:
    """The F (minimised objectives) and G (<= 0 when feasible) of a generation's rows.

    G: [uncomputed metrics (0, or 1 + their count), min_coverage - coverage, min_clearance - clearance].
    """
    n = len(rows)
    F = np.empty((n, len(objectives)))
    G = np.empty((n, 3))
    for j, r in enumerate(rows):
        for k, o in enumerate(objectives):
            v = float(r[o])
            F[j, k] = UNCOMPUTED if not math.isfinite(v) else (-v if METRICS[o] == "max" else v)
        missing = sum(1 for m in METRICS if not math.isfinite(float(r[m])))
        G[j, 0] = 1.0 + missing if missing else 0.0
        cov, clr = float(r["coverage"]), float(r["clearance"])
        G[j, 1] = task.min_coverage - cov if math.isfinite(cov) else 1.0
        G[j, 2] = task.min_clearance - clr if math.isfinite(clr) else 1.0
        if not r["feasible"] and (G[j] <= 0.0).all():
            G[j, 0] = 1.0  # infeasible on the boundary (clearance == min_clearance)
    return F, G


def _evaluate_generation(
    client: Any, space: DesignSpace, task: Task, X: Array, gen: int, tag: str, progress: Progress | None
) -> list[dict[str, Any]]:
    """Every design of a generation on the cluster, the results in submission order."""
    distributed = require("distributed", extra="design", package="dask[distributed]")
    futures = [
        client.submit(evaluate_design, space, task, x, key=f"pru-upr-design-{tag}-g{gen:05d}-{i:04d}", pure=False)
        for i, x in enumerate(X)
    ]
    try:
        for done, _ in enumerate(distributed.as_completed(futures), start=1):
            if progress is not None:
                progress(gen, done, len(futures))
        results = client.gather(futures)
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    except distributed.KilledWorker as exc:
        raise ClusterError(
            f"generation {gen}: a design killed every worker that ran it ({exc}); see the workers' logs",
            address=str(client.scheduler.address if client.scheduler else ""),
        ) from exc
    return list(results)


def optimise(
    space: DesignSpace,
    task: Task,
    population: int = 64,
    generations: int = 50,
    seed: int = 0,
    client: Any = None,
    store: str | os.PathLike[str] | None = None,
    resume: bool = False,
    *,
    objectives: tuple[str, ...] | str = DEFAULT_OBJECTIVES,
    workers: int | None = None,
    progress: Progress | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    max_evaluations: int = MAX_EVALUATIONS,
) -> DesignStudy:
    """Multi-objective search of a design space for a task (NSGA-II, evaluations on Dask).

    Args:
        space: The design space; its base design is the first member of the first population.
        task: What the designs must do.
        population: Designs per generation (>= :data:`MIN_POPULATION`).
        generations: Generations, the first (the initial population) included (>= 1).
        seed: Seed of the initial population and of NSGA-II.
        client: Where to evaluate (:func:`connect`): None starts a local cluster, one worker
            process per core (the caller must then run under ``if __name__ == "__main__":``).
        store: A folder for the evaluations (:mod:`pru_upr.design.store`), or None.
        resume: Continue the study stored in ``store`` from its last complete generation.
        objectives: Metrics to optimise (names of :data:`~pru_upr.design.METRICS`; each in its
            own better direction).
        workers: Worker processes of a local cluster, or the workers to wait for on another.
        progress: Called after each design of a generation: ``(generation, done, total)``.
        connect_timeout: Seconds to wait for a scheduler address.
        max_evaluations: The budget: most evaluations (population x generations); more are
            refused before any cluster starts, with the estimate (one core's time).

    Returns:
        The :class:`DesignStudy`.

    Raises:
        InputError: A population below :data:`MIN_POPULATION`, bad counts, unknown objectives,
            ``resume`` without a store.
        StoreError: The store holds another study (resume) or a study (no resume).
        ClusterError: The scheduler address does not answer, or a design kills every worker.
        BudgetError: More than ``max_evaluations`` evaluations, or a population whose pairs
            (:data:`MAX_PAIRS`) pymoo's duplicate check could not hold.
    """
    pd = require("pandas", extra="design")
    nsga2 = require("pymoo.algorithms.moo.nsga2", extra="design", package="pymoo")
    pm_problem = require("pymoo.core.problem", extra="design", package="pymoo")
    pm_static = require("pymoo.problems.static", extra="design", package="pymoo")
    pm_eval = require("pymoo.core.evaluator", extra="design", package="pymoo")
    if not isinstance(space, DesignSpace):
        raise InputError(f"space must be a DesignSpace, got {type(space).__name__}", name="space")
    if not isinstance(task, Task):
        raise InputError(f"task must be a Task, got {type(task).__name__}", name="task")
    if isinstance(population, bool) or not isinstance(population, int | np.integer) or population < MIN_POPULATION:
        raise InputError(
            f"population must be a whole number >= {MIN_POPULATION} (NSGA-II's tournaments and crossover), "
            f"got {population!r}",
            name="population",
        )
    population = int(population)
    generations = _count("generations", generations, 1)
    seed = _count("seed", seed, 0)
    objectives = check_objectives(objectives)
    job = f"optimise(population={population}, generations={generations})"
    budget.check(job, float(population) ** 2, PAIR_COST, MAX_PAIRS, "pru_upr.design.search.MAX_PAIRS",
                 "search a smaller population", name="population")  # fmt: skip
    budget.check(job, float(population) * generations, EVALUATION_COST, max_evaluations, "max_evaluations",
                 "search fewer generations or a smaller population", name="generations")  # fmt: skip
    if resume and store is None:
        raise InputError("resume=True needs the store of the study to resume", name="store")
    ident = study_identity(space, task, seed, population, objectives)
    st = Store(store, ident, resume=resume) if store is not None else None
    stored = st.read(st.generations()) if st is not None and resume else []
    if stored:
        logger.info("resuming %s: %d complete generations stored", st.path if st else "", len(stored))

    problem = pm_problem.Problem(
        n_var=len(space.names), n_obj=len(objectives), n_ieq_constr=3, xl=space.lower, xu=space.upper
    )
    algorithm = nsga2.NSGA2(pop_size=population, sampling=_initial(space, population, seed), eliminate_duplicates=True)
    algorithm.setup(problem, seed=seed, termination=("n_gen", generations), verbose=False)
    names = space.names
    # task keys: the study and this run (a rerun on the same cluster computes again, not reuses)
    tag = f"{ident['fingerprint'][:12]}-{uuid.uuid4().hex[:8]}"
    rows_all: list[dict[str, Any]] = []
    cluster = connect(client, workers, connect_timeout) if len(stored) < generations else contextlib.nullcontext()
    with cluster as c:
        for gen in range(generations):
            pop = algorithm.ask()
            X = np.asarray(pop.get("X"), dtype=np.float64)
            if gen < len(stored):
                rows = stored[gen]
                Xs = np.array([[r[n] for n in names] for r in rows], dtype=np.float64)
                if Xs.shape != X.shape or not np.array_equal(Xs, X):
                    raise StoreError(
                        f"generation {gen} in {st.path if st else ''} holds other designs than the replayed search "
                        "(another pymoo version, or an edited store); start a new store",
                        path=str(st.path if st else ""),
                        key=f"gen-{gen:05d}",
                    )
            else:
                results = _evaluate_generation(c, space, task, X, gen, tag, progress)
                rows = [
                    {"generation": gen, "index": i, **dict(zip(names, (float(v) for v in x), strict=True)), **r}
                    for i, (x, r) in enumerate(zip(X, results, strict=True))
                ]
                if st is not None:
                    st.write(gen, rows)
                feas = sum(bool(r["feasible"]) for r in rows)
                logger.info("generation %d/%d: %d designs, %d feasible", gen + 1, generations, len(rows), feas)
            F, G = _objectives(rows, objectives, task)
            pm_eval.Evaluator().eval(pm_static.StaticProblem(problem, F=F, G=G), pop)
            algorithm.tell(infills=pop)
            rows_all.extend(rows)
    evaluations = pd.DataFrame(rows_all)
    return DesignStudy(
        space, task, objectives, evaluations, seed, population, Path(store) if store is not None else None
    )
