"""The ``pru-upr identify`` and ``pru-upr excitation`` subcommands.

- ``pru-upr identify data.csv [--out DIR] [--params FILE] [--cutoff HZ] [--payload CSV
  --payload-mass KG --payload-point X,Y,Z] [--known NAME=VALUE]``: identify the dynamic
  parameters and the drives' efficiencies from a CSV with the columns t, q1, q2, q3, tau1,
  tau2, tau3 (motor-side forces); a payload run or known values fix the scale the data leave
  free (:mod:`pru_upr.identification.efficiency`); writes ``report.md``, ``identified.toml``
  (the nearest valid parameter set), ``forces.png`` (measured against predicted, and the
  residual beside the noise level) and ``base_parameters.csv``.
- ``pru-upr excitation [--out DIR] [--duration S] [--harmonics H] [--periods P]
  [--simulate TRUTH.toml | --simulate demo] [--noise N] [--payload-mass KG] [--max-samples N]``:
  an optimised excitation (every argument checked, and the sample budget with its estimate,
  before the search),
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
from pru_upr.errors import InputError
from pru_upr.parameters import Parameters


def _point(text: str) -> tuple[float, float, float]:
    """Three finite numbers 'x,y,z' (m)."""
    try:
        x, y, z = (float(v) for v in text.replace(",", " ").split())
    except ValueError as exc:
        raise InputError(
            f"--payload-point must be three numbers x,y,z in m, got {text!r}", name="payload_point"
        ) from exc
    if not np.isfinite([x, y, z]).all():
        raise InputError(f"--payload-point must be finite, got {text!r}", name="payload_point")
    return (x, y, z)


def run_identify(args: argparse.Namespace) -> int:
    """Identify from a data CSV; print the fit and write the report, the set and the plot."""
    from pru_upr.identification.estimate import PayloadRun
    from pru_upr.identification.io import read_csv
    from pru_upr.robot import Robot

    t, q, tau = read_csv(args.data)
    payload = None
    if args.payload or args.payload_mass is not None:
        if not (args.payload and args.payload_mass is not None and args.payload_point):
            raise InputError("--payload needs --payload-mass and --payload-point too", name="payload")
        tp, qp, taup = read_csv(args.payload)
        point = _point(args.payload_point)
        payload = PayloadRun(tp, qp, taup, args.payload_mass, point)
    known = {}
    for item in args.known:
        name, sep, value = item.partition("=")
        if not sep:
            raise InputError(f"--known must be NAME=VALUE, got {item!r}", name="known")
        try:
            known[name.strip()] = float(value)
        except ValueError as exc:
            raise InputError(f"--known {name}: {value!r} is not a number", name="known") from exc
    robot = Robot(load_params(args))
    ident = robot.identify(t, q, tau, cutoff=args.cutoff, payload=payload, known=known or None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(ident.report(), encoding="utf-8")
    ident.params.to_toml(out / "identified.toml")
    ident.figure().savefig(out / "forces.png", dpi=120)
    with (out / "base_parameters.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(
            ["index", "base_parameter", "scaled_value", "wls_value", "std", "std_percent", "consistent_value"]
        )
        cons = ident.base.base_vector(ident.consistent)
        for k, expr in enumerate(ident.base.expressions):
            w.writerow([k, expr, repr(float(ident.theta[k])), repr(float(ident.beta[k])),
                        repr(float(ident.beta_std[k])), f"{ident.beta_std_percent[k]:.4g}",
                        repr(float(cons[k]))])  # fmt: skip
    d = ident.data
    print(f"{d.t.size} samples at {d.sample_rate:.6g} Hz, cut-off {d.cutoff:.4g} Hz, "
          f"{ident.base.count} base parameters, condition number {ident.condition:.4g}")  # fmt: skip
    noise = ident.noise if ident.noise is not None else ident.sigma
    for i in range(3):
        print(f"q{i + 1}: residual rms {ident.residual_rms[i]:.4g} N ({100 * ident.residual_relative[i]:.3g} % "
              f"of the measured rms; noise level {noise[i]:.4g} N), "
              f"consistent {ident.consistent_residual_rms[i]:.4g} N")  # fmt: skip
    e = ident.efficiency
    print(f"efficiencies: forward x back {np.array2string(e.product, precision=4)}, forward / kappa "
          f"{np.array2string(e.ratio, precision=4)} (determined); scale kappa {e.scale:.4g} from the {e.scale_source}"
          f"{' (not determined by these data)' if e.scale_source == 'nominal set' else ''}: forward "
          f"{np.array2string(e.forward, precision=4)}, back {np.array2string(e.back, precision=4)}")  # fmt: skip
    for note in (*e.notes, *ident.notes):
        print(f"note: {note}")
    print(f"wrote {out / 'report.md'}, {out / 'identified.toml'}, {out / 'forces.png'}, {out / 'base_parameters.csv'}")
    return 0


def run_excitation(args: argparse.Namespace) -> int:
    """Write an optimised excitation (and, with --simulate, the measurements along it).

    Every argument, the truth file and the sample budget are checked before the search, so a
    bad one costs no time and writes nothing.
    """
    from pru_upr.identification.excitation import check_arguments, excitation
    from pru_upr.identification.synthetic import demo_truth, simulate_measurements

    nominal = load_params(args)
    truth = None
    if args.simulate:
        truth = demo_truth(nominal) if args.simulate == "demo" else Parameters.from_toml(args.simulate)
        if not (np.isfinite(args.noise) and args.noise >= 0):
            raise InputError(f"--noise must be a finite number of newtons >= 0, got {args.noise}", name="noise")
    if args.payload_mass is not None:
        if not args.simulate:
            raise InputError("--payload-mass needs --simulate", name="payload_mass")
        if not (np.isfinite(args.payload_mass) and args.payload_mass > 0):
            raise InputError(f"--payload-mass must be > 0 kg and finite, got {args.payload_mass}", name="payload_mass")
        _point(args.payload_point)
    if args.seed < 0:
        raise InputError(f"--seed must be an integer >= 0, got {args.seed}", name="seed")
    check_arguments(args.duration, args.harmonics, args.periods, 1000.0, 60, 8, 60, args.seed, args.max_samples)
    ex = excitation(
        nominal, args.duration, args.harmonics, periods=args.periods, seed=args.seed, max_samples=args.max_samples
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex.trajectory.to_csv(out / "excitation.csv")
    print(f"excitation: {len(ex.trajectory)} samples over {ex.trajectory.duration:.4g} s, {args.periods} periods "
          f"of {args.harmonics} harmonics; condition number {ex.condition:.4g} "
          f"(best start {ex.initial_condition:.4g})")  # fmt: skip
    print(f"wrote {out / 'excitation.csv'}")
    if truth is not None:
        if args.payload_mass is not None:
            pl = (args.payload_mass, _point(args.payload_point))
            loaded = simulate_measurements(
                truth, ex.trajectory, force_noise=args.noise, seed=args.seed + 1, payload=pl, progress=None
            )
            loaded.to_csv(str(out / "payload.csv"))
            print(f"wrote {out / 'payload.csv'} (a {pl[0]:g} kg point mass at {pl[1]} m on the platform)")
        meas = simulate_measurements(truth, ex.trajectory, force_noise=args.noise, seed=args.seed, progress=None)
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
    s.add_argument("--payload", metavar="CSV", help="a payload run (same columns): fixes the efficiencies' scale")
    s.add_argument("--payload-mass", type=float, metavar="KG", help="the payload's mass (kg)")
    s.add_argument("--payload-point", metavar="X,Y,Z", help="where it sits, in the platform frame (m)")
    s.add_argument(
        "--known", action="append", default=[], metavar="NAME=VALUE",
        help="a known parameter the data determine alone (e.g. drive_1.coulomb=20): fixes the scale",
    )  # fmt: skip
    s.set_defaults(func=run_identify)

    s = sub.add_parser("excitation", parents=list(parents), help="an optimised excitation motion for identification")
    s.add_argument("--out", default="out/excitation", help="output folder (default out/excitation)")
    s.add_argument("--duration", type=float, default=10.0, help="total length (s), default 10")
    s.add_argument("--harmonics", type=int, default=5, help="harmonics per period (default 5)")
    s.add_argument("--periods", type=int, default=10, help="repetitions of the period (default 10)")
    s.add_argument("--seed", type=int, default=0, help="seed of the search and the noise")
    s.add_argument("--simulate", metavar="TRUTH", help="'demo' or a TOML parameter set: also write data.csv")
    s.add_argument("--noise", type=float, default=2.0, help="force noise of --simulate (N rms, default 2)")
    s.add_argument(
        "--max-samples", type=int, default=1_000_000, help="refuse more samples than this (default 1,000,000)"
    )
    s.add_argument("--payload-mass", type=float, metavar="KG", help="with --simulate: also write payload.csv")
    s.add_argument("--payload-point", default="0,0,0.05", metavar="X,Y,Z", help="its platform point (m)")
    s.set_defaults(func=run_excitation)
