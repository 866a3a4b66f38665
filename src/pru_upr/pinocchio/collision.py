"""Self-collision checks of the 2PRU-UPR with Coal, through Pinocchio's ``GeometryModel``.

The collision geometry is the URDF's (one ``<collision>`` mesh per body part, loaded by
:func:`pru_upr.pinocchio.loader.load_pinocchio`). Meshes that are convex are replaced by their convex
representation, so Coal returns signed distances (negative = penetration depth) by GJK/EPA;
the others (the U-joint crosses, the hollow tube of limb 3) stay triangle meshes, whose
distance is between surfaces.

Which pairs are checked. Every pair of geometries on two different bodies, except:

- geometries on the same body (the base's plate, rails and post; the platform's two halves and
  the tool);
- bodies joined by a joint (each slider on its rail, link on slider, cross on link, cross_3 on
  the base, the tube on cross_3, the piston in its tube, the platform on the piston). The welds
  make ``end_i`` part of the platform, so each cross ``cross_i`` is joined to the platform too;
- the geometries that meet at a U-joint centre by design (:data:`DESIGNED_CONTACTS`): the end of
  link i runs into the anchor A_i on its half of the platform plate, and the foot of the
  limb-3 tube sits at B3 on top of its post. Their distance is zero at every pose, so checking
  them would only report the joint itself.

Names are those of the URDF's ``<collision name=...>`` elements (``link_1``, ``post_3``,
``platform_a1_side``, ...).
"""

from __future__ import annotations

import itertools
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import cast

import coal
import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import ArrayLike, NDArray

from pru_upr import description, topology
from pru_upr import kinematics as kin
from pru_upr.errors import DescriptionError, InputError
from pru_upr.pinocchio.model import ClosedLoopModel
from pru_upr.summary import summary_repr
from pru_upr.trajectory import Trajectory

#: Pairs that touch by design (:data:`pru_upr.topology.DESIGNED_CONTACTS`).
DESIGNED_CONTACTS = topology.DESIGNED_CONTACTS

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]



@dataclass(frozen=True)
class Clearance:
    """Smallest distance between checked pairs, per sample.

    Attributes:
        distance: (N,) smallest signed distance over the pairs (m); negative = penetration.
        pair: (N,) index into :attr:`pair_names` of the closest pair.
        pair_names: Names of every checked pair.
        t: (N,) sample times when a trajectory was given, else sample indices.
    """

    __repr__ = summary_repr

    distance: Array
    pair: NDArray[np.intp]
    pair_names: tuple[tuple[str, str], ...]
    t: Array

    @property
    def minimum(self) -> float:
        """The smallest distance over all samples (m)."""
        return float(np.min(self.distance))

    @property
    def argmin(self) -> int:
        """Index of the sample with the smallest distance."""
        return int(np.argmin(self.distance))

    @property
    def closest_pair(self) -> tuple[str, str]:
        """The pair at the smallest distance."""
        return self.pair_names[int(self.pair[self.argmin])]

    @property
    def collision_free(self) -> bool:
        """True when every sample keeps a positive distance."""
        return bool(np.all(self.distance > 0.0))

    def __str__(self) -> str:
        a, b = self.closest_pair
        return (
            f"minimum distance {self.minimum * 1e3:.3f} mm between {a} and {b} at sample {self.argmin} "
            f"(t = {self.t[self.argmin]:.6g}); {len(self.pair_names)} pairs checked"
        )


def _collision_names(urdf: str) -> dict[str, list[str]]:
    """Names of each link's ``<collision>`` elements, in file order (Pinocchio's ``<link>_<k>``)."""
    root = ET.fromstring(urdf)
    out: dict[str, list[str]] = {}
    for link in root.findall("link"):
        name = link.get("name", "")
        out[name] = [c.get("name") or f"{name}_{k}" for k, c in enumerate(link.findall("collision"))]
    return out


class SelfCollision:
    """Self-collision distances of the robot's collision geometry.

    Args:
        model: The closed-loop model (its collision geometry and tree); a paper-set model by
            default. Its geometry is copied, not changed.
        convex: Replace convex meshes by their convex representation (signed distances).
        geometry_model: Collision geometry to use instead of the model's (built on the same
            tree, from a URDF with the same links and ``<collision>`` elements).

    Attributes:
        names: Name of each geometry (URDF collision names).
        pair_names: The checked pairs.
        excluded: The pairs not checked, as (name, name, reason).
    """

    def __init__(
        self,
        model: ClosedLoopModel | None = None,
        *,
        convex: bool = True,
        geometry_model: pin.GeometryModel | None = None,
    ) -> None:
        self.model = model if model is not None else ClosedLoopModel()
        pmodel = self.model.model
        source = self.model.collision_model if geometry_model is None else geometry_model
        self.geometry = source.copy()
        self.names = self._names()
        if convex:
            self._convexify()
        parents = list(pmodel.parents)
        # welded bodies are one rigid body: map each weld's joint1 onto its joint2
        same = {cm.joint1_id: cm.joint2_id for cm in self.model.constraint_models}

        def body(j: int) -> int:
            return same.get(j, j)

        edges = {frozenset({body(parents[j]), body(j)}) for j in range(1, pmodel.njoints)}

        def joined(a: int, b: int) -> bool:
            return frozenset({body(a), body(b)}) in edges

        objs = self.geometry.geometryObjects
        pairs: list[tuple[int, int]] = []
        excluded: list[tuple[str, str, str]] = []
        for i, j in itertools.combinations(range(len(objs)), 2):
            a, b = objs[i].parentJoint, objs[j].parentJoint
            ni, nj = self.names[i], self.names[j]
            if body(a) == body(b):
                excluded.append((ni, nj, "same rigid body"))
            elif joined(a, b):
                excluded.append((ni, nj, "bodies joined by a joint"))
            elif frozenset({ni, nj}) in DESIGNED_CONTACTS:
                excluded.append((ni, nj, DESIGNED_CONTACTS[frozenset({ni, nj})]))
            else:
                pairs.append((i, j))
        for i, j in pairs:
            self.geometry.addCollisionPair(pin.CollisionPair(i, j))
        self.pair_names = tuple((self.names[i], self.names[j]) for i, j in pairs)
        self.excluded = tuple(excluded)
        self._data = pmodel.createData()
        self._gdata = pin.GeometryData(self.geometry)
        logger.debug("%d collision pairs, %d excluded", len(pairs), len(excluded))

    def __repr__(self) -> str:
        return f"SelfCollision({len(self.pair_names)} pairs, {len(self.excluded)} excluded)"

    def _names(self) -> list[str]:
        by_link = _collision_names(description.urdf_text(self.model.params))
        pmodel = self.model.model
        counters: dict[str, int] = {}
        out = []
        for g in self.geometry.geometryObjects:
            link = pmodel.frames[g.parentFrame].name
            k = counters.get(link, 0)
            counters[link] = k + 1
            names = by_link.get(link, [])
            if k >= len(names) or g.name != f"{link}_{k}":
                raise DescriptionError(
                    f"collision geometry {g.name!r} does not match the URDF's <collision> elements of link "
                    f"{link!r} ({names})",
                    element=g.name,
                    available=tuple(names),
                )
            out.append(names[k])
        return out

    def _convexify(self) -> None:
        for g in self.geometry.geometryObjects:
            if not isinstance(g.geometry, coal.BVHModelBase):
                continue
            try:
                # force="mesh" returns a Trimesh; trimesh.load is annotated as returning any Geometry
                mesh = cast(trimesh.Trimesh, trimesh.load(g.meshPath, force="mesh"))
            except (OSError, ValueError) as exc:  # pragma: no cover - the loader resolved the path
                raise DescriptionError(f"cannot read collision mesh {g.meshPath}: {exc}", element=g.name) from exc
            if not mesh.is_convex:
                continue
            g.geometry.buildConvexRepresentation(False)
            g.geometry = g.geometry.convex

    # Queries -----------------------------------------------------------------------------------
    def tree_distances(self, q_tree: ArrayLike) -> Array:
        """Signed distance of every checked pair (N, P) at tree configurations (m).

        Args:
            q_tree: (nq,) or (N, nq) tree configurations (closed or not).
        """
        q, single = kin.as_batch(q_tree, "q_tree", width=self.model.model.nq)
        out = np.empty((q.shape[0], len(self.pair_names)))
        m, d, gm, gd = self.model.model, self._data, self.geometry, self._gdata
        for k in range(q.shape[0]):
            pin.computeDistances(m, d, gm, gd, q[k])
            out[k] = [r.min_distance for r in gd.distanceResults]
        out.setflags(write=False)
        return out[0] if single else out

    def distances(self, eta: ArrayLike) -> Array:
        """Signed distance of every checked pair (N, P) at platform poses (m).

        Raises:
            InputError: Bad shape.
            WorkspaceError: A pose is out of reach.
        """
        e, single = kin.as_batch(eta, "eta")
        d = self.tree_distances(self.model.tree_configuration(e))
        return d[0] if single else d

    def min_distance(self, trajectory: Trajectory | ArrayLike) -> Clearance:
        """Smallest distance and closest pair at each sample of a trajectory or pose batch.

        Args:
            trajectory: A :class:`~pru_upr.trajectory.Trajectory`, or poses (N, 3).
        """
        if isinstance(trajectory, Trajectory):
            eta, t = np.asarray(trajectory.eta), np.asarray(trajectory.t, dtype=np.float64)
        else:
            eta, _ = kin.as_batch(trajectory, "eta")
            t = np.arange(eta.shape[0], dtype=np.float64)
        if not self.pair_names:
            raise InputError("no collision pair to check", name="pairs")
        D = np.atleast_2d(self.distances(eta))
        pair = np.argmin(D, axis=1)
        dist = D[np.arange(D.shape[0]), pair]
        for a in (dist, pair, t):
            a.setflags(write=False)
        return Clearance(dist, pair, self.pair_names, t)

    def in_collision(self, eta: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether any checked pair is closer than ``margin`` at each pose, (N,) or ().

        Args:
            eta: (3,) or (N, 3) poses.
            margin: Distance (m) below which a pair counts as colliding; 0 = touching or
                penetrating.
        """
        e, single = kin.as_batch(eta, "eta")
        margin = _margin(margin)
        flags = np.min(np.atleast_2d(self.distances(e)), axis=1) <= margin
        return flags[0] if single else flags

    def colliding_pairs(self, eta: ArrayLike, margin: float = 0.0) -> list[tuple[str, str, float]]:
        """The pairs closer than ``margin`` at one pose, as (name, name, distance), closest first."""
        e, single = kin.as_batch(eta, "eta")
        margin = _margin(margin)
        if not single:
            raise InputError("colliding_pairs takes one pose of shape (3,)", name="eta", shape=e.shape)
        d = self.distances(e[0])
        hits = [(self.pair_names[k][0], self.pair_names[k][1], float(d[k])) for k in np.argsort(d) if d[k] <= margin]
        return hits

    def distance_between(self, a: str, b: str, eta: ArrayLike) -> Array:
        """Signed distance (m) between two named geometries at poses, whether checked or not.

        Args:
            a: Name of a geometry (see :attr:`names`).
            b: Name of another geometry.
            eta: (3,) or (N, 3) poses.

        Returns:
            (N,) or () distances.

        Raises:
            InputError: Unknown name or bad shape.
        """
        for name in (a, b):
            if name not in self.names:
                raise InputError(f"no collision geometry {name!r}; geometries: {', '.join(self.names)}", name=name)
        i, j = self.names.index(a), self.names.index(b)
        e, single = kin.as_batch(eta, "eta")
        q = self.model.tree_configuration(e)
        m, d, gm, gd = self.model.model, self._data, self.geometry, self._gdata
        gi, gj = gm.geometryObjects[i].geometry, gm.geometryObjects[j].geometry
        out = np.empty(e.shape[0])
        for k in range(e.shape[0]):
            pin.updateGeometryPlacements(m, d, gm, gd, q[k])
            ti = coal.Transform3s(gd.oMg[i].rotation, gd.oMg[i].translation)
            tj = coal.Transform3s(gd.oMg[j].rotation, gd.oMg[j].translation)
            out[k] = coal.distance(gi, ti, gj, tj, coal.DistanceRequest(), coal.DistanceResult())
        out.setflags(write=False)
        return out[0] if single else out


def _margin(margin: float) -> float:
    """A finite distance (m), or InputError."""
    try:
        m = float(margin)
    except (TypeError, ValueError) as exc:
        raise InputError(f"margin must be a distance in m, got {margin!r}", name="margin") from exc
    if not np.isfinite(m):
        raise InputError(f"margin must be finite, got {m}", name="margin")
    return m
