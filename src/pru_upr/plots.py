"""Figures of the package's results, drawn on bare :class:`matplotlib.figure.Figure` objects.

No function here touches pyplot's global state or picks a backend (``matplotlib.use``): each
builds a :class:`~matplotlib.figure.Figure` and returns it (or saves it, for the ``plot_*``
functions that take a path), so the caller decides where it goes and nothing is left open.
A bare ``Figure`` saves to PNG/PDF/SVG on its own and shows itself as a notebook cell's value.

- :func:`plot_dme_maps`: the paper's Figs. 3 and 4 (dynamic manipulability maps).
- :func:`forces_figure`, :func:`plot_forces`: the paper's Fig. 2 (actuator forces of both
  solvers along a trajectory, and their difference).
- :func:`calibration_figure`: a kinematic calibration (:class:`pru_upr.calibration.Calibration`):
  the error per pose before and after, and their histograms.
- :func:`plan_figure`: a time-optimal plan (:class:`pru_upr.planning.TimeOptimal`): s_dot under
  the limit curves, and the motor torques against their peaks.
- :func:`design_front_figure`, :func:`design_front_page`: the Pareto front of a design study
  (:class:`pru_upr.design.DesignStudy`), as a figure and as an interactive plotly page.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from pru_upr.errors import InputError

if TYPE_CHECKING:
    from pru_upr.calibration import Calibration
    from pru_upr.compare import Comparison
    from pru_upr.control import TrackResult
    from pru_upr.design import DesignStudy
    from pru_upr.manipulability import DmeMap
    from pru_upr.planning import TimeOptimal
    from pru_upr.sizing import DriveSizing

__all__ = [
    "calibration_figure",
    "design_front_figure",
    "design_front_page",
    "forces_figure",
    "plan_figure",
    "plot_dme_maps",
    "plot_forces",
]


def _row_scale(maps: Sequence[DmeMap], key: str) -> float:
    top = max((float(getattr(m, key).max()) for m in maps if getattr(m, key).count()), default=1.0)
    return float(min(1.0, max(0.1, np.ceil(top * 10.0 - 1e-9) / 10.0)))


def plot_dme_maps(maps: Sequence[DmeMap], title: str | None = None) -> Figure:
    """The paper's Figs. 3 and 4 in one figure: rows omega_T and omega_R, one column per height.

    Filled contours with labelled contour lines, alpha on the horizontal axis and beta on the
    vertical one (deg), one colour scale per row from 0 to the row's maximum rounded up to 0.1;
    masked poses are grey and hatched. The figure is a bare :class:`matplotlib.figure.Figure`
    (no pyplot state): save it with ``fig.savefig(path)`` or show it as a notebook cell's value.

    Raises:
        InputError: No maps.
    """
    from matplotlib.patches import Patch, Rectangle

    if not maps:
        raise InputError("plot_dme_maps needs at least one map", name="maps")
    ncol = len(maps)
    fig = Figure(figsize=(3.6 * ncol + 1.4, 7.4), layout="constrained")
    axes = fig.subplots(2, ncol, sharex=True, sharey=True, squeeze=False)
    letters = "abcdefghijklmnopqrstuvwxyz"
    rows = (("omega_t", r"$\omega_T$", "translation (eq. 55)"), ("omega_r", r"$\omega_R$", "rotation (eq. 54)"))
    hatch: dict[str, Any] = {"facecolor": "0.82", "edgecolor": "0.55", "hatch": "////", "linewidth": 0.0}
    for r, (key, sym, what) in enumerate(rows):
        vmax = _row_scale(maps, key)
        levels = np.linspace(0.0, vmax, 21)
        lines = np.round(np.arange(0.1, vmax + 1e-9, 0.1), 10)
        cs = None
        for c, m in enumerate(maps):
            ax = axes[r, c]
            a, b = m.alpha_deg, m.beta_deg
            ax.add_patch(Rectangle((a[0], b[0]), a[-1] - a[0], b[-1] - b[0], zorder=0, **hatch))
            w = getattr(m, key)
            if w.count():
                # rows of the map are alpha: transpose so that alpha runs along x
                cs = ax.contourf(a, b, w.T, levels=levels, cmap="viridis", extend="neither", zorder=1)
                if w.count() > 3:
                    cl = ax.contour(a, b, w.T, levels=lines, colors="k", linewidths=0.6, zorder=2)
                    ax.clabel(cl, fmt="%.1f", fontsize=7, inline=True)
                i, j = np.unravel_index(int(np.ma.argmax(w)), w.shape)
                ax.plot(a[i], b[j], marker="+", color="w", markersize=9, mew=1.6, zorder=3)
                below = b[j] > 0.5 * (b[0] + b[-1])
                box = {"boxstyle": "round,pad=0.2", "facecolor": "k", "alpha": 0.5, "linewidth": 0}
                ax.annotate(f"max {float(w[i, j]):.2f}", (a[i], b[j]), xytext=(6, -13 if below else 5),
                            textcoords="offset points", color="w", fontsize=7, zorder=4, bbox=box)  # fmt: skip
            ax.set_xlim(a[0], a[-1])
            ax.set_ylim(b[0], b[-1])
            ax.set_title(f"({letters[r * ncol + c]}) {sym}, z = {m.z:.2f} m", fontsize=10)
            if r == 1:
                ax.set_xlabel(r"$\alpha$ [deg]")
            if c == 0:
                ax.set_ylabel(r"$\beta$ [deg]")
        if cs is not None:
            cb = fig.colorbar(cs, ax=list(axes[r, :]), shrink=0.92, pad=0.01)
            cb.set_label(f"{sym}: {what}")
            cb.set_ticks(np.round(np.arange(0.0, vmax + 1e-9, 0.1), 10).tolist())
    first = maps[0]
    text = title or (
        f"Dynamic manipulability indices, parameter set '{first.params_name}', M_eta from the {first.solver} solver"
    )
    # wrapped to the figure's width (about 11 characters an inch at 11 pt), so that one map's is not clipped
    fig.suptitle(textwrap.fill(text, width=max(30, int(11 * fig.get_figwidth()))), fontsize=11)
    fig.legend(
        handles=[Patch(label="masked: out of reach, outside the actuator limits, or singular", **hatch)],
        loc="outside lower center",
        frameon=False,
        fontsize=9,
    )
    return fig


def forces_figure(c: Comparison) -> Figure:
    """The paper's Fig. 2: tau1..tau3 against t for both solvers, and a panel for their difference."""
    t = c.trajectory.t
    colours = ("tab:blue", "tab:orange", "tab:green")
    fig = Figure(figsize=(8, 7), layout="constrained")
    ax, axd = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    for i, col in enumerate(colours):
        ax.plot(t, c.tau_pinocchio[:, i], color=col, lw=3.5, alpha=0.35, label=f"tau{i + 1}  Pinocchio")
        ax.plot(t, c.tau_screw[:, i], color=col, lw=1.2, ls="--", label=f"tau{i + 1}  screw theory")
        axd.plot(t, c.difference[:, i], color=col, lw=1.0, label=f"tau{i + 1}")
    ax.set_ylabel("actuator force [N]")
    ax.set_title("Driving forces along the paper's helix (eq. 48): screw theory vs Pinocchio")
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize=8, loc="best")
    axd.set_xlabel("t [s]")
    axd.set_ylabel("screw - Pinocchio [N]")
    axd.set_title(f"difference (max |delta tau| = {c.max_difference:.2e} N)", fontsize=10)
    axd.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
    axd.grid(alpha=0.3)
    return fig


def plot_forces(c: Comparison, path: str | Path) -> Path:
    """Draw :func:`forces_figure` and save it to ``path`` (PNG at 120 dpi for a ``.png`` name)."""
    path = Path(path)
    forces_figure(c).savefig(path, dpi=120)
    return path


def plot_drive_sizing(report: DriveSizing) -> Figure:
    """Motor torque and speed of each actuator over time against their limits (``pru-upr drives``).

    Args:
        report: A sizing report (:meth:`pru_upr.robot.Robot.size_drives`).
    """
    fig = Figure(figsize=(10.0, 6.5), layout="constrained")
    ax_t, ax_s = fig.subplots(2, 1, sharex=True)
    t = report.loads.t
    colours = ("tab:blue", "tab:orange", "tab:green")
    d = report.drives
    for j in range(3):
        ax_t.plot(t, report.loads.torque[:, j], color=colours[j], label=f"q{j + 1}")
        ax_s.plot(t, report.loads.speed[:, j], color=colours[j], label=f"q{j + 1}")
    for values, style, label in ((d.peak_torque, "--", "peak torque"), (d.rated_torque, ":", "rated torque")):
        for k, v in enumerate(np.unique(values)):
            ax_t.axhline(v, color="tab:red", ls=style, lw=1, label=label if k == 0 else None)
            ax_t.axhline(-v, color="tab:red", ls=style, lw=1)
    for k, v in enumerate(np.unique(d.max_speed)):
        ax_s.axhline(v, color="tab:red", ls="--", lw=1, label="max speed" if k == 0 else None)
        ax_s.axhline(-v, color="tab:red", ls="--", lw=1)
    ax_t.set_ylabel("motor torque [N m]")
    ax_s.set_ylabel("motor speed [rad/s]")
    ax_s.set_xlabel("t [s]")
    failed = sorted({c.name for c in report.checks if not c.passed.all()})
    verdict = "every check passes" if not failed else "fails " + ", ".join(failed)
    title = f"drive loads against their limits: {verdict}"
    if report.speed_up is not None and math.isfinite(report.speed_up):
        title += f"; largest uniform speed-up {report.speed_up:.3g}x"
    ax_t.set_title(title)
    for ax in (ax_t, ax_s):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")  # beside the axes, over no data
    return fig


def plan_figure(result: TimeOptimal, title: str | None = None) -> Figure:
    """Two panels: s_dot over s under the limit curves, and the motor torques against their peaks.

    Returns a bare :class:`matplotlib.figure.Figure` (no pyplot state); save it with ``savefig``.
    """
    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    styles = {"torque": "C3", "speed": "C1", "tool_speed": "C2", "tool_acceleration": "C4"}
    for name, curve in result.limit_curves.items():
        ax1.plot(result.grid, curve, color=styles.get(name, "k"), lw=1.0, ls="--", label=f"{name} limit")
    ax1.plot(result.s, result.s_dot, color="k", lw=1.6, label="planned s_dot")
    peak_sd = float(np.max(result.s_dot))
    highest = max([float(np.max(c)) for c in result.limit_curves.values()] + [peak_sd])
    ax1.set_ylim(0.0, max(1.3 * peak_sd, min(1.1 * highest, 4.0 * peak_sd)))
    ax1.set_xlabel("s (path length of the waypoints)")
    ax1.set_ylabel("s_dot (per s)")
    ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)  # beside the axes: no trace hidden
    ax1.set_title(title or f"time-optimal plan: {result.duration:.4f} s")
    assert result.limits is not None
    for i in range(3):
        ax2.plot(result.t, result.motor_torque[:, i], color=f"C{i}", lw=1.2, label=f"q{i + 1} motor")
        peak = float(result.limits.peak_torque[i])
        ax2.axhline(peak, color=f"C{i}", lw=0.8, ls=":")
        ax2.axhline(-peak, color=f"C{i}", lw=0.8, ls=":")
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("motor torque (N m); dotted: peaks")
    ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig


def tool_error_figure(results: Sequence[TrackResult]) -> Figure:
    """Tool-point error (m, log scale) of each tracking run against time (:mod:`pru_upr.control`)."""
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    for r in results:
        label = f"{r.controller} (max {r.summary.max_tool_error:.2e} m)"
        ax.semilogy(r.t, np.maximum(r.tool_error, 1e-12), label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tool-point error [m]")
    if results:
        ax.set_title(f"tracking at {results[0].rate:g} Hz, {results[0].solver} plant")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


def plot_tool_error(results: Sequence[TrackResult], path: str | Path) -> Path:
    """Draw :func:`tool_error_figure` and save it to ``path``."""
    path = Path(path)
    tool_error_figure(results).savefig(path, dpi=120)
    return path


def calibration_figure(cal: Calibration) -> Figure:
    """Error per pose before and after a calibration, and their histograms (:mod:`pru_upr.calibration`).

    Before: the nominal geometry with its best tracker frame and reflector; after: the
    calibrated model. Errors are the 3D distances between model and measurement (um).
    """
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    before, after = cal.before.errors * 1e6, cal.after.errors * 1e6
    k = np.arange(1, before.size + 1)
    ax1.semilogy(
        k, np.maximum(before, 1e-3), "o", ms=3, color="tab:red", label=f"before (rms {cal.before.rms * 1e6:.3g} um)"
    )
    ax1.semilogy(
        k, np.maximum(after, 1e-3), "o", ms=3, color="tab:blue", label=f"after (rms {cal.after.rms * 1e6:.3g} um)"
    )
    ax1.set_xlabel("pose")
    ax1.set_ylabel("|model - measured| [um]")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    edges = np.geomspace(max(min(after.min(), before.min()), 1e-2), max(before.max(), after.max()) * 1.01, 40)
    ax2.hist(before, bins=edges, color="tab:red", alpha=0.6, label="before")
    ax2.hist(after, bins=edges, color="tab:blue", alpha=0.6, label="after")
    ax2.set_xscale("log")
    ax2.set_xlabel("|model - measured| [um]")
    ax2.set_ylabel("poses")
    ax2.legend(fontsize=8)
    fig.suptitle(f"Calibration: {before.size} poses, {cal.identifiability.count} unknowns identified")
    return fig


#: Axis labels of the design metrics.
DESIGN_LABELS = {
    "coverage": "coverage of the task grid",
    "omega_t_mean": "mean omega_T",
    "omega_r_mean": "mean omega_R",
    "omega_t_min": "least omega_T",
    "omega_r_min": "least omega_R",
    "path_duration": "time-optimal path duration (s)",
    "moving_mass": "moving mass (kg)",
    "clearance": "self-collision clearance (m)",
}


def design_front_figure(study: DesignStudy) -> Figure:
    """Every pair of a design study's objectives: feasible designs, the Pareto front, the start.

    Grey dots are the feasible evaluations, coloured dots the front (coloured by the first
    objective), the red star the starting design and black rings the front designs that beat it
    on every objective. Returns a bare :class:`matplotlib.figure.Figure`.
    """
    obj = study.objectives
    pairs = [(a, b) for i, a in enumerate(obj) for b in obj[i + 1 :]]
    ncol = min(3, len(pairs))
    nrow = math.ceil(len(pairs) / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.6 * nrow + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    ev = study.evaluations
    feas = ev[ev["feasible"]]
    front, start, beat = study.front, study.start, study.beating_start()
    for ax, (a, b) in zip(axes, pairs, strict=False):
        ax.scatter(feas[a], feas[b], s=6, color="0.75", label="feasible designs")
        sc = ax.scatter(front[a], front[b], s=16, c=front[obj[0]], cmap="viridis", label="Pareto front")
        if len(beat):
            ax.scatter(beat[a], beat[b], s=60, facecolors="none", edgecolors="k", lw=1.0, label="beat the start")
        ax.scatter([start[a]], [start[b]], s=140, marker="*", color="C3", edgecolors="k", lw=0.6, label="start")
        ax.set_xlabel(DESIGN_LABELS.get(a, a))
        ax.set_ylabel(DESIGN_LABELS.get(b, b))
        ax.grid(True, alpha=0.3)
    for ax in axes[len(pairs) :]:
        ax.set_visible(False)
    if pairs:
        fig.colorbar(sc, ax=axes[: len(pairs)].tolist(), label=DESIGN_LABELS.get(obj[0], obj[0]), shrink=0.8)
        axes[0].legend(loc="best", fontsize=7)
    fig.suptitle(
        f"design study: {len(ev)} evaluations over {study.generations} generations, {len(front)} Pareto designs, "
        f"{len(beat)} beat the start on every objective"
    )
    return fig


def design_front_page(study: DesignStudy) -> str:
    """An interactive HTML page (plotly, self-contained) of a design study's front.

    A scatter matrix of the objectives: the Pareto designs (hovering a point shows its variables
    and metrics) and the starting design.

    Raises:
        MissingDependencyError: plotly is not installed (the ``design`` extra).
    """
    from pru_upr._extras import require

    go = require("plotly.graph_objects", extra="design", package="plotly")
    names = study.space.names
    metrics = list(DESIGN_LABELS)

    def hover(frame: Any, label: Any) -> list[str]:
        out = []
        for (_, row), tag in zip(frame.iterrows(), label, strict=True):
            lines = [f"<b>{tag}</b>"]
            lines += [f"{n} = {1e3 * float(row[n]):.2f} mm" for n in names]
            lines += [f"{m} = {float(row[m]):.4g}" for m in metrics]
            out.append("<br>".join(lines))
        return out

    front, start = study.front, study.start.to_frame().T
    dims = lambda f: [{"label": DESIGN_LABELS.get(o, o), "values": f[o].astype(float)} for o in study.objectives]  # noqa: E731
    fig = go.Figure()
    fig.add_trace(
        go.Splom(
            dimensions=dims(front),
            text=hover(front, [f"front {i}" for i in range(len(front))]),
            hoverinfo="text",
            marker={"size": 6, "color": front[study.objectives[0]].astype(float), "colorscale": "Viridis"},
            name="Pareto front",
            diagonal_visible=False,
        )
    )
    fig.add_trace(
        go.Splom(
            dimensions=dims(start),
            text=hover(start, ["start"]),
            hoverinfo="text",
            marker={"size": 14, "color": "red", "symbol": "star"},
            name="start",
            diagonal_visible=False,
        )
    )
    fig.update_layout(
        title=f"Pareto front: {len(front)} designs (hover a point for its design)",
        width=1000,
        height=900,
        showlegend=True,
    )
    return str(fig.to_html(include_plotlyjs=True, full_html=True))
