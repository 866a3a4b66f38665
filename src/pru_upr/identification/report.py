"""The Markdown report and the figure of an :class:`~pru_upr.identification.result.Identification`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pru_upr.identification.efficiency import SCALE_STATEMENT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from pru_upr.identification.result import Identification


def _join(x: np.ndarray, fmt: str = ".4g") -> str:
    return ", ".join(f"{v:{fmt}}" for v in x)


def efficiency_lines(ident: Identification) -> list[str]:
    """The report's section on the efficiencies and the scale."""
    e = ident.efficiency
    lo, hi = e.bounds
    lines = [
        "## Drive efficiencies and the scale",
        "",
        SCALE_STATEMENT,
        "",
        "Determined by the data (kappa = geometric mean of the forward efficiencies):",
        "",
        "| actuator | forward x back efficiency | forward efficiency / kappa | forward gain kappa/e "
        "| back gain kappa*b |",
        "|---|---|---|---|---|",
    ]
    for i in range(3):
        lines.append(
            f"| q{i + 1} | {e.product[i]:.4f} +- {e.product_std[i]:.2g} | {e.ratio[i]:.4f} +- {e.ratio_std[i]:.2g} | "
            f"{e.forward_gain[i]:.4f} | {e.back_gain[i]:.4f} |"
        )
    std = f" +- {e.scale_std:.2g}" if np.isfinite(e.scale_std) else ""
    lines += [
        "",
        f"- efficiencies <= 1 bound the scale by the data alone: {lo:.4f} <= kappa <= {hi:.4f}",
        f"- scale kappa = {e.scale:.4f}{std}, from the {e.scale_source}"
        + (
            " (not determined by these data: the masses, inertias and friction below, and the efficiencies, "
            "scale with it; fix it with a payload run or a known value)"
            if e.scale_source == "nominal set"
            else ""
        ),
        f"- at that scale: forward efficiencies {_join(e.forward)}, back efficiencies {_join(e.back)}",
    ]
    lines += [f"- {n}" for n in e.notes]
    return lines


def report(ident: Identification) -> str:
    """A Markdown report: data, filter, efficiencies and scale, fit per axis, base parameters, bodies."""
    d = ident.data
    lines = [
        "# Dynamic parameter identification",
        "",
        f"- samples used: {d.t.size} ({d.t[0]:.4g} s to {d.t[-1]:.4g} s), sample rate {d.sample_rate:.6g} Hz",
        f"- filter: Butterworth order {d.filter_order}, zero phase (filtfilt), cut-off {d.cutoff:.4g} Hz, on eta"
        f"{' and the forces' if d.forces_filtered else ' (forces as measured)'}",
    ]
    if ident.payload is not None:
        lines.append(f"- payload run: {ident.payload.t.size} samples")
    lines += [
        f"- base parameters: {ident.base.count}; condition number of the weighted base regressor "
        f"(unit-norm columns) {ident.condition:.4g}",
        f"- efficiencies: unknowns of the fit; branches settled after {ident.branch_iterations} fit(s)",
        f"- consistent fit (SDP): {ident.sdp_status}",
        "",
    ]
    lines += efficiency_lines(ident)
    lines += [
        "",
        "## Fit",
        "",
        "The noise level is measured from each force's content above the cut-off, away from reversals (no "
        "model); a residual at that level means the model explains the rest.",
        "",
        "| axis | rms measured (N) | noise level (N) | rms residual (N) | relative | consistent (N) | parameters (N) |",
        "|---|---|---|---|---|---|---|",
    ]
    rms = np.sqrt(np.mean(d.tau**2, axis=0))
    noise = ident.noise if ident.noise is not None else ident.sigma
    for i in range(3):
        lines.append(
            f"| q{i + 1} | {rms[i]:.4g} | {noise[i]:.4g} | {ident.residual_rms[i]:.4g} | "
            f"{100 * ident.residual_relative[i]:.3g} % | {ident.consistent_residual_rms[i]:.4g} | "
            f"{ident.params_residual_rms[i]:.4g} |"
        )
    lines += [
        "",
        f"| # | base parameter | scaled (data) | value at kappa = {ident.efficiency.scale:.4g} | std (%) "
        "| consistent |",
        "|---|---|---|---|---|---|",
    ]
    cons = ident.base.base_vector(ident.consistent)
    pct = ident.beta_std_percent
    for k, e in enumerate(ident.base.expressions):
        lines.append(f"| {k} | `{e}` | {ident.theta[k]:.6g} | {ident.beta[k]:.6g} | {pct[k]:.3g} | {cons[k]:.6g} |")
    lines += ["", "## Identified bodies (nearest valid set, BodyInertia form)", ""]
    if ident.notes:
        lines += [f"- {n}" for n in ident.notes] + [""]
    lines += ["| body | mass (kg) | centroid (m) | principal moments (kg m^2) |", "|---|---|---|---|"]
    for name, b in ident.params.bodies.items():
        com = ", ".join(f"{x:.5g}" for x in b.com)
        mom = ", ".join(f"{x:.5g}" for x in b.moments)
        lines.append(f"| {name} | {b.mass:.5g} | ({com}) | ({mom}) |")
    lines += [
        "",
        "| drive | armature (kg) | viscous (N s/m) | Coulomb (N) | efficiency | back efficiency |",
        "|---|---|---|---|---|---|",
    ]
    for i, dr in enumerate(ident.params.drives):
        lines.append(
            f"| {i + 1} | {dr.armature:.5g} | {dr.viscous:.5g} | {dr.coulomb:.5g} | {dr.efficiency:.4f} | "
            f"{dr.back_efficiency:.4f} |"
        )
    return "\n".join(lines) + "\n"


def figure(ident: Identification) -> Figure:
    """Per axis: measured and predicted forces (left), the residual beside the noise level (right)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 7), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True, gridspec_kw={"width_ratios": (3, 2)})
    d = ident.data
    cons = ident.predict(d.eta, d.eta_dot, d.eta_ddot, "consistent")
    for i in range(3):
        ax, rx = axes[i]
        ax.plot(d.t, d.tau[:, i], color="0.3", lw=1.0, label="measured")
        ax.plot(d.t, ident.predicted[:, i], color="tab:blue", lw=1.0, ls="--", label="predicted (WLS)")
        ax.plot(d.t, cons[:, i], color="tab:orange", lw=1.0, ls=":", label="consistent (SDP)")
        ax.set_ylabel(f"tau{i + 1} motor side [N]")
        ax.grid(alpha=0.3)
        res = d.tau[:, i] - ident.predicted[:, i]
        used = ident.used[:, i] if ident.used is not None else np.ones(res.size, dtype=bool)
        s = float(ident.noise[i]) if ident.noise is not None else float(ident.sigma[i])
        rx.plot(d.t, np.where(used, res, np.nan), color="tab:blue", lw=0.5, label="measured - predicted")
        out = ~used
        rx.plot(d.t[out], res[out], ".", color="0.6", ms=2, label="near a reversal (left out)")
        rx.axhspan(-s, s, color="tab:green", alpha=0.35, zorder=3, label="noise level (+-1 rms)")
        for level in (-s, s):
            rx.axhline(level, color="tab:green", lw=1.2, zorder=4)
        rx.axhline(0.0, color="0.3", lw=0.5)
        top = max(6.0 * s, 1.2 * float(np.max(np.abs(res[used]), initial=0.0)))
        rx.set_ylim(-top, top)
        hidden = int(np.sum(np.abs(res[out]) > top))
        rms = float(ident.residual_rms[i])
        rx.set_title(
            f"q{i + 1}: residual rms {rms:.3g} N, noise {s:.3g} N"
            + (f" ({hidden} left-out samples off scale)" if hidden else ""),
            fontsize=9,
        )
        rx.set_ylabel("residual [N]")
        rx.grid(alpha=0.3)
    # one legend below the panels, outside them: inside, it hid force peaks and residuals
    handles, labels = axes[0, 0].get_legend_handles_labels()
    more = axes[0, 1].get_legend_handles_labels()
    fig.legend(handles + more[0], labels + more[1], loc="outside lower center", ncols=6, fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.suptitle("Identification: measured and predicted motor-side forces, and the residual")
    return fig
