"""The viewer's scene, computed before anything is drawn: poses, arrows, colours, the path.

Everything the viewer shows is computed here as numpy arrays and plain descriptions
(:class:`Shape`), so it can be checked against the kinematics without a server, a browser or
meshcat (this module imports neither meshcat nor zmq). The robot's bodies are posed from the
Pinocchio model of a :class:`~pru_upr.robot.Robot` (its ``pinocchio`` property: the viewer
builds no model of its own), configured by
:meth:`~pru_upr.pinocchio.ClosedLoopModel.tree_configuration` (the one place where the tree joint
values are matched to the model's joints by name). The transport, :mod:`pru_upr.viewer.transport`,
turns a :class:`Scene` into meshcat commands.

Overlays, each a :class:`Shape` with a :class:`Track` of poses per playback frame:

* actuator forces of one or more solvers, one arrow (shaft and head) per actuator and solver,
  along the actuator's axis at its moving part: actuator 1 along +y at B1 (slider 1), actuator
  2 along -y at B2 (slider 2), actuator 3 along B3->A3 at A3 (piston 3); it points along the
  axis when the force is positive and against it when negative, ``|tau| * force_scale`` long,
  and the arrows of different solvers sit side by side;
* the path of the tool point o' (a line) and a marker that follows it;
* the platform frame (a triad);
* optionally an ellipsoid at the platform centre o (e.g. a dynamic manipulability ellipsoid).
"""

from __future__ import annotations

import functools
import html
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics, topology
from pru_upr.errors import DescriptionError, InputError, SingularityError, WorkspaceError
from pru_upr.parameters import Parameters
from pru_upr.robot import Robot

if TYPE_CHECKING:
    from pru_upr.trajectory import Trajectory

Array = NDArray[np.float64]

#: Name of the scene node that holds everything this module draws.
ROOT = "pru_upr"
#: Frames per second of playback, live and in the HTML animation.
DEFAULT_FPS = 30.0
#: Arrow colours (0xRRGGBB) of the two solvers the package ships; other names get PALETTE colours.
FORCE_COLORS: dict[str, int] = {"screw": 0xE7298A, "pinocchio": 0x17BECF}
#: Colours for force sets with other names, in order.
PALETTE: tuple[int, ...] = (0x7570B3, 0x66A61E, 0xE6AB02, 0xA6761D)
#: Colour of the tool-point path and marker.
PATH_COLOR = 0xFFD400
#: Colour of a reference tool path drawn beside the actual one (``reference=``).
REFERENCE_COLOR = 0x00B4FF
#: Colour and opacity of the ellipsoid.
ELLIPSOID_COLOR = 0x9467BD
ELLIPSOID_OPACITY = 0.35
#: Length (m) of the longest force arrow when ``force_scale`` is not given.
LONGEST_ARROW = 0.15
#: Distance (m) between the arrows of two solvers on one actuator.
ARROW_SPACING = 0.016
#: Shaft radius, head length and head radius of the arrows (m).
ARROW_SHAFT_RADIUS = 0.003
ARROW_HEAD_LENGTH = 0.018
ARROW_HEAD_RADIUS = 0.008
#: Shortest drawn shaft (m): keeps the transform invertible when a force is zero.
MIN_ARROW_LENGTH = 1e-4
#: Smallest drawn ellipsoid semi-axis (m), for the same reason.
MIN_SEMI_AXIS = 1e-6
#: Length (m) of the axes of the platform triad, radius (m) of the tool marker.
TRIAD_LENGTH = 0.12
TOOL_MARKER_RADIUS = 0.005
#: Points of the tool path line at most (the trajectory is decimated beyond that).
MAX_PATH_POINTS = 2000

# Frames of the URDF the overlays are attached to (see pru_upr.description).
_SLIDER_FRAMES = topology.SLIDER_FRAMES
_PISTON_FRAME = topology.PISTON_FRAME
_PLATFORM_FRAME = topology.PLATFORM_FRAME
_TOOL_FRAME = topology.TOOL_FRAME



# --------------------------------------------------------------------------------------------
# Scene description: everything the viewer sends, computed before any server starts
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Track:
    """Poses of one scene node at the K frames of the playback.

    Attributes:
        path: Node path below the meshcat root.
        position: (K, 3) positions (m, fixed frame).
        rotation: (K, 3, 3) orientations.
        scale: (K, 3) scale factors along the node's axes.
    """

    path: str
    position: Array
    rotation: Array
    scale: Array

    @functools.cached_property
    def matrices(self) -> Array:
        """Homogeneous transforms (K, 4, 4): rotation times scale, then translation."""
        k = self.position.shape[0]
        T = np.zeros((k, 4, 4))
        T[:, :3, :3] = self.rotation * self.scale[:, None, :]
        T[:, :3, 3] = self.position
        T[:, 3, 3] = 1.0
        return T




@dataclass(frozen=True)
class Shape:
    """One overlay object, described without the transport (meshcat builds it from this).

    Attributes:
        kind: ``"cylinder"`` (along its y axis, ``size = (length, radius)``), ``"cone"``
            (along y, tip at +y, ``size = (length, base radius)``), ``"sphere"``
            (``size = (radius,)``), ``"line"`` (through ``points``) or ``"triad"`` (red, green,
            blue axes, ``size = (length,)``).
        color: 0xRRGGBB.
        size: Dimensions (m), as ``kind`` says.
        opacity: 1 for opaque.
        points: (P, 3) float32 points of a line (m, fixed frame); None for the other kinds.
    """

    kind: str
    color: int = 0xFFFFFF
    size: tuple[float, ...] = ()
    opacity: float = 1.0
    points: NDArray[np.float32] | None = None


@dataclass(frozen=True)
class Scene:
    """What the viewer draws.

    Attributes:
        model: Pinocchio model of the tree (the Robot's).
        visual_model: Its visual geometry.
        times: (K,) playback times of the frames (s, from 0).
        samples: (K,) index of the trajectory sample shown at each frame.
        objects: Overlay objects as (path, :class:`Shape`) pairs.
        tracks: Poses of the robot's visuals and of the overlays at each frame.
        force_scale: Arrow length per unit force (m/N), 0 without forces.
        title: Title of the HTML page.
        legend: (label, 0xRRGGBB colour) of each overlay, for the page's key.
    """

    model: Any
    visual_model: Any
    times: Array
    samples: NDArray[np.intp]
    objects: tuple[tuple[str, Shape], ...]
    tracks: tuple[Track, ...]
    force_scale: float
    title: str
    legend: tuple[tuple[str, int], ...] = ()




def _robot(robot: Robot | Parameters | None) -> Robot:
    """The Robot whose model is drawn: ``robot`` itself, or a new one for a parameter set."""
    if isinstance(robot, Robot):
        return robot
    if robot is not None and not isinstance(robot, Parameters):
        raise InputError(
            f"the robot must be a pru_upr.Robot or a pru_upr.Parameters, got {type(robot).__name__}", name="params"
        )
    return Robot(robot)


def robot_models(robot: Robot | Parameters | None) -> tuple[Any, Any]:
    """Pinocchio tree model and visual model of a Robot (its ``pinocchio`` model) or parameter set."""
    cl = _robot(robot).pinocchio
    return cl.model, cl.visual_model



def _finite_array(value: ArrayLike, name: str, shape: tuple[int, ...]) -> Array:
    try:
        a = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array of shape {shape}: {exc}", name=name) from exc
    if a.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {a.shape}", name=name, shape=a.shape)
    if not np.isfinite(a).all():
        i = int(np.argwhere(~np.isfinite(a))[0][0])
        raise InputError(f"{name} is not finite at sample {i}", name=name, shape=a.shape)
    return a


#: Playback speeds accepted, exclusive (times real time): 1e-3 plays a 0.6 s motion in 10 minutes.
SPEED_RANGE: tuple[float, float] = (1e-3, 1e3)


def _positive(value: float, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a positive number, got {value!r}", name=name) from exc
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{name} must be a positive finite number, got {x}", name=name)
    return x


def schedule(t: Array, speed: float, fps: float) -> tuple[Array, NDArray[np.intp]]:
    """Playback times (K,) of the frames, and the sample (K,) nearest to each.

    Frames are 1/fps apart in playback time; playback time tau shows trajectory time
    t[0] + speed * tau. The last sample always gets the last frame.
    """
    duration = (t[-1] - t[0]) / speed
    times = np.arange(0.0, duration, 1.0 / fps)
    if times.size == 0 or duration - times[-1] > 1e-9:
        times = np.append(times, duration)
    if t.size == 1:
        return times, np.zeros(1, dtype=np.intp)
    target = t[0] + speed * times
    hi = np.clip(np.searchsorted(t, target), 1, t.size - 1)
    lo = hi - 1
    nearest = np.where(t[hi] - target < target - t[lo], hi, lo).astype(np.intp)
    nearest[-1] = t.size - 1
    return times, nearest




def _robot_poses(
    model: Any, visual_model: Any, q: Array
) -> tuple[list[Track], dict[str, tuple[Array, Array]]]:
    """Placements of every visual geometry and of the overlay frames for configurations (K, nq).

    Returns:
        One track per visual geometry (with its mesh scale), and for each overlay frame name
        its origins (K, 3) and orientations (K, 3, 3).
    """
    import pinocchio as pin  # the model is a Pinocchio one: it comes with the Robot

    data = model.createData()
    visual_data = visual_model.createData()
    frame_names = (*_SLIDER_FRAMES, _PISTON_FRAME, _PLATFORM_FRAME, _TOOL_FRAME)
    missing = [f for f in frame_names if not model.existFrame(f)]
    if missing:
        raise DescriptionError(
            f"the robot model has no frame(s) {missing}; the overlays need {list(frame_names)}",
            element=missing[0],
            available=tuple(f.name for f in model.frames),
        )
    frame_ids = [model.getFrameId(f) for f in frame_names]
    k, n_geom = q.shape[0], len(visual_model.geometryObjects)
    g_pos, g_rot = np.empty((k, n_geom, 3)), np.empty((k, n_geom, 3, 3))
    f_pos, f_rot = np.empty((k, len(frame_ids), 3)), np.empty((k, len(frame_ids), 3, 3))
    # Pinocchio's forward kinematics is one configuration per call; K is the number of frames.
    for i in range(k):
        pin.framesForwardKinematics(model, data, q[i])
        pin.updateGeometryPlacements(model, data, visual_model, visual_data)
        for g, placement in enumerate(visual_data.oMg):
            g_pos[i, g], g_rot[i, g] = placement.translation, placement.rotation
        for f, fid in enumerate(frame_ids):
            f_pos[i, f], f_rot[i, f] = data.oMf[fid].translation, data.oMf[fid].rotation
    tracks = [
        Track(
            f"{ROOT}/visuals/{obj.name}",
            g_pos[:, g],
            g_rot[:, g],
            np.tile(np.asarray(obj.meshScale, dtype=np.float64), (k, 1)),
        )
        for g, obj in enumerate(visual_model.geometryObjects)
    ]
    frames = {name: (f_pos[:, f], f_rot[:, f]) for f, name in enumerate(frame_names)}
    return tracks, frames



def _arrow_frames(direction: Array, lateral: Array) -> Array:
    """Rotations (K, 3, 3) whose y axis is ``direction`` and x axis ``lateral`` (both unit, orthogonal)."""
    return np.stack([lateral, direction, np.cross(lateral, direction)], axis=-1)


def _force_overlays(
    frames: dict[str, tuple[Array, Array]], forces: dict[str, Array], force_scale: float
) -> tuple[list[tuple[str, Shape]], list[Track]]:
    """Arrow objects and their poses; ``forces[name]`` is (K, 3) at the playback frames."""
    (b1, r1), (b2, r2) = frames[_SLIDER_FRAMES[0]], frames[_SLIDER_FRAMES[1]]
    a3, r3 = frames[_PISTON_FRAME]
    e_x, e_y, e_z = np.eye(3)
    # Actuator i: anchor (K, 3), unit axis (K, 3) along which tau_i > 0 pushes, lateral unit (K, 3).
    actuators = (
        (b1, r1 @ e_y, r1 @ e_x),  # slider 1 moves along +y
        (b2, r2 @ e_y, r2 @ e_x),  # slider 2's frame is turned by pi about z: its +y is world -y
        (a3, r3 @ e_z, r3 @ e_y),  # piston 3 slides along B3->A3; its y axis is parallel to v
    )
    objects: list[tuple[str, Shape]] = []
    tracks: list[Track] = []
    n_sets = len(forces)
    for s, (name, tau) in enumerate(forces.items()):
        color = FORCE_COLORS.get(name, PALETTE[s % len(PALETTE)])
        offset = (s - 0.5 * (n_sets - 1)) * ARROW_SPACING
        for i, (anchor, axis, lateral) in enumerate(actuators):
            f = tau[:, i]
            sign = np.where(f < 0.0, -1.0, 1.0)[:, None]
            direction = sign * axis
            length = np.maximum(np.abs(f) * force_scale, MIN_ARROW_LENGTH)
            rot = _arrow_frames(direction, sign * lateral)
            base = anchor + offset * lateral
            k = f.shape[0]
            path = f"{ROOT}/forces/{name}/actuator_{i + 1}"
            objects.append((f"{path}/shaft", Shape("cylinder", color, (1.0, ARROW_SHAFT_RADIUS))))
            objects.append((f"{path}/head", Shape("cone", color, (ARROW_HEAD_LENGTH, ARROW_HEAD_RADIUS))))
            ones = np.ones((k, 3))
            shaft_scale = np.column_stack([np.ones(k), length, np.ones(k)])
            tracks.append(Track(f"{path}/shaft", base + 0.5 * length[:, None] * direction, rot, shaft_scale))
            tracks.append(
                Track(f"{path}/head", base + (length + 0.5 * ARROW_HEAD_LENGTH)[:, None] * direction, rot, ones)
            )
    return objects, tracks


def ellipsoid_frames(axes: Array) -> tuple[Array, Array]:
    """Orientation (K, 3, 3) and semi-axis lengths (K, 3) of the ellipsoids {A x : |x| <= 1}.

    With A = U S V^T (SVD), the ellipsoid is the unit sphere scaled by S and turned by U; the
    columns of A need not be orthogonal, and a rank-deficient A gives a flat ellipsoid.
    """
    u, s, _ = np.linalg.svd(axes)
    flip = np.linalg.det(u) < 0
    u[flip, :, 2] *= -1.0
    return u, np.maximum(s, MIN_SEMI_AXIS)


def quaternions(rotation: Array) -> Array:
    """Unit quaternions (K, 4), in three.js order (x, y, z, w), of rotations (K, 3, 3).

    Shepperd's method: of the four ways to get the quaternion, each sample uses the one with
    the largest square root, which keeps it accurate near half turns.
    """
    R = rotation
    r00, r11, r22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = r00 + r11 + r22
    # Sums and differences of the off-diagonal pairs.
    s01, s02, s12 = R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]
    d21, d02, d10 = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    case = np.argmax(np.stack([tr, r00, r11, r22], axis=-1), axis=-1)
    q = np.empty((R.shape[0], 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        for c, (root, build) in enumerate(
            (
                (1.0 + tr, lambda s: (d21 / s, d02 / s, d10 / s, s / 4)),  # s = 4 w
                (1.0 + r00 - r11 - r22, lambda s: (s / 4, s01 / s, s02 / s, d21 / s)),  # s = 4 x
                (1.0 - r00 + r11 - r22, lambda s: (s01 / s, s / 4, s12 / s, d02 / s)),  # s = 4 y
                (1.0 - r00 - r11 + r22, lambda s: (s02 / s, s12 / s, s / 4, d10 / s)),  # s = 4 z
            )
        ):
            pick = case == c
            q[pick] = np.stack(build(2.0 * np.sqrt(np.maximum(root, 0.0))), axis=-1)[pick]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)



def _trajectory_arrays(trajectory: Trajectory) -> tuple[Array, Array]:
    try:
        t = np.asarray(trajectory.t, dtype=np.float64)
        eta = np.asarray(trajectory.eta, dtype=np.float64)
    except AttributeError as exc:
        raise InputError(
            f"trajectory must be a pru_upr.trajectory.Trajectory (with t and eta), got {type(trajectory).__name__}",
            name="trajectory",
        ) from exc
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 1 or eta.shape != (n, 3) or not (np.isfinite(t).all() and np.isfinite(eta).all()):
        raise InputError(
            f"trajectory must have t (N,) and eta (N, 3), finite; got {t.shape} and {eta.shape}",
            name="trajectory",
            shape=eta.shape,
        )
    return t, eta


def build_scene(
    trajectory: Trajectory,
    robot: Robot | Parameters | None,
    forces: Mapping[str, ArrayLike] | None,
    ellipsoids: ArrayLike | None,
    *,
    speed: float,
    fps: float,
    force_scale: float | None,
    ellipsoid_scale: float,
    reference: ArrayLike | None = None,
) -> Scene:
    """Check every input and compute every pose the viewer will send. Starts no server.

    ``reference`` is an optional (M, 3) polyline (m), e.g. a reference tool path, drawn beside
    the trajectory's own tool path in :data:`REFERENCE_COLOR`.

    Raises:
        InputError: Bad shapes, non-finite values, bad speed, fps or scales.
        WorkspaceError: A sample of the trajectory is out of reach (the first one is named).
        SingularityError: A sample the solvers refuse (cond(J_d) limit, other assembly mode).
        DescriptionError: The robot model lacks a joint or frame the viewer needs.
    """
    robot = _robot(robot)
    params = robot.params
    t, eta = _trajectory_arrays(trajectory)
    n = t.shape[0]
    speed = _positive(speed, "speed")
    lo, hi = SPEED_RANGE
    if not lo < speed < hi:
        raise InputError(
            f"speed must lie in ({lo:g}, {hi:g}) times real time, got {speed:g}: this {t[-1] - t[0]:.3g} s "
            f"motion would play for {(t[-1] - t[0]) / speed:.3g} s",
            name="speed",
        )
    fps = _positive(fps, "fps")
    ellipsoid_scale = _positive(ellipsoid_scale, "ellipsoid_scale")
    force_sets: dict[str, Array] = {}
    if forces is not None:
        if not isinstance(forces, Mapping):
            raise InputError(
                'forces must map a solver name to an (N, 3) array, e.g. {"screw": tau_s, "pinocchio": tau_p}',
                name="forces",
            )
        for name, value in forces.items():
            force_sets[str(name)] = _finite_array(value, f"forces[{name!r}]", (n, 3))
    axes = None if ellipsoids is None else _finite_array(ellipsoids, "ellipsoids", (n, 3, 3))
    ref_path = None
    if reference is not None:
        ref_path = np.asarray(reference, dtype=np.float64)
        if ref_path.ndim != 2 or ref_path.shape[0] < 2 or ref_path.shape[1] != 3:
            raise InputError(f"reference must be an (M, 3) polyline with M >= 2, got shape {ref_path.shape}",
                             name="reference", shape=ref_path.shape)  # fmt: skip
        ref_path = _finite_array(ref_path, "reference", ref_path.shape)
        if ref_path.shape[0] > MAX_PATH_POINTS:
            keep = np.unique(np.linspace(0, ref_path.shape[0] - 1, MAX_PATH_POINTS).round().astype(np.intp))
            ref_path = ref_path[keep]
    if force_scale is None:
        peak = max((float(np.abs(f).max()) for f in force_sets.values()), default=0.0)
        force_scale = LONGEST_ARROW / peak if peak > 0 else 0.0
    elif force_scale != 0:
        force_scale = _positive(force_scale, "force_scale (m/N)")

    try:
        tree = kinematics.joint_positions(params.geometry, eta, params.limits)
    except WorkspaceError as exc:
        i = exc.index if exc.index is not None else 0
        raise exc.restated(
            f"cannot show this trajectory: it leaves the workspace at sample {i} (t = {t[i]:.6g} s): {exc}", i
        ) from exc
    tree = tree.reshape(n, -1)
    singular = kinematics.first_singularity(
        params.geometry, np.asarray(eta, dtype=np.float64).reshape(n, 3), params.limits.actuator_condition
    )
    if singular is not None:  # the solvers refuse it: so does the viewer, which shows their forces
        i = singular.index if singular.index is not None else 0
        raise SingularityError(
            f"cannot show this trajectory: at sample {i} (t = {t[i]:.6g} s): {singular}",
            kind=singular.kind,
            condition_number=singular.condition_number,
            limit=singular.limit,
            index=i,
        ) from singular

    times, samples = schedule(t, speed, fps)
    cl = robot.pinocchio
    model, visual_model = cl.model, cl.visual_model
    tracks, frames = _robot_poses(model, visual_model, np.asarray(cl.tree_configuration(eta[samples])))
    objects: list[tuple[str, Shape]] = []
    k = samples.size
    ones = np.ones((k, 3))

    if force_sets:
        arrow_objects, arrow_tracks = _force_overlays(
            frames, {name: f[samples] for name, f in force_sets.items()}, float(force_scale)
        )
        objects += arrow_objects
        tracks += arrow_tracks

    path = kinematics.tool_point(params.geometry, eta).reshape(n, 3)
    if n > MAX_PATH_POINTS:
        path = path[np.unique(np.linspace(0, n - 1, MAX_PATH_POINTS).round().astype(np.intp))]
    if n > 1:
        objects.append((f"{ROOT}/tool_path", Shape("line", PATH_COLOR, points=path.astype(np.float32))))
    if ref_path is not None:
        objects.append((f"{ROOT}/reference_path", Shape("line", REFERENCE_COLOR, points=ref_path.astype(np.float32))))
    tool_p, tool_r = frames[_TOOL_FRAME]
    objects.append((f"{ROOT}/tool_marker", Shape("sphere", PATH_COLOR, (TOOL_MARKER_RADIUS,))))
    tracks.append(Track(f"{ROOT}/tool_marker", tool_p, tool_r, ones))

    plat_p, plat_r = frames[_PLATFORM_FRAME]
    objects.append((f"{ROOT}/platform_frame", Shape("triad", size=(TRIAD_LENGTH,))))
    tracks.append(Track(f"{ROOT}/platform_frame", plat_p, plat_r, ones))

    if axes is not None:
        rot, semi = ellipsoid_frames(ellipsoid_scale * axes[samples])
        objects.append((f"{ROOT}/ellipsoid", Shape("sphere", ELLIPSOID_COLOR, (1.0,), opacity=ELLIPSOID_OPACITY)))
        tracks.append(Track(f"{ROOT}/ellipsoid", plat_p, rot, semi))

    return Scene(
        model=model,
        visual_model=visual_model,
        times=times,
        samples=samples,
        objects=tuple(objects),
        tracks=tuple(tracks),
        force_scale=float(force_scale),
        title=f"pru-upr: {n} samples over {t[-1] - t[0]:.4g} s",
        legend=_legend(force_sets, float(force_scale), axes is not None, ref_path is not None),
    )


def _legend(
    force_sets: Mapping[str, Array], force_scale: float, ellipsoid: bool, reference: bool = False
) -> tuple[tuple[str, int], ...]:
    """The key of the overlays: one entry per force set, the tool path, the reference path and the ellipsoid."""
    entries = [
        (
            f"{name} actuator forces (arrow {1e3 * force_scale * 100:.2g} mm per 100 N)",
            FORCE_COLORS.get(name, PALETTE[s % len(PALETTE)]),
        )
        for s, name in enumerate(force_sets)
    ]
    entries.append(("tool-point path o'", PATH_COLOR))
    if reference:
        entries.append(("reference tool path", REFERENCE_COLOR))
    if ellipsoid:
        entries.append(("manipulability ellipsoid", ELLIPSOID_COLOR))
    return tuple(entries)


def legend_html(legend: tuple[tuple[str, int], ...], title: str) -> str:
    """A small fixed key (HTML) naming the overlay colours, for the top-left corner of a page."""
    rows = "".join(
        f'<div><span style="display:inline-block;width:14px;height:10px;margin-right:6px;'
        f'background:#{color:06x}"></span>{html.escape(label)}</div>'
        for label, color in legend
    )
    return (
        '<div id="pru-upr-legend" style="position:fixed;top:8px;left:8px;z-index:10;padding:6px 10px;'
        "background:rgba(255,255,255,0.85);border-radius:4px;font:12px sans-serif;color:#222;"
        f'pointer-events:none"><div style="font-weight:bold;margin-bottom:2px">{html.escape(title)}</div>'
        f"{rows}</div>"
    )

