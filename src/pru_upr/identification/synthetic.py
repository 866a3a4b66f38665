"""Measurements the package simulates itself, to test identification end to end.

Along a trajectory, the 'true' parameter set gives the exact actuator motion and the rigid
forces (screw solver); the drive model of :mod:`pru_upr.drives` turns them into motor-side
forces (friction, efficiency by branch, armature). Then the sensors degrade them: q is
quantised to the encoder's resolution (lead / counts per revolution) and the force gets white
Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pru_upr.drives import DriveArrays, motor_side_force, motor_torque
from pru_upr.parameters import Parameters
from pru_upr.robot import Robot
from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]

#: Counts per motor revolution of a 17-bit absolute encoder (the ECMA servo's class).
ENCODER_COUNTS = 2**17


@dataclass(frozen=True)
class Measurements:
    """Simulated measurements.

    Attributes:
        t: (N,) times (s).
        q: (N, 3) quantised actuator positions (m).
        tau: (N, 3) noisy motor-side forces (N).
        q_exact: (N, 3) exact positions.
        tau_exact: (N, 3) exact motor-side forces.
        resolution: (3,) encoder resolution on q (m).
        force_noise: Standard deviation of the force noise (N).
    """

    t: Array
    q: Array
    tau: Array
    q_exact: Array
    tau_exact: Array
    resolution: Array
    force_noise: float

    def to_csv(self, path: str) -> None:
        """Write the columns t, q1, q2, q3, tau1, tau2, tau3 (the ``pru-upr identify`` layout)."""
        from pru_upr.identification.io import write_csv

        write_csv(path, self.t, self.q, self.tau)


def motor_side_forces(params: Parameters, trajectory: Trajectory) -> Array:
    """Exact motor-side forces (N, 3) of a motion: motor torque x 2 pi / lead (:mod:`pru_upr.drives`)."""
    robot = Robot(params)
    tr = trajectory
    tau = robot.inverse_dynamics(tr.eta, tr.eta_dot, tr.eta_ddot, solver="screw")
    _, qd, qdd = robot.actuator_motion(tr.eta, tr.eta_dot, tr.eta_ddot)
    d = DriveArrays.of(params.drives)
    return motor_side_force(d, motor_torque(d, tau, qd, qdd))


def simulate_measurements(
    params: Parameters,
    trajectory: Trajectory,
    *,
    force_noise: float = 1.0,
    encoder_counts: int = ENCODER_COUNTS,
    seed: int = 0,
) -> Measurements:
    """Measurements of a motion by the robot ``params`` describes (module docstring).

    Args:
        params: The 'true' parameter set (bodies, drives with friction and efficiency).
        trajectory: The motion.
        force_noise: Standard deviation of the motor-side force noise (N).
        encoder_counts: Encoder counts per motor revolution (q resolution = lead / counts).
        seed: Seed of the noise.
    """
    tr = trajectory
    q = Robot(params).inverse_kinematics(tr.eta)
    F = motor_side_forces(params, tr)
    d = DriveArrays.of(params.drives)
    res = d.lead / encoder_counts
    rng = np.random.default_rng(seed)
    qm = np.round(q / res) * res
    Fm = F + rng.normal(scale=force_noise, size=F.shape)
    return Measurements(np.array(tr.t), qm, Fm, q, F, np.array(res), float(force_noise))
