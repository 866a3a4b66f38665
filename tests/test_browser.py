"""The viewer in a real browser: Debian's headless Chromium, driven by Playwright.

Each test loads a page, checks that no JavaScript error occurred, and checks that the robot is
drawn: against a page with an empty scene, the robot's page has many changed pixels and shows the
platform's orange (rgba 1.0 0.5 0.0 in the URDF), which the empty page does not. Screenshots go
to artifacts/screenshots/.
"""

from __future__ import annotations

import io
import threading
import time
from pathlib import Path

import meshcat
import numpy as np
import pytest
from PIL import Image

from pru_upr import viewer
from pru_upr._meshcat_server import MeshcatServer
from pru_upr.trajectory import paper_helix
from tolerances import (
    BROWSER_CHANGED_LEVEL,
    BROWSER_EMPTY_ORANGE,
    BROWSER_MIN_CHANGED_FRACTION,
    BROWSER_MIN_ORANGE,
    BROWSER_MIN_PATH_PIXELS,
)

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (apt-get install chromium)"
    ),
]

#: Flags under which headless Chromium renders WebGL on this kind of machine (SwiftShader through
#: ANGLE; --use-gl=swiftshader renders blank). Playwright adds --headless and a fresh
#: --user-data-dir itself (it refuses the latter as an argument).
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
SCREENSHOTS = Path(__file__).resolve().parent.parent / "artifacts" / "screenshots"
VIEWPORT = {"width": 960, "height": 720}

#: Seconds to wait for a page to draw the robot.
DRAW_TIMEOUT = 30.0


def _orange(img: np.ndarray) -> np.ndarray:
    """Mask of platform-orange pixels: red high, green about half of red, little blue."""
    r, g, b = (img[..., i].astype(float) for i in range(3))
    return (r > 140) & (g > 0.3 * r) & (g < 0.7 * r) & (b < 0.25 * r)


def _path_pixels(img: np.ndarray) -> int:
    rgb = np.array([(viewer.PATH_COLOR >> 16) & 255, (viewer.PATH_COLOR >> 8) & 255, viewer.PATH_COLOR & 255])
    return int((np.abs(img.astype(int) - rgb).max(axis=-1) < 40).sum())


def _png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


class _Page:
    """A page that records JavaScript errors (uncaught exceptions and console errors)."""

    def __init__(self, browser, url: str) -> None:
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page = browser.new_page(viewport=VIEWPORT)
        self.page.on("request", lambda request: self.requests.append(request.url))
        self.page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))
        self.page.on("console", self._console)
        self.page.goto(url)

    def _console(self, message) -> None:
        if message.type != "error":
            return
        where = message.location.get("url", "")
        # Chromium asks every http page for /favicon.ico; meshcat's server has none (a 404).
        if where.endswith("/favicon.ico"):
            return
        self.errors.append(f"console: {message.text} ({where})")

    def canvas(self) -> np.ndarray:
        return _png(self.page.locator("canvas").first.screenshot())

    def wait_for_robot(self) -> np.ndarray:
        """Canvas once the platform's orange shows (or after DRAW_TIMEOUT)."""
        deadline = time.monotonic() + DRAW_TIMEOUT
        while True:
            img = self.canvas()
            if _orange(img).sum() >= BROWSER_MIN_ORANGE or time.monotonic() > deadline:
                return img
            time.sleep(0.25)

    def save(self, name: str) -> Path:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        out = SCREENSHOTS / name
        self.page.screenshot(path=str(out))
        return out

    def close(self) -> None:
        self.page.close()


@pytest.fixture(scope="module")
def empty_page(tmp_path_factory) -> Path:
    """The same camera and page, without the robot."""
    with MeshcatServer() as server:
        window = viewer._Window(server.zmq_url, server.web_url)
        vis = meshcat.Visualizer(window=window)
        viewer._set_view(vis)
        page = vis.static_html()
        window.close()
    out = tmp_path_factory.mktemp("empty") / "empty.html"
    out.write_text(page, encoding="utf-8")
    return out


@pytest.fixture(scope="module")
def empty_canvas(browser, empty_page) -> np.ndarray:
    page = _Page(browser, empty_page.as_uri())
    page.page.wait_for_timeout(2000)
    img = page.canvas()
    page.save("empty_scene.png")
    assert page.errors == []
    page.close()
    assert _orange(img).sum() < BROWSER_EMPTY_ORANGE
    assert _path_pixels(img) == 0
    return img


def _assert_robot_drawn(img: np.ndarray, empty: np.ndarray) -> None:
    assert img.shape == empty.shape
    changed = (np.abs(img.astype(int) - empty.astype(int)).max(axis=-1) > BROWSER_CHANGED_LEVEL).mean()
    assert changed > BROWSER_MIN_CHANGED_FRACTION, f"only {changed:.1%} of the canvas differs from the empty scene"
    assert _orange(img).sum() >= BROWSER_MIN_ORANGE, "the platform's orange does not show"


@pytest.fixture(scope="module")
def tau():
    helix = paper_helix()
    s = np.sin(2 * np.pi * helix.t / helix.duration)
    base = np.column_stack([-200 + 250 * s, -180 - 30 * s, 65 + 10 * s])
    return {"screw": base, "pinocchio": 1.1 * base}


def test_static_page_draws_the_robot_offline(browser, tmp_path, empty_canvas, tau):
    helix = paper_helix()
    path = viewer.export_html(helix, tmp_path / "helix.html", forces=tau, loop=False, speed=1.0)
    page = _Page(browser, path.as_uri())
    page.page.wait_for_timeout(1000 * (helix.duration + 1.5))  # the animation has ended
    img = page.wait_for_robot()
    page.save("static_final_pose.png")
    assert page.errors == []
    assert page.requests[0] == path.as_uri()
    offline = ("file:", "data:", "blob:")
    assert [u for u in page.requests if not u.startswith(offline)] == [], "the page reached for the network"
    _assert_robot_drawn(img, empty_canvas)
    assert _path_pixels(img) >= BROWSER_MIN_PATH_PIXELS, "the tool path does not show"
    # The animation has run: its final pose differs from its first.
    first = viewer.export_html(helix.slice(0, 1), tmp_path / "first.html", forces={k: v[:1] for k, v in tau.items()})
    page0 = _Page(browser, first.as_uri())
    img0 = page0.wait_for_robot()
    page0.save("static_first_pose.png")
    assert page0.errors == []
    moved = (np.abs(img.astype(int) - img0.astype(int)).max(axis=-1) > BROWSER_CHANGED_LEVEL).mean()
    assert moved > 0.002, "the final pose looks like the first"
    page.close()
    page0.close()


def test_live_page_draws_and_follows_the_robot(browser, empty_canvas, params, tau):
    helix = paper_helix()
    scene = viewer.build_scene(helix, params, tau, None, speed=1.0, fps=30.0, force_scale=None, ellipsoid_scale=1.0)
    with viewer._session(None) as (server, vis):
        viewer._load(vis, scene)
        assert server.web_url.startswith("http://127.0.0.1:")
        page = _Page(browser, server.web_url)
        img0 = page.wait_for_robot()
        page.save("live_first_pose.png")
        _assert_robot_drawn(img0, empty_canvas)
        viewer._show(vis, scene, scene.times.size - 1)
        page.page.wait_for_timeout(1000)
        img1 = page.canvas()
        page.save("live_last_pose.png")
        _assert_robot_drawn(img1, empty_canvas)
        moved = (np.abs(img1.astype(int) - img0.astype(int)).max(axis=-1) > BROWSER_CHANGED_LEVEL).mean()
        assert moved > 0.002, "the live page did not follow the new pose"
        assert page.errors == []
        page.close()


def test_serve_waits_for_the_browser_then_plays_and_returns(browser, empty_canvas):
    helix = paper_helix()
    urls: list[str] = []
    failures: list[BaseException] = []

    def run() -> None:
        try:
            viewer.serve(helix, loop=False, speed=1.0, wait_for_browser=True, on_ready=urls.append)
        except BaseException as exc:  # reported by the main thread
            failures.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    deadline = time.monotonic() + DRAW_TIMEOUT
    while not urls and time.monotonic() < deadline:
        time.sleep(0.05)
    assert urls, failures
    time.sleep(1.0)
    assert thread.is_alive(), "serve() did not wait for a browser"
    page = _Page(browser, urls[0])
    thread.join(DRAW_TIMEOUT)
    assert not thread.is_alive() and failures == []
    # The server is gone; the page keeps the last pose it was sent.
    img = page.wait_for_robot()
    page.save("live_after_serve.png")
    _assert_robot_drawn(img, empty_canvas)
    assert page.errors == []
    page.close()
