"""Browser viewer of the 2PRU-UPR robot: live in a browser, as an offline HTML file, or in Jupyter.

The robot is drawn by Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer` from the
package's own URDF and meshes (:func:`pru_upr.pinocchio.loader.load_pinocchio`), posed along a
:class:`~pru_upr.trajectory.Trajectory` by the closed-form tree configuration
(:func:`pru_upr.kinematics.joint_positions`, matched to the model's joints by name). Overlays:

* actuator forces of one or more solvers, one arrow per actuator and solver, drawn along the
  actuator's axis at its moving part: actuator 1 along +y at B1 (slider 1), actuator 2 along -y at
  B2 (slider 2), actuator 3 along B3->A3 at A3 (piston 3). An arrow points along the axis when
  the force is positive (it pushes the actuator's coordinate up) and against it when negative;
  its length is ``|tau| * force_scale``. The arrows of different solvers sit side by side;
* the path of the tool point o' (a line) and a marker that follows it;
* the platform frame (u, v, w drawn red, green, blue);
* optionally an ellipsoid at the platform centre o, e.g. a dynamic manipulability ellipsoid.

Three ways to show it:

* :func:`serve` starts a meshcat server on 127.0.0.1 only, prints nothing but logs (and passes
  to ``on_ready``) the URL, plays the motion in real time (``speed`` times faster), optionally in
  a loop, and stops the server on return, on Ctrl-C, on SIGTERM and at interpreter exit. On
  Linux the server also dies when this process is killed outright.
* :func:`export_html` writes one self-contained HTML file (meshcat's ``static_html()`` with a
  meshcat animation) that plays offline.
* :func:`show_inline` returns an :class:`IPython.display.HTML` that renders the same scene in a
  notebook cell.

Every input is checked, and the whole trajectory is checked against the workspace, before any
server starts.
"""

from __future__ import annotations

import contextlib
import functools
import html
import logging
import math
import signal
import threading
import time
import warnings
import webbrowser
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import zmq
from meshcat.animation import Animation
from meshcat.visualizer import ViewerWindow
from numpy.typing import ArrayLike, NDArray
from pinocchio.visualize import MeshcatVisualizer

from pru_upr import kinematics
from pru_upr._meshcat_server import MeshcatServer
from pru_upr.errors import DescriptionError, InputError, ViewerError, WorkspaceError
from pru_upr.parameters import Parameters
from pru_upr.pinocchio.loader import load_pinocchio

if TYPE_CHECKING:
    from IPython.display import HTML

    from pru_upr.trajectory import Trajectory

__all__ = [
    "DEFAULT_FPS",
    "FORCE_COLORS",
    "export_html",
    "scene_html",
    "serve",
    "show_inline",
]

logger = logging.getLogger(__name__)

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
#: Camera: the point it orbits (m, fixed frame) and its offset from that point (m).
CAMERA_TARGET = (0.05, 0.0, 0.1)
CAMERA_OFFSET = (0.5, -0.4, 0.26)
#: Seconds the client waits for any answer of the server before it gives up.
ZMQ_TIMEOUT = 30.0
#: Seconds the live view holds the last pose before a loop starts over.
LOOP_PAUSE = 0.5

# Frames of the URDF the overlays are attached to (see pru_upr.description).
_SLIDER_FRAMES = ("slider_1", "slider_2")
_PISTON_FRAME = "piston_3"
_PLATFORM_FRAME = "platform"
_TOOL_FRAME = "tool"


# --------------------------------------------------------------------------------------------
# Scene description: everything the viewer sends, computed before any server starts
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Track:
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
class _Scene:
    """What the viewer draws.

    Attributes:
        model: Pinocchio model of the tree.
        visual_model: Its visual geometry.
        times: (K,) playback times of the frames (s, from 0).
        samples: (K,) index of the trajectory sample shown at each frame.
        objects: Overlay objects as (path, meshcat object) pairs.
        tracks: Poses of the robot's visuals and of the overlays at each frame.
        force_scale: Arrow length per unit force (m/N), 0 without forces.
        title: Title of the HTML page.
        legend: (label, 0xRRGGBB colour) of each overlay, for the page's key.
    """

    model: Any
    visual_model: Any
    times: Array
    samples: NDArray[np.intp]
    objects: tuple[tuple[str, Any], ...]
    tracks: tuple[_Track, ...]
    force_scale: float
    title: str
    legend: tuple[tuple[str, int], ...] = ()


def _robot_models(params: Parameters) -> tuple[Any, Any]:
    """Pinocchio tree model and visual model of the robot described by ``params``."""
    description = load_pinocchio(params)
    return description.model, description.visual_model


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


def _positive(value: float, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a positive number, got {value!r}", name=name) from exc
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{name} must be a positive finite number, got {x}", name=name)
    return x


def _schedule(t: Array, speed: float, fps: float) -> tuple[Array, NDArray[np.intp]]:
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


def _tree_configurations(model: Any, tree: Array) -> Array:
    """Pinocchio configurations (K, nq) from tree joint values (K, 12) in TREE_JOINT_NAMES order.

    Joints are matched by name; a revolute joint stored as (cos, sin) is handled too.

    Raises:
        DescriptionError: The model lacks one of the tree joints, or a joint has an unexpected
            number of coordinates.
    """
    names = tuple(model.names)
    q = np.tile(pin.neutral(model), (tree.shape[0], 1))
    for j, name in enumerate(kinematics.TREE_JOINT_NAMES):
        if name not in names:
            raise DescriptionError(
                f"the robot model has no joint {name!r}; the viewer needs the joints "
                f"{list(kinematics.TREE_JOINT_NAMES)}",
                element=name,
                available=names[1:],
            )
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[:, joint.idx_q] = tree[:, j]
        elif joint.nq == 2:
            q[:, joint.idx_q] = np.cos(tree[:, j])
            q[:, joint.idx_q + 1] = np.sin(tree[:, j])
        else:
            raise DescriptionError(
                f"joint {name!r} has {joint.nq} coordinates; the viewer expects 1 (or 2 for a "
                "continuous joint)",
                element=name,
            )
    return q


def _robot_poses(
    model: Any, visual_model: Any, q: Array
) -> tuple[list[_Track], dict[str, tuple[Array, Array]]]:
    """Placements of every visual geometry and of the overlay frames for configurations (K, nq).

    Returns:
        One track per visual geometry (with its mesh scale), and for each overlay frame name
        its origins (K, 3) and orientations (K, 3, 3).
    """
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
        _Track(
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
) -> tuple[list[tuple[str, Any]], list[_Track]]:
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
    objects: list[tuple[str, Any]] = []
    tracks: list[_Track] = []
    n_sets = len(forces)
    for s, (name, tau) in enumerate(forces.items()):
        color = FORCE_COLORS.get(name, PALETTE[s % len(PALETTE)])
        material = mg.MeshPhongMaterial(color=color)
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
            objects.append((f"{path}/shaft", mg.Mesh(mg.Cylinder(1.0, ARROW_SHAFT_RADIUS), material)))
            objects.append(
                (
                    f"{path}/head",
                    mg.Mesh(mg.Cylinder(ARROW_HEAD_LENGTH, radiusTop=0.0, radiusBottom=ARROW_HEAD_RADIUS),
                            material),
                )
            )
            ones = np.ones((k, 3))
            shaft_scale = np.column_stack([np.ones(k), length, np.ones(k)])
            tracks.append(_Track(f"{path}/shaft", base + 0.5 * length[:, None] * direction, rot, shaft_scale))
            tracks.append(
                _Track(f"{path}/head", base + (length + 0.5 * ARROW_HEAD_LENGTH)[:, None] * direction, rot, ones)
            )
    return objects, tracks


def _ellipsoid_frames(axes: Array) -> tuple[Array, Array]:
    """Orientation (K, 3, 3) and semi-axis lengths (K, 3) of the ellipsoids {A x : |x| <= 1}.

    With A = U S V^T (SVD), the ellipsoid is the unit sphere scaled by S and turned by U; the
    columns of A need not be orthogonal, and a rank-deficient A gives a flat ellipsoid.
    """
    u, s, _ = np.linalg.svd(axes)
    flip = np.linalg.det(u) < 0
    u[flip, :, 2] *= -1.0
    return u, np.maximum(s, MIN_SEMI_AXIS)


def _quaternions(rotation: Array) -> Array:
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


def _build_scene(
    trajectory: Trajectory,
    params: Parameters | None,
    forces: Mapping[str, ArrayLike] | None,
    ellipsoids: ArrayLike | None,
    *,
    speed: float,
    fps: float,
    force_scale: float | None,
    ellipsoid_scale: float,
) -> _Scene:
    """Check every input and compute every pose the viewer will send. Starts no server.

    Raises:
        InputError: Bad shapes, non-finite values, bad speed, fps or scales.
        WorkspaceError: A sample of the trajectory is out of reach (the first one is named).
        DescriptionError: The robot model lacks a joint or frame the viewer needs.
    """
    params = Parameters.paper() if params is None else params
    t, eta = _trajectory_arrays(trajectory)
    n = t.shape[0]
    speed = _positive(speed, "speed")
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
    if force_scale is None:
        peak = max((float(np.abs(f).max()) for f in force_sets.values()), default=0.0)
        force_scale = LONGEST_ARROW / peak if peak > 0 else 0.0
    elif force_scale != 0:
        force_scale = _positive(force_scale, "force_scale (m/N)")

    try:
        tree = kinematics.joint_positions(params.geometry, eta, params.limits)
    except WorkspaceError as exc:
        i = exc.index if exc.index is not None else 0
        raise WorkspaceError(
            f"cannot show this trajectory: it leaves the workspace at sample {i} (t = {t[i]:.6g} s): {exc}",
            limb=exc.limb,
            condition=exc.condition,
            value=exc.value,
            limit=exc.limit,
            index=i,
        ) from exc
    tree = tree.reshape(n, -1)

    times, samples = _schedule(t, speed, fps)
    model, visual_model = _robot_models(params)
    tracks, frames = _robot_poses(model, visual_model, _tree_configurations(model, tree[samples]))
    objects: list[tuple[str, Any]] = []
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
        objects.append(
            (
                f"{ROOT}/tool_path",
                mg.Line(mg.PointsGeometry(path.T.astype(np.float32)), mg.LineBasicMaterial(color=PATH_COLOR)),
            )
        )
    tool_p, tool_r = frames[_TOOL_FRAME]
    marker = mg.Mesh(mg.Sphere(TOOL_MARKER_RADIUS), mg.MeshPhongMaterial(color=PATH_COLOR))
    objects.append((f"{ROOT}/tool_marker", marker))
    tracks.append(_Track(f"{ROOT}/tool_marker", tool_p, tool_r, ones))

    plat_p, plat_r = frames[_PLATFORM_FRAME]
    objects.append((f"{ROOT}/platform_frame", mg.triad(TRIAD_LENGTH)))
    tracks.append(_Track(f"{ROOT}/platform_frame", plat_p, plat_r, ones))

    if axes is not None:
        rot, semi = _ellipsoid_frames(ellipsoid_scale * axes[samples])
        material = mg.MeshPhongMaterial(color=ELLIPSOID_COLOR, transparent=True, opacity=ELLIPSOID_OPACITY)
        objects.append((f"{ROOT}/ellipsoid", mg.Mesh(mg.Sphere(1.0), material)))
        tracks.append(_Track(f"{ROOT}/ellipsoid", plat_p, rot, semi))

    return _Scene(
        model=model,
        visual_model=visual_model,
        times=times,
        samples=samples,
        objects=tuple(objects),
        tracks=tuple(tracks),
        force_scale=float(force_scale),
        title=f"pru-upr: {n} samples over {t[-1] - t[0]:.4g} s",
        legend=_legend(force_sets, float(force_scale), axes is not None),
    )


def _legend(force_sets: Mapping[str, Array], force_scale: float, ellipsoid: bool) -> tuple[tuple[str, int], ...]:
    """The key of the overlays: one entry per force set, the tool path and the ellipsoid."""
    entries = [
        (
            f"{name} actuator forces (arrow {1e3 * force_scale * 100:.2g} mm per 100 N)",
            FORCE_COLORS.get(name, PALETTE[s % len(PALETTE)]),
        )
        for s, name in enumerate(force_sets)
    ]
    entries.append(("tool-point path o'", PATH_COLOR))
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


# --------------------------------------------------------------------------------------------
# Talking to the server
# --------------------------------------------------------------------------------------------
class _Window(ViewerWindow):  # type: ignore[misc]
    """meshcat's client window for a server we started, with timeouts and without prints.

    meshcat's own window prints the URL to stdout, waits forever for a dead server, and has no
    ``close`` (which is why ``Visualizer.close()`` raises in 0.3.2).
    """

    def __init__(self, zmq_url: str, web_url: str, timeout: float = ZMQ_TIMEOUT) -> None:
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._timeout_ms = int(timeout * 1000)
        self.connect_zmq()

    def connect_zmq(self) -> None:
        sock = self.context.socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        sock.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        sock.connect(self.zmq_url)
        self.zmq_socket = sock

    def close(self) -> None:
        self.zmq_socket.close(linger=0)


@contextlib.contextmanager
def _session(port: int | None) -> Iterator[tuple[MeshcatServer, Any]]:
    """A running loopback server and a meshcat Visualizer connected to it; both closed on exit."""
    server = MeshcatServer(port).start()
    window = None
    try:
        window = _Window(str(server.zmq_url), str(server.web_url))
        try:
            yield server, meshcat.Visualizer(window=window)
        except zmq.ZMQError as exc:
            state = "running" if server.running else "gone"
            raise ViewerError(f"lost contact with the meshcat server (pid {server.pid}, {state}): {exc}") from exc
    finally:
        if window is not None:
            window.close()
        server.stop()


def _set_view(vis: Any) -> None:
    """Aim the camera at the robot; hide meshcat's world axes and grid.

    The 0.5 m axes look like a part of the robot, and the grid showed as a strip at the horizon
    (the base plate is the floor).
    """
    vis["/Axes"].set_property("visible", False)
    vis["/Grid"].set_property("visible", False)
    # meshcat 0.3.2 has no set_cam_pos: move the camera rig to the target, then place the camera
    # in the rig's y-up frame, where fixed-frame (x, y, z) reads (x, z, -y).
    T = np.eye(4)
    T[:3, 3] = CAMERA_TARGET
    vis["/Cameras/default"].set_transform(T)
    x, y, z = CAMERA_OFFSET
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])


def _load(vis: Any, scene: _Scene) -> None:
    """Send the robot, the overlays, the camera and the first pose."""
    viz = MeshcatVisualizer(scene.model, None, scene.visual_model)
    viz.initViewer(viewer=vis)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.loadViewerModel(rootNodeName=ROOT)
    # Pinocchio reports a geometry it cannot load with a plain UserWarning and goes on.
    problems = [str(w.message) for w in caught if w.category is UserWarning]
    for w in caught:
        if w.category is not UserWarning:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    if problems:
        raise ViewerError("the robot's meshes could not all be loaded: " + "; ".join(problems))
    for path, obj in scene.objects:
        vis[path].set_object(obj)
    _set_view(vis)
    _show(vis, scene, 0)


def _show(vis: Any, scene: _Scene, k: int) -> None:
    """Pose every node as in frame k."""
    for track in scene.tracks:
        vis[track.path].set_transform(track.matrices[k])


def _animation(vis: Any, scene: _Scene, fps: float) -> Animation:
    """The motion as a meshcat animation; scale is animated only where it changes."""
    anim = Animation(default_framerate=fps)
    frames = scene.times * fps
    for track in scene.tracks:
        quat = _quaternions(track.rotation)
        scaled = bool(np.ptp(track.scale, axis=0).max() > 0)
        for k, frame in enumerate(frames):
            with anim.at_frame(vis, float(frame)) as f:
                node = f[track.path]
                node.set_property("position", "vector3", track.position[k].tolist())
                node.set_property("quaternion", "quaternion", quat[k].tolist())
                if scaled:
                    node.set_property("scale", "vector3", track.scale[k].tolist())
    return anim


def _wait_for_browser(vis: Any, server: MeshcatServer) -> None:
    """Block until a browser has opened the page; Ctrl-C and signals still get through."""
    sock = vis.window.zmq_socket
    sock.send(b"wait")
    while not sock.poll(250):
        if not server.running:
            raise ViewerError(f"the meshcat server (pid {server.pid}) exited while waiting for a browser")
    sock.recv()


def _play(vis: Any, scene: _Scene, loop: bool) -> None:
    """Show the frames at their playback times, skipping frames when late; loop if asked."""
    k_last = scene.times.size - 1
    while True:
        start = time.monotonic()
        for k in range(k_last + 1):
            now = time.monotonic() - start
            if k < k_last and now > scene.times[k + 1]:
                continue  # late: the next frame is already due
            if scene.times[k] > now:
                time.sleep(scene.times[k] - now)
            _show(vis, scene, k)
        if not loop:
            return
        time.sleep(LOOP_PAUSE)


@contextlib.contextmanager
def _exit_on_termination() -> Iterator[None]:
    """Turn SIGTERM and SIGHUP into SystemExit(128 + signal) so that cleanup code runs.

    Python's default for these signals ends the process without running ``finally`` blocks or
    atexit handlers. SIGINT already raises KeyboardInterrupt. Only the main thread may install
    handlers; elsewhere this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    sigs = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    previous = {s: signal.signal(s, handler) for s in sigs}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------
def serve(
    trajectory: Trajectory,
    params: Parameters | None = None,
    forces: Mapping[str, ArrayLike] | None = None,
    ellipsoids: ArrayLike | None = None,
    *,
    loop: bool = False,
    speed: float = 1.0,
    port: int | None = None,
    open_browser: bool = False,
    wait_for_browser: bool = True,
    fps: float = DEFAULT_FPS,
    force_scale: float | None = None,
    ellipsoid_scale: float = 1.0,
    on_ready: Callable[[str], None] | None = None,
) -> None:
    """Play a trajectory in the browser, live, until it ends (or, with ``loop``, until stopped).

    Starts a meshcat server bound to 127.0.0.1, logs its URL (and passes it to ``on_ready``),
    optionally opens a browser, waits for a browser to connect (unless told not to), then plays.
    Ctrl-C stops playback and returns normally; SIGTERM and SIGHUP stop it and raise
    ``SystemExit(128 + signal)``. In every case the server is stopped before this returns, and
    on Linux it also dies if this process is killed.

    Args:
        trajectory: The motion, a :class:`~pru_upr.trajectory.Trajectory` (t (N,) s, eta (N, 3)).
        params: Parameter set of the robot (default: the paper's).
        forces: Actuator forces per solver, name -> (N, 3) array (N), e.g.
            ``{"screw": tau_screw, "pinocchio": tau_pinocchio}``.
        ellipsoids: (N, 3, 3) ellipsoid at the platform centre: column k of ``ellipsoids[i]`` is
            the k-th semi-axis at sample i (m in the scene, after ``ellipsoid_scale``).
        loop: Start over at the end, until interrupted.
        speed: Playback speed relative to real time (2.0 plays twice as fast).
        port: Web port; ``None`` takes the first free port from 7000 on. An explicit port that
            is in use is an error.
        open_browser: Open the system's web browser on the URL.
        wait_for_browser: Start playing only once a browser shows the page.
        fps: Frames per second of playback.
        force_scale: Arrow length per unit force (m/N); default: the largest force is drawn
            :data:`LONGEST_ARROW` long.
        ellipsoid_scale: Factor applied to ``ellipsoids``.
        on_ready: Called with the URL once the scene is loaded, e.g. ``print``.

    Raises:
        InputError: Malformed inputs.
        WorkspaceError: The trajectory leaves the workspace (raised before any server starts).
        ViewerError: The server could not start (port in use, ...) or stopped answering.
    """
    scene = _build_scene(
        trajectory, params, forces, ellipsoids, speed=speed, fps=fps, force_scale=force_scale,
        ellipsoid_scale=ellipsoid_scale,
    )
    with _exit_on_termination(), _session(port) as (server, vis):
        try:
            _load(vis, scene)
            url = str(server.web_url)
            logger.info("viewer ready at %s (server pid %s)", url, server.pid)
            if on_ready is not None:
                on_ready(url)
            if open_browser:
                webbrowser.open(url, new=2)
            if wait_for_browser:
                logger.info("waiting for a browser to open %s", url)
                _wait_for_browser(vis, server)
            _play(vis, scene, loop)
        except KeyboardInterrupt:
            logger.info("interrupted; stopping the viewer")


def scene_html(
    trajectory: Trajectory,
    params: Parameters | None = None,
    forces: Mapping[str, ArrayLike] | None = None,
    ellipsoids: ArrayLike | None = None,
    *,
    loop: bool = True,
    speed: float = 1.0,
    fps: float = DEFAULT_FPS,
    force_scale: float | None = None,
    ellipsoid_scale: float = 1.0,
) -> str:
    """The animated scene as one self-contained HTML page (no network needed to view it).

    Arguments as for :func:`serve`; ``loop`` repeats the animation forever, otherwise it plays
    once and holds the last pose. A short-lived loopback server is used to assemble the page.

    Returns:
        The HTML text.

    Raises:
        InputError, WorkspaceError, DescriptionError: As :func:`serve`, before any server starts.
        ViewerError: The server could not start.
    """
    scene = _build_scene(
        trajectory, params, forces, ellipsoids, speed=speed, fps=fps, force_scale=force_scale,
        ellipsoid_scale=ellipsoid_scale,
    )
    with _session(None) as (_server, vis):
        _load(vis, scene)
        if scene.times.size > 1:
            repetitions = math.inf if loop else 1
            vis.set_animation(_animation(vis, scene, float(fps)), play=True, repetitions=repetitions)
        page = vis.static_html()
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(scene.title)}</title>", 1)
    return page.replace("<body>", "<body>" + legend_html(scene.legend, scene.title), 1)


def export_html(
    trajectory: Trajectory,
    path: str | Path,
    params: Parameters | None = None,
    forces: Mapping[str, ArrayLike] | None = None,
    ellipsoids: ArrayLike | None = None,
    **options: Any,
) -> Path:
    """Write the animated scene to a self-contained HTML file.

    Args:
        trajectory: The motion.
        path: File to write (its folder must exist).
        params: Parameter set (default: the paper's).
        forces: Actuator forces per solver, name -> (N, 3) (N).
        ellipsoids: (N, 3, 3) ellipsoid semi-axes at the platform centre.
        **options: ``loop``, ``speed``, ``fps``, ``force_scale``, ``ellipsoid_scale`` as in
            :func:`scene_html`.

    Returns:
        The path written.

    Raises:
        ViewerError: The file cannot be written, or the server could not start.
    """
    page = scene_html(trajectory, params, forces, ellipsoids, **options)
    out = Path(path)
    try:
        out.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise ViewerError(f"cannot write the viewer page to {out}: {exc}") from exc
    logger.info("wrote %s (%.1f MB)", out, len(page) / 1e6)
    return out


def show_inline(
    trajectory: Trajectory,
    params: Parameters | None = None,
    forces: Mapping[str, ArrayLike] | None = None,
    ellipsoids: ArrayLike | None = None,
    *,
    height: int = 480,
    **options: Any,
) -> HTML:
    """The animated scene for a Jupyter cell: make it the cell's last expression.

    The page is embedded in an ``<iframe srcdoc>``, so it works with the kernel on another
    machine and keeps working after the kernel stops; no server stays behind.

    Args:
        trajectory: The motion.
        params: Parameter set (default: the paper's).
        forces: Actuator forces per solver, name -> (N, 3) (N).
        ellipsoids: (N, 3, 3) ellipsoid semi-axes at the platform centre.
        height: Height of the cell's view (px).
        **options: As for :func:`scene_html`.

    Returns:
        An :class:`IPython.display.HTML` object.
    """
    from IPython.display import HTML

    page = scene_html(trajectory, params, forces, ellipsoids, **options)
    srcdoc = html.escape(page, quote=True)
    return HTML(
        f'<div style="height: {int(height)}px; width: 100%; overflow: hidden; resize: both">'
        f'<iframe srcdoc="{srcdoc}" style="width: 100%; height: 100%; border: none"></iframe></div>'
    )
