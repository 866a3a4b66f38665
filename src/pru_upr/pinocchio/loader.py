"""Load the robot description into Pinocchio (tree + loop closures) or yourdfpy.

:func:`load_pinocchio` follows Gepetto's example-parallel-robots loader: it returns the tree
model, the loop-closure constraint models (one :class:`pinocchio.RigidConstraintModel` per pair
of welded frames of the sidecar), the actuation, and the visual and collision geometry. The
result unpacks as ``model, constraint_models, actuation, visual_model, collision_model``.

Both loaders check the URDF (well-formed XML, links, joints, numbers) and the sidecar before
handing them to the libraries, and raise :class:`~pru_upr.errors.DescriptionError` naming the
file and the element at fault.
"""

from __future__ import annotations

import io
import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
import yaml
from numpy.typing import NDArray

from pru_upr import description
from pru_upr.errors import DescriptionError, InputError
from pru_upr.parameters import Parameters
from pru_upr.topology import weld_name

logger = logging.getLogger(__name__)

#: Joint types of the URDF format.
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Keys of the sidecar (Gepetto's format); ``joint_name``/``joint_type`` must be empty here.
_SIDECAR_KEYS = ("closed_loop", "type", "name_mot", "joint_name", "joint_type")
_CONTACT_TYPES = {"6d": pin.ContactType.CONTACT_6D, "3d": pin.ContactType.CONTACT_3D}


@dataclass(frozen=True)
class Actuation:
    """Which tree joints are actuated, and where they sit in q and v.

    Attributes:
        names: Actuated joint names, in the order of the actuator vector (q1, q2, q3).
        joint_ids: Their Pinocchio joint ids.
        idx_q: Their indices in the configuration vector.
        idx_v: Their indices in the velocity vector.
        nq: Size of the configuration vector.
        nv: Size of the velocity vector.
        selection: Selection matrix S, shape (n_act, nv), read-only: ``S @ v`` gives the
            actuator rates and ``S.T @ tau`` the generalized forces of actuator forces tau.
    """

    names: tuple[str, ...]
    joint_ids: tuple[int, ...]
    idx_q: tuple[int, ...]
    idx_v: tuple[int, ...]
    nq: int
    nv: int
    selection: NDArray[np.float64] = field(repr=False)

    @property
    def mot_ids_q(self) -> NDArray[np.int64]:
        """Configuration indices of the actuated joints (Gepetto's ``ActuationModel`` name)."""
        return np.asarray(self.idx_q, dtype=np.int64)

    @property
    def mot_ids_v(self) -> NDArray[np.int64]:
        """Velocity indices of the actuated joints (Gepetto's name)."""
        return np.asarray(self.idx_v, dtype=np.int64)

    @property
    def free_ids_q(self) -> NDArray[np.int64]:
        """Configuration indices of the passive joints (Gepetto's name)."""
        return np.asarray([i for i in range(self.nq) if i not in self.idx_q], dtype=np.int64)

    @property
    def free_ids_v(self) -> NDArray[np.int64]:
        """Velocity indices of the passive joints (Gepetto's name)."""
        return np.asarray([i for i in range(self.nv) if i not in self.idx_v], dtype=np.int64)


class PinocchioDescription(NamedTuple):
    """The robot loaded in Pinocchio; unpacks like Gepetto's loader.

    Attributes:
        model: The kinematic tree (12 joints, nq = nv = 12).
        constraint_models: One 6D ``RigidConstraintModel`` per loop closure (LOCAL frame),
            between the two welded frames of the sidecar.
        actuation: The actuated joints.
        visual_model: Visual geometry.
        collision_model: Collision geometry.
    """

    model: pin.Model
    constraint_models: list[pin.RigidConstraintModel]
    actuation: Actuation
    visual_model: pin.GeometryModel
    collision_model: pin.GeometryModel


@dataclass(frozen=True)
class _Sidecar:
    pairs: tuple[tuple[str, str], ...]
    types: tuple[str, ...]
    name_mot: tuple[str, ...]


# Sources ------------------------------------------------------------------------------------
def _sources(
    params: Parameters | None, urdf_path: str | Path | None, sidecar_path: str | Path | None
) -> tuple[str, str, str, str, Path | None]:
    """(urdf text, urdf source name, sidecar text, sidecar source name, urdf folder)."""
    if params is not None and urdf_path is not None:
        raise InputError("give either params or urdf_path, not both", name="urdf_path")
    base_dir: Path | None = None
    if params is not None:
        urdf = description.urdf_text(params)
        urdf_source = f"<URDF generated from parameter set {params.name!r}>"
    else:
        path = Path(urdf_path) if urdf_path is not None else description.packaged_urdf_path()
        urdf, urdf_source, base_dir = _read(path), str(path), path.parent
        beside = path.with_suffix(".yaml")  # Gepetto's layout: robot.urdf next to robot.yaml
        if sidecar_path is None and beside.is_file():
            sidecar_path = beside
    if sidecar_path is not None:
        sidecar, sidecar_source = _read(sidecar_path), str(sidecar_path)
    else:
        sidecar = description.sidecar_text(params if params is not None else Parameters.paper())
        sidecar_source = "<sidecar generated by pru_upr.description>"
    return urdf, urdf_source, sidecar, sidecar_source, base_dir


def _read(path: str | Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise DescriptionError(f"{path}: file does not exist", path=str(path), element="file") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise DescriptionError(f"{path}: cannot read: {exc}", path=str(path), element="file") from exc


# URDF checks --------------------------------------------------------------------------------
def _numbers(source: str, where: str, text: str | None, n: int) -> list[float]:
    try:
        values = [float(t) for t in (text or "").split()]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise DescriptionError(
            f"{source}: {where} must hold {n} finite numbers, got {text!r}", path=source, element=where
        )
    return values


def validate_urdf(text: str, source: str = "<string>") -> ET.Element:
    """Check that a URDF is well formed and consistent, before a library parses it.

    Checks: XML syntax; a ``<robot>`` root; unique link and joint names; each joint's type,
    parent and child (existing links, one parent per link, no cycle); numeric ``origin``,
    ``axis``, ``limit``, ``mass`` and ``inertia`` attributes; a filename on every mesh.

    Args:
        text: The URDF text.
        source: File name (or description) used in error messages.

    Returns:
        The parsed ``<robot>`` element.

    Raises:
        DescriptionError: The first problem found, with ``path`` = source and ``element``
            naming the element (``joint 'u_1a_joint' <origin xyz>``, ``line 12``, ...).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, col = exc.position
        raise DescriptionError(
            f"{source}: not well-formed XML at line {line}, column {col}: {exc}",
            path=source,
            element=f"line {line}",
        ) from exc
    if root.tag != "robot":
        raise DescriptionError(f"{source}: root element is <{root.tag}>, expected <robot>", path=source,
                               element=f"<{root.tag}>")
    links: list[str] = []
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise DescriptionError(f"{source}: a <link> has no name", path=source, element="<link>")
        if name in links:
            raise DescriptionError(f"{source}: link {name!r} is defined twice", path=source,
                                   element=f"link {name!r}")
        links.append(name)
        _check_link(source, name, el)
    if not links:
        raise DescriptionError(f"{source}: no <link> element", path=source, element="<robot>")
    parents: dict[str, str] = {}
    joints: list[str] = []
    for el in root.findall("joint"):
        name = el.get("name")
        if not name:
            raise DescriptionError(f"{source}: a <joint> has no name", path=source, element="<joint>")
        if name in joints:
            raise DescriptionError(f"{source}: joint {name!r} is defined twice", path=source,
                                   element=f"joint {name!r}")
        joints.append(name)
        where = f"joint {name!r}"
        kind = el.get("type")
        if kind not in _URDF_JOINT_TYPES:
            raise DescriptionError(
                f"{source}: {where} has type {kind!r}; URDF types: {', '.join(_URDF_JOINT_TYPES)}",
                path=source, element=f"{where} type",
            )
        ends = {}
        for tag in ("parent", "child"):
            sub = el.find(tag)
            link = sub.get("link") if sub is not None else None
            if link is None:
                raise DescriptionError(f"{source}: {where} has no <{tag} link=...>", path=source,
                                       element=f"{where} <{tag}>")
            if link not in links:
                raise DescriptionError(
                    f"{source}: {where} <{tag}> names link {link!r}, which is not defined",
                    path=source, element=f"{where} <{tag}>", available=tuple(links),
                )
            ends[tag] = link
        if ends["child"] in parents:
            raise DescriptionError(
                f"{source}: link {ends['child']!r} has two parent joints", path=source,
                element=f"{where} <child>",
            )
        parents[ends["child"]] = ends["parent"]
        _check_origin(source, where, el.find("origin"))
        axis = el.find("axis")
        if axis is not None:
            values = _numbers(source, f"{where} <axis xyz>", axis.get("xyz"), 3)
            if kind != "fixed" and not any(values):
                raise DescriptionError(f"{source}: {where} <axis xyz> is zero", path=source,
                                       element=f"{where} <axis xyz>")
        limit = el.find("limit")
        if kind in ("revolute", "prismatic") and limit is None:
            raise DescriptionError(f"{source}: {where} ({kind}) needs a <limit>", path=source,
                                   element=f"{where} <limit>")
        if limit is not None:
            for attr in ("lower", "upper", "effort", "velocity"):
                if limit.get(attr) is not None or attr in ("effort", "velocity"):
                    _numbers(source, f"{where} <limit {attr}>", limit.get(attr), 1)
    roots = [link for link in links if link not in parents]
    if len(roots) != 1:
        raise DescriptionError(
            f"{source}: the links must form one tree; links without a parent joint: {roots}",
            path=source, element="tree", available=tuple(roots),
        )
    for link in links:  # every link reaches the root without a cycle
        seen, current = set(), link
        while current in parents:
            if current in seen:
                raise DescriptionError(f"{source}: the joints form a cycle through link {current!r}",
                                       path=source, element=f"link {current!r}")
            seen.add(current)
            current = parents[current]
    return root


def _check_origin(source: str, where: str, origin: ET.Element | None) -> None:
    if origin is None:
        return
    for attr in ("xyz", "rpy"):
        if origin.get(attr) is not None:
            _numbers(source, f"{where} <origin {attr}>", origin.get(attr), 3)


def _check_link(source: str, name: str, el: ET.Element) -> None:
    where = f"link {name!r}"
    inertial = el.find("inertial")
    if inertial is not None:
        _check_origin(source, f"{where} <inertial>", inertial.find("origin"))
        mass = inertial.find("mass")
        if mass is None:
            raise DescriptionError(f"{source}: {where} <inertial> has no <mass>", path=source,
                                   element=f"{where} <mass>")
        (m,) = _numbers(source, f"{where} <mass value>", mass.get("value"), 1)
        if m < 0.0:
            raise DescriptionError(f"{source}: {where} has negative mass {m}", path=source,
                                   element=f"{where} <mass value>")
        inertia = inertial.find("inertia")
        if inertia is None:
            raise DescriptionError(f"{source}: {where} <inertial> has no <inertia>", path=source,
                                   element=f"{where} <inertia>")
        for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            _numbers(source, f"{where} <inertia {attr}>", inertia.get(attr), 1)
    for tag in ("visual", "collision"):
        for k, geo_el in enumerate(el.findall(tag)):
            w = f"{where} <{tag}> #{k}"
            _check_origin(source, w, geo_el.find("origin"))
            geometry = geo_el.find("geometry")
            if geometry is None or len(geometry) == 0:
                raise DescriptionError(f"{source}: {w} has no <geometry>", path=source,
                                       element=f"{w} <geometry>")
            mesh = geometry.find("mesh")
            if mesh is not None:
                if not mesh.get("filename"):
                    raise DescriptionError(f"{source}: {w} <mesh> has no filename", path=source,
                                           element=f"{w} <mesh filename>")
                if mesh.get("scale") is not None:
                    _numbers(source, f"{w} <mesh scale>", mesh.get("scale"), 3)


# Sidecar checks -----------------------------------------------------------------------------
def parse_sidecar(text: str, source: str = "<string>") -> _Sidecar:
    """Parse and check a loop-closure sidecar (Gepetto's example-parallel-robots format).

    Args:
        text: YAML text with ``closed_loop`` (list of [frame_a, frame_b]), ``type`` (``6d`` or
            ``3d`` per pair; default ``6d``), ``name_mot`` (actuated joint names), and optional
            empty ``joint_name``/``joint_type`` lists.
        source: File name used in error messages.

    Returns:
        The closures, their types (lower case) and the actuated joint names.

    Raises:
        DescriptionError: Bad YAML, a missing or unknown key, or a value of the wrong kind.
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        element = f"line {mark.line + 1}" if mark is not None else "yaml"
        raise DescriptionError(f"{source}: not valid YAML ({element}): {exc}", path=source,
                               element=element) from exc
    if not isinstance(data, dict):
        raise DescriptionError(f"{source}: top level must be a mapping with keys {list(_SIDECAR_KEYS)}",
                               path=source, element="top level")
    unknown = [k for k in data if k not in _SIDECAR_KEYS]
    if unknown:
        raise DescriptionError(f"{source}: unknown keys {unknown}; known keys: {list(_SIDECAR_KEYS)}",
                               path=source, element=str(unknown[0]), available=_SIDECAR_KEYS)
    for key in ("closed_loop", "name_mot"):
        if key not in data:
            raise DescriptionError(f"{source}: missing key {key!r}", path=source, element=key)
    loops = data["closed_loop"]
    if not isinstance(loops, list):
        raise DescriptionError(f"{source}: closed_loop must be a list of [frame_a, frame_b] pairs",
                               path=source, element="closed_loop")
    pairs = []
    for i, pair in enumerate(loops):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(n, str) for n in pair)):
            raise DescriptionError(
                f"{source}: closed_loop[{i}] must be a pair of frame names, got {pair!r}",
                path=source, element=f"closed_loop[{i}]",
            )
        pairs.append((pair[0], pair[1]))
    types_in = data.get("type", ["6d"] * len(pairs))
    if not isinstance(types_in, list) or len(types_in) != len(pairs):
        raise DescriptionError(
            f"{source}: type must be a list with one entry per closed_loop pair ({len(pairs)}), "
            f"got {types_in!r}", path=source, element="type",
        )
    types = []
    for i, t in enumerate(types_in):
        if not isinstance(t, str) or t.lower() not in _CONTACT_TYPES:
            raise DescriptionError(f"{source}: type[{i}] must be '6d' or '3d', got {t!r}", path=source,
                                   element=f"type[{i}]", available=tuple(_CONTACT_TYPES))
        types.append(t.lower())
    mot = data["name_mot"]
    if not (isinstance(mot, list) and all(isinstance(n, str) for n in mot)):
        raise DescriptionError(f"{source}: name_mot must be a list of joint names, got {mot!r}",
                               path=source, element="name_mot")
    for key in ("joint_name", "joint_type"):
        value = data.get(key, [])
        if value not in ([], None):
            raise DescriptionError(
                f"{source}: {key} = {value!r}: joint replacement (SPHERICAL, CARDAN, ...) is not "
                "supported by this loader; leave it empty", path=source, element=key,
            )
    return _Sidecar(tuple(pairs), tuple(types), tuple(mot))


# Loaders ------------------------------------------------------------------------------------
def _actuation(model: pin.Model, names: Sequence[str], source: str) -> Actuation:
    joints = list(model.names)
    ids, idx_q, idx_v = [], [], []
    for i, name in enumerate(names):
        if name not in joints:
            raise DescriptionError(
                f"{source}: name_mot[{i}] = {name!r} is not a joint of the model; joints: "
                f"{', '.join(joints[1:])}", path=source, element=f"name_mot[{i}]", available=tuple(joints[1:]),
            )
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq != 1 or joint.nv != 1:
            raise DescriptionError(f"{source}: actuated joint {name!r} must have one coordinate",
                                   path=source, element=f"name_mot[{i}]")
        ids.append(int(jid))
        idx_q.append(int(joint.idx_q))
        idx_v.append(int(joint.idx_v))
    selection = np.zeros((len(names), model.nv))
    selection[np.arange(len(names)), idx_v] = 1.0
    selection.flags.writeable = False
    return Actuation(tuple(names), tuple(ids), tuple(idx_q), tuple(idx_v), int(model.nq), int(model.nv),
                     selection)


def _constraints(model: pin.Model, sidecar: _Sidecar, source: str) -> list[pin.RigidConstraintModel]:
    frames = tuple(f.name for f in model.frames)
    out = []
    for i, ((a, b), kind) in enumerate(zip(sidecar.pairs, sidecar.types, strict=True)):
        for j, name in enumerate((a, b)):
            if not model.existFrame(name):
                raise DescriptionError(
                    f"{source}: closed_loop[{i}][{j}] names frame {name!r}, which the model does not "
                    f"have; frames: {', '.join(frames)}",
                    path=source, element=f"closed_loop[{i}][{j}]", available=frames,
                )
        fa, fb = model.frames[model.getFrameId(a)], model.frames[model.getFrameId(b)]
        cm = pin.RigidConstraintModel(
            _CONTACT_TYPES[kind], model, fa.parentJoint, fa.placement, fb.parentJoint, fb.placement,
            pin.ReferenceFrame.LOCAL,
        )
        cm.name = weld_name(a, b)  # Gepetto's naming
        out.append(cm)
    return out


def massless_joints(model: pin.Model) -> tuple[str, ...]:
    """Joints whose whole subtree carries no mass and no rotational inertia.

    Their rows and columns of the joint-space inertia matrix vanish (here the U joints of
    limbs 1 and 2, whose crosses and end bodies are massless), so ``aba`` and
    ``constraintDynamics`` meet a zero pivot and return NaN. Giving these joints a tiny
    ``model.armature`` (say 1e-12) makes forward dynamics well defined; inverse dynamics
    through the closure null space needs nothing.

    Args:
        model: A Pinocchio model.

    Returns:
        The joint names, in model order.
    """
    names = []
    for i in range(1, model.njoints):
        subtree = model.subtrees[i]
        if all(model.inertias[j].mass == 0.0 and not np.any(model.inertias[j].inertia) for j in subtree):
            names.append(model.names[i])
    return tuple(names)


def load_pinocchio(
    params: Parameters | None = None,
    *,
    urdf_path: str | Path | None = None,
    sidecar_path: str | Path | None = None,
    package_dirs: Sequence[str] | None = None,
) -> PinocchioDescription:
    """Load the robot into Pinocchio: tree model, loop closures, actuation and geometry.

    Args:
        params: A parameter set; its URDF is generated in memory. ``None`` (and no
            ``urdf_path``) loads the packaged paper-set files.
        urdf_path: A URDF file to load instead (then ``params`` must be ``None``).
        sidecar_path: The loop-closure sidecar; default: the ``.yaml`` file beside the URDF
            when there is one (the packaged one for the packaged URDF), else the generated one.
        package_dirs: Folders for ``package://`` mesh URIs; default :func:`description.package_dirs`
            plus the URDF's folder.

    Returns:
        A :class:`PinocchioDescription` ``(model, constraint_models, actuation, visual_model,
        collision_model)``.

    Raises:
        DescriptionError: Malformed URDF or sidecar (naming the file and element), a closure
            frame or actuated joint the model does not have (listing those it has), or a mesh
            Pinocchio cannot find.
        InputError: Both ``params`` and ``urdf_path`` were given.
    """
    urdf, urdf_source, sidecar_str, sidecar_source, base_dir = _sources(params, urdf_path, sidecar_path)
    validate_urdf(urdf, urdf_source)
    sidecar = parse_sidecar(sidecar_str, sidecar_source)
    dirs = list(description.package_dirs() if package_dirs is None else package_dirs)
    if base_dir is not None:
        dirs.append(str(base_dir))
    try:
        model = pin.buildModelFromXML(urdf)
    except (RuntimeError, ValueError) as exc:
        raise DescriptionError(f"{urdf_source}: Pinocchio cannot build the model: {exc}", path=urdf_source,
                               element="model") from exc
    geometry = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        try:
            geometry.append(pin.buildGeomFromUrdfString(model, urdf, kind, package_dirs=dirs))
        except (RuntimeError, ValueError) as exc:
            raise DescriptionError(f"{urdf_source}: Pinocchio cannot load the {kind} geometry: {exc}",
                                   path=urdf_source, element="mesh", available=tuple(dirs)) from exc
    constraint_models = _constraints(model, sidecar, sidecar_source)
    actuation = _actuation(model, sidecar.name_mot, sidecar_source)
    logger.debug("loaded %s: nq=%d, %d closures", urdf_source, model.nq, len(constraint_models))
    return PinocchioDescription(model, constraint_models, actuation, geometry[0], geometry[1])


def load_yourdfpy(
    params: Parameters | None = None,
    *,
    urdf_path: str | Path | None = None,
    package_dirs: Sequence[str] | None = None,
    load_meshes: bool = True,
) -> Any:
    """Load the robot tree into yourdfpy (for forward kinematics and scenes without Pinocchio).

    Args:
        params: A parameter set; its URDF is generated in memory. ``None`` (and no
            ``urdf_path``) loads the packaged paper-set URDF.
        urdf_path: A URDF file to load instead (then ``params`` must be ``None``).
        package_dirs: Folders for ``package://`` URIs; default :func:`description.package_dirs`.
        load_meshes: Load the visual meshes (off for kinematics only).

    Returns:
        A ``yourdfpy.URDF``; its configuration is set by joint name with ``update_cfg``.

    Raises:
        DescriptionError: Malformed URDF, or a mesh URI that does not resolve.
        InputError: Both ``params`` and ``urdf_path`` were given.
    """
    import yourdfpy

    if params is not None and urdf_path is not None:
        raise InputError("give either params or urdf_path, not both", name="urdf_path")
    if params is not None:
        text = description.urdf_text(params)
        source, base_dir = f"<URDF generated from parameter set {params.name!r}>", Path(".")
    else:
        path = Path(urdf_path) if urdf_path is not None else description.packaged_urdf_path()
        text, source, base_dir = _read(path), str(path), path.parent
    root = validate_urdf(text, source)
    dirs = list(description.package_dirs() if package_dirs is None else package_dirs)
    if load_meshes:
        for mesh in root.iter("mesh"):
            description.resolve_mesh_uri(mesh.get("filename", ""), base_dir, dirs)

    def handler(fname: str) -> str:
        return str(description.resolve_mesh_uri(fname, base_dir, dirs))

    return yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), filename_handler=handler,
                              load_meshes=load_meshes, build_scene_graph=True)
