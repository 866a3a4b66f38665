"""Simulated campaigns: what a tracker would read on a robot built with known errors.

For sizing a campaign before measuring anything (how many poses, what noise, for what accuracy)
and for testing the fit against a known truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.calibration.checks import check_noise, check_seed, poses_inside, rows
from pru_upr.calibration.frames import TrackerFrame, measure
from pru_upr.calibration.model import error_model
from pru_upr.parameters import Parameters
from pru_upr.summary import summary_repr

Array = NDArray[np.float64]

#: Reflector position (u, v, w) on the platform of the simulated campaigns (m): a nest off the
#: platform's centre line, below the tool point, so that no fit can start on it by chance.
DEMO_REFLECTOR = (0.03, -0.02, 0.035)


@dataclass(frozen=True)
class Campaign:
    """A simulated tracker campaign.

    Attributes:
        eta: Poses the real robot reached (N, 3).
        q: Encoder readings there (N, 3) (m): q_true - offset.
        measured: Tracker readings with noise (N, 3), tracker frame (m).
        exact: The same without noise (N, 3).
        frame: The true tracker frame.
        reflector: The true reflector position on the platform (3,) (m).
        sigma: Noise per axis (m).
    """

    __repr__ = summary_repr

    eta: Array
    q: Array
    measured: Array
    exact: Array
    frame: TrackerFrame
    reflector: Array
    sigma: float


def readings_to_points(
    true_params: Parameters,
    q: ArrayLike,
    *,
    frame: TrackerFrame,
    reflector: ArrayLike = DEMO_REFLECTOR,
) -> Array:
    """What the tracker reads, without noise (N, 3), when the robot true_params is at readings q.

    The truth of a compensation: the reflector's real position at commanded readings.
    """
    model = error_model(true_params)
    _, p, R = model.platform(np.zeros(len(model.names)), rows(q, "q"))
    return measure(p, R, np.asarray(reflector, dtype=float), frame)


def simulate(
    true_params: Parameters,
    poses: ArrayLike,
    sigma: float = 1e-5,
    seed: int = 0,
    *,
    frame: TrackerFrame | None = None,
    reflector: ArrayLike = DEMO_REFLECTOR,
) -> Campaign:
    """The measurements a campaign would give on the robot true_params.

    Args:
        true_params: The robot as built (its build errors, encoder offsets included: a
            :meth:`Parameters.perturbed <pru_upr.parameters.Parameters.perturbed>` set, say).
        poses: Poses eta (N, 3) the real robot is put at (a plan's ``eta``).
        sigma: Tracker noise per axis (m), normal and independent.
        seed: Seed of the noise (and of the frame when none is given).
        frame: The tracker frame; by default one 1-2 m away, turned at random
            (:meth:`TrackerFrame.random` with ``seed``).
        reflector: The reflector on the platform (m).

    Raises:
        InputError: Bad shapes, NaN, a negative sigma, or a seed that is not a whole number >= 0.
        WorkspaceError: A pose is out of reach or outside the limits (naming the row).
    """
    eta = rows(poses, "poses")
    check_seed(seed)
    check_noise(sigma)
    poses_inside(true_params, eta)
    fr = frame if frame is not None else TrackerFrame.random(seed=seed)
    r = np.asarray(reflector, dtype=float).reshape(3)
    model = error_model(true_params)
    x = np.zeros(len(model.names))
    q = model.readings(x, eta)
    _, p, R = model.platform(x, q, eta_guess=eta)
    exact = measure(p, R, r, fr)
    noise = np.random.default_rng(seed).normal(0.0, sigma, exact.shape)
    return Campaign(eta=eta, q=q, measured=exact + noise, exact=exact, frame=fr, reflector=r, sigma=float(sigma))
