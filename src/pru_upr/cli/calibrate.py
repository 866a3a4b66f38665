"""The ``pru-upr calibration-plan`` and ``pru-upr calibrate`` subcommands.

- ``pru-upr calibration-plan [--n N] [--out plan.csv] [--candidates C] [--seed S]
  [--simulate TRUTH.toml | --simulate demo] [--sigma M] [--measurements FILE]``: n poses for a
  laser-tracker campaign, chosen for observability; writes z, alpha, beta and the readings to
  command (q1, q2, q3) and prints the plan's observability against random poses. With
  ``--simulate``, also the campaign file the robot TRUTH would give (q1, q2, q3, x, y, z, m);
  ``demo`` is a random build of the nominal set (0.5 mm, 0.3 deg; ``--seed``).
- ``pru-upr calibrate measurements.csv [--out DIR] [--sigma M] [--reflector U,V,W]``: the
  calibration of a campaign file; writes ``report.md``, ``calibrated.toml`` (the calibrated
  parameter set) and ``residuals.png``.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pru_upr.cli._common import floats, load_params
from pru_upr.parameters import Parameters

#: Size of the demo build of ``--simulate demo``: position (m) and angle (rad) errors.
DEMO_BUILD = (5e-4, math.radians(0.3))


def run_plan(args: argparse.Namespace) -> int:
    """Write a calibration plan (and, with --simulate, the campaign it would give)."""
    from pru_upr.calibration import calibration_poses, simulate, write_csv
    from pru_upr.calibration.checks import check_noise

    nominal = load_params(args)
    truth = None
    if args.simulate:  # before the plan: a bad --simulate or --sigma writes nothing
        check_noise(args.sigma)
        truth = (
            nominal.perturbed(*DEMO_BUILD, seed=args.seed)
            if args.simulate == "demo"
            else Parameters.from_toml(args.simulate)
        )
    plan = calibration_poses(
        nominal, args.n, candidates=args.candidates, seed=args.seed, max_candidates=args.max_candidates
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["z", "alpha", "beta", "q1", "q2", "q3"])
        for e, q in zip(plan.eta, plan.q, strict=True):
            w.writerow([repr(float(v)) for v in (*e, *q)])
    print(plan.summary())
    print(f"wrote {out}")
    if truth is not None:
        camp = simulate(truth, plan.eta, args.sigma, seed=args.seed)
        path = Path(args.measurements) if args.measurements else out.with_name("measurements.csv")
        write_csv(path, camp.q, camp.measured)
        print(
            f"simulated campaign of {truth.name!r}: tracker {camp.frame.distance:.3g} m away, noise "
            f"{args.sigma * 1e6:.3g} um per axis"
        )
        print(f"wrote {path}")
    return 0


def run_calibrate(args: argparse.Namespace) -> int:
    """Calibrate from a campaign file; print the fit and write the report, the set and the plot."""
    from pru_upr.calibration import calibrate, read_csv

    q, measured = read_csv(args.measurements)
    reflector = floats(args.reflector, 3, "--reflector") if args.reflector else None
    cal = calibrate(load_params(args), q, measured, sigma=args.sigma, reflector=reflector, first_row=2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(cal.report(), encoding="utf-8")
    cal.params.to_toml(out / "calibrated.toml")
    cal.figure().savefig(out / "residuals.png", dpi=120)
    ident = cal.identifiability
    print(
        f"{q.shape[0]} poses; {ident.count} unknowns identified (9 tracker and reflector, "
        f"{ident.count - 9} build errors: {', '.join(ident.build_errors)})"
    )
    print(
        f"residual rms per axis: before {cal.before.rms_per_axis * 1e6:.4g} um, after "
        f"{cal.after.rms_per_axis * 1e6:.4g} um; prediction floor {cal.floor() * 1e6:.3g} um rms"
    )
    print(f"wrote {out / 'report.md'}, {out / 'calibrated.toml'}, {out / 'residuals.png'}")
    return 0


def add_parser(sub: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``calibration-plan`` and ``calibrate`` on the ``pru-upr`` subparsers."""
    s = sub.add_parser("calibration-plan", parents=list(parents), help="poses for a laser-tracker calibration campaign")
    s.add_argument("--n", type=int, default=60, help="number of poses (default 60)")
    s.add_argument("--out", default="plan.csv", help="plan CSV (default plan.csv)")
    s.add_argument("--candidates", type=int, default=1000, help="random candidates to choose from (default 1000)")
    s.add_argument("--seed", type=int, default=0, help="seed of the candidates, the demo build and the noise")
    s.add_argument("--simulate", metavar="TRUTH", help="'demo' or a TOML parameter set: also write the campaign")
    s.add_argument("--sigma", type=float, default=1e-5, help="tracker noise of --simulate (m per axis, default 1e-5)")
    s.add_argument("--measurements", metavar="FILE", help="campaign file of --simulate (default beside the plan)")
    s.add_argument("--max-candidates", type=int, default=100_000, help="the budget: most candidates (default 100000)")
    s.set_defaults(func=run_plan)

    s = sub.add_parser("calibrate", parents=list(parents), help="kinematic calibration from laser-tracker data")
    s.add_argument("measurements", help="CSV with columns q1, q2, q3 (encoder readings) and x, y, z (tracker), m")
    s.add_argument("--out", default="out/calibrate", help="output folder (default out/calibrate)")
    s.add_argument("--sigma", type=float, default=1e-5, help="tracker noise per axis (m, default 1e-5)")
    s.add_argument("--reflector", metavar="U,V,W", help="guess of the reflector on the platform (m); default (0, 0, H)")
    s.set_defaults(func=run_calibrate)
