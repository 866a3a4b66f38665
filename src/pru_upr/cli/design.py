"""``pru-upr design``: a multi-objective search of the robot's dimensions, on a Dask cluster.

Searches :meth:`pru_upr.design.DesignSpace.around` the parameter set (``--params``, the paper's
by default) for :meth:`pru_upr.design.Task.paper` with :func:`pru_upr.design.optimise`, one
progress bar per generation, and writes into ``--out DIR``: the store (``study.json`` and
``evaluations/``, which ``--resume`` continues), the front (``front.csv``, ``front.parquet``),
``design_front.png``, ``design_front.html`` (hover a point for its design), a TOML per front
design (``designs/``) and ``table.md`` (the starting design beside the front designs that beat it
on every objective, the best of them on each objective first), whose first table it also prints.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import load_params

#: Columns of the printed table: the lengths in mm, then the metrics.
_METRIC_FORMATS = {
    "coverage": ("coverage", "{:.3f}"),
    "omega_t_mean": ("mean omega_T", "{:.4f}"),
    "omega_r_mean": ("mean omega_R", "{:.4f}"),
    "omega_t_min": ("min omega_T", "{:.4f}"),
    "omega_r_min": ("min omega_R", "{:.4f}"),
    "path_duration": ("path (s)", "{:.4f}"),
    "moving_mass": ("mass (kg)", "{:.2f}"),
    "clearance": ("clearance (mm)", "{:.2f}"),
}


def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``design``."""
    s = subparsers.add_parser(
        "design", parents=list(parents), help="multi-objective search of the robot's dimensions on Dask"
    )
    s.add_argument("--population", type=int, default=64, help="designs per generation (default 64)")
    s.add_argument("--generations", type=int, default=50, help="generations, the first included (default 50)")
    s.add_argument("--seed", type=int, default=0, help="seed of the search (default 0)")
    s.add_argument("--scheduler", metavar="ADDR", help="a Dask scheduler (tcp://HOST:PORT); a local cluster if absent")
    s.add_argument("--workers", type=int, help="local worker processes (one per core by default), or workers to await")
    s.add_argument("--rel", type=float, default=0.2, help="bounds: each length within +-REL of the set (default 0.2)")
    s.add_argument("--stroke", action="store_true", help="also vary the common actuator stroke")
    s.add_argument("--fix", default="", metavar="NAMES", help="variables to keep at the set's value, e.g. 'l2,a2'")
    s.add_argument(
        "--objectives",
        default="omega_t_mean,omega_r_mean,path_duration,moving_mass",
        help="metrics to optimise, comma-separated (default: omega_t_mean,omega_r_mean,path_duration,moving_mass)",
    )
    s.add_argument(
        "--min-clearance", type=float, default=2.0, metavar="MM",
        help="self-collision clearance a design must keep along the path, mm (default 2)",
    )
    s.add_argument("--out", default="out/design", help="output folder and store (default out/design)")
    s.add_argument("--resume", action="store_true", help="continue the study stored in --out")
    s.add_argument(
        "--max-evaluations", type=int, default=100_000, metavar="N",
        help="the budget: most designs evaluated (population x generations, default 100000)",
    )
    s.set_defaults(func=run)


def _quiet_dask(record: Any) -> bool:
    """Drop Dask's INFO records (a filter of the root handler); keep its warnings and errors."""
    return not (str(record.name).startswith("distributed") and int(record.levelno) < 30)


def _progress(generations: int) -> Any:
    from tqdm import tqdm

    bars: dict[int, Any] = {}

    def update(gen: int, done: int, total: int) -> None:
        bar = bars.get(gen)
        if bar is None:
            bar = bars[gen] = tqdm(total=total, desc=f"generation {gen + 1}/{generations}", unit="design")
        bar.update(done - bar.n)
        if done == total:
            bar.close()

    return update


def table_rows(study: Any, rows: Any = None) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the start-vs-front table (:meth:`DesignStudy.table`): the lengths in mm, then the metrics."""
    table = study.table(rows)
    names = study.space.names
    head = ["design", *(f"{n} (mm)" for n in names), *(label for label, _ in _METRIC_FORMATS.values())]
    rows = []
    for _, r in table.iterrows():
        row = [str(r["design"])] + [f"{1e3 * float(r[n]):.1f}" for n in names]
        for key, (_, fmt) in _METRIC_FORMATS.items():
            v = float(r[key]) * (1e3 if key == "clearance" else 1.0)
            row.append(fmt.format(v))
        rows.append(row)
    return head, rows


def markdown(head: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def text(head: list[str], rows: list[list[str]]) -> str:
    """A plain text table with aligned columns."""
    widths = [max(len(x) for x in col) for col in zip(head, *rows, strict=True)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join(fmt.format(*r) for r in [head, *rows])


def run(args: argparse.Namespace) -> int:
    """Search, print the table, write the front, its figures, the TOMLs and table.md."""
    import logging

    from pru_upr.design import DesignSpace, Task, optimise

    if not args.verbose:  # Dask logs every worker's start and stop at INFO through the root handler
        for handler in logging.getLogger().handlers:
            handler.addFilter(_quiet_dask)

    params = load_params(args)
    fixed = [s.strip() for s in args.fix.split(",") if s.strip()]
    space = DesignSpace.around(params, args.rel, stroke=args.stroke, fixed=fixed)
    task = Task.paper(min_clearance=args.min_clearance * 1e-3)
    out = Path(args.out)
    study = optimise(
        space,
        task,
        population=args.population,
        generations=args.generations,
        seed=args.seed,
        client=args.scheduler,
        store=out,
        resume=args.resume,
        objectives=args.objectives,
        workers=args.workers,
        progress=_progress(args.generations),
        max_evaluations=args.max_evaluations,
    )
    paths = study.save(out)
    head, rows = table_rows(study)
    head_all, rows_all = table_rows(study, study.beating_start())
    beat = len(rows_all) - 1
    (out / "table.md").write_text(
        f"The starting design and, of the {beat} front designs that beat it on every objective, the best on each:\n\n"
        + markdown(head, rows)
        + f"\nAll {beat} front designs that beat the start on every objective:\n\n"
        + markdown(head_all, rows_all),
        encoding="utf-8",
    )
    ev = study.evaluations
    gens = f"{study.generations} generation{'s' if study.generations != 1 else ''}"
    print(
        f"{len(ev)} designs evaluated over {gens} ({int(ev['feasible'].sum())} feasible), "
        f"{len(study.front)} on the Pareto front of {', '.join(study.objectives)}; "
        f"{beat} beat the start on every objective (below: the best of them on each objective); "
        f"one evaluation {ev['seconds'].median():.3f} s (median)"
    )
    print(text(head, rows))
    print(f"wrote {out / 'front.csv'}, {out / 'front.parquet'}, {out / 'table.md'}")
    print(f"wrote {paths[2]}, {paths[3]} and {len(study.front)} TOMLs in {out / 'designs'}")
    return 0
