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
"""

from __future__ import annotations

import time

import numpy as np

import pru_upr
from pru_upr.identification import (
    base_parameters,
    demo_truth,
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
