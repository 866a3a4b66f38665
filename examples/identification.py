"""End-to-end identification on data the package simulates itself: prints every figure the README quotes.

Run (from the repository root, about a minute): ``.venv/bin/python examples/identification.py``.

1. The regressor twice (screw theory and Pinocchio) on 200 random states: their agreement, and
   ``Y pi`` against ``inverse_dynamics(..., drives=True)``, for the paper set and with friction.
2. The base parameters (pivoted QR, relative rank tolerance 1e-8).
3. An optimised excitation (10 s, 10 periods of 1 s, 5 harmonics) and, along it, the
   'measurements' of the demonstration set (``demo_truth``: masses changed, inertias x 10,
   centroids moved, piston_3 1.5 kg, friction), with a 17-bit encoder and 2 N rms force noise.
4. ``Robot.identify`` with the paper set as the nominal one; then the prediction of two other
   motions (the paper's helix and a quintic) by each estimate, against the truth.
5. Efficiencies not known (issue 25): the same motion by a robot whose ball screws have
   efficiencies 0.84-0.94 (forward and back differ per actuator), identified from nominal sets
   taking them as 0.9 and as 1 (lossless); what the data determine, the prediction of the
   other motions, and the efficiencies a payload run (2 kg at (10, -20, 50) mm on the
   platform) recovers.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import pru_upr
from pru_upr.identification import (
    PayloadRun,
    base_parameters,
    demo_truth,
    determined_alone,
    excitation,
    motor_side_forces,
    parameter_vector,
    random_states,
    regressor,
    simulate_measurements,
)
from pru_upr.identification.layout import DRIVE_PARAMETERS, drive_slice
from pru_upr.pinocchio.regressor import pinocchio_regressor

NOISE = 2.0  # N rms


def main() -> int:
    """Print the figures (sections 1-4 of the module docstring)."""
    nominal = pru_upr.Parameters.paper()
    robot = pru_upr.Robot(nominal)

    # 1. the regressor twice
    eta, ed, edd = random_states(nominal, 200, seed=0)
    Ys = regressor(nominal, eta, ed, edd)
    Yp = pinocchio_regressor(robot.pinocchio, eta, ed, edd)
    scale = np.abs(Ys).max(axis=(0, 1))
    live = scale > 1e-12 * scale.max()
    rel = (np.abs(Ys - Yp).max(axis=(0, 1))[live] / scale[live]).max()
    truth = demo_truth(nominal)
    print("1. regressor, 200 random states")
    print(f"   screw vs Pinocchio: max |dY| / column max = {rel:.2e} over the {live.sum()} non-zero columns")
    for name, p in (("paper set", nominal), ("demo truth (friction)", truth)):
        tau = pru_upr.Robot(p).inverse_dynamics(eta, ed, edd, drives=True)
        err = np.abs(Ys @ parameter_vector(p) - tau).max()
        top = np.abs(tau).max()
        print(f"   |Y pi - inverse_dynamics(drives=True)| max, {name}: {err:.2e} N (forces up to {top:.0f} N)")

    # 2. base parameters
    base = base_parameters(nominal)
    base1 = base_parameters(nominal, efficiency=False)
    print(f"2. base parameters: {base.count} (motor side, efficiency 0.9); {base1.count} with efficiency 1")

    # 3. excitation and measurements
    t0 = time.perf_counter()
    ex = excitation(nominal, duration=10.0, harmonics=5, periods=10, seed=0, base=base)
    t_ex = time.perf_counter() - t0
    meas = simulate_measurements(truth, ex.trajectory, force_noise=NOISE, seed=1)
    print(f"3. excitation: cond {ex.condition:.4g} (best random start {ex.initial_condition:.4g}), "
          f"found in {t_ex:.1f} s")  # fmt: skip
    peak = np.array2string(np.abs(meas.tau_exact).max(axis=0), precision=0)
    print(f"   measurements: {len(meas.t)} samples at 1 kHz, encoder resolution {meas.resolution[0] * 1e9:.1f} nm, "
          f"force noise {NOISE:g} N rms, peak forces {peak} N")  # fmt: skip

    # 4. identification and prediction
    t0 = time.perf_counter()
    ident = robot.identify(meas.t, meas.q, meas.tau, base=base)
    t_id = time.perf_counter() - t0
    print(f"4. identify: {t_id:.1f} s; cond of the weighted base regressor {ident.condition:.4g}; "
          f"SDP {ident.sdp_status}")  # fmt: skip
    print(f"   residual rms per axis (N): WLS {np.array2string(ident.residual_rms, precision=3)}, "
          f"consistent {np.array2string(ident.consistent_residual_rms, precision=3)}, "
          f"Parameters {np.array2string(ident.params_residual_rms, precision=3)}")  # fmt: skip
    pct = ident.beta_std_percent
    print(f"   std of the base parameters: median {np.median(pct):.3g} %, {np.sum(pct < 5)} of {base.count} below 5 %")
    got, want = parameter_vector(ident.params), parameter_vector(truth)
    for i in range(3):
        s = drive_slice(i)
        triples = zip(DRIVE_PARAMETERS, got[s], want[s], strict=True)
        pairs = ", ".join(f"{n} {g:.4g} (true {w:.4g})" for n, g, w in triples)
        print(f"   drive {i + 1}: {pairs}")
    others = {
        "paper helix (0.6 s)": pru_upr.paper_helix(samples=601, H=nominal.geometry.H),
        "quintic (1 s)": pru_upr.quintic([0.13, -0.2, 0.1], [0.17, 0.25, -0.2], 1.0, samples=501),
    }
    print("   prediction of other motions, max |error| / peak force, per axis (%):")
    for name, tr in others.items():
        F = motor_side_forces(truth, tr)
        peak = np.abs(F).max(axis=0)
        nom = np.abs(motor_side_forces(nominal, tr) - F).max(axis=0) / peak
        print(f"     {name}: peak {np.array2string(peak, precision=0)} N; the nominal (Table 1) set: "
              f"{np.array2string(100 * nom, precision=1)}")  # fmt: skip
        for est in ("least_squares", "consistent", "parameters"):
            P = ident.predict(tr.eta, tr.eta_dot, tr.eta_ddot, est)
            err = np.abs(P - F).max(axis=0) / peak
            print(f"       {est:<14} {np.array2string(100 * err, precision=2)}")
    print(f"   noise level measured from the forces alone: {np.array2string(ident.noise, precision=3)} N")
    unknown_efficiencies(nominal, ex.trajectory, base, others)
    return 0


FORWARD, BACK = (0.90, 0.84, 0.94), (0.85, 0.93, 0.88)
PAYLOAD = (2.0, (0.01, -0.02, 0.05))


def _efficiency(p: pru_upr.Parameters, forward: tuple, back: tuple) -> pru_upr.Parameters:
    drives = tuple(
        dataclasses.replace(d, efficiency=e, back_efficiency=b) for d, e, b in zip(p.drives, forward, back, strict=True)
    )
    return dataclasses.replace(p, drives=drives)


def unknown_efficiencies(nominal: pru_upr.Parameters, motion: pru_upr.Trajectory, base, others: dict) -> None:
    """Section 5 of the module docstring."""
    truth = _efficiency(demo_truth(nominal), FORWARD, BACK)
    meas = simulate_measurements(truth, motion, force_noise=NOISE, seed=1)
    loaded = simulate_measurements(truth, motion, force_noise=NOISE, seed=2, payload=PAYLOAD)
    lossless = _efficiency(nominal, (1.0,) * 3, (1.0,) * 3)
    kappa = float(np.prod(FORWARD) ** (1 / 3))
    print(f"5. efficiencies not known: truth forward {FORWARD}, back {BACK} (kappa {kappa:.4f})")
    alone = determined_alone(base)
    print(f"   parameters the data determine alone (a known value fixes the scale): {', '.join(alone)}")
    sets = {
        "nominal 0.9": (nominal, {}),
        "nominal 1.0 (lossless)": (lossless, {}),
        "nominal 1.0 + payload run": (lossless, {"payload": PayloadRun(loaded.t, loaded.q, loaded.tau, *PAYLOAD)}),
    }
    for name, (p, kw) in sets.items():
        t0 = time.perf_counter()
        ident = pru_upr.Robot(p).identify(meas.t, meas.q, meas.tau, base=base, **kw)
        e = ident.efficiency
        print(
            f"   {name}: {time.perf_counter() - t0:.1f} s, "
            f"residual rms {np.array2string(ident.residual_rms, precision=3)} N"
        )
        print(f"     forward x back {np.array2string(e.product, precision=4)} (true "
              f"{np.array2string(np.multiply(FORWARD, BACK), precision=4)}); forward / kappa "
              f"{np.array2string(e.ratio, precision=4)} "
              f"(true {np.array2string(np.array(FORWARD) / kappa, precision=4)})")  # fmt: skip
        print(f"     scale kappa {e.scale:.4f} from the {e.scale_source} (the data bound it to "
              f"{e.bounds[0]:.4f}-{e.bounds[1]:.4f}); forward {np.array2string(e.forward, precision=4)}, "
              f"back {np.array2string(e.back, precision=4)}")  # fmt: skip
        if e.scale_source == "payload run":
            ef = 100 * np.abs(e.forward / np.array(FORWARD) - 1)
            eb = 100 * np.abs(e.back / np.array(BACK) - 1)
            print(f"     efficiency errors: forward {np.array2string(ef, precision=2)} %, back "
                  f"{np.array2string(eb, precision=2)} %")  # fmt: skip
        for note in (*e.notes, *ident.notes):
            print(f"     note: {note}")
        for tname, tr in others.items():
            F = motor_side_forces(truth, tr)
            errs = []
            for est in ("least_squares", "consistent", "parameters"):
                err = np.abs(ident.predict(tr.eta, tr.eta_dot, tr.eta_ddot, est) - F).max(axis=0) / np.abs(F).max(
                    axis=0
                )
                errs.append(f"{est} {100 * err.max():.2f}")
            print(f"     {tname}: max |error| / peak, worst axis (%): {', '.join(errs)}")
    tr = others["paper helix (0.6 s)"]
    F = motor_side_forces(truth, tr)
    wrong = motor_side_forces(_efficiency(truth, (0.9,) * 3, (0.9,) * 3), tr)
    print(f"   taking 0.9 as known for these drives instead: helix off by "
          f"{100 * (np.abs(wrong - F).max(axis=0) / np.abs(F).max(axis=0)).max():.2f} % of peak")  # fmt: skip
    # data from lossless drives, the nominal set's 0.9
    free = _efficiency(demo_truth(nominal), (1.0,) * 3, (1.0,) * 3)
    m0 = simulate_measurements(free, motion, force_noise=NOISE, seed=1)
    ident = pru_upr.Robot(nominal).identify(m0.t, m0.q, m0.tau, base=base)
    e = ident.efficiency
    print(f"   data from lossless drives, nominal 0.9: forward x back {np.array2string(e.product, precision=4)}, "
          f"kappa {e.scale:.4f}; {len(e.notes)} notes")  # fmt: skip
    for tname, tr in others.items():
        F = motor_side_forces(free, tr)
        errs = []
        for est in ("least_squares", "consistent", "parameters"):
            err = np.abs(ident.predict(tr.eta, tr.eta_dot, tr.eta_ddot, est) - F).max(axis=0) / np.abs(F).max(axis=0)
            errs.append(f"{est} {100 * err.max():.2f}")
        print(f"     {tname}: max |error| / peak, worst axis (%): {', '.join(errs)}")


if __name__ == "__main__":
    raise SystemExit(main())
