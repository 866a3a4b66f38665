"""Speed of the two solvers and of the manipulability map, as ratios measured in one run.

Run: ``make bench`` (or ``.venv/bin/python bench/bench.py``). Every figure is the best of
several repeats, so that a busy machine slows the run less than it slows each number.

Targets (issue 4 and 6):
- batched screw solver per sample at most 1.0x one ``pin.rnea`` call on the 12-dof tree;
- Pinocchio closed-loop inverse dynamics per sample at most 15x one ``pin.rnea`` call;
- screw solver latency for one sample (N = 1) at most 200 us;
- one 161 x 161 manipulability map at most 1 s;
- ``Robot.motor_loads`` over 10,000 samples at most 2x the batched screw inverse dynamics (issue 11);
- (issue 16) one call on one sample through ``Robot.inverse_dynamics``, as a controller calls
  it once per tick: screw solver at most 20 us, Pinocchio at most 100 us;
- (issue 14, ``bench/identify.py``) the regressor over 10,000 samples in at most 0.5 s and
  ``Robot.identify`` on 10 s of 1 kHz data in at most 10 s;
- the time-optimal plan of the helix on 1,000 grid points, check included, at most 1 s (bench/plan.py).

The CSV reader's speed and memory are measured by ``bench/csv_read.py``.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import pru_upr
from pru_upr import screw
from pru_upr.manipulability import default_angles, dme_map

sys.path.insert(0, str(Path(__file__).resolve().parent))
import control as control_bench  # bench/control.py: the closed-loop figures
from timing import best_of


def time_map(params: pru_upr.Parameters, *, z: float = 0.14, samples: int = 161, repeat: int = 3) -> float:
    """Best wall-clock time (s) of one ``samples x samples`` DME map (screw M_eta) over ``repeat`` runs."""
    ang = default_angles(samples)
    dme_map(params, z, ang[:3], ang[:3])  # warm-up: imports, compilation
    return best_of(lambda: dme_map(params, z, ang, ang), max(1, int(repeat)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    params = pru_upr.Parameters.paper()
    robot = pru_upr.Robot(params)

    # 10,000 samples of the paper helix (smooth states inside the workspace)
    big = pru_upr.paper_helix(samples=10_000)
    eta, ed, edd = big.eta, big.eta_dot, big.eta_ddot

    # one rnea call on the same 12-dof tree, at a state of the helix
    model = robot.pinocchio.model
    data = model.createData()
    motion = pru_upr.kinematics.joint_motion(params.geometry, eta[5000], ed[5000], edd[5000])
    q, v, a = (np.ascontiguousarray(x) for x in motion)
    t_rnea = best_of(lambda: pin.rnea(model, data, q, v, a), args.repeats, inner=2000)

    # the compiled screw backend's first call in a new process: numba import, then a cache load (or a compile)
    first = (
        "import time, pru_upr; from pru_upr import screw; p = pru_upr.Parameters.paper(); t = time.perf_counter(); "
        "screw.inverse_dynamics(p, [0.15, 0, 0], [0, 0, 0], [0, 0, 0], backend='compiled'); "
        "print(time.perf_counter() - t)"
    )
    t_first = float(subprocess.run([sys.executable, "-c", first], capture_output=True, text=True, check=True).stdout)

    def screw_id(backend: str, *state: np.ndarray) -> Callable[[], object]:
        return lambda: screw.inverse_dynamics(params, *state, backend=backend)

    e1, d1, dd1 = eta[:1], ed[:1], edd[:1]
    t_screw_batch = best_of(screw_id("compiled", eta, ed, edd), args.repeats) / len(eta)
    t_screw_one = best_of(screw_id("compiled", e1, d1, dd1), args.repeats, inner=200)
    t_numpy_batch = best_of(screw_id("numpy", eta, ed, edd), args.repeats) / len(eta)
    t_numpy_one = best_of(screw_id("numpy", e1, d1, dd1), args.repeats, inner=20)

    # motor loads (screw forces + actuator motion + drive formulas) against the screw forces alone
    robot.motor_loads(big)
    t_loads = best_of(lambda: robot.motor_loads(big), args.repeats) / len(eta)

    helix = pru_upr.paper_helix()
    hargs = (helix.eta, helix.eta_dot, helix.eta_ddot)
    robot.inverse_dynamics(*hargs, solver="pinocchio")
    t_pin = best_of(lambda: robot.inverse_dynamics(*hargs, solver="pinocchio"), args.repeats) / len(helix)

    t_map = time_map(params, z=0.14, samples=161, repeat=max(2, args.repeats // 2))

    # one call on one sample through the facade, (3,) arrays in and out (issue 16)
    s1 = (eta[5000].copy(), ed[5000].copy(), edd[5000].copy())
    robot.inverse_dynamics(*s1, solver="screw")
    robot.inverse_dynamics(*s1, solver="pinocchio")
    t_robot_screw = best_of(lambda: robot.inverse_dynamics(*s1, solver="screw"), args.repeats, inner=200)
    t_robot_pin = best_of(lambda: robot.inverse_dynamics(*s1, solver="pinocchio"), args.repeats, inner=200)

    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}, pinocchio {pin.__version__}")
    print(f"{'measurement':<52} {'time':>12} {'ratio':>10} {'target':>10}")
    rows = [
        ("pin.rnea, one call, 12-dof tree", t_rnea, 1.0, None),
        ("screw solver per sample, N = 10,000 (batched)", t_screw_batch, t_screw_batch / t_rnea, 1.0),
        ("  the same, backend='numpy'", t_numpy_batch, t_numpy_batch / t_rnea, None),
        ("pinocchio closed-loop ID per sample, N = 601", t_pin, t_pin / t_rnea, 15.0),
        ("screw solver latency, N = 1", t_screw_one, t_screw_one / t_rnea, None),
        ("  the same, backend='numpy'", t_numpy_one, t_numpy_one / t_rnea, None),
    ]
    for name, t, ratio, target in rows:
        tgt = f"<= {target:g}x" if target is not None else ""
        print(f"{name:<52} {1e6 * t:9.2f} us {ratio:9.2f}x {tgt:>10}")
    print(f"{'screw latency N = 1 against its 200 us budget':<52} {1e6 * t_screw_one:9.2f} us "
          f"{t_screw_one / 200e-6:9.2f}x {'<= 1x':>10}")
    print(f"{'manipulability map 161 x 161 (screw M_eta)':<52} {t_map * 1e3:9.1f} ms {t_map / 1.0:9.2f}x "
          f"{'<= 1x':>10}")
    print(f"{'motor_loads per sample, N = 10,000, against the screw':<52} {1e6 * t_loads:9.2f} us "
          f"{t_loads / t_screw_batch:9.2f}x {'<= 2x':>10}")
    print(f"{'compiled screw backend, first call in a new process':<52} {t_first:9.2f} s")
    for name, t, budget in (
        ("Robot.inverse_dynamics, one sample, screw", t_robot_screw, 20e-6),
        ("Robot.inverse_dynamics, one sample, pinocchio", t_robot_pin, 100e-6),
    ):
        print(f"{name:<52} {1e6 * t:9.2f} us {t / t_rnea:9.2f}x {f'<= {1e6 * budget:g} us':>10}")
    ok = t_screw_batch <= t_rnea and t_pin <= 15 * t_rnea and t_screw_one <= 200e-6 and t_map <= 1.0
    ok = ok and t_loads <= 2.0 * t_screw_batch
    ok = ok and t_robot_screw <= 20e-6 and t_robot_pin <= 100e-6
    import plan  # bench/plan.py, beside this file

    plan_ok = plan.report(max(2, args.repeats // 2))
    ok = ok and plan_ok
    print()
    ok = control_bench.report(control_bench.measure(max(4, 2 * args.repeats))) and ok  # issue 12, same run
    print("all targets met" if ok else "SOME TARGETS MISSED")

    # identification (issue 14): regressor and identify, in the same run (bench/identify.py)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import identify as identify_bench

    identify_bench.run(args.repeats)

    # the built robot (issue 21): its figures beside the ideal ones (bench/built.py)
    import built as built_bench

    print()
    built_bench.report(max(2, args.repeats // 2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
