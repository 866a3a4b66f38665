"""The Markdown report of a calibration."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pru_upr.calibration import observability as cj

if TYPE_CHECKING:
    from pru_upr.calibration.result import Calibration


def _value(v: float, unit: str) -> str:
    if abs(v) >= 1.0:
        return f"{v:.6f} m" if unit == "m" else f"{v:.6f} rad"
    return f"{v * 1e3:.4f} mm" if unit == "m" else f"{v * 1e3:.4f} mrad"


def markdown(cal: Calibration) -> str:
    """Identified combinations with their deviations, the residual before and after, the tracker."""
    ident = cal.identifiability
    units = cj.units(cal.model)
    b, a = cal.before, cal.after
    n = cal.q.shape[0]
    lines = [
        "# Kinematic calibration",
        "",
        f"- poses: {n} ({3 * n} tracker readings), stated noise {cal.sigma * 1e6:.3g} um per axis",
        f"- unknowns fitted: {ident.count} = 9 (tracker frame 6, reflector 3) + {ident.count - 9} build errors "
        f"(of {len(cal.model.names)} in the model; a rich campaign identifies {cal.reference.count - 9})",
        f"- not identified from position data, kept at nominal: {', '.join(ident.unidentified) or 'none'}",
        f"- scaled identification Jacobian (1 mm, 1 mrad): O1 {ident.o1:.4g}, smallest singular value "
        f"{ident.sigma_min:.4g}, condition number {ident.singular_values[0] / ident.sigma_min:.4g}",
        f"- Levenberg-Marquardt (scipy, method lm): {a.nfev} evaluations; noise estimated from the "
        f"residual {a.sigma_hat * 1e6:.3g} um per reading",
        f"- prediction floor on these poses (from the covariance): {cal.floor() * 1e6:.3g} um rms (3D)",
        "",
        "| residual (tracker frame) | rms per axis (um) | rms 3D (um) | max 3D (um) |",
        "|---|---|---|---|",
        f"| before: nominal geometry, frame and reflector fitted | {b.rms_per_axis * 1e6:.4g} | {b.rms * 1e6:.4g} | "
        f"{b.errors.max() * 1e6:.4g} |",
        f"| after: calibrated | {a.rms_per_axis * 1e6:.4g} | {a.rms * 1e6:.4g} | {a.errors.max() * 1e6:.4g} |",
        "",
        "The tracker's unknowns are its frame in the base frame (R_t as a rotation vector, t_t); each "
        "build error is the combination of errors it stands for (the others at nominal).",
        "",
        "| unknown | combination it estimates | value | std |",
        "|---|---|---|---|",
    ]
    expr = dict(zip(ident.identified[cj.NUISANCE :], ident.expressions, strict=True))
    values, std = cal.values, cal.std
    for k, i in enumerate(ident.identified):
        name = ident.names[i]
        what = expr.get(i, name)
        shown = _value(values[k], units[i])
        lines.append(f"| `{name}` | `{what}` | {shown} | {_value(std[k], units[i])} |")
    f = cal.frame
    rot = np.degrees(np.arccos(np.clip((np.trace(f.rotation) - 1) / 2, -1, 1)))
    lines += [
        "",
        "## Tracker frame and reflector",
        "",
        f"- tracker origin in the base frame: {np.array2string(f.translation, precision=6)} m "
        f"({f.distance:.4g} m away), its axes turned {rot:.4g} deg from the base's",
        f"- R_t (columns: the tracker's axes in the base frame): {np.array2string(f.rotation, precision=6)}",
        f"- reflector on the platform (u, v, w): {np.array2string(cal.reflector, precision=6)} m",
        "",
        "## Starts tried",
        "",
    ]
    lines += [f"- {s}" for s in cal.starts]
    return "\n".join(lines) + "\n"
