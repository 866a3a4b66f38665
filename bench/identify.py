"""Speed of the identification pipeline (issue 14), as ratios to its targets measured in one run.

Run: ``.venv/bin/python bench/identify.py`` (``bench/bench.py`` runs it at its end). Targets:
- the screw regressor (79 columns) over 10,000 samples in at most 0.5 s;
- ``Robot.identify`` on 10 s of 1 kHz data (10,001 samples: forward kinematics, filtering,
  WLS with the efficiency branches, the SDP and the Parameters fit) in at most 10 s.

Every figure is the best of several repeats. The data are the package's own simulation of the
demonstration set (``pru_upr.identification.demo_truth``) along an optimised excitation; making
them is not timed.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from timing import best_of

import pru_upr
from pru_upr.identification import demo_truth, excitation, regressor, simulate_measurements

REGRESSOR_TARGET = 0.5  # s for 10,000 samples
IDENTIFY_TARGET = 10.0  # s for 10 s at 1 kHz


def run(repeats: int = 3) -> bool:
    """Print the identification rows; True when both targets are met."""
    params = pru_upr.Parameters.paper()
    robot = pru_upr.Robot(params)
    big = pru_upr.paper_helix(samples=10_000)
    regressor(params, big.eta, big.eta_dot, big.eta_ddot)  # warm caches
    t_reg = best_of(lambda: regressor(params, big.eta, big.eta_dot, big.eta_ddot), repeats)

    ex = excitation(params, duration=10.0, harmonics=5, periods=10, starts=3, iterations=10, seed=0)
    meas = simulate_measurements(demo_truth(params), ex.trajectory, force_noise=2.0, seed=1)
    t_id = best_of(lambda: robot.identify(meas.t, meas.q, meas.tau), max(1, repeats - 1))

    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(f"identification (OPENBLAS_NUM_THREADS={threads}, numpy {np.__version__})")
    print(f"{'measurement':<52} {'time':>12} {'ratio':>10} {'target':>10}")
    print(f"{'screw regressor (79 columns), N = 10,000':<52} {t_reg:10.3f} s {t_reg / REGRESSOR_TARGET:9.2f}x "
          f"{'<= 1x':>10}")  # fmt: skip
    print(f"{'Robot.identify, 10 s at 1 kHz (' + str(len(meas.t)) + ' samples)':<52} {t_id:10.3f} s "
          f"{t_id / IDENTIFY_TARGET:9.2f}x {'<= 1x':>10}")  # fmt: skip
    ok = t_reg <= REGRESSOR_TARGET and t_id <= IDENTIFY_TARGET
    print("identification targets met" if ok else "SOME IDENTIFICATION TARGETS MISSED")
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    run(args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
