"""The laser tracker's frame and the reflector on the platform (the measurement model, MECHANISM s.9).

The tracker measures one reflector (SMR) fixed on the platform, in the tracker's own frame:

    y = R_t^T (p + R r - t_t),

with (p, R) the platform pose in the base frame (p the centre o, R = [u v w]), r the reflector's
position in the platform frame, and (R_t, t_t) the tracker frame in the base frame.
:func:`register` gives the starting frame of a fit: the rigid motion that best maps the measured
points onto the nominal model's points (Kabsch's method, scipy's ``Rotation.align_vectors``),
alternated with the least-squares reflector position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from pru_upr.errors import InputError
from pru_upr.summary import summary_repr

Array = NDArray[np.float64]

#: Alternations of registration and reflector solve in :func:`register`, before the joint polish.
REGISTER_ITERATIONS = 10


@dataclass(frozen=True)
class TrackerFrame:
    """The tracker frame in the base frame.

    Attributes:
        rotation: R_t (3, 3), the tracker's axes as columns, in the base frame.
        translation: t_t (3,), the tracker's origin in the base frame (m).
    """

    __repr__ = summary_repr

    rotation: Array
    translation: Array

    def __post_init__(self) -> None:
        R = np.array(self.rotation, dtype=float)
        t = np.array(self.translation, dtype=float)
        if R.shape != (3, 3) or t.shape != (3,):
            raise InputError(
                f"a tracker frame needs a (3, 3) rotation and a (3,) translation, got {R.shape} and {t.shape}",
                name="frame",
                shape=R.shape,
            )
        if not (np.isfinite(R).all() and np.isfinite(t).all()):
            raise InputError("the tracker frame holds NaN or infinity", name="frame")
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
            gap = float(np.abs(R.T @ R - np.eye(3)).max())
            raise InputError(
                f"the tracker frame's rotation is not a rotation (|R^T R - I| = {gap:.3g}, det {np.linalg.det(R):.3g})",
                name="frame",
            )
        R.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "translation", t)

    @classmethod
    def identity(cls) -> TrackerFrame:
        """The base frame itself."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def random(cls, distance: tuple[float, float] = (1.0, 2.0), seed: int = 0) -> TrackerFrame:
        """A tracker standing ``distance`` m (uniform in the range) from the base origin, any orientation.

        The tracker stands level-ish as a real one does, but its heading and tilt are drawn at
        random (a uniform rotation), so that no fit can lean on it being near the identity.
        """
        rng = np.random.default_rng(seed)
        d = rng.uniform(*distance)
        heading = rng.uniform(0.0, 2.0 * np.pi)
        t = np.array([d * np.cos(heading), d * np.sin(heading), rng.uniform(-0.3, 0.3)])
        R = Rotation.random(random_state=rng).as_matrix()
        return cls(R, t)

    def to_tracker(self, points: ArrayLike) -> Array:
        """Points (N, 3) in the base frame -> the same points in the tracker frame."""
        return (np.asarray(points, dtype=float) - self.translation) @ self.rotation

    def to_base(self, points: ArrayLike) -> Array:
        """Points (N, 3) in the tracker frame -> the same points in the base frame."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.translation

    def moved(self, rotation_vector: ArrayLike, translation: ArrayLike) -> TrackerFrame:
        """This frame turned by ``rotation_vector`` (rad, base axes, about the tracker origin) and shifted (m)."""
        dR = Rotation.from_rotvec(np.asarray(rotation_vector, dtype=float)).as_matrix()
        return TrackerFrame(dR @ self.rotation, self.translation + np.asarray(translation, dtype=float))

    @property
    def distance(self) -> float:
        """Distance of the tracker's origin from the base origin (m)."""
        return float(np.linalg.norm(self.translation))


def reflector_points(p: Array, R: Array, reflector: ArrayLike) -> Array:
    """Reflector positions p + R r (N, 3) in the base frame, from platform poses (N, 3), (N, 3, 3)."""
    return p + np.einsum("nij,j->ni", R, np.asarray(reflector, dtype=float))


def measure(p: Array, R: Array, reflector: ArrayLike, frame: TrackerFrame) -> Array:
    """What the tracker reads (N, 3): y = R_t^T (p + R r - t_t) (MECHANISM s.9)."""
    return frame.to_tracker(reflector_points(p, R, reflector))


def rigid_fit(source: Array, target: Array) -> TrackerFrame:
    """The rigid motion (R, t) minimising sum |R source_i + t - target_i|^2 (Kabsch, scipy).

    Returned as a frame whose ``to_base`` maps ``source`` onto ``target``.
    """
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    rot, _ = Rotation.align_vectors(target - ct, source - cs)
    R = rot.as_matrix()
    return TrackerFrame(R, ct - R @ cs)


def solve_reflector(p: Array, R: Array, base_points: Array) -> Array:
    """The reflector r (3,) minimising sum |p_i + R_i r - b_i|^2: linear least squares."""
    A = R.reshape(-1, 3)
    rhs = (base_points - p).reshape(-1)
    return np.asarray(np.linalg.lstsq(A, rhs, rcond=None)[0], dtype=float)


def register(p: Array, R: Array, measured: Array, reflector: ArrayLike) -> tuple[TrackerFrame, Array, float]:
    """Starting tracker frame and reflector of a fit, from the nominal poses and the measurements.

    Alternates the rigid registration of the measured points onto the model's points p + R r
    (Kabsch) with the least-squares reflector r for that frame, starting from the guess
    ``reflector``, then polishes the nine numbers together (``scipy.optimize.least_squares``,
    Levenberg-Marquardt; the poses are fixed, so this costs no kinematics). The alternation
    alone gets near the optimum from any guess but approaches it slowly.

    Args:
        p: Platform centres (N, 3) of the nominal model at the measured readings (m).
        R: Platform orientations (N, 3, 3).
        measured: Tracker readings (N, 3) (m).
        reflector: Guess of r (3,) in the platform frame (m).

    Returns:
        The frame, the reflector and the rms distance (m, 3D) left between the model's points and
        the registered measurements.
    """
    r = np.asarray(reflector, dtype=float)
    frame = rigid_fit(measured, reflector_points(p, R, r))
    for _ in range(REGISTER_ITERATIONS):
        frame = rigid_fit(measured, reflector_points(p, R, r))
        r = solve_reflector(p, R, frame.to_base(measured))

    def residual(s: Array) -> Array:
        f = frame.moved(s[0:3], s[3:6])
        return (f.to_base(measured) - reflector_points(p, R, r + s[6:9])).reshape(-1)

    sol = scipy.optimize.least_squares(residual, np.zeros(9), method="lm", xtol=1e-15, ftol=1e-15)
    s = sol.x
    frame, r = frame.moved(s[0:3], s[3:6]), r + s[6:9]
    rms = float(np.sqrt(np.mean(np.sum((frame.to_base(measured) - reflector_points(p, R, r)) ** 2, axis=1))))
    return frame, r, rms
