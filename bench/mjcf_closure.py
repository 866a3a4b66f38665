"""Choose the welds' solref/solimp of the MJCF export by measuring the closure along the paper helix.

Run: PYTHONPATH=src python bench/mjcf_closure.py   (about a minute on one core)

For each (solref, solimp) of a grid, the MJCF of the paper set is simulated in MuJoCo at its default
2 ms step and default (Euler) integrator along the paper helix for 0.5 s, starting at the helix
start pose with its velocity, driven by the package's inverse-dynamics forces plus a light PD on q
(KP, KD below). It prints the largest weld position error (m) and rotation error (rad), the tool
error (m), the constraint-solver iterations and MuJoCo's warnings, then picks the softest setting
whose position error stays ten times below the 1e-4 m target, and says whether that is the one
pru_upr.mjcf ships (WELD_SOLREF, WELD_SOLIMP).

Then, with the shipped setting: open loop (no PD) over growing windows, the same with MuJoCo's RK4
integrator, and the package's own simulation (Robot.simulate, constraintDynamics
+ RK4 at 1 ms) for comparison.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

import pru_upr
from pru_upr import description, mjcf
from pru_upr.trajectory import paper_helix

KP, KD = 2.0e4, 2.0e2  # N/m, N s/m: ~4 Hz on the ~30 kg the actuators move, damping ratio ~0.1
DURATION = 0.5
TARGET = 1e-4
TIMECONSTS = (0.02, 0.01, 0.004)
IMPEDANCES = ((0.9, 0.95), (0.99, 0.999), (0.999, 0.9999), (0.9999, 0.9999))


def model_for(params, solref, solimp, integrator=None):
    import mujoco

    text = mjcf.mjcf_text(params, meshdir=str(description.packaged_mesh_dir()), solref=solref, solimp=solimp)
    if integrator is not None:
        text = text.replace("<option ", f'<option integrator="{integrator}" ', 1)
    model = mujoco.MjModel.from_xml_string(text)
    return model, mujoco.MjData(model)


def redundant_rows(model, data):
    """The welds' 12 rows at the helix start: their Jacobian's rank, A = J M^-1 J^T and MuJoCo's A + R."""
    import mujoco

    h = paper_helix([0.0])
    motion = pru_upr.kinematics.joint_motion(pru_upr.Parameters.paper().geometry, h.eta, h.eta_dot, h.eta_ddot)
    mujoco.mj_resetData(model, data)
    data.qpos[mjcf.qpos_indices(model)] = motion.q[0]
    mujoco.mj_forward(model, data)
    rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    J = data.efc_J.reshape(data.nefc, model.nv)[rows]
    MinvJt = np.zeros_like(J)
    mujoco.mj_solveM(model, data, MinvJt, np.ascontiguousarray(J))  # rows: M^-1 J^T, transposed
    A = J @ MinvJt.T
    A = 0.5 * (A + A.T)
    R = np.diag(data.efc_R[rows])
    s = np.linalg.svd(J, compute_uv=False)
    eig_a = np.linalg.eigvalsh(A)
    eig_ar = np.linalg.eigvalsh(A + R)
    print(f"\nredundant rows at the helix start: {int(rows.sum())} weld rows, Jacobian rank "
          f"{int(np.sum(s > 1e-9 * s[0]))} (singular values {s[-4]:.2e} {s[-3]:.2e} {s[-2]:.2e} {s[-1]:.2e})")
    print(f"  A = J M^-1 J^T eigenvalues: smallest three {eig_a[0]:.2e} {eig_a[1]:.2e} {eig_a[2]:.2e}, "
          f"then {eig_a[3]:.2e} .. {eig_a[-1]:.2e}")
    print(f"  MuJoCo's regulariser R = {R.diagonal().min():.2e} .. {R.diagonal().max():.2e}; "
          f"A + R eigenvalues {eig_ar[0]:.2e} .. {eig_ar[-1]:.2e} (condition {eig_ar[-1] / eig_ar[0]:.2e})")


def main():
    params = pru_upr.Parameters.paper()
    dt = mjcf.TIMESTEP
    steps = round(DURATION / dt)
    helix = paper_helix(dt * np.arange(steps + 1))
    print(f"paper helix, {DURATION} s at dt = {dt} s (MuJoCo's default step, Euler), "
          f"PD kp = {KP:g} N/m, kd = {KD:g} N s/m")
    print(f"{'solref':>14} {'solimp (d0, dwidth)':>20} {'closure m':>10} {'angle rad':>10} {'tool m':>9} "
          f"{'iter':>4} {'warn':>4}")
    rows = []
    for tc, (d0, d1) in itertools.product(TIMECONSTS, IMPEDANCES):
        solref, solimp = (tc, 1.0), (d0, d1, 0.001, 0.5, 2.0)
        model, data = model_for(params, solref, solimp)
        run = mjcf.simulate_trajectory(model, data, params, helix, kp=KP, kd=KD)
        rows.append((solref, solimp, run.closure.max()))
        print(f"{tc:>8} {1.0:>5} {f'({d0}, {d1})':>20} {run.closure.max():>10.2e} {run.closure_angle.max():>10.2e} "
              f"{run.tool_error.max():>9.2e} {run.solver_iterations.max():>4} {run.warnings:>4}")
    good = [r for r in rows if r[2] <= TARGET / 10]
    solref, solimp, err = good[0]  # rows run from the softest time constant and impedance up
    print(f"softest setting with closure <= {TARGET / 10:g} m: solref {solref}, solimp {solimp} ({err:.2e} m)")
    shipped = (mjcf.WELD_SOLREF, mjcf.WELD_SOLIMP)
    print("the shipped setting (pru_upr.mjcf.WELD_SOLREF, WELD_SOLIMP) is", "this one" if shipped == (solref, solimp)
          else f"{shipped}: DIFFERENT, update pru_upr.mjcf")

    model, data = model_for(params, mjcf.WELD_SOLREF, mjcf.WELD_SOLIMP)
    run = mjcf.simulate_trajectory(model, data, params, helix, kp=KP, kd=KD)
    share = np.abs(run.ctrl - run.feedforward).max() / np.abs(run.feedforward).max()
    print(f"\nshipped setting, PD: largest PD force {np.abs(run.ctrl - run.feedforward).max():.3g} N "
          f"= {100 * share:.2f} % of the largest feed-forward force")
    print("open loop (feed-forward only), by window:")
    for integrator, label in ((None, "Euler (default)"), ("RK4", "RK4")):
        m2, d2 = model_for(params, mjcf.WELD_SOLREF, mjcf.WELD_SOLIMP, integrator)
        start = time.perf_counter()
        ol = mjcf.simulate_trajectory(m2, d2, params, helix)
        wall = time.perf_counter() - start
        parts = []
        for window in (0.1, 0.2, 0.3, 0.5):
            k = round(window / dt) + 1
            parts.append(f"{window} s: tool {ol.tool_error[:k].max():.2e} m, closure {ol.closure[:k].max():.2e} m")
        print(f"  {label:<16} " + "; ".join(parts) + f"  ({wall * 1e3:.0f} ms wall for {steps} steps)")

    redundant_rows(model, data)

    robot = pru_upr.Robot(params)
    h0 = paper_helix([0.0])

    def tau(t):
        h = paper_helix([t])
        return robot.inverse_dynamics(h.eta[0], h.eta_dot[0], h.eta_ddot[0])

    start = time.perf_counter()
    sim = robot.simulate(h0.eta[0], h0.eta_dot[0], duration=DURATION, dt=1e-3, tau=tau, solver="pinocchio")
    wall = time.perf_counter() - start
    ref = pru_upr.kinematics.tool_point(params.geometry, paper_helix(sim.t).eta)
    err = np.linalg.norm(sim.tool - ref, axis=1)
    print(f"package Robot.simulate (constraintDynamics + RK4, 1 ms, open loop, Baumgarte): tool {err.max():.2e} m, "
          f"closure {sim.closure_position.max():.2e} (|log6|, m and rad)  ({wall:.1f} s wall)")


if __name__ == "__main__":
    main()
