"""Speed of the solvers on a built robot (``Parameters.perturbed``), beside the ideal figures.

A parameter set with build errors takes the numpy screw path and the numpy tree motion of the
Pinocchio path (the compiled kernels hold the ideal robot only; ``docs/method.md``). Ratios are
to one ``pin.rnea`` call on the built robot's own 12-dof tree, measured in the same run.

Run: ``.venv/bin/python bench/built.py`` (``bench/bench.py`` prints it too).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import pru_upr
from pru_upr import screw

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of


def report(repeats: int = 3) -> None:
    """Print the built robot's figures (ratios to pin.rnea) next to the ideal robot's."""
    rows = []
    for label, params in (
        ("ideal", pru_upr.Parameters.paper()),
        ("built", pru_upr.Parameters.paper().perturbed(position=1e-3, angle=np.radians(0.5), seed=0)),
    ):
        robot = pru_upr.Robot(params)
        big = pru_upr.paper_helix(samples=10_000)
        helix = pru_upr.paper_helix()
        model = robot.pinocchio.model
        data = model.createData()
        q, v, a = (np.ascontiguousarray(x) for x in pru_upr.kinematics.joint_motion(
            params.geometry, big.eta[5000], big.eta_dot[5000], big.eta_ddot[5000]))  # fmt: skip
        t_rnea = best_of(lambda: pin.rnea(model, data, q, v, a), repeats, inner=2000)
        args = (big.eta, big.eta_dot, big.eta_ddot)
        screw.inverse_dynamics(params, *args)
        t_screw = best_of(lambda: screw.inverse_dynamics(params, *args), repeats) / len(big)
        hargs = (helix.eta, helix.eta_dot, helix.eta_ddot)
        robot.inverse_dynamics(*hargs, solver="pinocchio")
        t_pin = best_of(lambda: robot.inverse_dynamics(*hargs, solver="pinocchio"), repeats) / len(helix)
        s1 = (big.eta[5000].copy(), big.eta_dot[5000].copy(), big.eta_ddot[5000].copy())
        robot.inverse_dynamics(*s1)
        t_one = best_of(lambda: robot.inverse_dynamics(*s1), repeats, inner=100)
        rows.append((label, t_rnea, t_screw, t_pin, t_one))
    print(f"{'robot':<6} {'pin.rnea':>10} {'screw/sample N=10,000':>24} {'pinocchio ID/sample':>22} "
          f"{'Robot.inverse_dynamics N=1':>28}")  # fmt: skip
    for label, t_rnea, t_screw, t_pin, t_one in rows:
        cells = [f"{1e6 * t:9.2f}us ({t / t_rnea:6.2f}x)" for t in (t_screw, t_pin, t_one)]
        print(f"{label:<6} {1e6 * t_rnea:8.2f}us {cells[0]:>24} {cells[1]:>22} {cells[2]:>28}")


if __name__ == "__main__":
    report()
