"""Which build errors can a rigid model assemble? Close the loops in Pinocchio, one error at a time.

For every component of every field of :class:`pru_upr.build.BuildErrors` (a position error of
0.3 mm, or a tilt of 3 mrad, alone), the URDF of the paper set with that error is loaded in
Pinocchio, the actuators are held at the ideal robot's q at poses over the workspace, and the 9
passive joints are solved by Levenberg-Marquardt on the 12 weld residuals
(:func:`pru_upr.pinocchio.closures.close`). A compatible error closes to about 1e-15 at every
pose; an incompatible one leaves a residual of the order of the error. A random compatible set
(``Parameters.perturbed``) is checked last.

Run: ``.venv/bin/python bench/closure_probe.py`` (about 20 s). The table it prints is the proof
quoted in ``docs/conventions.md`` ("The robot as built").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pru_upr import Parameters
from pru_upr import kinematics as K
from pru_upr.build import ENCODER_FIELD, POSITION_FIELDS, TILT_FIELDS, BuildErrors
from pru_upr.errors import ConvergenceError
from pru_upr.pinocchio import closures
from pru_upr.pinocchio.model import ClosedLoopModel

POSES = np.array(
    [
        [0.13, 0.07, 0.18],
        [0.18, -0.3, 0.1],
        [0.10, 0.25, -0.2],
        [0.22, 0.0, 0.3],
        [0.15, -0.1, -0.35],
        [0.12, 0.35, 0.05],
    ]
)


def closure_residual(params: Parameters, ideal: Parameters) -> float:
    """Largest weld residual left after closing the loops at each pose, actuators held at ideal q."""
    m = ClosedLoopModel(params)
    m0 = ClosedLoopModel(ideal)
    worst = 0.0
    for eta in POSES:
        q_act = K.inverse_kinematics(ideal.geometry, eta)
        guess = m0.tree_configuration(eta)
        try:
            q = closures.close(m, guess, q_act, 1e-14, 200, None)
            res = float(np.max(np.abs(closures.residual(m, q))))
        except ConvergenceError as exc:
            res = float(exc.residual)
        worst = max(worst, res)
    return worst


def forced(params: Parameters, errors: BuildErrors) -> Parameters:
    """``params`` with ``errors`` put in place without the compatibility check (a probe only)."""
    g = dataclasses.replace(params.geometry)
    object.__setattr__(g, "errors", errors)
    object.__setattr__(g, "_ideal", errors.is_ideal)
    out = dataclasses.replace(params)
    object.__setattr__(out, "geometry", g)
    return out


def main() -> None:
    ideal = Parameters.paper()
    print(f"{'field':<18} {'k':>2} {'size':>8}  {'max weld residual':>18}  verdict")
    for name in (*POSITION_FIELDS, *TILT_FIELDS):
        n = 2 if name in TILT_FIELDS else 3
        size = 3e-3 if name in TILT_FIELDS else 3e-4
        for k in range(n):
            value = [0.0] * n
            value[k] = size
            errors = BuildErrors(**{name: tuple(value)})
            res = closure_residual(forced(ideal, errors), ideal)
            verdict = "compatible" if res < 1e-12 else "INCOMPATIBLE"
            print(f"{name:<18} {k:>2} {size:>8.1e}  {res:>18.3e}  {verdict}")
    pairs = {
        "both sliders' origins x = 0.3 mm (one plane)": BuildErrors(slider_1=(3e-4, 0, 0), slider_2=(3e-4, 0, 0)),
        "revolute_1 x = +0.3, revolute_2 x = -0.3 mm": BuildErrors(revolute_1=(3e-4, 0, 0), revolute_2=(-3e-4, 0, 0)),
        "ujoint_1 x = +0.3, slider_2 x = +0.3 mm": BuildErrors(ujoint_1=(3e-4, 0, 0), slider_2=(3e-4, 0, 0)),
        "anchor_1 and anchor_2 u = 0.3 mm": BuildErrors(anchor_1=(3e-4, 0, 0), anchor_2=(3e-4, 0, 0)),
        "anchor_1 and anchor_2 w = 0.3 mm": BuildErrors(anchor_1=(0, 0, 3e-4), anchor_2=(0, 0, 3e-4)),
    }
    for label, errors in pairs.items():
        res = closure_residual(forced(ideal, errors), ideal)
        print(f"{label:<48} {res:.3e}  {'compatible' if res < 1e-12 else 'INCOMPATIBLE'}")
    print(f"{ENCODER_FIELD}: maps readings to q only (q = reading + offset); no closure effect")
    for seed in range(3):
        built = ideal.perturbed(position=1e-3, angle=np.radians(0.5), seed=seed)
        res = closure_residual(built, ideal)
        print(f"perturbed(1 mm, 0.5 deg, seed={seed}): max weld residual {res:.3e}")


if __name__ == "__main__":
    main()
