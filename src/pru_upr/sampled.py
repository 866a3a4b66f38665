"""The checked inputs of one sampled-data control run, shared by the screw and the Pinocchio plant.

:func:`pru_upr.control.track` builds a :class:`LoopSetup` once (reference sampled at the
control rate, gains, feed-forward, force limits, sensor noise) and hands it to the plant that
integrates the loop: the compiled screw loop or :func:`pru_upr.pinocchio.track.track_pinocchio`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LoopSetup:
    """Everything a loop needs, built and checked once (shared by the two solvers).

    Attributes:
        ref: The reference sampled at the control rate (n + 1 samples).
        mode: The controller's mode number (``pru_upr.screw._forward``: PD, FF_PD, ...).
        gains: (2, 3) kp (N/m) and kd (N s/m) per actuator.
        qref: (n + 1, 6) actuator reference (q, q_dot) per sample.
        ff: (n + 1, 3) feed-forward force per sample (N).
        lim: (2, 3) lower and upper force limits (N).
        quantum: (3,) encoder resolution (m), 0 for none.
        noise: (n + 1, 6) sensor noise added to (q, q_dot).
        differencing: Whether the velocity is the encoder's difference quotient.
        callback: A Python controller ``(t, q, q_dot) -> (3,)``, or None.
        name: The controller's name.
        rate: Control rate (Hz).
        dt: Integration step (s).
        sub: Integration steps per control period.
        x0: (6,) initial (eta, eta_dot).
    """

    ref: Trajectory
    mode: int
    gains: Array  # (2, 3)
    qref: Array  # (n + 1, 6)
    ff: Array  # (n + 1, 3)
    lim: Array  # (2, 3)
    quantum: Array  # (3,)
    noise: Array  # (n + 1, 6)
    differencing: bool
    callback: Callable[[float, Array, Array], ArrayLike] | None
    name: str
    rate: float
    dt: float
    sub: int
    x0: Array  # (6,)
