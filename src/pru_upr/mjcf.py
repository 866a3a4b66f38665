"""The robot for MuJoCo: an MJCF file with the loop closures as weld equality constraints.

:func:`mjcf_text` writes the URDF tree of :mod:`pru_upr.description` as MJCF (MuJoCo's XML):

- one ``<body>`` per URDF link, nested as the tree, all inside one root body ``base`` (Pinocchio's
  MJCF reader parses only the first child of ``<worldbody>``, pinocchio#2364); the fixed URDF
  joints become bodies without a joint; every hinge and slide joint carries the URDF axis and the
  parameter set's range (``<compiler angle="radian">``, so the numbers are those of the URDF);
- the two 6D welds of the sidecar (``end_i`` on ``platform_ai``) as ``<weld>`` equality
  constraints written on the moving body that carries the platform: ``body1 = platform_hinge``
  with ``relpose`` the placement of ``platform_ai`` in it, ``body2 = end_i`` (Pinocchio 4.1's
  reader drops the placement of a jointless body such as ``platform_ai`` when it reads a weld);
  their ``solref``/``solimp`` are :data:`WELD_SOLREF`/:data:`WELD_SOLIMP`, chosen by
  ``bench/mjcf_closure.py`` (see ``docs/mujoco.md``);
- the three actuated prismatic joints with ``<motor>`` actuators in the order of q, gear 1, so
  ``data.ctrl`` is the package's tau (N); ``ctrlrange`` is +- each drive's peak force
  (:attr:`pru_upr.drives.Drive.peak_force`);
- a keyframe ``home``: the tree configuration of the package's home pose (alpha = beta = 0,
  z = half the shorter link), closed, at rest, with ``ctrl`` the forces that hold it against
  gravity (screw-theory inverse dynamics);
- one mesh geom per URDF ``<collision>`` (the same canonical meshes, scaled), with
  ``contype = conaffinity = 0`` and an explicit ``<contact><pair>`` for each pair that
  :class:`pru_upr.pinocchio.collision.SelfCollision` checks (:func:`collision_pairs`), so MuJoCo tests
  exactly the pairs Coal tests. MuJoCo collides meshes by their convex hulls.

Massless bodies. The U-joint crosses, ``end_i``, ``piston_3`` and ``platform_hinge`` carry no
inertia in the paper set, which leaves joints that move no mass; MuJoCo refuses to compile a moving
body without mass. As in :meth:`pru_upr.pinocchio.ClosedLoopModel.simulation_model`, a share
:data:`END_INERTIA_SHARE` of the platform's spatial inertia is moved onto each ``end_i`` (written in
``end_i``'s frame); the welds hold ``end_i`` rigidly on the platform, so the closed chain has
exactly the same inertia and gravity load, and the actuator forces are unchanged. The remaining
zeros are lifted to MuJoCo's floor :data:`BOUND_MASS`, :data:`BOUND_INERTIA` (``<compiler
boundmass boundinertia>``), which moves the forces by ~5e-11 N. No armature is added.

Redundant closure rows. The two welds give 12 constraint rows of rank 9 at a regular pose (the
mobility count of :meth:`pru_upr.pinocchio.ClosedLoopModel.mobility`). Nothing is removed: MuJoCo's
soft constraints regularise every row (its solver minimises a strictly convex cost), so the
three redundant rows only make the impedance share the internal wrench; the measured effect is
in ``docs/mujoco.md``.

This module imports neither Pinocchio nor MuJoCo to write a file; :func:`load_mujoco` imports
``mujoco`` (the optional extra ``pru-upr[mujoco]``).
"""

from __future__ import annotations

import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pru_upr import description, topology
from pru_upr import kinematics as kin
from pru_upr._extras import require
from pru_upr.errors import DescriptionError, InputError, ParameterError, WorkspaceError
from pru_upr.parameters import BodyInertia, Parameters
from pru_upr.trajectory import Trajectory

if TYPE_CHECKING:
    import mujoco

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Share of the platform's spatial inertia moved onto each ``end_i`` (as the simulation model).
END_INERTIA_SHARE = topology.END_INERTIA_SHARE
#: solref (time constant s, damping ratio) of the two welds, from ``bench/mjcf_closure.py``.
WELD_SOLREF: tuple[float, float] = (0.01, 1.0)
#: solimp (d0, d_width, width m, midpoint, power) of the two welds, from ``bench/mjcf_closure.py``.
WELD_SOLIMP: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: ``<compiler boundmass>`` (kg) and ``boundinertia`` (kg m^2): the floor under the massless bodies
#: (crosses, piston_3, platform_hinge, the fixed frames), which MuJoCo refuses to compile at zero.
#: Pinocchio's MJCF reader applies it too; it moves the closed-loop forces by ~5e-11 N.
BOUND_MASS = 1e-12
BOUND_INERTIA = 1e-14
#: MuJoCo's default time step (s), written explicitly.
TIMESTEP = 0.002
#: Name of the keyframe holding the home pose.
HOME_KEY = "home"
#: Name of the site at the tool point o'.
TOOL_SITE = "tool"
#: Mesh folder written in the packaged file, relative to it (``pru_upr/urdf`` -> ``pru_upr/meshes``).
PACKAGED_MESHDIR = "../meshes"

#: Geometry pairs (URDF collision names) that touch by design at a U-joint centre (the topology's).
DESIGNED_CONTACTS: frozenset[frozenset[str]] = frozenset(topology.DESIGNED_CONTACTS)


number_text = description.number_text


def _v(values: Any) -> str:
    return " ".join(number_text(float(x)) for x in values)


def _rotation_rpy(rpy: tuple[float, float, float]) -> Array:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _quat_rpy(rpy: tuple[float, float, float]) -> tuple[float, ...]:
    """Unit quaternion (w, x, y, z) of URDF roll-pitch-yaw angles."""
    return _quat_matrix(_rotation_rpy(rpy))


def check_params(params: Parameters) -> Parameters:
    """``params`` if it is a parameter set (:func:`pru_upr.description.check_params`)."""
    return description.check_params(params)


# Topology ------------------------------------------------------------------------------------
def _rigid_body_of(params: Parameters) -> dict[str, str]:
    """Each link -> the moving link it is rigidly part of (fixed joints and welds merged)."""
    joints = description.joint_specs(params)
    parent_fixed = {j.child: j.parent for j in joints if j.kind == "fixed"}

    def moving(link: str) -> str:
        while link in parent_fixed:
            link = parent_fixed[link]
        return link

    out = {link: moving(link) for link in description.LINK_NAMES}
    for a, b in description.CLOSURE_FRAME_PAIRS:  # end_i is welded onto the platform
        merged, into = out[a], out[b]
        out = {k: (into if v == merged else v) for k, v in out.items()}
    return out


def collision_pairs(params: Parameters) -> tuple[tuple[str, str], ...]:
    """The collision-geometry pairs to check, by the rule of :mod:`pru_upr.pinocchio.collision`.

    Every pair of collision geometries on two different rigid bodies (welded bodies are one),
    except bodies joined by a joint and the :data:`DESIGNED_CONTACTS`. Names are the URDF's
    ``<collision name>``; the order is that of the URDF (links in :data:`description.LINK_NAMES`
    order, geometries in file order), as Pinocchio's geometry model lists them.

    Args:
        params: The parameter set (it decides whether the tool has a geometry).

    Returns:
        The pairs (name_a, name_b).
    """
    params = check_params(params)
    body = _rigid_body_of(params)
    visuals = description.visual_specs(params)
    geoms = [(vis.name, body[link]) for link in description.LINK_NAMES for vis in visuals.get(link, [])]
    edges = {
        frozenset({body[j.parent], body[j.child]}) for j in description.joint_specs(params) if j.kind != "fixed"
    }
    pairs = []
    for i, (na, ba) in enumerate(geoms):
        for nb, bb in geoms[i + 1 :]:
            if ba == bb or frozenset({ba, bb}) in edges or frozenset({na, nb}) in DESIGNED_CONTACTS:
                continue
            pairs.append((na, nb))
    return tuple(pairs)


def home_configuration(params: Parameters) -> Array:
    """Tree joint values (12,) of the home pose, in :data:`~pru_upr.kinematics.TREE_JOINT_NAMES` order.

    The home pose is that of :meth:`pru_upr.pinocchio.ClosedLoopModel.home_pose`: alpha = beta = 0,
    z = half the shorter link length.

    Raises:
        WorkspaceError: The home pose is outside the parameter set's limits.
    """
    g = params.geometry
    eta = np.array([0.5 * min(g.l1, g.l2), 0.0, 0.0])
    return np.asarray(kin.joint_positions(g, eta, params.limits), dtype=np.float64)


def _home_forces(params: Parameters) -> Array:
    """Actuator forces (3,) (N) that hold the home pose at rest (screw theory, no Pinocchio)."""
    from pru_upr.screw import inverse_dynamics

    g = params.geometry
    eta = np.array([0.5 * min(g.l1, g.l2), 0.0, 0.0])
    zero = np.zeros(3)
    return np.asarray(inverse_dynamics(params, eta, zero, zero, backend="numpy"), dtype=np.float64)


def _share_inertial(platform: BodyInertia, placement_xyz: tuple[float, float, float],
                    placement_rpy: tuple[float, float, float], share: float) -> tuple[float, Array, Array]:
    """(mass, com (3,), inertia at com (3, 3)) of a share of the platform, in the frame of a platform child.

    The child frame sits at ``placement_xyz`` with rotation ``placement_rpy`` in the platform frame.
    """
    R = _rotation_rpy(placement_rpy)
    com = R.T @ (np.asarray(platform.com) - np.asarray(placement_xyz))
    inertia = R.T @ np.diag(platform.moments) @ R
    return share * platform.mass, com, share * inertia


def _weld_placement(joints: list[description.JointSpec], frame: str) -> tuple[str, Array, tuple[float, ...]]:
    """(moving body, position (3,), quaternion (w, x, y, z)) of a fixed frame in its moving ancestor body.

    The weld is written on the moving body that carries ``frame`` (``platform_hinge`` for
    ``platform_ai``), with ``relpose`` that frame's placement: Pinocchio 4.1's MJCF reader drops
    the placement of a jointless body inside its parent when it reads a weld, so a weld on
    ``platform_ai`` itself would close the chain at the wrong point in Pinocchio.
    """
    by_child = {j.child: j for j in joints}
    T = np.eye(4)
    link = frame
    while by_child[link].kind == "fixed":
        j = by_child[link]
        step = np.eye(4)
        step[:3, :3] = _rotation_rpy(j.rpy)
        step[:3, 3] = j.xyz
        T = step @ T
        link = j.parent
    return link, T[:3, 3], _quat_matrix(T[:3, :3])


def _quat_matrix(R: Array) -> tuple[float, ...]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd), components below 1e-15 written as 0."""
    tr = float(np.trace(R))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        q = ((R[k, j] - R[j, k]) / s, v[0], v[1], v[2])
    return tuple(0.0 if abs(c) < 1e-15 else float(c) for c in q)


# Text ----------------------------------------------------------------------------------------
def mjcf_text(
    params: Parameters,
    *,
    meshdir: str = "meshes",
    solref: tuple[float, float] = WELD_SOLREF,
    solimp: tuple[float, float, float, float, float] = WELD_SOLIMP,
) -> str:
    """The MJCF of the robot for a parameter set (module docstring for what it holds).

    Args:
        params: The parameter set (geometry, inertias, limits, drives, gravity).
        meshdir: The ``<compiler meshdir>``: the folder of the canonical STL meshes, relative to
            the file (MuJoCo's rule) or absolute.
        solref: The welds' ``solref`` (time constant s, damping ratio), or MuJoCo's direct form
            (-stiffness, -damping).
        solimp: The welds' ``solimp`` (d0, d_width, width, midpoint, power).

    Returns:
        The MJCF as text, deterministic (floats as their shortest round-trip repr).

    Raises:
        ParameterError: ``params`` is not a Parameters, or its platform is massless.
        InputError: ``solref`` or ``solimp`` is not 2 or 5 finite numbers.
        WorkspaceError: The home pose is outside the parameter set's limits.
    """
    params = check_params(params)
    joints = description.joint_specs(params)
    visuals = description.visual_specs(params)
    bodies = dict(params.bodies.items())
    children: dict[str, list[description.JointSpec]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    # the weld frames: each end_i gets a share of the platform, placed through platform_ai
    placement = {j.child: j for j in joints if j.parent == "platform"}
    platform = bodies["platform"]
    if platform.is_massless:
        raise ParameterError(
            "the platform is massless: the welded limb ends would move no mass and MuJoCo's mass matrix "
            "would be singular; give the platform a mass",
            field="bodies.platform.mass",
            value=platform.mass,
        )
    for name, values, size in (("solref", solref, 2), ("solimp", solimp, 5)):
        if len(values) != size or not all(math.isfinite(float(x)) for x in values):
            raise InputError(f"{name} must be {size} finite numbers, got {values!r}", name=name)
    extra: dict[str, tuple[float, Array, Array]] = {}
    for a, b in description.CLOSURE_FRAME_PAIRS:
        pj = placement[b]
        extra[a] = _share_inertial(platform, pj.xyz, pj.rpy, END_INERTIA_SHARE)
    keep = 1.0 - END_INERTIA_SHARE * len(extra)

    lines = [
        f"<!-- Generated by pru_upr.mjcf from the parameter set {description.comment_safe(params.name)!r}; "
        "do not edit.",
        "     Regenerate with: python -m pru_upr.cli.urdf (option write). SI units: m, kg, kg m^2, rad, N.",
        f"     The platform's inertia is shared: {number_text(END_INERTIA_SHARE)} of it on each end_i (welded to it),",
        "     the rest on the platform; the closed chain's dynamics are those of the URDF. -->",
        f'<mujoco model="{description.ROBOT_NAME}">',
        f'  <compiler angle="radian" meshdir="{meshdir}" inertiafromgeom="false" autolimits="true" '
        f'boundmass="{number_text(BOUND_MASS)}" boundinertia="{number_text(BOUND_INERTIA)}"/>',
        f'  <option timestep="{number_text(TIMESTEP)}" gravity="{_v(params.gravity)}"/>',
        "  <asset>",
    ]
    for link in description.LINK_NAMES:
        for vis in visuals.get(link, []):
            lines.append(f'    <mesh name="{vis.name}" file="{vis.mesh}.stl" scale="{_v(vis.scale)}"/>')
    for name, rgba in description.COLOURS.items():
        lines.append(f'    <material name="{name}" rgba="{_v(rgba)}"/>')
    lines += ["  </asset>", "  <worldbody>"]

    def body_lines(link: str, joint: description.JointSpec | None, depth: int) -> list[str]:
        pad = "  " * depth
        out = []
        if joint is None:
            out.append(f'{pad}<body name="{link}">')
        else:
            attrs = f'name="{link}" pos="{_v(joint.xyz)}"'
            if any(joint.rpy):
                attrs += f' quat="{_v(_quat_rpy(joint.rpy))}"'
            out.append(f"{pad}<body {attrs}>")
        inner = pad + "  "
        body = bodies.get(link)
        mass, com, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
        if body is not None and not body.is_massless:
            scale = keep if link == "platform" else 1.0
            mass, com, inertia = scale * body.mass, np.asarray(body.com), scale * np.diag(body.moments)
        if link in extra:
            mass, com, inertia = extra[link]
        # every body gets an <inertial>, massless ones too: Pinocchio's reader requires one when
        # inertiafromgeom is false (MuJoCo then lifts the zeros to BOUND_MASS, BOUND_INERTIA)
        full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
        out.append(f'{inner}<inertial pos="{_v(com)}" mass="{number_text(mass)}" fullinertia="{_v(full)}"/>')
        if joint is not None and joint.kind != "fixed":
            kind = "hinge" if joint.kind == "revolute" else "slide"
            if joint.axis is None or joint.limit is None:  # pragma: no cover - description.joint_specs sets both
                raise DescriptionError(f"joint {joint.name!r} has no axis or limit", element=joint.name)
            out.append(
                f'{inner}<joint name="{joint.name}" type="{kind}" axis="{_v(joint.axis)}" '
                f'range="{_v(joint.limit)}"/>'
            )
        for vis in visuals.get(link, []):
            attrs = f'name="{vis.name}" type="mesh" mesh="{vis.name}" material="{vis.material}"'
            if any(vis.xyz):
                attrs += f' pos="{_v(vis.xyz)}"'
            if any(vis.rpy):
                attrs += f' quat="{_v(_quat_rpy(vis.rpy))}"'
            out.append(f'{inner}<geom {attrs} contype="0" conaffinity="0"/>')
        if link == "tool":
            out.append(f'{inner}<site name="{TOOL_SITE}" size="0.004"/>')
        for child in children.get(link, []):
            out += body_lines(child.child, child, depth + 1)
        out.append(f"{pad}</body>")
        return out

    lines += body_lines("base", None, 2)
    lines += ["  </worldbody>", "  <contact>"]
    for a, b in collision_pairs(params):
        lines.append(f'    <pair geom1="{a}" geom2="{b}"/>')
    lines += ["  </contact>", "  <equality>"]
    for a, b in description.CLOSURE_FRAME_PAIRS:
        moving, pos, quat = _weld_placement(joints, b)
        lines.append(
            f'    <weld name="{a}C{b}" body1="{moving}" body2="{a}" relpose="{_v(pos)} {_v(quat)}" '
            f'solref="{_v(solref)}" solimp="{_v(solimp)}"/>'
        )
    lines += ["  </equality>", "  <actuator>"]
    for i, name in enumerate(description.ACTUATED_JOINT_NAMES):
        peak = params.drives[i].peak_force
        lines.append(
            f'    <motor name="q{i + 1}" joint="{name}" gear="1.0" ctrlrange="{_v((-peak, peak))}"/>'
        )
    lines += ["  </actuator>", "  <keyframe>"]
    try:
        home = home_configuration(params)
    except WorkspaceError as exc:
        raise WorkspaceError(f"the MJCF keyframe {HOME_KEY!r} needs the home pose inside the limits: {exc}") from exc
    lines.append(
        f'    <key name="{HOME_KEY}" qpos="{_v(home)}" qvel="{_v(np.zeros(home.size))}" '
        f'ctrl="{_v(_home_forces(params))}"/>'
    )
    lines += ["  </keyframe>", "</mujoco>"]
    return "\n".join(lines) + "\n"


# Files ---------------------------------------------------------------------------------------
def packaged_mjcf_path() -> Path:
    """Path of the packaged MJCF of the paper parameter set (beside the URDF)."""
    return description.packaged_urdf_path().with_suffix(".xml")


def packaged_mjcf_text() -> str:
    """The packaged file's expected text: :func:`mjcf_text` of the paper set, meshes in ``../meshes``."""
    return mjcf_text(Parameters.paper(), meshdir=PACKAGED_MESHDIR)


def export_mjcf(params: Parameters, path: str | Path, *, copy_meshes: bool = True) -> Path:
    """Write the MJCF of a parameter set to ``path``, with the meshes it needs beside it.

    Args:
        params: The parameter set.
        path: The file to write (``.xml``); its folder is created if missing.
        copy_meshes: Copy the canonical STL meshes into ``meshes/`` beside the file, so the
            folder is self-contained (the file's ``meshdir`` is ``meshes``). With ``False``
            the file points to the installed package's mesh folder (absolute path).

    Returns:
        The path written.

    Raises:
        ParameterError: ``params`` is not a Parameters.
        WorkspaceError: The home pose is outside the parameter set's limits.
        DescriptionError: The file cannot be written.
    """
    params = check_params(params)
    path = Path(path)
    mesh_src = description.packaged_mesh_dir()
    blocker = _file_in_the_way(path.parent)
    if blocker is not None:
        raise DescriptionError(
            f"cannot write the MJCF to {path}: {blocker} is a file, not a folder; choose a path under a folder",
            path=str(path),
            element="file",
        )
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if copy_meshes:
            target = path.parent / "meshes"
            target.mkdir(exist_ok=True)
            for mesh in sorted(mesh_src.glob("*.stl")):
                shutil.copyfile(mesh, target / mesh.name)
            meshdir = "meshes"
        else:
            meshdir = str(mesh_src)
        path.write_text(mjcf_text(params, meshdir=meshdir), encoding="utf-8")
    except OSError as exc:
        raise DescriptionError(f"cannot write the MJCF to {path}: {exc}", path=str(path), element="file") from exc
    logger.info("wrote %s", path)
    return path


def _file_in_the_way(folder: Path) -> Path | None:
    """The nearest existing ancestor of ``folder`` (itself included) when it is not a folder, else None."""
    for p in (folder, *folder.parents):
        if p.exists():
            return None if p.is_dir() else p
    return None


# MuJoCo --------------------------------------------------------------------------------------
def _import_mujoco() -> Any:
    return require("mujoco", extra="mujoco")


def load_mujoco(params: Parameters | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Load the robot into MuJoCo, as :func:`pru_upr.load_pinocchio` does for Pinocchio.

    Args:
        params: A parameter set; its MJCF is generated in memory (meshes from the installed
            package). ``None`` loads the packaged paper-set file.

    Returns:
        (model, data), the data reset to the keyframe ``home`` (closed, at rest, ``ctrl``
        holding it against gravity).

    Raises:
        MissingDependencyError: ``mujoco`` is not installed.
        DescriptionError: MuJoCo cannot compile the model (its message included).
        WorkspaceError: The home pose is outside the parameter set's limits.
    """
    mj = _import_mujoco()
    try:
        if params is None:
            path = packaged_mjcf_path()
            model = mj.MjModel.from_xml_path(str(path))
        else:
            text = mjcf_text(check_params(params), meshdir=str(description.packaged_mesh_dir()))
            model = mj.MjModel.from_xml_string(text)
    except ValueError as exc:
        raise DescriptionError(f"MuJoCo cannot compile the MJCF: {exc}", element="mjcf") from exc
    data = mj.MjData(model)
    mj.mj_resetDataKeyframe(model, data, mj.mj_name2id(model, mj.mjtObj.mjOBJ_KEY, HOME_KEY))
    mj.mj_forward(model, data)
    return model, data


def qpos_indices(model: Any) -> NDArray[np.intp]:
    """Index in ``qpos`` (= in ``qvel``, all joints being 1-dof) of each tree joint, in TREE_JOINT_NAMES order.

    Args:
        model: A ``mujoco.MjModel`` loaded from this module's MJCF.

    Raises:
        DescriptionError: A tree joint is missing from the model.
    """
    mj = _import_mujoco()
    out = []
    for name in kin.TREE_JOINT_NAMES:
        jid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise DescriptionError(f"the MuJoCo model has no joint {name!r}", element=name)
        out.append(int(model.jnt_qposadr[jid]))
    return np.asarray(out, dtype=np.intp)


@dataclass(frozen=True)
class MujocoRun:
    """A MuJoCo simulation of a trajectory driven by the package's actuator forces.

    Attributes:
        t: (N,) sample times (s), every ``model.opt.timestep``.
        tool: (N, 3) tool point o' simulated (m), from the ``tool`` site.
        tool_reference: (N, 3) tool point of the trajectory (m).
        tool_error: (N,) distance between them (m).
        closure: (N,) largest distance between a welded pair of frames (``end_i`` and
            ``platform_ai``) (m).
        closure_angle: (N,) largest rotation angle between a welded pair (rad).
        feedforward: (N, 3) the package's actuator forces tau along the trajectory (N).
        ctrl: (N, 3) the forces applied (feed-forward plus the PD term) (N).
        solver_iterations: (N,) MuJoCo constraint-solver iterations of each step.
        warnings: Total MuJoCo warnings raised during the run.
        kp: Proportional gain on q (N/m); 0 = open loop.
        kd: Derivative gain on q_dot (N s/m).
    """

    t: Array
    tool: Array
    tool_reference: Array
    tool_error: Array
    closure: Array
    closure_angle: Array
    feedforward: Array
    ctrl: Array
    solver_iterations: NDArray[np.int64]
    warnings: int
    kp: float
    kd: float


def _quat_angle(q1: Array, q2: Array) -> float:
    dot = abs(float(np.dot(q1, q2)))
    return 2.0 * math.acos(min(1.0, dot))


def simulate_trajectory(
    model: Any,
    data: Any,
    params: Parameters,
    trajectory: Trajectory,
    *,
    kp: float = 0.0,
    kd: float = 0.0,
) -> MujocoRun:
    """Drive the MuJoCo model along a trajectory with the package's inverse-dynamics forces.

    The state starts at the trajectory's first sample (the closed tree configuration and its
    velocity v = G eta_dot). Before each ``mj_step`` the controls are
    ``tau(t_k) + kp (q_ref - q) + kd (q_dot_ref - q_dot)``, tau from the screw-theory inverse
    dynamics (equal to the Pinocchio path to ~1e-12 N) at the step's start time. Open loop
    (kp = kd = 0) the error grows about tenfold every 0.1 s on fast motions; a light PD on q
    keeps it bounded.

    Args:
        model: A ``mujoco.MjModel`` from this module's MJCF of ``params``.
        data: Its ``mujoco.MjData`` (overwritten).
        params: The parameter set the model was written for.
        trajectory: Sampled every ``model.opt.timestep`` from t = 0 (e.g. ``paper_helix(t)``).
        kp: Proportional gain (N/m) on the actuated coordinates; 0 for open loop.
        kd: Derivative gain (N s/m).

    Returns:
        A :class:`MujocoRun`.

    Raises:
        InputError: The trajectory is not sampled at the model's time step, or bad gains.
        WorkspaceError: The trajectory leaves the workspace.
    """
    mj = _import_mujoco()
    from pru_upr.screw import inverse_dynamics

    t = np.asarray(trajectory.t, dtype=np.float64)
    dt = float(model.opt.timestep)
    if t.size < 2 or not np.allclose(np.diff(t), dt, rtol=0.0, atol=1e-12):
        raise InputError(
            f"the trajectory must be sampled every model.opt.timestep = {dt} s (got steps "
            f"{np.diff(t).min() if t.size > 1 else 'none'} .. {np.diff(t).max() if t.size > 1 else 'none'})",
            name="trajectory",
        )
    for name, gain in (("kp", kp), ("kd", kd)):
        if not (math.isfinite(gain) and gain >= 0.0):
            raise InputError(f"{name} must be a finite gain >= 0, got {gain}", name=name)
    eta, eta_dot, eta_ddot = (np.asarray(x) for x in (trajectory.eta, trajectory.eta_dot, trajectory.eta_ddot))
    g = params.geometry
    tau = np.asarray(inverse_dynamics(params, eta, eta_dot, eta_ddot, backend="numpy"))
    motion = kin.joint_motion(g, eta, eta_dot, eta_ddot, params.limits)
    act = list(kin.ACTUATED_INDICES)
    q_ref, qd_ref = motion.q[:, act], motion.v[:, act]
    tool_ref = kin.tool_point(g, eta)
    idx = qpos_indices(model)
    iact = idx[act]
    mj.mj_resetData(model, data)
    data.qpos[idx] = motion.q[0]
    data.qvel[idx] = motion.v[0]
    mj.mj_forward(model, data)

    def body(name: str) -> int:
        return int(mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, name))

    pairs = [(body(a), body(b)) for a, b in description.CLOSURE_FRAME_PAIRS]
    site = int(mj.mj_name2id(model, mj.mjtObj.mjOBJ_SITE, TOOL_SITE))
    n = t.size
    tool, closure, angle = np.empty((n, 3)), np.empty(n), np.empty(n)
    ctrl = np.empty((n, 3))
    iters = np.zeros(n, dtype=np.int64)
    warnings_before = int(sum(w.number for w in data.warning))
    for k in range(n):
        tool[k] = data.site_xpos[site]
        closure[k] = max(float(np.linalg.norm(data.xpos[a] - data.xpos[b])) for a, b in pairs)
        angle[k] = max(_quat_angle(data.xquat[a], data.xquat[b]) for a, b in pairs)
        ctrl[k] = tau[k] + kp * (q_ref[k] - data.qpos[iact]) + kd * (qd_ref[k] - data.qvel[iact])
        if k == n - 1:
            break
        data.ctrl[:] = ctrl[k]
        mj.mj_step(model, data)
        iters[k + 1] = int(data.solver_niter[0])
    warnings = int(sum(w.number for w in data.warning)) - warnings_before
    err = np.linalg.norm(tool - tool_ref, axis=1)
    out = MujocoRun(t, tool, tool_ref, err, closure, angle, tau, ctrl, iters, warnings, float(kp), float(kd))
    for a in (out.t, out.tool, out.tool_reference, out.tool_error, out.closure, out.closure_angle,
              out.feedforward, out.ctrl, out.solver_iterations):
        a.setflags(write=False)
    return out
