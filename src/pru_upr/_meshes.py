"""Canonical meshes of the 2PRU-UPR robot, generated with trimesh.

Each mesh is drawn in the frame of the body that carries it (see :mod:`pru_upr.description`).
Lengths that follow the parameter set (a link's length, the platform's reach, the tool's
height) are unit lengths here; the URDF stretches them with the ``scale`` attribute of its
``<mesh>`` elements, so one set of files serves every parameter set and a user's URDF
references the packaged files. Cross sections are in metres, sized for the paper's robot;
the URDF scales them too, by the ratio of the mean link length to the paper's 0.259 m.

The files are binary STL with a zero header, so regenerating them gives the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

#: Segments around the circumference of round meshes (kept modest: the files stay small).
SECTIONS = 24


def _translated(mesh: trimesh.Trimesh, offset: tuple[float, float, float]) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.apply_translation(offset)
    return mesh


def _bar(radius: float, z0: float, z1: float) -> trimesh.Trimesh:
    """Solid cylinder of ``radius`` (m) along z from ``z0`` to ``z1``."""
    mesh = trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=SECTIONS)
    return _translated(mesh, (0.0, 0.0, 0.5 * (z0 + z1)))


def _prism(polygon: list[tuple[float, float]], z0: float, z1: float) -> trimesh.Trimesh:
    """Right prism over a convex, counter-clockwise polygon in the xy-plane, from z0 to z1."""
    n = len(polygon)
    xy = np.asarray(polygon, dtype=np.float64)
    vertices = np.vstack([np.column_stack([xy, np.full(n, z0)]), np.column_stack([xy, np.full(n, z1)])])
    faces: list[tuple[int, int, int]] = []
    for i in range(1, n - 1):
        faces.append((0, i + 1, i))  # bottom, facing -z
        faces.append((n, n + i, n + i + 1))  # top, facing +z
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, j, n + j))
        faces.append((i, n + j, n + i))
    mesh = trimesh.Trimesh(vertices=vertices, faces=np.asarray(faces), process=True)
    mesh.fix_normals()
    return mesh


def build_meshes() -> dict[str, trimesh.Trimesh]:
    """All canonical meshes, by file stem.

    Returns:
        Mapping from mesh name (the file is ``<name>.stl``) to its mesh, in the carrying
        body's frame:

        - ``base_plate``, ``rail``: unit cubes centred at the origin (scaled to size).
        - ``slider``: a 60 x 50 x 30 mm block below the slider frame origin B_i.
        - ``link``: a bar of radius 8 mm along z from 0 to 1 (scaled by l_i).
        - ``cross``: a U-joint cross, two 30 mm pins along x and y.
        - ``cylinder_3``: a tube (radii 12 and 20 mm) along z from 0 to 1 (scaled).
        - ``piston_3``: a rod of radius 10 mm along z from -1 to 0 (scaled): it reaches back
          from A3 into the tube.
        - ``platform``: half of the platform plate, over the unit anchors (0, 1) and (1, 0)
          in the u-v plane, 12 mm thick; the URDF places it twice (the second turned by pi
          about u) and scales it by (a3, a1) and (a3, a2).
        - ``tool``: a spindle cone along z from its base at -1 to its tip at 0 (scaled by H).
    """
    unit_box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    slider = _translated(trimesh.creation.box(extents=(0.06, 0.05, 0.03)), (0.0, 0.0, -0.02))
    pin_x = _bar(0.005, -0.015, 0.015)
    pin_x.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (0.0, 1.0, 0.0)))
    pin_y = _bar(0.005, -0.015, 0.015)
    pin_y.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1.0, 0.0, 0.0)))
    cross = trimesh.util.concatenate([pin_x, pin_y])
    tube = _translated(trimesh.creation.annulus(r_min=0.012, r_max=0.02, height=1.0, sections=SECTIONS),
                       (0.0, 0.0, 0.5))
    plate = _prism([(-0.15, 0.0), (1.15, 0.0), (1.15, 0.15), (0.15, 1.15), (-0.15, 1.15)], -0.006, 0.006)
    tool = _translated(trimesh.creation.cone(radius=0.008, height=1.0, sections=SECTIONS), (0.0, 0.0, -1.0))
    return {
        "base_plate": unit_box,
        "rail": unit_box.copy(),
        "slider": slider,
        "link": _bar(0.008, 0.0, 1.0),
        "cross": cross,
        "cylinder_3": tube,
        "piston_3": _bar(0.01, -1.0, 0.0),
        "platform": plate,
        "tool": tool,
    }


#: Names of the mesh files (without ``.stl``), in a fixed order.
MESH_NAMES: tuple[str, ...] = (
    "base_plate",
    "rail",
    "slider",
    "link",
    "cross",
    "cylinder_3",
    "piston_3",
    "platform",
    "tool",
)


def mesh_bytes() -> dict[str, bytes]:
    """The binary STL bytes of every mesh, by name (deterministic)."""
    meshes = build_meshes()
    out: dict[str, bytes] = {}
    for name in MESH_NAMES:
        data = meshes[name].export(file_type="stl")
        out[name] = data if isinstance(data, bytes) else str(data).encode()
    return out


def write_meshes(directory: str | Path) -> list[Path]:
    """Write every mesh as ``directory/<name>.stl``; returns the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, data in mesh_bytes().items():
        path = directory / f"{name}.stl"
        path.write_bytes(data)
        paths.append(path)
    return paths
