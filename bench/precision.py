"""How precise can the prototype be? Tool-point error of each controller on the paper's helix.

Run: ``.venv/bin/python bench/precision.py``. Prints the README's table (markdown): the
prototype's drives, 1 kHz, exact sensors, default gains (``pru_upr.control``), 0.6 s of eq. (48),
for a plant equal to the controller's model and for a plant whose Table 1 principal moments are
ten times the model's (the paper's doubtful moments; masses unchanged), and for the exact plant
seen through a 20-bit encoder.
"""

from __future__ import annotations

import numpy as np

import pru_upr
from pru_upr import control

RATE = 1000.0
SETTLE = 0.05  # s: the "after the first 50 ms" column
#: Counts per motor revolution of a 20-bit encoder (q then moves 5 mm / 2^20 = 4.8 nm per count,
#: and q_dot is the difference of the counts over one sample).
ENCODER_COUNTS = 2**20


def main() -> int:
    model = pru_upr.Parameters.paper()
    heavy = control.scale_inertias(model, 10.0)
    encoder = control.Sensors(counts_per_rev=ENCODER_COUNTS)
    cases = {
        "plant = model": (model, None),
        "plant moments x 10": (heavy, None),
        "plant = model, 20-bit encoder": (model, encoder),
    }
    ref = pru_upr.paper_helix(np.arange(601) / RATE)
    print("| controller | plant | max tool error | RMS tool error | max after 50 ms | max torque use |")
    print("|---|---|---|---|---|---|")
    for name in control.CONTROLLER_NAMES:
        for label, (plant, sensors) in cases.items():
            r = control.track(plant, ref, name, RATE, model=model, sensors=sensors)
            s = r.summary
            late = r.tool_error[r.t >= SETTLE].max()
            print(f"| {name} | {label} | {s.max_tool_error * 1e6:.3g} um | {s.rms_tool_error * 1e6:.3g} um | "
                  f"{late * 1e6:.3g} um | {100 * s.max_torque_use:.1f} % |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
