"""Accuracy of the kinematic calibration on simulated campaigns (issue 22): the README table.

Run: ``.venv/bin/python bench/calibration.py [--campaigns 10] [--poses 100]``. Each campaign
is the issue's: a random compatible build of 0.5 mm and 0.3 deg (``Parameters.perturbed``), a
tracker 1-2 m away turned at random, 10 um of noise per axis, the poses of
``calibration_poses`` (100 by default). On 200 other poses (or targets) it prints the rms 3D
error of the reflector's position:

- uncalibrated: the nominal geometry, with the tracker frame and reflector fitted to the
  campaign (the best the drawing's robot can do);
- calibrated: :meth:`Calibration.predict` against the truth;
- compensated: the reflector put at targets by :meth:`Calibration.compensate`, against the
  targets; uncompensated: the readings the nominal geometry (with its own fitted tracker frame
  and reflector) commands for them;
- floor: the rms prediction error the fit's covariance allows on those poses (noise only).

It then prints, for one build and 20 noise draws, the rms prediction error against the floor
(the floor is the expectation; a single campaign scatters about it), and the plan's observability
against random poses, and the floor against the number of poses (sizing a campaign).
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np

from pru_upr import Parameters
from pru_upr import calibration as C

SIGMA = 1e-5
BUILD = (5e-4, math.radians(0.3))


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(a**2, axis=-1))))


def campaign(nominal: Parameters, plan: C.CalibrationPlan, other: np.ndarray, seed: int) -> dict[str, float]:
    """The five figures (m) of one simulated campaign."""
    truth = nominal.perturbed(*BUILD, seed=seed)
    camp = C.simulate(truth, plan.eta, SIGMA, seed=seed)
    cal = C.calibrate(nominal, camp.q, camp.measured, sigma=SIGMA)
    co = C.simulate(truth, other, 0.0, seed=seed, frame=camp.frame, reflector=camp.reflector)
    targets = co.exact
    q = cal.compensate(targets)
    reached = C.readings_to_points(truth, q, frame=camp.frame, reflector=camp.reflector)
    naive = cal.compensate_uncalibrated(targets)
    missed = C.readings_to_points(truth, naive, frame=camp.frame, reflector=camp.reflector)
    return {
        "uncalibrated": _rms(cal.predict_uncalibrated(co.q) - co.exact),
        "calibrated": _rms(cal.predict(co.q) - co.exact),
        "uncompensated": _rms(missed - targets),
        "compensated": _rms(reached - targets),
        "floor": cal.floor(co.q),
        "residual": cal.after.rms_per_axis,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--campaigns", type=int, default=10, help="simulated campaigns (seeds 1..N)")
    parser.add_argument("--poses", type=int, default=100, help="poses per campaign")
    parser.add_argument("--draws", type=int, default=20, help="noise draws on one build")
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 40, 60, 100, 200], help="campaign sizes")
    args = parser.parse_args()
    logging.getLogger("pru_upr").setLevel(logging.ERROR)
    nominal = Parameters.paper()
    t0 = time.perf_counter()
    plan = C.calibration_poses(nominal, args.poses, seed=0)
    other = C.candidate_poses(nominal, 200, seed=99)
    rows = [campaign(nominal, plan, other, s) for s in range(1, args.campaigns + 1)]
    keys = ("uncalibrated", "calibrated", "compensated", "floor")
    print(
        f"{args.campaigns} simulated campaigns: builds of 0.5 mm and 0.3 deg, tracker 1-2 m away, "
        f"{SIGMA * 1e6:g} um per axis, {args.poses} planned poses; rms 3D error on 200 other poses (um)"
    )
    print()
    print("| | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for label, fn in (("median", np.median), ("max", np.max)):
        print(f"| {label} | " + " | ".join(f"{fn([r[k] for r in rows]) * 1e6:.3g}" for k in keys) + " |")
    print()
    unc = np.median([r["uncompensated"] for r in rows]) * 1e6
    print(f"uncompensated (the nominal geometry's readings for the targets): median {unc:.3g} um")
    ratio = np.array([r["calibrated"] / r["floor"] for r in rows])
    pooled = math.sqrt(np.mean([r["calibrated"] ** 2 for r in rows])) / math.sqrt(
        np.mean([r["floor"] ** 2 for r in rows])
    )
    print(
        f"calibrated / floor per campaign: median {np.median(ratio):.2f}, max {ratio.max():.2f}, "
        f"{int((ratio <= 1.5).sum())} of {ratio.size} within 1.5x; pooled {pooled:.2f}"
    )
    print(f"residual rms per axis: median {np.median([r['residual'] for r in rows]) * 1e6:.3g} um")

    truth = nominal.perturbed(*BUILD, seed=1)
    frame = C.TrackerFrame.random(seed=1)
    errs, floors = [], []
    for d in range(args.draws):
        camp = C.simulate(truth, plan.eta, SIGMA, seed=1000 + d, frame=frame)
        cal = C.calibrate(nominal, camp.q, camp.measured, sigma=SIGMA)
        co = C.simulate(truth, other, 0.0, frame=frame, reflector=camp.reflector)
        errs.append(_rms(cal.predict(co.q) - co.exact))
        floors.append(cal.floor(co.q))
    e, f = math.sqrt(np.mean(np.square(errs))), math.sqrt(np.mean(np.square(floors)))
    print(
        f"one build, {args.draws} noise draws: rms prediction error {e * 1e6:.3g} um, floor {f * 1e6:.3g} um "
        f"(ratio {e / f:.2f})"
    )
    print("plan: " + plan.summary())
    print()
    print("sizing a campaign (build seed 1, 10 um): poses -> floor on the other poses (rms 3D, um)")
    print("| poses | " + " | ".join(str(n) for n in args.sizes) + " |")
    print("|---|" + "---|" * len(args.sizes))
    cells = []
    for n in args.sizes:
        p = C.calibration_poses(nominal, n, seed=0)
        camp = C.simulate(truth, p.eta, SIGMA, seed=1)
        cal = C.calibrate(nominal, camp.q, camp.measured, sigma=SIGMA)
        cells.append(f"{cal.floor(C.simulate(truth, other, 0.0).q) * 1e6:.3g}")
    print("| floor (um) | " + " | ".join(cells) + " |")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
