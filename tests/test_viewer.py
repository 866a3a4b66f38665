"""Viewer: scene numbers checked against the closed-form kinematics, the loopback server, and its lifecycle.

The browser itself is exercised in test_browser.py.
"""

from __future__ import annotations

import base64
import contextlib
import html
import os
import re
import signal
import socket
import subprocess
import sys
import time

import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin
import psutil
import pytest
import umsgpack

from pru_upr import kinematics, viewer
from pru_upr._meshcat_server import HOST, MeshcatServer
from pru_upr.errors import InputError, ViewerError, WorkspaceError
from pru_upr.trajectory import Trajectory, paper_helix
from pru_upr.viewer import transport
from tolerances import (
    VIEWER_ARROW_GEOMETRY,
    VIEWER_ELLIPSOID_FRAMES,
    VIEWER_ELLIPSOID_RANK_2,
    VIEWER_FLOAT32_PATH,
    VIEWER_FRAME_INTERVAL,
    VIEWER_POSE_MATCH,
    VIEWER_QUAT_MATCH,
    VIEWER_VISUAL_TRANSFORM,
)

#: Seconds a process gets to exit after a signal, and the server after its parent.
EXIT_TIMEOUT = 15.0
#: Seconds the viewer subprocess gets to print its URL (imports Pinocchio, starts a server).
READY_TIMEOUT = 60.0


@pytest.fixture(scope="module")
def helix() -> Trajectory:
    return paper_helix()


@pytest.fixture(scope="module")
def tau(helix) -> dict[str, np.ndarray]:
    # Made-up forces with both signs, so the arrow directions are checked both ways.
    s = np.sin(2 * np.pi * helix.t / helix.duration)
    base = np.column_stack([-200 + 250 * s, -180 - 30 * s, 65 + 10 * s])
    return {"screw": base, "pinocchio": 1.1 * base}


@pytest.fixture(scope="module")
def scene(helix, tau, params):
    axes = np.tile(np.diag([0.05, 0.03, 0.0]), (len(helix), 1, 1))
    return viewer.build_scene(
        helix, params, tau, axes, speed=0.5, fps=30.0, force_scale=None, ellipsoid_scale=1.0
    )


def _track(scene, path: str):
    matches = [tr for tr in scene.tracks if tr.path == f"{viewer.ROOT}/{path}"]
    assert len(matches) == 1, [tr.path for tr in scene.tracks]
    return matches[0]


def _random_rotations(rng, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return np.stack([mtf.quaternion_matrix(x / np.linalg.norm(x))[:3, :3] for x in q])


# --------------------------------------------------------------------------------------------
# Pure helpers
# --------------------------------------------------------------------------------------------
def test_quaternions_match_meshcat_including_half_turns(rng):
    half_turns = np.stack([mtf.rotation_matrix(np.pi, axis)[:3, :3] for axis in rng.normal(size=(20, 3))])
    near = np.stack([mtf.rotation_matrix(np.pi - 1e-9, axis)[:3, :3] for axis in rng.normal(size=(20, 3))])
    R = np.concatenate([_random_rotations(rng, 200), half_turns, near, np.eye(3)[None]])
    ours = viewer.quaternions(R)  # x, y, z, w
    theirs = np.stack([mtf.quaternion_from_matrix(np.pad(r, (0, 1)) + np.diag([0, 0, 0, 1.0])) for r in R])
    theirs = theirs[:, [1, 2, 3, 0]]
    sign = np.sign(np.sum(ours * theirs, axis=1, keepdims=True))
    np.testing.assert_allclose(ours, sign * theirs, atol=VIEWER_QUAT_MATCH * 10)
    rebuilt = np.stack([mtf.quaternion_matrix(q[[3, 0, 1, 2]])[:3, :3] for q in ours])
    np.testing.assert_allclose(rebuilt, R, atol=VIEWER_QUAT_MATCH * 10)


def test_schedule_picks_the_nearest_sample_and_ends_on_the_last():
    t = np.cumsum(np.r_[0.0, np.random.default_rng(1).uniform(0.001, 0.02, 300)])
    for speed, fps in [(1.0, 30.0), (0.25, 60.0), (3.0, 24.0)]:
        times, samples = viewer.schedule(t, speed, fps)
        np.testing.assert_allclose(np.diff(times)[:-1], 1 / fps, rtol=VIEWER_FRAME_INTERVAL)
        assert times[-1] == pytest.approx((t[-1] - t[0]) / speed)
        assert samples[-1] == t.size - 1
        target = t[0] + speed * times[:-1]
        brute = np.argmin(np.abs(t[None, :] - target[:, None]), axis=1)
        np.testing.assert_array_equal(samples[:-1], brute)
    times, samples = viewer.schedule(np.array([2.0]), 1.0, 30.0)
    assert times.tolist() == [0.0] and samples.tolist() == [0]


def test_ellipsoid_frames_reproduce_the_ellipsoid(rng):
    A = rng.normal(size=(50, 3, 3))
    A[:5, :, 2] = 0.0  # rank 2, as a dynamic manipulability ellipsoid is
    U, s = viewer.ellipsoid_frames(A)
    np.testing.assert_allclose(np.linalg.det(U), 1.0, atol=VIEWER_ELLIPSOID_FRAMES)
    # The ellipsoid {A x : |x| <= 1} has shape matrix A A^T = U S^2 U^T.
    rebuilt = U @ (s[:, :, None] ** 2 * np.swapaxes(U, 1, 2))
    np.testing.assert_allclose(rebuilt[5:], (A @ np.swapaxes(A, 1, 2))[5:], atol=VIEWER_ELLIPSOID_FRAMES)
    np.testing.assert_allclose(rebuilt[:5], (A @ np.swapaxes(A, 1, 2))[:5], atol=VIEWER_ELLIPSOID_RANK_2)
    assert (s[:5, 2] == viewer.MIN_SEMI_AXIS).all()


# --------------------------------------------------------------------------------------------
# The scene against the closed-form kinematics
# --------------------------------------------------------------------------------------------
def test_platform_and_tool_follow_the_closed_form(scene, helix, params):
    eta = helix.eta[scene.samples]
    p, R = kinematics.platform_pose(eta)
    frame = _track(scene, "platform_frame")
    np.testing.assert_allclose(frame.position, p, atol=VIEWER_POSE_MATCH)
    np.testing.assert_allclose(frame.rotation, R, atol=VIEWER_POSE_MATCH)
    marker = _track(scene, "tool_marker")
    np.testing.assert_allclose(marker.position, kinematics.tool_point(params.geometry, eta), atol=VIEWER_POSE_MATCH)
    # The drawn path is the closed-form tool path of every sample.
    (path_obj,) = [o for name, o in scene.objects if name.endswith("tool_path")]
    assert path_obj.kind == "line" and path_obj.points.dtype == np.float32
    drawn = path_obj.points
    np.testing.assert_allclose(  # float32
        drawn, kinematics.tool_point(params.geometry, helix.eta), atol=VIEWER_FLOAT32_PATH
    )


def test_tree_configuration_closes_both_loops(scene, helix, cl):
    """The configurations the scene poses (matched by name) put end_i on platform_ai."""
    eta = helix.eta[scene.samples]
    q = cl.tree_configuration(eta)
    data = scene.model.createData()
    for qi in q:
        pin.framesForwardKinematics(scene.model, data, qi)
        for end, plat in (("end_1", "platform_a1"), ("end_2", "platform_a2")):
            a = data.oMf[scene.model.getFrameId(end)]
            b = data.oMf[scene.model.getFrameId(plat)]
            np.testing.assert_allclose(a.translation, b.translation, atol=VIEWER_POSE_MATCH)
            np.testing.assert_allclose(a.rotation, b.rotation, atol=VIEWER_POSE_MATCH)


def test_every_visual_is_posed_with_its_mesh_scale(scene):
    names = [g.name for g in scene.visual_model.geometryObjects]
    assert len(names) >= 10
    for g in scene.visual_model.geometryObjects:
        tr = _track(scene, f"visuals/{g.name}")
        np.testing.assert_array_equal(tr.scale, np.tile(g.meshScale, (scene.samples.size, 1)))
        gram = tr.rotation @ np.swapaxes(tr.rotation, 1, 2)
        np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=VIEWER_VISUAL_TRANSFORM)
    slider = _track(scene, "visuals/slider_1_0")
    # The live transform carries the scale; three.js splits it back into scale and rotation.
    M = slider.matrices
    np.testing.assert_allclose(np.linalg.norm(M[:, :3, :3], axis=1), slider.scale, atol=VIEWER_VISUAL_TRANSFORM)


def test_force_arrows_sit_on_the_actuators_and_scale_with_force(scene, helix, tau, params):
    g = params.geometry
    eta = helix.eta[scene.samples]
    q = kinematics.inverse_kinematics(g, eta)
    B = kinematics.base_points(g, q)
    A = kinematics.anchors(g, eta)
    axes = (
        np.tile([0.0, 1.0, 0.0], (len(q), 1)),  # actuator 1: +y
        np.tile([0.0, -1.0, 0.0], (len(q), 1)),  # actuator 2: -y
        (A[:, 2] - B[:, 2]) / q[:, 2:3],  # actuator 3: B3 -> A3
    )
    anchors = (B[:, 0], B[:, 1], A[:, 2])
    peak = max(np.abs(f).max() for f in tau.values())
    assert scene.force_scale == pytest.approx(viewer.LONGEST_ARROW / peak)
    for s, (name, f) in enumerate(tau.items()):
        fk = f[scene.samples]
        for i in range(3):
            shaft = _track(scene, f"forces/{name}/actuator_{i + 1}/shaft")
            head = _track(scene, f"forces/{name}/actuator_{i + 1}/head")
            length = shaft.scale[:, 1]
            expected = np.maximum(np.abs(fk[:, i]) * scene.force_scale, viewer.MIN_ARROW_LENGTH)
            np.testing.assert_allclose(length, expected)
            direction = shaft.rotation[:, :, 1]  # the arrow's y axis
            np.testing.assert_allclose(direction, np.sign(fk[:, i])[:, None] * axes[i], atol=VIEWER_ARROW_GEOMETRY)
            start = shaft.position - 0.5 * length[:, None] * direction
            # Side by side: the start is off the anchor by +-ARROW_SPACING/2, across the axis.
            offset = start - anchors[i]
            np.testing.assert_allclose(
                np.linalg.norm(offset, axis=1), viewer.ARROW_SPACING / 2, atol=VIEWER_ARROW_GEOMETRY
            )
            np.testing.assert_allclose(np.sum(offset * axes[i], axis=1), 0.0, atol=VIEWER_ARROW_GEOMETRY)
            tip = head.position - 0.5 * viewer.ARROW_HEAD_LENGTH * direction
            np.testing.assert_allclose(tip, start + length[:, None] * direction, atol=VIEWER_ARROW_GEOMETRY)
    screw = _track(scene, "forces/screw/actuator_1/shaft").position
    pino = _track(scene, "forces/pinocchio/actuator_1/shaft").position
    assert np.abs(screw[:, 0] - pino[:, 0]).min() > 0.9 * viewer.ARROW_SPACING  # not on top of each other


def test_ellipsoid_sits_at_the_platform_centre(scene, helix):
    ell = _track(scene, "ellipsoid")
    p, _ = kinematics.platform_pose(helix.eta[scene.samples])
    np.testing.assert_allclose(ell.position, p, atol=VIEWER_POSE_MATCH)
    np.testing.assert_allclose(np.sort(ell.scale, axis=1), np.tile([viewer.MIN_SEMI_AXIS, 0.03, 0.05], (len(p), 1)))


# --------------------------------------------------------------------------------------------
# Bad input is refused before any server starts
# --------------------------------------------------------------------------------------------
@pytest.fixture
def no_server(monkeypatch):
    started = []

    class Refuse(MeshcatServer):
        def start(self):
            started.append(self)
            raise AssertionError("a server was started")

    monkeypatch.setattr(transport, "MeshcatServer", Refuse)
    return started


def test_trajectory_leaving_the_workspace_is_refused_naming_the_sample(helix, tmp_path, no_server):
    eta = helix.eta.copy()
    eta[137, 0] = 0.5  # far above the reach of limbs 1 and 2 (l = 0.259 m)
    bad = Trajectory(helix.t, eta, helix.eta_dot, helix.eta_ddot)
    for call in (
        lambda: viewer.export_html(bad, tmp_path / "x.html"),
        lambda: viewer.serve(bad, wait_for_browser=False),
        lambda: viewer.show_inline(bad),
    ):
        with pytest.raises(WorkspaceError, match=r"sample 137 \(t = 0\.137 s\)") as info:
            call()
        assert info.value.index == 137
    assert no_server == []
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"forces": {"screw": np.zeros((5, 3))}}, r"forces\['screw'\] must have shape \(601, 3\)"),
        ({"forces": np.zeros((601, 3))}, "forces must map a solver name"),
        ({"forces": {"screw": np.full((601, 3), np.nan)}}, "not finite at sample 0"),
        ({"ellipsoids": np.zeros((601, 3))}, r"ellipsoids must have shape \(601, 3, 3\)"),
        ({"speed": 0.0}, "speed must be a positive"),
        ({"fps": -1}, "fps must be a positive"),
        ({"force_scale": -1.0}, r"force_scale \(m/N\) must be a positive"),
        ({"force_scale": "big"}, r"force_scale \(m/N\) must be a positive"),
    ],
)
def test_bad_inputs_are_refused(helix, no_server, kwargs, match):
    with pytest.raises(InputError, match=match):
        viewer.scene_html(helix, **kwargs)
    assert no_server == []


def test_trajectory_type_is_checked(no_server):
    with pytest.raises(InputError, match="trajectory must be"):
        viewer.scene_html(np.zeros((3, 3)))


# --------------------------------------------------------------------------------------------
# The static page
# --------------------------------------------------------------------------------------------
def _commands(page: str) -> list[dict]:
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_static_page_holds_robot_overlays_and_animation(helix, tau, params):
    page = viewer.scene_html(helix, params, tau, loop=False)
    cmds = _commands(page)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    visual_names = [g.name for g in viewer.robot_models(params)[1].geometryObjects]
    for name in visual_names:
        assert f"/meshcat/{viewer.ROOT}/visuals/{name}/<object>" in objects or any(
            p.startswith(f"/meshcat/{viewer.ROOT}/visuals/{name}") for p in objects
        ), name
    assert f"/meshcat/{viewer.ROOT}/forces/pinocchio/actuator_3/head" in objects
    assert f"/meshcat/{viewer.ROOT}/tool_path" in objects
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    assert anim["options"] == {"play": True, "repetitions": 1}
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    times, _ = viewer.schedule(helix.t, 1.0, viewer.DEFAULT_FPS)
    clip = clips[f"/meshcat/{viewer.ROOT}/platform_frame"]
    (position,) = [tr for tr in clip["tracks"] if tr["name"] == ".position"]
    assert len(position["keys"]) == times.size
    # The last key is the last sample's platform centre.
    p_last, _ = kinematics.platform_pose(helix.eta[-1])
    np.testing.assert_allclose(position["keys"][-1]["value"], p_last, atol=VIEWER_POSE_MATCH)
    assert position["keys"][-1]["time"] / clip["fps"] == pytest.approx(helix.duration)
    # The arrows change length: their shafts carry a scale track, the constant-scale meshes do not.
    shaft = clips[f"/meshcat/{viewer.ROOT}/forces/screw/actuator_1/shaft"]
    assert {tr["name"] for tr in shaft["tracks"]} == {".position", ".quaternion", ".scale"}
    base = clips[f"/meshcat/{viewer.ROOT}/visuals/{visual_names[0]}"]
    assert {tr["name"] for tr in base["tracks"]} == {".position", ".quaternion"}
    assert "<script" in page and "MeshCat.Viewer" in page and "http://" not in page.split("<script>")[0]


def test_export_html_writes_a_looping_page(helix, tmp_path):
    out = viewer.export_html(helix, tmp_path / "helix.html", speed=2.0)
    page = out.read_text(encoding="utf-8")
    (anim,) = [c for c in _commands(page) if c["type"] == "set_animation"]
    assert anim["options"]["repetitions"] == float("inf")
    assert "<title>pru-upr: 601 samples over 0.6 s</title>" in page


def test_show_inline_embeds_the_scene(helix):
    shown = viewer.show_inline(helix.slice(0, None, 50), height=300)
    markup = shown._repr_html_()
    assert 'height: 300px' in markup
    srcdoc = re.search(r'srcdoc="([^"]*)"', markup).group(1)
    page = html.unescape(srcdoc)
    paths = {c["path"] for c in _commands(page) if c["type"] == "set_object"}
    assert any(p.startswith(f"/meshcat/{viewer.ROOT}/visuals/platform") for p in paths)
    assert "MeshCat.Viewer" in page


# --------------------------------------------------------------------------------------------
# The loopback server
# --------------------------------------------------------------------------------------------
def _listening(pid: int) -> list[tuple[str, int]]:
    return [c.laddr for c in psutil.Process(pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]


def _listeners(port: int) -> set[int]:
    """Pids of the processes listening on a TCP port (other test runs may use ports too)."""
    return {
        c.pid for c in psutil.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN and c.laddr.port == port
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_server_listens_on_loopback_only():
    with MeshcatServer() as server:
        addrs = _listening(server.pid)
        ports = {a.port for a in addrs}
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert {server.web_port, zmq_port} <= ports
        assert {a.ip for a in addrs} == {HOST}, addrs
        assert server.web_url == f"http://{HOST}:{server.web_port}/static/"
        pid = server.pid
    assert _gone(pid)


def test_port_in_use_gives_next_port_or_a_clear_error():
    with socket.socket() as s:
        s.bind((HOST, 0))
        s.listen()
        taken = s.getsockname()[1]
        with pytest.raises(ViewerError, match=f"web port {taken} on 127.0.0.1 is in use"):
            MeshcatServer(port=taken).start()
        with MeshcatServer(first_port=taken) as server:
            assert server.web_port > taken
    with pytest.raises(ViewerError, match="port must be an integer"):
        MeshcatServer(port=70000)


# --------------------------------------------------------------------------------------------
# Lifecycle: the server never outlives the viewer process
# --------------------------------------------------------------------------------------------
_VIEWER_SCRIPT = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with SIGINT ignored
from pru_upr import viewer
from pru_upr.trajectory import paper_helix
viewer.serve(paper_helix(), loop=True, wait_for_browser=False, port=int(sys.argv[1]),
             on_ready=lambda url: print("URL", url, flush=True))
print("RETURNED", flush=True)
"""


@contextlib.contextmanager
def _viewer_process():
    proc = subprocess.Popen(
        [sys.executable, "-c", _VIEWER_SCRIPT, str(_free_port())],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    server_pids: list[int] = []
    try:
        deadline = time.monotonic() + READY_TIMEOUT
        line = ""
        while not line.startswith("URL") and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                pytest.fail(f"viewer exited early: {proc.stderr.read()}")
        port = int(re.search(r":(\d+)/static/", line).group(1))
        children = psutil.Process(proc.pid).children(recursive=True)
        servers = [c for c in children if "pru_upr._meshcat_server" in " ".join(c.cmdline())]
        assert len(servers) == 1, children
        server_pids.append(servers[0].pid)
        assert port in {a.port for a in _listening(servers[0].pid)}
        assert os.getpgid(servers[0].pid) != os.getpgid(proc.pid)  # own process group
        yield proc, servers[0].pid, port
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        for pid in server_pids:  # never leave a server behind, even when the test fails
            with contextlib.suppress(psutil.NoSuchProcess):
                psutil.Process(pid).kill()


def _wait_gone(pid: int, port: int) -> None:
    deadline = time.monotonic() + EXIT_TIMEOUT
    while time.monotonic() < deadline and not _gone(pid):
        time.sleep(0.05)
    assert _gone(pid), f"server {pid} outlived its parent"
    # The port was picked at random by the kernel, so no other process is expected on it.
    assert _listeners(port) == set(), f"something still listens on {port}"


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 128 + signal.SIGTERM), (signal.SIGINT, 0)])
def test_signal_stops_viewer_and_server(sig, status):
    with _viewer_process() as (proc, server_pid, port):
        time.sleep(0.5)  # let it play a few frames
        proc.send_signal(sig)
        assert proc.wait(EXIT_TIMEOUT) == status, proc.stderr.read()
        _wait_gone(server_pid, port)
        out = proc.stdout.read()
        assert ("RETURNED" in out) == (sig == signal.SIGINT)


def test_server_dies_with_a_killed_parent():
    with _viewer_process() as (proc, server_pid, port):
        proc.kill()  # SIGKILL: no cleanup code runs in the parent
        proc.wait(EXIT_TIMEOUT)
        _wait_gone(server_pid, port)


def test_server_stops_when_its_owner_exits_normally():
    """No stop() call: atexit (or, failing that, the parent-death watch) stops the server."""
    script = (
        "from pru_upr._meshcat_server import MeshcatServer\n"
        "s = MeshcatServer(first_port=int(__import__('sys').argv[1])).start()\n"
        "print(s.pid, s.web_port, flush=True)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script, str(_free_port())], capture_output=True, text=True, timeout=READY_TIMEOUT
    )
    assert out.returncode == 0, out.stderr
    pid, port = (int(x) for x in out.stdout.split())
    _wait_gone(pid, port)


def test_a_reference_path_is_drawn_beside_the_tool_path(helix, params):
    ref = kinematics.tool_point(params.geometry, helix.eta) + np.array([0.0, 0.0, 0.01])
    scene = viewer.build_scene(
        helix, params, None, None, speed=1.0, fps=30.0, force_scale=None, ellipsoid_scale=1.0, reference=ref
    )
    (drawn,) = [o for name, o in scene.objects if name.endswith("reference_path")]
    assert drawn.kind == "line" and drawn.color == viewer.scene.REFERENCE_COLOR
    np.testing.assert_allclose(drawn.points, ref, atol=VIEWER_FLOAT32_PATH)
    assert ("reference tool path", viewer.scene.REFERENCE_COLOR) in scene.legend
    with pytest.raises(InputError, match="reference"):
        viewer.build_scene(
            helix, params, None, None, speed=1.0, fps=30.0, force_scale=None, ellipsoid_scale=1.0, reference=ref[:, :2]
        )
