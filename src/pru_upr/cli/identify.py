"""The ``pru-upr identify`` and ``pru-upr excitation`` subcommands.

- ``pru-upr identify data.csv [--out DIR] [--params FILE] [--cutoff HZ]``: identify the
  dynamic parameters from a CSV with the columns t, q1, q2, q3, tau1, tau2, tau3 (motor-side
  forces); writes ``report.md``, ``identified.toml`` (the consistent estimate as a parameter
  set), ``forces.png`` (measured against predicted) and ``base_parameters.csv``.
- ``pru-upr excitation [--out DIR] [--duration S] [--harmonics H] [--periods P]
  [--simulate TRUTH.toml | --simulate demo] [--noise N]``: an optimised excitation,
  written as a trajectory CSV (``excitation.csv``); with ``--simulate``, also the
  measurements (``data.csv``) that the robot described by TRUTH would give along it (encoder
  quantisation, force noise ``--noise`` N rms); ``demo`` is
  :func:`~pru_upr.identification.synthetic.demo_truth` of the nominal set.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pru_upr.cli._common import load_params
from pru_upr.parameters import Parameters


def run_identify(args: argparse.Namespace) -> int:
    """Identify from a data CSV; print the fit and write the report, the set and the plot."""
    from pru_upr.identification.io import read_csv
    from pru_upr.robot import Robot

    t, q, tau = read_csv(args.data)
    robot = Robot(load_params(args))
    ident = robot.identify(t, q, tau, cutoff=args.cutoff)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(ident.report(), encoding="utf-8")
    ident.params.to_toml(out / "identified.toml")
    ident.figure().savefig(out / "forces.png", dpi=120)
    with (out / "base_parameters.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["index", "base_parameter", "wls_value", "std", "std_percent", "consistent_value"])
        cons = ident.base.base_vector(ident.consistent)
        for k, e in enumerate(ident.base.expressions):
            w.writerow([k, e, repr(float(ident.beta[k])), repr(float(ident.beta_std[k])),
                        f"{ident.beta_std_percent[k]:.4g}", repr(float(cons[k]))])  # fmt: skip
    d = ident.data
    print(f"{d.t.size} samples at {d.sample_rate:.6g} Hz, cut-off {d.cutoff:.4g} Hz, "
          f"{ident.base.count} base parameters, condition number {ident.condition:.4g}")  # fmt: skip
    for i in range(3):
        print(f"q{i + 1}: residual rms {ident.residual_rms[i]:.4g} N ({100 * ident.residual_relative[i]:.3g} % "
              f"of the measured rms), consistent {ident.consistent_residual_rms[i]:.4g} N")  # fmt: skip
    print(f"wrote {out / 'report.md'}, {out / 'identified.toml'}, {out / 'forces.png'}, {out / 'base_parameters.csv'}")
    return 0


def run_excitation(args: argparse.Namespace) -> int:
    """Write an optimised excitation (and, with --simulate, the measurements along it)."""
    from pru_upr.identification.excitation import excitation
    from pru_upr.identification.synthetic import demo_truth, simulate_measurements

    nominal = load_params(args)
    ex = excitation(nominal, args.duration, args.harmonics, periods=args.periods, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex.trajectory.to_csv(out / "excitation.csv")
    print(f"excitation: {len(ex.trajectory)} samples over {ex.trajectory.duration:.4g} s, {args.periods} periods "
          f"of {args.harmonics} harmonics; condition number {ex.condition:.4g} "
          f"(best start {ex.initial_condition:.4g})")  # fmt: skip
    print(f"wrote {out / 'excitation.csv'}")
    if args.simulate:
        truth = demo_truth(nominal) if args.simulate == "demo" else Parameters.from_toml(args.simulate)
        meas = simulate_measurements(truth, ex.trajectory, force_noise=args.noise, seed=args.seed)
        meas.to_csv(str(out / "data.csv"))
        peak = np.abs(meas.tau_exact).max(axis=0)
        print(f"simulated measurements of {truth.name!r}: force noise {args.noise:g} N rms, encoder "
              f"resolution {meas.resolution[0] * 1e9:.3g} nm; "
              f"peak forces {np.array2string(peak, precision=1)} N")  # fmt: skip
        print(f"wrote {out / 'data.csv'}")
    return 0


def add_parser(sub: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``identify`` and ``excitation`` on the ``pru-upr`` subparsers."""
    s = sub.add_parser("identify", parents=list(parents), help="identify the dynamic parameters from measured data")
    s.add_argument("data", help="CSV with columns t, q1, q2, q3, tau1, tau2, tau3 (motor-side forces, N)")
    s.add_argument("--out", default="out/identify", help="output folder (default out/identify)")
    s.add_argument("--cutoff", type=float, help="low-pass cut-off (Hz); default sample rate / 20")
    s.set_defaults(func=run_identify)

    s = sub.add_parser("excitation", parents=list(parents), help="an optimised excitation motion for identification")
    s.add_argument("--out", default="out/excitation", help="output folder (default out/excitation)")
    s.add_argument("--duration", type=float, default=10.0, help="total length (s), default 10")
    s.add_argument("--harmonics", type=int, default=5, help="harmonics per period (default 5)")
    s.add_argument("--periods", type=int, default=10, help="repetitions of the period (default 10)")
    s.add_argument("--seed", type=int, default=0, help="seed of the search and the noise")
    s.add_argument("--simulate", metavar="TRUTH", help="'demo' or a TOML parameter set: also write data.csv")
    s.add_argument("--noise", type=float, default=2.0, help="force noise of --simulate (N rms, default 2)")
    s.set_defaults(func=run_excitation)
