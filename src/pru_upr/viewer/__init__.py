"""Browser viewer of the 2PRU-UPR robot: live in a browser, as an offline HTML file, or in Jupyter.

The robot is drawn by Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer` from the
Pinocchio model of a :class:`~pru_upr.robot.Robot` (``robot.pinocchio``; pass the robot, or a
parameter set and one is made), posed along a :class:`~pru_upr.trajectory.Trajectory` by the
closed-form tree configuration. Overlays:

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

Two modules: :mod:`pru_upr.viewer.scene` computes everything that is drawn (numpy; no meshcat,
no server, testable on its own) and :mod:`pru_upr.viewer.transport` sends it through meshcat.
``import pru_upr.viewer.scene`` does not import meshcat; the transport's names below are
imported from it on first use.
"""

from typing import Any

from pru_upr.viewer.scene import (
    ARROW_HEAD_LENGTH,
    ARROW_HEAD_RADIUS,
    ARROW_SHAFT_RADIUS,
    ARROW_SPACING,
    DEFAULT_FPS,
    ELLIPSOID_COLOR,
    ELLIPSOID_OPACITY,
    FORCE_COLORS,
    LONGEST_ARROW,
    MAX_PATH_POINTS,
    MIN_ARROW_LENGTH,
    MIN_SEMI_AXIS,
    PALETTE,
    PATH_COLOR,
    ROOT,
    SPEED_RANGE,
    TOOL_MARKER_RADIUS,
    TRIAD_LENGTH,
    Shape,
    legend_html,
)
from pru_upr.viewer.scene import Scene as Scene
from pru_upr.viewer.scene import Track as Track
from pru_upr.viewer.scene import build_scene as build_scene  # helpers the tests use
from pru_upr.viewer.scene import ellipsoid_frames as ellipsoid_frames
from pru_upr.viewer.scene import quaternions as quaternions
from pru_upr.viewer.scene import robot_models as robot_models
from pru_upr.viewer.scene import schedule as schedule

#: Names of :mod:`pru_upr.viewer.transport` (meshcat), imported on first use (PEP 562).
_TRANSPORT = frozenset({
    "serve", "scene_html", "export_html", "show_inline", "MeshcatServer",
    "CAMERA_OFFSET", "CAMERA_TARGET", "LOOP_PAUSE", "ZMQ_TIMEOUT",
    "_Window", "_session", "_set_view", "_load", "_show", "_animation", "_wait_for_browser", "_play",
    "_exit_on_termination", "_meshcat_object",
})  # fmt: skip


def __getattr__(name: str) -> Any:
    """The meshcat transport's names, imported on first use."""
    if name in _TRANSPORT:
        from pru_upr.viewer import transport

        return getattr(transport, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ARROW_HEAD_LENGTH",
    "ARROW_HEAD_RADIUS",
    "ARROW_SHAFT_RADIUS",
    "ARROW_SPACING",
    "DEFAULT_FPS",
    "ELLIPSOID_COLOR",
    "ELLIPSOID_OPACITY",
    "FORCE_COLORS",
    "LONGEST_ARROW",
    "MAX_PATH_POINTS",
    "MIN_ARROW_LENGTH",
    "MIN_SEMI_AXIS",
    "PALETTE",
    "PATH_COLOR",
    "ROOT",
    "SPEED_RANGE",
    "TOOL_MARKER_RADIUS",
    "TRIAD_LENGTH",
    "Shape",
    "export_html",
    "legend_html",
    "scene_html",
    "serve",
    "show_inline",
]
