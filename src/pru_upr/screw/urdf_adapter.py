"""Read a serial robot from a URDF into screw coordinates (:class:`~pru_upr.screw.chain.SerialChain`).

The URDF is parsed with yourdfpy (no meshes are loaded, no scene graph is built, and Pinocchio is
never imported). At the home configuration q = 0 every joint's motion is the identity, so the
pose of each link follows from the joint origins alone; a joint whose child frame has rotation R
and origin p, with unit axis ``a`` in that frame, has the home screw

- revolute / continuous: ``(R a; p x R a)``;
- prismatic: ``(0; R a)``.

Each moving joint moves one rigid body: its child link together with every link welded to it by
fixed joints (an end-effector flange, a tool, a payload). Their inertias are merged into one
(mass, centroid in the child link's frame, inertia about that centroid in the child link's axes),
with the parallel-axis theorem; this is what Pinocchio does when it builds a model from a URDF.
Links welded to the root belong to the fixed base and are dropped.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pru_upr.errors import DescriptionError
from pru_upr.screw.chain import SerialChain

if TYPE_CHECKING:
    from yourdfpy import Joint, Link
    from yourdfpy import Robot as UrdfRobot

Array = NDArray[np.float64]

#: URDF joint types that move one freedom, and those this adapter refuses.
MOVING_TYPES: tuple[str, ...] = ("revolute", "continuous", "prismatic")
_UNSUPPORTED_TYPES: tuple[str, ...] = ("floating", "planar")


def _load(source: str | Path, path: str | None) -> UrdfRobot:
    try:
        import yourdfpy
    except ImportError as exc:  # pragma: no cover - yourdfpy is a dependency
        raise DescriptionError("reading a URDF needs yourdfpy (pip install yourdfpy)", path=path) from exc
    kwargs = {
        "build_scene_graph": False,
        "build_collision_scene_graph": False,
        "load_meshes": False,
        "load_collision_meshes": False,
    }
    try:
        if isinstance(source, Path) or (isinstance(source, str) and not source.lstrip().startswith("<")):
            p = Path(source)
            if not p.is_file():
                raise DescriptionError(f"URDF file {p} does not exist", path=str(p))
            return yourdfpy.URDF.load(str(p), **kwargs).robot
        return yourdfpy.URDF.load(io.BytesIO(source.encode("utf-8")), **kwargs).robot
    except DescriptionError:
        raise
    except Exception as exc:  # yourdfpy/lxml raise many types on malformed XML
        raise DescriptionError(f"cannot parse URDF {path or '<string>'}: {exc}", path=path) from exc


def _inertial(link: Link) -> tuple[float, Array, Array]:
    """Mass, centroid (link frame) and inertia about the centroid (link axes) of a URDF link."""
    inertial = getattr(link, "inertial", None)
    if inertial is None or inertial.mass is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    T = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
    I_frame = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, dtype=float)
    R = T[:3, :3]
    return float(inertial.mass), T[:3, 3].copy(), R @ I_frame @ R.T


def _merge(parts: Iterable[tuple[float, Array, Array]]) -> tuple[float, Array, Array]:
    """Combine (mass, centroid, inertia about centroid), all in one frame (parallel-axis theorem)."""
    parts = list(parts)
    m = sum(p[0] for p in parts)
    if m <= 0.0:
        return 0.0, np.zeros(3), sum((p[2] for p in parts), np.zeros((3, 3)))
    c = sum((p[0] * p[1] for p in parts), np.zeros(3)) / m
    inertia = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        d = ci - c
        inertia += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def serial_chain_from_urdf(source: str | Path, tip: str | None = None) -> SerialChain:
    """Home joint screws, home body poses and body inertias of a serial robot described by a URDF.

    Args:
        source: Path of a URDF file, or the URDF XML text itself.
        tip: Name of the last link of the chain. By default the moving joints must all lie on one
            path from the root, which then ends at the deepest of them.

    Returns:
        The chain, base frame = the URDF root link's frame; joints ordered from base to tip.

    Raises:
        DescriptionError: The file is missing or malformed, a joint type is not supported, the
            moving joints do not form one serial chain, or ``tip`` is not a link.
    """
    path = str(source) if isinstance(source, Path) or not str(source).lstrip().startswith("<") else None
    robot = _load(source, path)
    links = {lk.name: lk for lk in robot.links}
    joints = list(robot.joints)
    child_joint = {j.child: j for j in joints}
    children: dict[str, list[Joint]] = {}
    for j in joints:
        if j.type in _UNSUPPORTED_TYPES:
            raise DescriptionError(
                f"joint {j.name!r} is {j.type}; only revolute, continuous, prismatic and fixed joints are supported",
                path=path,
                element=j.name,
            )
        if getattr(j, "mimic", None) is not None:
            raise DescriptionError(f"joint {j.name!r} mimics another joint; not supported", path=path, element=j.name)
        children.setdefault(j.parent, []).append(j)
    roots = [name for name in links if name not in child_joint]
    if len(roots) != 1:
        raise DescriptionError(f"a URDF tree has one root link; found {roots}", path=path, available=tuple(roots))
    root = roots[0]

    def chain_to(link: str) -> list[Joint]:
        out: list[Joint] = []
        while link in child_joint:
            j = child_joint[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    moving = [j for j in joints if j.type in MOVING_TYPES]
    if tip is None:
        if not moving:
            raise DescriptionError("the URDF has no moving joint", path=path)
        deepest = max(moving, key=lambda j: len(chain_to(j.child)))
        path_joints = chain_to(deepest.child)
        stray = [j.name for j in moving if j not in path_joints]
        if stray:
            raise DescriptionError(
                f"the moving joints do not form one serial chain ({stray} are off the path to "
                f"{deepest.child!r}); pass tip= to choose a branch",
                path=path,
                element="tip",
                available=tuple(links),
            )
    else:
        if tip not in links:
            raise DescriptionError(
                f"tip link {tip!r} is not in the URDF", path=path, element=tip, available=tuple(links)
            )
        path_joints = chain_to(tip)
    chain_moving = [j for j in path_joints if j.type in MOVING_TYPES]
    # a moving joint off the path that hangs from a chain body would move mass the chain ignores
    chain_ids = {id(j) for j in chain_moving}
    for j in moving:
        if id(j) not in chain_ids and any(id(a) in chain_ids for a in chain_to(j.parent)):
            raise DescriptionError(
                f"moving joint {j.name!r} hangs from the chain but is not on the path to its tip; "
                "the robot is not serial (or choose a deeper tip)",
                path=path,
                element=j.name,
            )

    # home poses of every link (q = 0): compose the joint origins from the root
    home: dict[str, Array] = {root: np.eye(4)}
    stack = [root]
    while stack:
        parent = stack.pop()
        for j in children.get(parent, []):
            origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
            home[j.child] = home[parent] @ origin
            stack.append(j.child)

    def welded(link: str) -> list[str]:
        """The link and every link attached to it through fixed joints only."""
        out, todo = [], [link]
        while todo:
            lk = todo.pop()
            out.append(lk)
            todo.extend(j.child for j in children.get(lk, []) if j.type == "fixed")
        return out

    names, screws, poses, masses, coms, inertias, bodies = [], [], [], [], [], [], []
    for j in chain_moving:
        M = home[j.child]
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
        norm = np.linalg.norm(axis)
        if not norm > 0.0:
            raise DescriptionError(f"joint {j.name!r} has a zero axis", path=path, element=j.name)
        s = M[:3, :3] @ (axis / norm)
        if j.type == "prismatic":
            screw = np.concatenate([np.zeros(3), s])
        else:
            screw = np.concatenate([s, np.cross(M[:3, 3], s)])
        Minv_R, Minv_p = M[:3, :3].T, -M[:3, :3].T @ M[:3, 3]
        parts = []
        for lk in welded(j.child):
            m, c, inertia = _inertial(links[lk])
            T = home[lk]
            R = Minv_R @ T[:3, :3]  # link axes in the body frame
            parts.append((m, R @ c + Minv_R @ T[:3, 3] + Minv_p, R @ inertia @ R.T))
        m, c, inertia = _merge(parts)
        names.append(j.name)
        screws.append(screw)
        poses.append(M)
        masses.append(m)
        coms.append(c)
        inertias.append(inertia)
        bodies.append(j.child)
    return SerialChain(
        joint_names=tuple(names),
        home_screws=np.array(screws),
        home_poses=np.array(poses),
        masses=np.array(masses),
        coms=np.array(coms),
        inertias=np.array(inertias),
        body_names=tuple(bodies),
    )
