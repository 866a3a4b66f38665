"""Text tables, CSV and Markdown of the package's results (presentation, no maths).

Everything here formats results the core modules computed: the kinematics and actuator-force
tables the CLI prints, the two-solver comparison (:class:`pru_upr.compare.Comparison`) as a
table and ``compare.csv``, and the dynamic manipulability maps
(:class:`pru_upr.manipulability.DmeMap`) as CSV and their statistics as a Markdown table, and a
time-optimal plan's duration and limit use (:class:`pru_upr.planning.TimeOptimal`).
Figures are in :mod:`pru_upr.plots`. This module imports neither matplotlib nor argparse.
"""

from __future__ import annotations

import csv
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError, PruUprError
from pru_upr.manipulability import COLLAPSE_THRESHOLD, DmeMap, DmeStatistics, dme_statistics

if TYPE_CHECKING:
    from pru_upr.compare import Comparison
    from pru_upr.planning import TimeOptimal

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

__all__ = [
    "DME_CSV_COLUMNS",
    "DmeOutputs",
    "comparison_table",
    "forces_table",
    "kinematics_table",
    "plan_table",
    "statistics_table",
    "write_comparison_csv",
    "write_dme_csv",
    "write_dme_outputs",
    "write_forces_csv",
]


# --------------------------------------------------------------------------------------------
# Kinematics and actuator forces along a trajectory
# --------------------------------------------------------------------------------------------
def kinematics_table(
    t: ArrayLike, eta: ArrayLike, q: ArrayLike, condition: ArrayLike, every: int = 1, *, rows: int | None = None
) -> str:
    """Every ``every``-th sample (or ``rows`` samples) as a row: t, eta, q and the condition number of J_d.

    Args:
        t: (N,) times (s).
        eta: (N, 3) poses (m, rad).
        q: (N, 3) actuated coordinates (m).
        condition: (N,) condition number of J_d.
        every: Row stride (>= 1).
        rows: Instead of ``every``: this many rows (>= 1; fewer when there are fewer samples),
            evenly spaced from the first sample to the last (one row: the first sample).

    Returns:
        The table, one line per row, a header line first, ending in a newline.
    """
    t, eta, q, cond = (np.asarray(x, dtype=np.float64) for x in (t, eta, q, condition))
    n = t.shape[0]
    if rows is None:
        picked = range(0, n, max(1, int(every)))
    else:
        count = max(1, min(int(rows), n))
        picked = range(n)[:1] if count == 1 else np.unique(np.round(np.linspace(0, n - 1, count)).astype(int)).tolist()
    head = ("t [s]", "z [m]", "alpha", "beta", "q1 [m]", "q2 [m]", "q3 [m]")
    lines = [f"{head[0]:>7} " + " ".join(f"{h:>10}" for h in head[1:]) + f" {'cond J_d':>9}"]
    for i in picked:
        z, a, b = eta[i]
        lines.append(
            f"{t[i]:7.3f} {z:10.6f} {a:10.6f} {b:10.6f} {q[i, 0]:10.6f} {q[i, 1]:10.6f} {q[i, 2]:10.6f} "
            f"{cond[i]:9.2f}"
        )
    return "\n".join(lines) + "\n"


def forces_table(t: ArrayLike, tau: ArrayLike, every: int = 1) -> str:
    """Every ``every``-th sample as a row: t (s) and tau1..tau3 (N); a header line first."""
    t, tau = np.asarray(t, dtype=np.float64), np.asarray(tau, dtype=np.float64)
    lines = [f"{'t [s]':>7} {'tau1 [N]':>14} {'tau2 [N]':>14} {'tau3 [N]':>14}"]
    for i in range(0, t.shape[0], max(1, int(every))):
        lines.append(f"{t[i]:7.3f} {tau[i, 0]:14.7f} {tau[i, 1]:14.7f} {tau[i, 2]:14.7f}")
    return "\n".join(lines) + "\n"


def write_forces_csv(path: str | Path, t: ArrayLike, tau: ArrayLike) -> Path:
    """Write ``t, tau1, tau2, tau3`` (s, N) as CSV with a header line, full precision."""
    path = Path(path)
    np.savetxt(
        path,
        np.column_stack([np.asarray(t, dtype=np.float64), np.asarray(tau, dtype=np.float64)]),
        delimiter=",",
        header="t,tau1,tau2,tau3",
        comments="",
        fmt="%.17g",
    )
    return path


# --------------------------------------------------------------------------------------------
# The two-solver comparison
# --------------------------------------------------------------------------------------------
def comparison_table(c: Comparison) -> str:
    """Per actuator, each solver's max and RMS force and the max difference (:meth:`Comparison.table`)."""
    return c.table()


def write_comparison_csv(c: Comparison, path: str | Path) -> Path:
    """Write t, eta, q, both solvers' forces and their difference as CSV (``compare.csv``)."""
    path = Path(path)
    tr = c.trajectory
    cols = np.column_stack([tr.t, tr.eta, c.q, c.tau_screw, c.tau_pinocchio, c.difference])
    header = ",".join(
        ["t", "z", "alpha", "beta", "q1", "q2", "q3"]
        + [f"tau{i}_screw" for i in (1, 2, 3)]
        + [f"tau{i}_pinocchio" for i in (1, 2, 3)]
        + [f"delta_tau{i}" for i in (1, 2, 3)]
    )
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.17g")
    return path


# --------------------------------------------------------------------------------------------
# Dynamic manipulability maps
# --------------------------------------------------------------------------------------------
def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def statistics_table(stats: Sequence[DmeStatistics]) -> str:
    """A Markdown table of :func:`pru_upr.manipulability.dme_statistics` results, one row per height and index."""
    head = (
        "| z [m] | index | max | at (alpha, beta) [deg] | max asym. alpha | max asym. beta "
        "| share < {thr} | collapse |alpha| at beta=0 [deg] | collapse beta at alpha=0 [deg] | valid |"
    )
    thr = stats[0].omega_t.threshold if stats else COLLAPSE_THRESHOLD
    lines = [head.format(thr=thr), "|" + "---|" * 10]
    for s in stats:
        for name, st in (("omega_T", s.omega_t), ("omega_R", s.omega_r)):
            lo, hi = st.collapse_beta_deg
            lines.append(
                f"| {s.z:.2f} | {name} | {_fmt(st.maximum, '.3f')} "
                f"| ({_fmt(st.argmax_alpha_deg, '.1f')}, {_fmt(st.argmax_beta_deg, '.1f')}) "
                f"| {_fmt(st.alpha_asymmetry, '.1e')} | {_fmt(st.beta_asymmetry, '.3f')} "
                f"| {_fmt(None if st.collapsed_fraction is None else 100 * st.collapsed_fraction, '.1f')} % "
                f"| {_fmt(st.collapse_alpha_deg, '.1f')} | {_fmt(lo, '.1f')} / {_fmt(hi, '.1f')} "
                f"| {100 * s.valid_fraction:.1f} % |"
            )
    return "\n".join(lines) + "\n"


#: Columns of :func:`write_dme_csv`.
DME_CSV_COLUMNS: tuple[str, ...] = ("z", "alpha_deg", "beta_deg", "omega_t", "omega_r", "reachable", "reason")


def write_dme_csv(maps: Sequence[DmeMap], path: str | Path) -> Path:
    """Write every map as rows ``z, alpha_deg, beta_deg, omega_t, omega_r, reachable, reason``.

    Masked poses have empty ``omega_t`` and ``omega_r`` and a non-empty ``reason``.
    """
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(DME_CSV_COLUMNS)
        for m in maps:
            ot, orr = m.omega_t.filled(np.nan), m.omega_r.filled(np.nan)
            for i, a in enumerate(m.alpha_deg):
                for j, b in enumerate(m.beta_deg):
                    valid = not m.mask[i, j]
                    w.writerow((
                        f"{m.z:.6g}", f"{a:.6g}", f"{b:.6g}",
                        f"{ot[i, j]:.12g}" if valid else "", f"{orr[i, j]:.12g}" if valid else "",
                        int(m.reachable[i, j]), m.reason[i, j],
                    ))  # fmt: skip
    return path


class DmeOutputs(NamedTuple):
    """Files written by :func:`write_dme_outputs`."""

    figure: Path
    csv: Path
    statistics: Path


def write_dme_outputs(maps: Sequence[DmeMap], out_dir: str | Path, stem: str = "dme") -> DmeOutputs:
    """Write the figure (PNG), the data (CSV) and the statistics table (Markdown) of some maps.

    Args:
        maps: The maps, one per height (the figure has one column per map).
        out_dir: Output folder (created if needed).
        stem: File name stem: ``<stem>_maps.png``, ``<stem>_maps.csv``, ``<stem>_statistics.md``.

    Returns:
        The three paths.

    Raises:
        InputError: No maps.
        PruUprError: The folder cannot be written (``OSError`` is wrapped).
    """
    from pru_upr.plots import plot_dme_maps  # matplotlib only when a figure is drawn

    if not maps:
        raise InputError("write_dme_outputs needs at least one map", name="maps")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fig = plot_dme_maps(maps)
        png = out / f"{stem}_maps.png"
        fig.savefig(png, dpi=150)
        csv_path = write_dme_csv(maps, out / f"{stem}_maps.csv")
        md = out / f"{stem}_statistics.md"
        md.write_text(statistics_table([dme_statistics(m) for m in maps]), encoding="utf-8")
    except OSError as exc:
        raise PruUprError(f"cannot write the DME outputs to {out}: {exc}") from exc
    logger.info("wrote %s, %s, %s", png, csv_path, md)
    return DmeOutputs(png, csv_path, md)


def plan_table(result: TimeOptimal) -> str:
    """Duration, the largest use of each limit and the share of time each limit binds."""
    share = result.binding_share()
    lines = [
        f"duration {result.duration:.6f} s over {result.grid.size} grid points "
        f"({result.rounds} solve{'s' if result.rounds > 1 else ''}, toppra {result.solver}, {result.elapsed:.2f} s)",
        f"{'limit':<18} {'max use':>8} {'time at >= 98 %':>16}",
    ]
    for name, u in result.max_use.items():
        lines.append(f"{name:<18} {u:8.4f} {100 * share[name]:15.1f}%")
    binding = [k for k, v in share.items() if v > 0]
    lines.append("binding: " + (", ".join(sorted(binding, key=lambda k: -share[k])) if binding else "none"))
    return "\n".join(lines)
