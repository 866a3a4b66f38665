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
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as kin
from pru_upr.drives import DriveArrays, motor_side_force, motor_torque
from pru_upr.errors import InputError
from pru_upr.parameters import Parameters
from pru_upr.screw.pru_upr import inverse_dynamics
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


def payload_vector(mass: float, point: ArrayLike) -> Array:
    """Ten parameters (platform frame, about its origin) of a point mass ``mass`` (kg) at ``point`` (m)."""
    from pru_upr.inertial_parameters import inertia_entries

    m = float(mass)
    c = np.asarray(point, dtype=np.float64)
    return np.concatenate([[m], m * c, inertia_entries(m * (c @ c * np.eye(3) - np.outer(c, c)))])


def motor_side_forces(
    params: Parameters,
    trajectory: Trajectory,
    payload: tuple[float, ArrayLike] | None = None,
    progress: bool | None = False,
) -> Array:
    """Exact motor-side forces (N, 3) of a motion: motor torque x 2 pi / lead (:mod:`pru_upr.drives`).

    Args:
        params: The parameter set.
        trajectory: The motion.
        payload: (mass in kg, point in the platform frame in m) of a point mass fixed to the platform.
        progress: A tqdm bar on stderr over the chunks of :data:`CHUNK` samples; ``None``: on
            a terminal, above one chunk.
    """
    import sys

    from tqdm import tqdm

    tr = trajectory
    n = len(tr)
    show = (n > CHUNK and sys.stderr.isatty()) if progress is None else bool(progress)
    parts = []
    with tqdm(total=n, desc="simulate", unit="sample", disable=not show, file=sys.stderr) as bar:
        for s in _chunks(n):
            parts.append(_motor_side_chunk(params, tr.eta[s], tr.eta_dot[s], tr.eta_ddot[s], payload))
            bar.update(parts[-1].shape[0])
    return np.concatenate(parts) if parts else np.zeros((0, 3))


#: Samples per chunk of the simulation (bounds its memory).
CHUNK = 20_000


def _chunks(n: int) -> list[slice]:
    return [slice(k, k + CHUNK) for k in range(0, n, CHUNK)]


def _motor_side_chunk(
    params: Parameters, eta: Array, eta_dot: Array, eta_ddot: Array, payload: tuple[float, ArrayLike] | None
) -> Array:
    tau = inverse_dynamics(params, eta, eta_dot, eta_ddot)
    if payload is not None:
        from pru_upr.identification.regressor import regressor
        from pru_upr.inertial_parameters import body_slice

        Y = regressor(params, eta, eta_dot, eta_ddot)
        tau = tau + Y[:, :, body_slice("platform")] @ payload_vector(*payload)
    _, qd, qdd = kin.actuator_motion(params.geometry, eta, eta_dot, eta_ddot, params.limits)
    d = DriveArrays.of(params.drives)
    return motor_side_force(d, motor_torque(d, tau, qd, qdd))


def simulate_measurements(
    params: Parameters,
    trajectory: Trajectory,
    *,
    force_noise: float = 1.0,
    encoder_counts: int = ENCODER_COUNTS,
    seed: int = 0,
    payload: tuple[float, ArrayLike] | None = None,
    progress: bool | None = False,
) -> Measurements:
    """Measurements of a motion by the robot ``params`` describes (module docstring).

    Args:
        params: The 'true' parameter set (bodies, drives with friction and efficiency).
        trajectory: The motion.
        force_noise: Standard deviation of the motor-side force noise (N).
        encoder_counts: Encoder counts per motor revolution (q resolution = lead / counts).
        seed: Seed of the noise.
        payload: (mass kg, point in the platform frame m) of a point mass fixed to the platform.
        progress: As :func:`motor_side_forces`.

    Raises:
        InputError: A force noise that is not finite and >= 0, encoder counts < 1, a seed < 0.
    """
    try:
        noise = float(force_noise)
    except (TypeError, ValueError) as exc:
        raise InputError(f"force_noise must be a number of newtons, got {force_noise!r}", name="force_noise") from exc
    if not (np.isfinite(noise) and noise >= 0.0):
        raise InputError(f"force_noise must be finite and >= 0 N, got {noise}", name="force_noise")
    if not (isinstance(encoder_counts, int | np.integer) and encoder_counts >= 1):
        raise InputError(f"encoder_counts must be an integer >= 1, got {encoder_counts!r}", name="encoder_counts")
    if isinstance(seed, bool) or not (isinstance(seed, int | np.integer) and seed >= 0):
        raise InputError(f"seed must be an integer >= 0, got {seed!r}", name="seed")
    tr = trajectory
    q = kin.inverse_kinematics(params.geometry, tr.eta, params.limits)
    F = motor_side_forces(params, tr, payload, progress)
    d = DriveArrays.of(params.drives)
    res = d.lead / encoder_counts
    rng = np.random.default_rng(seed)
    qm = np.round(q / res) * res
    Fm = F + rng.normal(scale=noise, size=F.shape)
    return Measurements(np.array(tr.t), qm, Fm, q, F, np.array(res), noise)


#: Mass factors of the demonstration set, per body (piston_3, massless in Table 1, gets 1.5 kg).
DEMO_MASS_FACTOR = {"slider_1": 1.2, "link_1": 0.8, "slider_2": 1.1, "link_2": 0.9, "cylinder_3": 1.3, "platform": 0.75}
#: Coulomb (N) and viscous (N s/m) friction of the demonstration set's drives.
DEMO_COULOMB = (20.0, 15.0, 25.0)
DEMO_VISCOUS = (300.0, 250.0, 400.0)


def demo_truth(nominal: Parameters) -> Parameters:
    """A 'true' parameter set unlike Table 1, for demonstrations and tests of identification.

    From ``nominal``: masses scaled by :data:`DEMO_MASS_FACTOR` (piston_3 given 1.5 kg and
    moments (2e-3, 2e-3, 5e-4) kg m^2), every principal moment times 10 (the size Table 1's
    masses and lengths imply, ``docs/conventions.md``), every centroid moved by (4, -3, 10) mm,
    and friction on the drives (:data:`DEMO_COULOMB`, :data:`DEMO_VISCOUS`); the drives'
    armature and efficiency stay the prototype's.
    """
    import dataclasses

    from pru_upr.parameters import Bodies, BodyInertia

    shift = np.array([0.004, -0.003, 0.010])
    bodies = {}
    for name, b in nominal.bodies.items():
        if b.mass > 0:
            mass = b.mass * DEMO_MASS_FACTOR.get(name, 1.0)
            moments = (10.0 * b.moments[0], 10.0 * b.moments[1], 10.0 * b.moments[2])
        else:
            mass, moments = 1.5, (2e-3, 2e-3, 5e-4)
        c = np.asarray(b.com) + shift
        com = (float(c[0]), float(c[1]), float(c[2]))
        bodies[name] = BodyInertia(mass=mass, com=com, moments=moments, name=name)
    d0, d1, d2 = (
        dataclasses.replace(d, coulomb=c, viscous=v)
        for d, c, v in zip(nominal.drives, DEMO_COULOMB, DEMO_VISCOUS, strict=True)
    )
    drives = (d0, d1, d2)
    return dataclasses.replace(nominal, bodies=Bodies(**bodies), drives=drives, name=f"{nominal.name} demo truth")
