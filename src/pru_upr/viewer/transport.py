"""The meshcat transport of the viewer: the loopback server, live playback, the HTML page, Jupyter.

A :class:`~pru_upr.viewer.scene.Scene` (computed by :mod:`pru_upr.viewer.scene`, before any
server starts) is sent to a meshcat server started by the package itself
(:class:`pru_upr._meshcat_server.MeshcatServer`, bound to 127.0.0.1): the robot's meshes by
Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer`, the overlays as meshcat objects.
"""

from __future__ import annotations

import contextlib
import dataclasses
import html
import logging
import math
import signal
import threading
import time
import warnings
import webbrowser
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import zmq
from meshcat.animation import Animation
from meshcat.visualizer import ViewerWindow
from numpy.typing import ArrayLike
from pinocchio.visualize import MeshcatVisualizer

from pru_upr._meshcat_server import MeshcatServer
from pru_upr.errors import ViewerError
from pru_upr.parameters import Parameters
from pru_upr.robot import Robot
from pru_upr.viewer.scene import (
    DEFAULT_FPS,
    ROOT,
    Scene,
    Shape,
    build_scene,
    legend_html,
    quaternions,
)

if TYPE_CHECKING:
    from IPython.display import HTML

    from pru_upr.trajectory import Trajectory

logger = logging.getLogger("pru_upr.viewer")

#: Camera: the point it orbits (m, fixed frame) and its offset from that point (m).
CAMERA_TARGET = (0.05, 0.0, 0.1)
CAMERA_OFFSET = (0.5, -0.4, 0.26)
#: Seconds the client waits for any answer of the server before it gives up.
ZMQ_TIMEOUT = 30.0
#: Seconds the live view holds the last pose before a loop starts over.
LOOP_PAUSE = 0.5


def _meshcat_object(shape: Shape) -> Any:
    """The meshcat object drawing a :class:`~pru_upr.viewer.scene.Shape`."""
    if shape.kind == "triad":
        return mg.triad(shape.size[0])
    if shape.kind == "line":
        if shape.points is None:
            raise ViewerError("a line shape needs points")
        return mg.Line(mg.PointsGeometry(shape.points.T), mg.LineBasicMaterial(color=shape.color))
    if shape.opacity < 1.0:
        material = mg.MeshPhongMaterial(color=shape.color, transparent=True, opacity=shape.opacity)
    else:
        material = mg.MeshPhongMaterial(color=shape.color)
    if shape.kind == "cylinder":
        geometry = mg.Cylinder(shape.size[0], shape.size[1])
    elif shape.kind == "cone":
        geometry = mg.Cylinder(shape.size[0], radiusTop=0.0, radiusBottom=shape.size[1])
    elif shape.kind == "sphere":
        geometry = mg.Sphere(shape.size[0])
    else:
        raise ViewerError(f"the viewer cannot draw a shape of kind {shape.kind!r}")
    return mg.Mesh(geometry, material)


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
def _session(port: int | None, banner: str = "") -> Iterator[tuple[MeshcatServer, Any]]:
    """A running loopback server (its page topped by ``banner``) and a Visualizer on it; both closed on exit."""
    server = MeshcatServer(port, banner=banner).start()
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


def _load(vis: Any, scene: Scene) -> None:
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
    for path, shape in scene.objects:
        vis[path].set_object(_meshcat_object(shape))
    _set_view(vis)
    _show(vis, scene, 0)


def _show(vis: Any, scene: Scene, k: int) -> None:
    """Pose every node as in frame k."""
    for track in scene.tracks:
        vis[track.path].set_transform(track.matrices[k])


def _animation(vis: Any, scene: Scene, fps: float) -> Animation:
    """The motion as a meshcat animation; scale is animated only where it changes."""
    anim = Animation(default_framerate=fps)
    frames = scene.times * fps
    for track in scene.tracks:
        quat = quaternions(track.rotation)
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


def _play(vis: Any, scene: Scene, loop: bool) -> None:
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
    params: Robot | Parameters | None = None,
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
        params: The robot (a :class:`~pru_upr.robot.Robot`, whose Pinocchio model is drawn) or
            its parameter set (default: the paper's).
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
    scene = build_scene(
        trajectory, params, forces, ellipsoids, speed=speed, fps=fps, force_scale=force_scale,
        ellipsoid_scale=ellipsoid_scale,
    )
    banner = legend_html(scene.legend, scene.title)  # the key of the live page, as of the exported one
    with _exit_on_termination(), _session(port, banner) as (server, vis):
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
    params: Robot | Parameters | None = None,
    forces: Mapping[str, ArrayLike] | None = None,
    ellipsoids: ArrayLike | None = None,
    *,
    loop: bool = True,
    speed: float = 1.0,
    fps: float = DEFAULT_FPS,
    force_scale: float | None = None,
    ellipsoid_scale: float = 1.0,
    reference: ArrayLike | None = None,
    title: str | None = None,
) -> str:
    """The animated scene as one self-contained HTML page (no network needed to view it).

    Arguments as for :func:`serve`; ``loop`` repeats the animation forever, otherwise it plays
    once and holds the last pose. ``reference`` (M, 3) is a path (m) drawn beside the tool
    path, e.g. the reference of a tracking run. ``title`` replaces the page's title (its tab and
    the head of its legend; by default the samples and the span). A short-lived loopback server
    is used to assemble the page.

    Returns:
        The HTML text.

    Raises:
        InputError, WorkspaceError, DescriptionError: As :func:`serve`, before any server starts.
        ViewerError: The server could not start.
    """
    scene = build_scene(
        trajectory, params, forces, ellipsoids, speed=speed, fps=fps, force_scale=force_scale,
        ellipsoid_scale=ellipsoid_scale, reference=reference,
    )
    if title is not None:
        scene = dataclasses.replace(scene, title=str(title))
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
    params: Robot | Parameters | None = None,
    forces: Mapping[str, ArrayLike] | None = None,
    ellipsoids: ArrayLike | None = None,
    **options: Any,
) -> Path:
    """Write the animated scene to a self-contained HTML file.

    Args:
        trajectory: The motion.
        path: File to write (its folder must exist).
        params: The robot or its parameter set (default: the paper's), as for :func:`serve`.
        forces: Actuator forces per solver, name -> (N, 3) (N).
        ellipsoids: (N, 3, 3) ellipsoid semi-axes at the platform centre.
        **options: ``loop``, ``speed``, ``fps``, ``force_scale``, ``ellipsoid_scale``,
            ``reference``, ``title`` as in :func:`scene_html`.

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
    params: Robot | Parameters | None = None,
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
        params: The robot or its parameter set (default: the paper's), as for :func:`serve`.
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
