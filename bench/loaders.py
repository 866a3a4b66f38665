"""The three loaders side by side: what each returns for the packaged paper set, and how long it takes.

Run: PYTHONPATH=src python bench/loaders.py

Each loader is called REPEAT times in this process (the first call, which imports the library, is
timed separately); the median of the rest is printed with the model's size.
"""

from __future__ import annotations

import statistics
import time

import pru_upr

REPEAT = 7


def timed(fn):
    start = time.perf_counter()
    first = fn()
    first_s = time.perf_counter() - start
    times = []
    for _ in range(REPEAT - 1):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return first, first_s, statistics.median(times)


def main():
    desc, first, median = timed(pru_upr.load_pinocchio)
    print(f"load_pinocchio: first {first * 1e3:.0f} ms, then median {median * 1e3:.1f} ms; nq = {desc.model.nq}, "
          f"{len(desc.constraint_models)} 6D closures ({sum(c.residualSize() for c in desc.constraint_models)} rows), "
          f"{len(desc.collision_model.geometryObjects)} collision geometries")
    urdf, first, median = timed(pru_upr.load_yourdfpy)
    print(f"load_yourdfpy: first {first * 1e3:.0f} ms, then median {median * 1e3:.1f} ms; "
          f"{len(urdf.actuated_joints)} joints (tree only), {len(urdf.scene.geometry)} meshes in its scene")
    (model, data), first, median = timed(pru_upr.load_mujoco)
    print(f"load_mujoco: first {first * 1e3:.0f} ms, then median {median * 1e3:.1f} ms; nq = {model.nq}, "
          f"{model.neq} welds, {model.nu} motors, {model.npair} contact pairs, keyframe 'home'")
    import mujoco

    steps = 500
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - start
    print(f"  mj_step from 'home' with its ctrl: {wall / steps * 1e6:.0f} us per 2 ms step "
          f"({steps * model.opt.timestep / wall:.0f} x real time)")


if __name__ == "__main__":
    main()
