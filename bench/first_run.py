"""First calls after an install: numba's compile time from a cold cache (issue 24).

Run: ``.venv/bin/python bench/first_run.py``. It runs a child interpreter with ``NUMBA_CACHE_DIR``
set to a fresh folder (nothing cached: what a new install sees) and times, in order, the first
call of each compiled path: the inverse dynamics (the screw kernel), the reduced inertia (the
kernel's inertia entry), the compiled tree kinematics, ``Robot.forward_dynamics``,
a screw-path simulation, and ``Robot.track`` with each built-in controller on 0.05 s of the helix.
With ``--warm`` the child reuses the folder of a previous cold run (what every later run sees).
Numba compiles on one thread, so the CPU time is what the call takes on an idle machine (the wall
time on a shared one is longer); the target of issue 24 is 20 s or less for any first call.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import time, numpy as np
t0 = time.perf_counter()
import pru_upr
r = pru_upr.Robot()
h = pru_upr.paper_helix(samples=61)
print(f"import                         {time.perf_counter() - t0:7.2f} s", flush=True)
def timed(label, fn):
    t, c = time.perf_counter(), time.process_time()
    fn()
    print(f"{label:<30} {time.perf_counter() - t:7.2f} s wall {time.process_time() - c:7.2f} s CPU", flush=True)
timed("inverse_dynamics (kernel)", lambda: r.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot))
from pru_upr import kinematics as kin
from pru_upr.screw import reduced_inertia
timed("reduced inertia (kernel)", lambda: reduced_inertia(r.params, h.eta))
z = np.zeros((61, 3))
timed("tree motion (tree kernel)", lambda: kin.compiled_tree_motion(r.geometry, r.params.limits, h.eta, z, z))
timed("forward_dynamics", lambda: r.forward_dynamics(h.eta[0], h.eta_dot[0], np.zeros(3)))
timed("simulate (screw)", lambda: r.simulate(h.eta[0], solver="screw", duration=0.01))
ref = pru_upr.paper_helix(np.arange(51) / 1000.0)
for name in ("pd", "ff-pd", "computed-torque"):
    timed(f"track {name}", lambda: r.track(ref, name))
"""


def main() -> None:
    """Run the child on a fresh (or the given) numba cache folder and print its timings."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--cache", help="numba cache folder (default: a fresh temporary one)")
    args = parser.parse_args()
    folder = args.cache or tempfile.mkdtemp(prefix="pru-upr-numba-")
    print(f"NUMBA_CACHE_DIR={folder} ({'reused' if args.cache else 'fresh'})", flush=True)
    env = dict(os.environ, NUMBA_CACHE_DIR=folder)
    subprocess.run([sys.executable, "-c", CHILD], env=env, check=True)


if __name__ == "__main__":
    main()
