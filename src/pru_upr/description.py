"""The robot description: URDF tree and loop-closure sidecar, generated from a parameter set.

The 2PRU-UPR is a closed-chain mechanism. It is described as a kinematic tree of 12 joints
(limbs 1 and 2 end in the massless bodies ``end_1`` and ``end_2``; limb 3 carries the platform)
and two 6D welds that close limbs 1 and 2 onto the platform frames ``platform_a1`` and
``platform_a2``. The welds live in a YAML sidecar in the format of Gepetto's
example-parallel-robots (keys ``closed_loop``, ``type``, ``name_mot``).

Joint value conventions (c = cos, s = sin; eta = (z, alpha, beta)), every frame as in the
project's conventions:

- ``slider_1_joint`` (P, +y): q1, the slider frame at B1 = (0, q1, 0) with the fixed axes.
- ``link_1_joint`` (R, x): theta1 = atan2(-dy, dz), (0, dy, dz) = (A1 - B1) / l1.
- ``u_1a_joint`` (R, x, at (0, 0, l1) on the link): -alpha - theta1.
- ``u_1b_joint`` (R, y): beta. ``end_1`` then has the platform axes, at A1.
- ``slider_2_joint`` (P, +y of a frame turned by pi about z): q2, so B2 = (0, -q2, 0).
- ``link_2_joint`` (R, x of slider_2 = -x): theta2 = atan2(y_A2 + q2, z_A2).
- ``u_2a_joint`` (R, x): alpha - theta2; ``u_2b_joint`` (R, y): -beta. ``end_2`` has the
  platform axes turned by pi about w, at A2.
- ``u_3a_joint`` (R, x, at B3 = (b3, 0, 0)): -alpha.
- ``u_3b_joint`` (R, y): psi3 = atan2(a3 c(beta) - b3, z / c(alpha) - a3 s(beta)).
- ``piston_3_joint`` (P, z): q3 = |A3 - B3| (eq. 8).
- ``platform_joint`` (R, y): beta - psi3. ``platform_hinge`` sits at A3 with the platform axes;
  ``platform`` (fixed to it) at o; ``platform_a1``, ``platform_a2`` and ``tool`` (at
  o' = p + H w) are fixed frames on the platform.

Each body's ``<inertial>`` is the parameter set's mass, centroid and principal moments in that
body's frame; massless bodies (U-joint crosses, ``end_i``, ``platform_hinge``, and ``piston_3``
in the paper set) get no ``<inertial>``.

The visual and collision meshes are the packaged canonical meshes of :mod:`pru_upr._meshes`,
stretched to the parameter set with ``<mesh scale>``, so a URDF written for any parameter set
loads with :func:`package_dirs` and needs no files of its own.

Run ``python -m pru_upr.description --write --top-level .`` from a source checkout to regenerate
the packaged files (under ``src/pru_upr/``) and their top-level copies (``urdf/``, ``meshes/``).
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pru_upr.build import piston_axis, slider_axis
from pru_upr.errors import DescriptionError, ParameterError
from pru_upr.parameters import Parameters
from pru_upr.topology import ACTUATED_JOINT_NAMES, LINK_NAMES
from pru_upr.topology import WELDS as CLOSURE_FRAME_PAIRS  # the loop closures, (limb frame, platform frame)

logger = logging.getLogger(__name__)

#: Name of the robot in the URDF, and stem of the packaged files.
ROBOT_NAME = "pru_upr"

#: Passive revolute joints without an explicit limit in the parameter set get (-pi, pi).
DEFAULT_PASSIVE_LIMIT: tuple[float, float] = (-math.pi, math.pi)

#: Effort (N) and velocity (m/s) limits written on the actuated joints (not used by the models).
ACTUATOR_EFFORT = 10000.0
ACTUATOR_VELOCITY = 10.0
#: Velocity limit (rad/s) written on passive joints; their effort limit is 0 (unactuated).
PASSIVE_VELOCITY = 100.0

#: Link length (m) of the paper's robot: cross sections of the meshes scale with l / this.
_PAPER_LINK_LENGTH = 0.259

_PI = math.pi

#: Colours (RGBA) of the visuals, by material name.
COLOURS: dict[str, tuple[float, float, float, float]] = {
    "grey": (0.6, 0.6, 0.62, 1.0),
    "dark_grey": (0.25, 0.25, 0.28, 1.0),
    "blue": (0.15, 0.35, 0.8, 1.0),
    "green": (0.2, 0.65, 0.3, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
    "purple": (0.5, 0.3, 0.7, 1.0),
    "silver": (0.82, 0.82, 0.86, 1.0),
    "orange": (1.0, 0.5, 0.0, 1.0),
    "red": (0.85, 0.1, 0.1, 1.0),
}

_Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class _Visual:
    mesh: str
    material: str
    xyz: _Vec3 = (0.0, 0.0, 0.0)
    rpy: _Vec3 = (0.0, 0.0, 0.0)
    scale: _Vec3 = (1.0, 1.0, 1.0)
    name: str = ""


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str  # "revolute", "prismatic" or "fixed"
    parent: str
    child: str
    xyz: _Vec3 = (0.0, 0.0, 0.0)
    rpy: _Vec3 = (0.0, 0.0, 0.0)
    axis: _Vec3 | None = None
    limit: tuple[float, float] | None = None
    effort: float = 0.0
    velocity: float = PASSIVE_VELOCITY


def _f(x: float) -> str:
    """Shortest round-trip text of a float (deterministic; -0.0 written as 0.0)."""
    x = float(x)
    if x == 0.0:
        x = 0.0
    return repr(x)


def _v(values: tuple[float, ...]) -> str:
    return " ".join(_f(x) for x in values)


def _comment_safe(text: str) -> str:
    """``text`` with no ``--`` (forbidden inside an XML comment)."""
    while "--" in text:
        text = text.replace("--", "-")
    return text


def _check_params(params: Parameters) -> Parameters:
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"expected a pru_upr.Parameters, got {type(params).__name__}; use Parameters.paper() "
            "or Parameters.from_toml(path)",
            field="params",
        )
    return params


def _joints(params: Parameters) -> list[_Joint]:
    g = params.geometry
    lo, hi = params.limits.actuator_lower, params.limits.actuator_upper
    passive = params.limits.passive

    def rev(name: str, parent: str, child: str, axis: _Vec3, xyz: _Vec3 = (0.0, 0.0, 0.0)) -> _Joint:
        return _Joint(name, "revolute", parent, child, xyz=xyz, axis=axis,
                      limit=passive.get(name, DEFAULT_PASSIVE_LIMIT))

    x, y, z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    e = g.errors

    def add(a: _Vec3, b: tuple[float, ...]) -> _Vec3:
        return (a[0] + b[0], a[1] + b[1], a[2] + b[2])

    def neg(a: _Vec3) -> _Vec3:
        return (-a[0], -a[1], -a[2])

    def axis(v: object) -> _Vec3:
        a = [float(t) for t in v]  # type: ignore[attr-defined]
        return (a[0], a[1], a[2])

    # the joint origins and axes carry the build errors (pru_upr.build; docs/conventions.md)
    s1, s2, d3 = (axis(slider_axis(e.slider_1_axis)), axis(slider_axis(e.slider_2_axis)),
                  axis(piston_axis(e.piston_3_axis)))
    if g.is_ideal:
        s1 = s2 = y
        d3 = z
    return [
        _Joint("slider_1_joint", "prismatic", "base", "slider_1", xyz=add((0.0, 0.0, 0.0), e.slider_1), axis=s1,
               limit=(lo[0], hi[0]), effort=ACTUATOR_EFFORT, velocity=ACTUATOR_VELOCITY),
        rev("link_1_joint", "slider_1", "link_1", x, xyz=add((0.0, 0.0, 0.0), e.revolute_1)),
        rev("u_1a_joint", "link_1", "cross_1", x, xyz=add((0.0, 0.0, g.l1), e.ujoint_1)),
        rev("u_1b_joint", "cross_1", "end_1", y),
        _Joint("slider_2_joint", "prismatic", "base", "slider_2", xyz=add((0.0, 0.0, 0.0), e.slider_2),
               rpy=(0.0, 0.0, _PI), axis=s2, limit=(lo[1], hi[1]), effort=ACTUATOR_EFFORT,
               velocity=ACTUATOR_VELOCITY),
        rev("link_2_joint", "slider_2", "link_2", x, xyz=add((0.0, 0.0, 0.0), e.revolute_2)),
        rev("u_2a_joint", "link_2", "cross_2", x, xyz=add((0.0, 0.0, g.l2), e.ujoint_2)),
        rev("u_2b_joint", "cross_2", "end_2", y),
        rev("u_3a_joint", "base", "cross_3", x, xyz=add((g.b3, 0.0, 0.0), e.ujoint_3)),
        rev("u_3b_joint", "cross_3", "cylinder_3", y),
        _Joint("piston_3_joint", "prismatic", "cylinder_3", "piston_3", xyz=add((0.0, 0.0, 0.0), e.piston_3),
               axis=d3, limit=(lo[2], hi[2]), effort=ACTUATOR_EFFORT, velocity=ACTUATOR_VELOCITY),
        rev("platform_joint", "piston_3", "platform_hinge", y),
        _Joint("platform_fixed", "fixed", "platform_hinge", "platform", xyz=neg(add((g.a3, 0.0, 0.0), e.anchor_3))),
        _Joint("platform_a1_joint", "fixed", "platform", "platform_a1", xyz=add((0.0, g.a1, 0.0), e.anchor_1)),
        _Joint("platform_a2_joint", "fixed", "platform", "platform_a2", xyz=add((0.0, -g.a2, 0.0), e.anchor_2),
               rpy=(0.0, 0.0, _PI)),
        _Joint("tool_joint", "fixed", "platform", "tool", xyz=add((0.0, 0.0, g.H), e.tool)),
    ]


def _box(name: str, material: str, lo: _Vec3, hi: _Vec3, mesh: str) -> _Visual:
    """A unit-cube mesh stretched to the axis-aligned box [lo, hi]."""
    cx, cy, cz = (0.5 * (a + b) for a, b in zip(lo, hi, strict=True))
    sx, sy, sz = (b - a for a, b in zip(lo, hi, strict=True))
    return _Visual(mesh, material, xyz=(cx, cy, cz), scale=(sx, sy, sz), name=name)


def _visuals(params: Parameters) -> dict[str, list[_Visual]]:
    g = params.geometry
    lo, hi = params.limits.actuator_lower, params.limits.actuator_upper
    k = 0.5 * (g.l1 + g.l2) / _PAPER_LINK_LENGTH
    kk: _Vec3 = (k, k, k)
    base = [
        _box("base_plate", "grey", (-0.06 * k, -(hi[1] + 0.05 * k), -0.06 * k),
             (g.b3 + 0.06 * k, hi[0] + 0.05 * k, -0.05 * k), "base_plate"),
        _box("rail_1", "dark_grey", (-0.015 * k, max(lo[0] - 0.04 * k, 0.0), -0.05 * k),
             (0.015 * k, hi[0] + 0.04 * k, -0.035 * k), "rail"),
        _box("rail_2", "dark_grey", (-0.015 * k, -(hi[1] + 0.04 * k), -0.05 * k),
             (0.015 * k, -max(lo[1] - 0.04 * k, 0.0), -0.035 * k), "rail"),
        _box("post_3", "dark_grey", (g.b3 - 0.01 * k, -0.01 * k, -0.05 * k),
             (g.b3 + 0.01 * k, 0.01 * k, -0.005 * k), "rail"),
    ]
    stroke3 = 0.09 * k  # drawn length of the limb-3 tube and rod: clears the helix (q3 >= 0.112 m) by 7.9 mm
    out: dict[str, list[_Visual]] = {
        "base": base,
        "slider_1": [_Visual("slider", "blue", scale=kk, name="slider_1")],
        "link_1": [_Visual("link", "green", scale=(k, k, g.l1), name="link_1")],
        "cross_1": [_Visual("cross", "black", scale=kk, name="cross_1")],
        "slider_2": [_Visual("slider", "blue", scale=kk, name="slider_2")],
        "link_2": [_Visual("link", "green", scale=(k, k, g.l2), name="link_2")],
        "cross_2": [_Visual("cross", "black", scale=kk, name="cross_2")],
        "cross_3": [_Visual("cross", "black", scale=kk, name="cross_3")],
        "cylinder_3": [_Visual("cylinder_3", "purple", scale=(k, k, stroke3), name="cylinder_3")],
        "piston_3": [_Visual("piston_3", "silver", scale=(k, k, stroke3), name="piston_3")],
        "platform": [
            _Visual("platform", "orange", scale=(g.a3, g.a1, k), name="platform_a1_side"),
            _Visual("platform", "orange", rpy=(_PI, 0.0, 0.0), scale=(g.a3, g.a2, k), name="platform_a2_side"),
        ],
    }
    if g.H > 0.0:
        out["tool"] = [_Visual("tool", "red", scale=(k, k, g.H), name="tool")]
    return out


def mesh_uri(name: str) -> str:
    """The ``package://`` URI of a packaged mesh."""
    return f"package://{ROBOT_NAME}/meshes/{name}.stl"


#: Folder, beside the URDF, of the meshes a standalone description carries (``write_description(meshes=True)``).
STANDALONE_MESH_DIR = "meshes"


def urdf_text(params: Parameters, *, standalone: bool = False) -> str:
    """The URDF of the kinematic tree for a parameter set.

    Args:
        params: The parameter set (geometry, inertias, limits).
        standalone: Write mesh paths relative to the URDF (``meshes/NAME.stl``) instead of
            ``package://pru_upr/meshes/NAME.stl``: for a folder that carries its own meshes.

    Returns:
        The URDF as text, deterministic (floats written as their shortest round-trip repr),
        so the packaged file can be compared byte for byte with a fresh generation.

    Raises:
        ParameterError: ``params`` is not a :class:`~pru_upr.parameters.Parameters`.
    """
    params = _check_params(params)
    bodies = dict(params.bodies.items())
    visuals = _visuals(params)
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by pru_upr.description from the parameter set {_comment_safe(params.name)!r}; do not edit.",
        "     Regenerate with: python -m pru_upr.description (option write). SI units: m, kg, kg m^2, rad. -->",
        f'<robot name="{ROBOT_NAME}">',
    ]
    for link in LINK_NAMES:
        lines.append(f'  <link name="{link}">')
        body = bodies.get(link)
        if body is not None and not body.is_massless:
            ix, iy, iz = body.moments
            lines += [
                "    <inertial>",
                f'      <origin xyz="{_v(body.com)}" rpy="0.0 0.0 0.0"/>',
                f'      <mass value="{_f(body.mass)}"/>',
                f'      <inertia ixx="{_f(ix)}" ixy="0.0" ixz="0.0" iyy="{_f(iy)}" iyz="0.0" izz="{_f(iz)}"/>',
                "    </inertial>",
            ]
        for vis in visuals.get(link, []):
            origin = f'<origin xyz="{_v(vis.xyz)}" rpy="{_v(vis.rpy)}"/>'
            uri = f"{STANDALONE_MESH_DIR}/{vis.mesh}.stl" if standalone else mesh_uri(vis.mesh)
            mesh = f'<mesh filename="{uri}" scale="{_v(vis.scale)}"/>'
            lines += [
                f'    <visual name="{vis.name}">',
                f"      {origin}",
                f"      <geometry>{mesh}</geometry>",
                f'      <material name="{vis.material}"><color rgba="{_v(COLOURS[vis.material])}"/></material>',
                "    </visual>",
                f'    <collision name="{vis.name}">',
                f"      {origin}",
                f"      <geometry>{mesh}</geometry>",
                "    </collision>",
            ]
        lines.append("  </link>")
    for j in _joints(params):
        lines += [
            f'  <joint name="{j.name}" type="{j.kind}">',
            f'    <parent link="{j.parent}"/>',
            f'    <child link="{j.child}"/>',
            f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>',
        ]
        if j.axis is not None:
            lines.append(f'    <axis xyz="{_v(j.axis)}"/>')
        if j.limit is not None:
            lines.append(
                f'    <limit lower="{_f(j.limit[0])}" upper="{_f(j.limit[1])}" '
                f'effort="{_f(j.effort)}" velocity="{_f(j.velocity)}"/>'
            )
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def sidecar_text(params: Parameters) -> str:
    """The loop-closure sidecar (YAML) in the format of Gepetto's example-parallel-robots.

    Keys: ``closed_loop`` (pairs of frame names welded together), ``type`` (``6d`` or ``3d``
    per pair), ``name_mot`` (actuated joints), and the empty ``joint_name``/``joint_type``
    lists that Gepetto's loader also reads.

    Args:
        params: The parameter set (the closures do not depend on it; checked for type only).

    Returns:
        The YAML text.
    """
    _check_params(params)
    pairs = ", ".join(f"['{a}', '{b}']" for a, b in CLOSURE_FRAME_PAIRS)
    types = ", ".join("'6d'" for _ in CLOSURE_FRAME_PAIRS)
    mot = ", ".join(f"'{n}'" for n in ACTUATED_JOINT_NAMES)
    return (
        "# Loop closures of the 2PRU-UPR tree (format of Gepetto's example-parallel-robots).\n"
        "# Each pair of frames is welded (6D): limbs 1 and 2 close onto the platform.\n"
        f"closed_loop: [{pairs}]\n"
        f"type: [{types}]\n"
        f"name_mot: [{mot}]\n"
        "joint_name: []\n"
        "joint_type: []\n"
    )


def _package_root() -> Path:
    return Path(str(resources.files("pru_upr")))


def packaged_urdf_path() -> Path:
    """Path of the packaged URDF of the paper parameter set."""
    return _package_root() / "urdf" / f"{ROBOT_NAME}.urdf"


def packaged_sidecar_path() -> Path:
    """Path of the packaged loop-closure sidecar."""
    return _package_root() / "urdf" / f"{ROBOT_NAME}.yaml"


def packaged_mesh_dir() -> Path:
    """Folder of the packaged meshes (``package://pru_upr/meshes/...``)."""
    return _package_root() / "meshes"


def package_dirs() -> list[str]:
    """Folders in which ``package://pru_upr/...`` URIs resolve (the folder holding ``pru_upr``)."""
    return [str(_package_root().parent)]


def resolve_mesh_uri(uri: str, base_dir: str | Path | None = None,
                     dirs: list[str] | None = None) -> Path:
    """The file a mesh URI of a URDF names.

    Args:
        uri: ``package://<package>/<path>``, ``file://<path>``, an absolute path, or a path
            relative to ``base_dir``.
        base_dir: Folder of the URDF, for relative paths (default: the working directory).
        dirs: Folders searched for ``package://`` URIs (default: :func:`package_dirs`).

    Returns:
        The path of an existing file.

    Raises:
        DescriptionError: No such file exists.
    """
    search = package_dirs() if dirs is None else list(dirs)
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        candidates = [Path(d) / rest for d in search]
    elif uri.startswith("file://"):
        candidates = [Path(uri[len("file://"):])]
    else:
        path = Path(uri)
        candidates = [path if path.is_absolute() else Path(base_dir or ".") / path]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise DescriptionError(
        f"mesh {uri!r} does not resolve to a file; looked for: {', '.join(str(c) for c in candidates)}",
        element=uri,
        available=tuple(search),
    )


def write_description(
    params: Parameters, directory: str | Path, *, meshes: bool = False
) -> tuple[Path, ...]:
    """Write the URDF and the sidecar of a parameter set into ``directory``.

    By default the URDF references the packaged meshes (``package://pru_upr/meshes/...``,
    stretched with ``<mesh scale>``), so it loads from anywhere with :func:`package_dirs`.
    With ``meshes=True`` the folder is standalone: the meshes are copied into
    ``directory/meshes/`` and referenced by paths relative to the URDF, so that it loads with
    nothing but the folder::

        model, collision, visual = pinocchio.buildModelsFromUrdf("DIR/pru_upr.urdf", package_dirs=["DIR"])
        robot = yourdfpy.URDF.load("DIR/pru_upr.urdf")

    Args:
        params: The parameter set.
        directory: Output folder (created if missing).
        meshes: Copy the meshes beside the URDF (see above).

    Returns:
        ``directory/pru_upr.urdf``, ``directory/pru_upr.yaml`` and, with ``meshes``, the mesh files.
    """
    params = _check_params(params)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    urdf_path = directory / f"{ROBOT_NAME}.urdf"
    sidecar_path = directory / f"{ROBOT_NAME}.yaml"
    urdf_path.write_text(urdf_text(params, standalone=meshes), encoding="utf-8")
    sidecar_path.write_text(sidecar_text(params), encoding="utf-8")
    written = [urdf_path, sidecar_path]
    if meshes:
        mesh_dir = directory / STANDALONE_MESH_DIR
        mesh_dir.mkdir(exist_ok=True)
        for src in sorted(packaged_mesh_dir().glob("*.stl")):
            dst = mesh_dir / src.name
            dst.write_bytes(src.read_bytes())
            written.append(dst)
    logger.info("wrote %s and %s (%d meshes)", urdf_path, sidecar_path, len(written) - 2)
    return tuple(written)


def write_packaged(top_level: str | Path | None = None) -> list[Path]:
    """Regenerate the packaged paper-set URDF, sidecar, MJCF and meshes inside the package folder.

    Args:
        top_level: A source checkout's root: the same files are also written into its
            top-level ``urdf/`` and ``meshes/`` folders (plain copies, no symlinks; a test
            checks they equal the packaged ones).

    Returns:
        The paths written.
    """
    from pru_upr import _meshes, mjcf

    urdf_path, sidecar_path = write_description(Parameters.paper(), packaged_urdf_path().parent)
    mjcf_path = mjcf.packaged_mjcf_path()
    mjcf_path.write_text(mjcf.packaged_mjcf_text(), encoding="utf-8")
    written = [urdf_path, sidecar_path, mjcf_path, *_meshes.write_meshes(packaged_mesh_dir())]
    if top_level is not None:
        root = Path(top_level)
        for folder in ("urdf", "meshes"):
            target = root / folder
            if target.is_symlink():
                target.unlink()
            target.mkdir(exist_ok=True)
        for path in list(written):
            copy = root / path.parent.name / path.name
            copy.write_bytes(path.read_bytes())
            written.append(copy)
    return written


def main(argv: list[str] | None = None) -> int:
    """Deprecated: the command line moved to :func:`pru_upr.cli.urdf.regenerate_main`."""
    warnings.warn(
        "pru_upr.description.main moved to pru_upr.cli.urdf.regenerate_main; the old name goes in the next release",
        DeprecationWarning,
        stacklevel=2,
    )
    from pru_upr.cli.urdf import regenerate_main

    return regenerate_main(argv)


if __name__ == "__main__":
    from pru_upr.cli.urdf import regenerate_main

    raise SystemExit(regenerate_main())
