"""The accuracy figures of the README, measured in one run.

Run: ``.venv/bin/python bench/accuracy.py`` (about 5 s on this machine). Each line is one check of the
"Measured results" table: the two solvers against each other and against the reference value,
the reduced inertia three ways, power balance, loop closures, a feed-forward simulation, free
fall, and the self-collision clearance of the helix.
"""

from __future__ import annotations

import numpy as np

import pru_upr
from pru_upr import kinematics as kin
from pru_upr.manipulability import reduced_inertia

REF_TAU = np.array([-206.0428356, -180.3019386, 65.4382875])


def main() -> int:
    params = pru_upr.Parameters.paper()
    robot = pru_upr.Robot(params)
    cl = robot.pinocchio
    g = params.geometry
    h = pru_upr.paper_helix()
    args = (h.eta, h.eta_dot, h.eta_ddot)
    rng = np.random.default_rng(7)

    ref = pru_upr.paper_helix([0.3])
    tau_ref = robot.inverse_dynamics(ref.eta[0], ref.eta_dot[0], ref.eta_ddot[0], solver="screw")
    print(f"reference at t = 0.3 s (screw): {np.array2string(tau_ref, precision=10)} N, "
          f"max error {np.abs(tau_ref - REF_TAU).max():.2g} N")
    ts, tp = robot.inverse_dynamics(*args, solver="screw"), robot.inverse_dynamics(*args, solver="pinocchio")
    print(f"screw vs pinocchio, 601 helix samples: {np.abs(ts - tp).max():.2g} N")
    rs, rp = robot.reactions(*args, solver="screw"), robot.reactions(*args, solver="pinocchio")
    print(f"weld reactions screw vs pinocchio, 601 helix samples: {np.abs(rs.wrenches - rp.wrenches).max():.2g} "
          f"(N and N m; largest {np.abs(rp.wrenches).max():.4g})")
    w = rng.normal(scale=[50, 50, 200, 5, 5, 5], size=(601, 6))
    d = robot.inverse_dynamics(*args, solver="screw", wrench=w) - robot.inverse_dynamics(
        *args, solver="pinocchio", wrench=w
    )
    print(f"the same with a random load at the tool point: {np.abs(d).max():.2g} N")

    eta = h.eta[::20]
    Ms, Mp = reduced_inertia(params, eta, "screw"), reduced_inertia(params, eta, "pinocchio")
    print(f"M_eta screw vs pinocchio (31 helix poses): {np.abs(Ms - Mp).max() / np.abs(Mp).max():.2g} relative")

    qd = np.einsum("nij,nj->ni", robot.actuator_jacobian(h.eta), h.eta_dot)
    power = np.einsum("ni,ni->n", ts, qd)
    # dE/dt exactly: d/dt (T + V) along the motion, from the tree energy of the exact tree motion
    m = kin.joint_motion(g, h.eta, h.eta_dot, h.eta_ddot)
    step = 1e-6
    e_plus = cl.kinetic_energy(h.eta + step * h.eta_dot, h.eta_dot + step * h.eta_ddot) + cl.potential_energy(
        h.eta + step * h.eta_dot
    )
    e_minus = cl.kinetic_energy(h.eta - step * h.eta_dot, h.eta_dot - step * h.eta_ddot) + cl.potential_energy(
        h.eta - step * h.eta_dot
    )
    dE = (e_plus - e_minus) / (2 * step)
    print(f"power balance tau . q_dot - dE/dt along the helix: {np.abs(power - dE).max():.2g} W "
          f"(dE/dt by a central difference of 1e-6 s; |power| up to {np.abs(power).max():.3g} W)")

    qt = cl.tree_configuration(h.eta)
    print(f"closure residual of the closed-form tree configuration: {np.abs(cl.closure_residual(qt)).max():.2g}")
    qc = cl.configuration_from_actuators(m.q[:, list(kin.ACTUATED_INDICES)][::50])
    print(f"closure residual after constrained forward kinematics from q: {np.abs(cl.closure_residual(qc)).max():.2g}")

    def forces(t: float) -> np.ndarray:
        s = pru_upr.paper_helix([t])
        return robot.inverse_dynamics(s.eta[0], s.eta_dot[0], s.eta_ddot[0], solver="pinocchio")

    sim = robot.simulate(h.eta[0], h.eta_dot[0], duration=0.6, dt=1e-3, tau=forces, solver="pinocchio")
    err = np.linalg.norm(sim.tool - robot.tool_point(pru_upr.paper_helix(sim.t).eta), axis=1)
    print(f"feed-forward simulation, RK4 1 ms, 0.6 s: tool-point error {err.max():.2g} m, "
          f"closure drift {sim.closure_position.max():.2g}")

    fall = robot.simulate(ref.eta[0], duration=0.3, dt=1e-3, solver="pinocchio")
    T, V = cl.tree_energy(fall.q_tree, fall.v_tree)
    released = V[0] - V.min()
    drift = np.abs(T + V - T[0] - V[0]).max()
    print(f"free fall (tau = 0) for {fall.t[-1]:.3f} s ({fall.stop_reason or 'full duration'}): "
          f"energy error {drift / released:.2g} of the {released:.3g} J released")

    c = robot.min_distance(h)
    print(f"self-collision clearance along the helix: {c}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
