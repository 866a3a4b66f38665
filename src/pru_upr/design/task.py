"""What a design must do: a task workspace (a grid of poses) and a task path (a tool path), with the drives.

The task workspace is the grid z x alpha x beta of platform poses eta that the robot should reach
away from singularities (its share that a design covers is ``coverage``, its DME statistics the
``omega_*`` metrics). The task path is a list of tool points o' in the fixed frame, joined by the
C2 spline of :func:`pru_upr.planning.fit_path` and timed optimally within the drives' limits
(``path_duration``); the self-collision clearance is measured along it. A tool path is fixed in
space, so a design with another tool offset H follows it with other platform poses.

:meth:`Task.paper` is the paper's: heights 0.10-0.22 m and angles within +-20 deg (the central
part of the maps of Figs. 3 and 4, 7 x 9 x 9 = 567 poses), and the eq. 48 helix (61 tool points
over its 0.6 s), with the prototype's drives; a design must cover the whole grid and keep 2 mm of
self-collision clearance along the path.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.drives import Drive, check_drives, prototype_drives
from pru_upr.errors import InputError

Array = NDArray[np.float64]

#: The paper's task workspace: heights (m) and the half range of alpha and beta (deg).
PAPER_HEIGHTS = (0.10, 0.22)
PAPER_HALF_ANGLE_DEG = 20.0
#: The clearance (m) a design of :meth:`Task.paper` must keep along the path (the paper's keeps 7.9 mm).
PAPER_MIN_CLEARANCE = 0.002
#: Duration of the eq. 48 helix in the paper (s).
HELIX_DURATION = 0.6


def _axis(values: ArrayLike, name: str, unit: str) -> Array:
    try:
        a = np.array(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a list of numbers ({unit}), got {values!r:.80}", name=name) from exc
    if a.size < 1 or not np.isfinite(a).all():
        raise InputError(f"{name} must hold at least one finite value ({unit}), got {a!r:.80}", name=name)
    a.setflags(write=False)
    return a


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InputError(f"{name} must be a whole number >= {minimum}, got {value!r}", name=name)
    return int(value)


@dataclass(frozen=True, eq=False)
class Task:
    """A task workspace, a task path and the drives that must do it.

    Attributes:
        z: (nz,) heights of the platform centre (m).
        alpha: (na,) rotations alpha (rad).
        beta: (nb,) rotations beta (rad).
        waypoints: (M, 3) tool points o' of the task path (m, fixed frame), M >= 2.
        drives: The drives every design is given (``None`` keeps each design's own).
        plan_grid: Grid points of the time-optimal plan (:func:`pru_upr.planning.time_optimal`;
            its check runs on a grid ten times denser).
        clearance_samples: Poses along the planned path where the self-collision clearance is
            measured (evenly spaced in path length, both ends included).
        min_clearance: A design whose clearance is not above this (m) is infeasible.
        min_coverage: A design covering less of the grid than this share is infeasible.
        name: A label.
    """

    z: Array
    alpha: Array
    beta: Array
    waypoints: Array
    drives: tuple[Drive, Drive, Drive] | None = field(default_factory=prototype_drives)
    plan_grid: int = 200
    clearance_samples: int = 21
    min_clearance: float = 0.0
    min_coverage: float = 0.0
    name: str = "task"

    def __post_init__(self) -> None:
        object.__setattr__(self, "z", _axis(self.z, "z", "m"))
        object.__setattr__(self, "alpha", _axis(self.alpha, "alpha", "rad"))
        object.__setattr__(self, "beta", _axis(self.beta, "beta", "rad"))
        if (self.z <= 0.0).any():
            raise InputError(f"heights z must be positive (m), got {self.z}", name="z")
        for name in ("alpha", "beta"):
            a = getattr(self, name)
            if (np.abs(a) >= 0.5 * math.pi).any():
                raise InputError(f"{name} must lie within +-pi/2 rad, got {a}", name=name)
        try:
            w = np.array(self.waypoints, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"waypoints must be an (M, 3) array of tool points (m), got {self.waypoints!r:.80}",
                             name="waypoints") from exc
        if w.ndim != 2 or w.shape[1] != 3 or w.shape[0] < 2 or not np.isfinite(w).all():
            raise InputError(
                f"waypoints must be an (M, 3) array of finite tool points (m), M >= 2, got shape {w.shape}",
                name="waypoints",
                shape=w.shape,
            )
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        if self.drives is not None:
            object.__setattr__(self, "drives", check_drives(self.drives))
        object.__setattr__(self, "plan_grid", _count("plan_grid", self.plan_grid, 10))
        object.__setattr__(self, "clearance_samples", _count("clearance_samples", self.clearance_samples, 2))
        for name, lo, hi in (("min_clearance", -math.inf, math.inf), ("min_coverage", 0.0, 1.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and lo <= v <= hi):
                raise InputError(f"{name} must be a finite number in [{lo}, {hi}], got {v!r}", name=name)
            object.__setattr__(self, name, float(v))

    @classmethod
    def paper(
        cls,
        heights: int = 7,
        angles: int = 9,
        path_samples: int = 61,
        plan_grid: int = 200,
        clearance_samples: int = 21,
        **kwargs: Any,
    ) -> Task:
        """The paper's task: z in 0.10-0.22 m, alpha and beta within +-20 deg, the eq. 48 helix.

        Args:
            heights: Grid heights over 0.10-0.22 m (7: every 0.02 m).
            angles: Grid angles over -20..20 deg, for alpha and for beta (9: every 5 deg).
            path_samples: Tool points of the helix over its 0.6 s (61: every 0.01 s).
            plan_grid: Grid of the time-optimal plan (200: within 0.05 % of the duration on
                1000 points for the paper's design).
            clearance_samples: Poses of the clearance check along the path.
            **kwargs: ``drives``, ``min_clearance`` (2 mm here: a margin for the poses between
                the clearance samples), ``min_coverage`` (1.0 here: a design must cover the whole
                task grid, as the paper's does), ``name``.
        """
        heights = _count("heights", heights, 1)
        angles = _count("angles", angles, 1)
        path_samples = _count("path_samples", path_samples, 2)
        half = math.radians(PAPER_HALF_ANGLE_DEG)
        ang = np.linspace(-half, half, angles) if angles > 1 else np.zeros(1)
        # eq. 48's tool points over its 0.6 s: x' = 0.015 cos(pi t), y' = 0.015 sin(pi t), z' = 0.15 + 0.03 pi t
        t = np.linspace(0.0, HELIX_DURATION, path_samples)
        tool = np.stack([0.015 * np.cos(np.pi * t), 0.015 * np.sin(np.pi * t), 0.15 + 0.03 * np.pi * t], axis=-1)
        kwargs.setdefault("name", "paper")
        kwargs.setdefault("min_coverage", 1.0)
        kwargs.setdefault("min_clearance", PAPER_MIN_CLEARANCE)
        return cls(
            z=np.linspace(*PAPER_HEIGHTS, heights) if heights > 1 else np.array([np.mean(PAPER_HEIGHTS)]),
            alpha=ang,
            beta=ang,
            waypoints=tool,
            plan_grid=plan_grid,
            clearance_samples=clearance_samples,
            **kwargs,
        )

    def grid(self) -> Array:
        """(N, 3) the task workspace as eta = (z, alpha, beta), z slowest, N = nz na nb."""
        Z, A, B = np.meshgrid(self.z, self.alpha, self.beta, indexing="ij")
        out = np.stack([Z.ravel(), A.ravel(), B.ravel()], axis=-1)
        out.setflags(write=False)
        return out

    def __repr__(self) -> str:
        return (
            f"Task({self.name!r}: {self.grid().shape[0]} poses (z {self.z.min():.3g}-{self.z.max():.3g} m, "
            f"{self.alpha.size} x {self.beta.size} angles), path of {self.waypoints.shape[0]} tool points)"
        )

    def to_dict(self) -> dict[str, Any]:
        """The task as plain data (lists of floats)."""
        return {
            "name": self.name,
            "z": self.z.tolist(),
            "alpha": self.alpha.tolist(),
            "beta": self.beta.tolist(),
            "waypoints": self.waypoints.tolist(),
            "drives": None if self.drives is None else [d.to_dict() for d in self.drives],
            "plan_grid": self.plan_grid,
            "clearance_samples": self.clearance_samples,
            "min_clearance": self.min_clearance,
            "min_coverage": self.min_coverage,
        }

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`to_dict` (a store records it and refuses another task's resume)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()
