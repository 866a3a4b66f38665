"""A meshcat server that listens on the loopback interface only, and its launcher.

meshcat 0.3.2's own server (``meshcat.servers.zmqserver``) binds its web server to every
interface (``0.0.0.0:7000``), has no option to change that, and keeps running when the process
that started it is killed. This module fixes both:

* Run as a program (``python -m pru_upr._meshcat_server``), it starts meshcat's
  ZMQ-to-WebSocket bridge with the web server *and* the ZMQ socket bound to ``127.0.0.1``. On
  Linux it asks the kernel (``prctl(PR_SET_PDEATHSIG)``) to send it SIGTERM when its parent
  dies, and on every platform it also exits when it notices that its parent is gone.
* :class:`MeshcatServer` starts that program in its own process group, waits for it to report
  its URLs, and stops it (SIGTERM to the group, then SIGKILL) on :meth:`MeshcatServer.stop`, at
  interpreter exit and when used as a context manager.

The child reports on its standard output, one ``key=value`` line each, then goes quiet::

    zmq_url=tcp://127.0.0.1:6000
    web_url=http://127.0.0.1:7000/static/

or, when an explicitly requested port is taken, ``error=port_in_use`` (``error=port_denied``
when binding it is not permitted) with ``kind`` and
``port`` fields, and exits with :data:`EXIT_PORT_IN_USE`.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import ctypes
import errno
import logging
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any, TypeVar, cast

from pru_upr.errors import ViewerError

logger = logging.getLogger(__name__)

#: The only interface the server binds.
HOST = "127.0.0.1"
#: First web port tried when none is requested (meshcat's own default).
DEFAULT_WEB_PORT = 7000
#: First ZMQ port tried (meshcat's own default).
DEFAULT_ZMQ_PORT = 6000
#: How many consecutive ports are tried before giving up, when the port is not fixed.
PORT_ATTEMPTS = 100
#: Exit status of the child when a fixed port is taken.
EXIT_PORT_IN_USE = 3
#: Seconds the launcher waits for the child to report its URLs.
STARTUP_TIMEOUT = 30.0
#: Seconds the launcher waits after SIGTERM before it sends SIGKILL.
STOP_TIMEOUT = 5.0
#: Seconds between two checks, in the child, that its parent is still alive.
PARENT_POLL_INTERVAL = 0.5

_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>

T = TypeVar("T")


# --------------------------------------------------------------------------------------------
# Child side
# --------------------------------------------------------------------------------------------
class _PortInUse(Exception):
    def __init__(self, kind: str, port: int) -> None:
        super().__init__(f"{kind} port {port} is in use")
        self.kind = kind
        self.port = port


class _PortDenied(Exception):
    """Binding the port needs a right this process lacks (EACCES: below 1024 without root)."""

    def __init__(self, kind: str, port: int) -> None:
        super().__init__(f"no permission to bind {kind} port {port}")
        self.kind = kind
        self.port = port


def _die_with_parent(parent_pid: int) -> None:
    """Make the kernel send SIGTERM to this process when its parent dies (Linux only)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:  # pragma: no cover
            print(f"prctl(PR_SET_PDEATHSIG) failed: errno {ctypes.get_errno()}", file=sys.stderr)
    # The parent may have died before prctl took effect; then we were re-parented already.
    if os.getppid() != parent_pid:
        sys.exit(0)


def _bind_first_free(bind: Callable[[int], T], kind: str, first: int, fixed: bool) -> tuple[T, int]:
    """Call ``bind(port)`` on ``first``, ``first + 1``, ... until one is free.

    With ``fixed``, only ``first`` is tried and :class:`_PortInUse` is raised if it is taken.
    """
    import zmq

    attempts = 1 if fixed else PORT_ATTEMPTS
    for port in range(first, first + attempts):
        try:
            return bind(port), port
        except (OSError, zmq.ZMQError) as exc:
            code = exc.errno
            if code in (errno.EACCES, errno.EPERM):  # not "in use": the next port would not help
                raise _PortDenied(kind, port) from exc
            if code != errno.EADDRINUSE:
                raise
            if fixed:
                raise _PortInUse(kind, port) from exc
            print(f"{kind} port {port} is in use, trying {port + 1}", file=sys.stderr)
    raise _PortInUse(kind, first + attempts - 1)


def _make_bridge(host: str, web_port: int, zmq_port: int, fixed_web_port: bool, banner: str = "") -> Any:
    """The ZMQWebSocketBridge of meshcat with both of its sockets bound to ``host``.

    ``banner`` (HTML) is put at the top of the viewer page's body (the scene's legend).
    """
    import tornado.ioloop
    import tornado.web
    import zmq
    from meshcat.servers import zmqserver
    from meshcat.servers.tree import SceneTree
    from meshcat.servers.zmqserver import ZMQWebSocketBridge
    from tornado.routing import PathMatches, Rule
    from zmq.eventloop.zmqstream import ZMQStream

    class PageWithBanner(tornado.web.RequestHandler):  # type: ignore[misc]
        # meshcat's index.html with the banner after <body>; the other files stay static
        def get(self, *_: Any) -> None:
            page = (Path(zmqserver.VIEWER_ROOT) / zmqserver.VIEWER_HTML).read_text(encoding="utf-8")
            self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
            self.write(page.replace("<body>", "<body>" + banner, 1))

    class LoopbackBridge(ZMQWebSocketBridge):  # type: ignore[misc]
        # ZMQWebSocketBridge.__init__ calls app.listen(port) with no address, which binds every
        # interface; this replaces it and keeps the rest of the class (handlers, scene tree).
        def __init__(self) -> None:
            self.host = host
            self.websocket_pool: set[Any] = set()  # meshcat's WebSocket handlers
            self.app = self.make_app()
            self.ioloop = tornado.ioloop.IOLoop.current()
            self.tree = SceneTree()

            def bind_zmq(port: int) -> tuple[Any, Any, str]:
                url = f"tcp://{host}:{port}"
                sock = self.context.socket(zmq.REP)
                try:
                    sock.bind(url)
                except zmq.ZMQError:
                    sock.close(linger=0)
                    raise
                stream = ZMQStream(sock)
                stream.on_recv(self.handle_zmq)
                return sock, stream, url

            (self.zmq_socket, self.zmq_stream, self.zmq_url), _ = _bind_first_free(
                bind_zmq, "zmq", zmq_port, fixed=False
            )
            _, self.fileserver_port = _bind_first_free(
                lambda port: self.app.listen(port, address=host), "web", web_port, fixed=fixed_web_port
            )
            self.web_url = f"http://{host}:{self.fileserver_port}/static/"

        def make_app(self) -> Any:
            app = super().make_app()
            if banner:  # the page itself, before meshcat's static route
                app.wildcard_router.rules.insert(0, Rule(PathMatches(r"/static/(index\.html)?$"), PageWithBanner))
            return app

        def wait_for_websockets(self) -> None:
            # meshcat answers "wait" from a timer with zmq_socket.send(), behind the back of the
            # ZMQStream that owns the socket; the stream then misses the client's next request
            # and the client hangs. Answer through the stream instead.
            if self.websocket_pool:
                self.zmq_stream.send(b"ok")
            else:
                self.ioloop.call_later(0.1, self.wait_for_websockets)

    return LoopbackBridge()


def _watch_parent(parent_pid: int) -> None:
    """Stop the event loop once the parent is gone (covers platforms without prctl)."""
    import tornado.ioloop

    def check() -> None:
        if os.getppid() != parent_pid:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(check, PARENT_POLL_INTERVAL * 1000).start()


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null so that late prints never block on a pipe nobody reads."""
    sys.stdout.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the server process. Returns the exit status."""
    parser = argparse.ArgumentParser(description="meshcat server bound to the loopback interface")
    parser.add_argument("--parent-pid", type=int, required=True)
    parser.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT)
    parser.add_argument("--zmq-port", type=int, default=DEFAULT_ZMQ_PORT)
    parser.add_argument("--fixed-port", action="store_true", help="fail instead of trying the next port")
    parser.add_argument("--banner-file", help="HTML file put at the top of the viewer page (the legend)")
    args = parser.parse_args(argv)
    banner = Path(args.banner_file).read_text(encoding="utf-8") if args.banner_file else ""

    _die_with_parent(args.parent_pid)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        bridge = _make_bridge(HOST, args.web_port, args.zmq_port, args.fixed_port, banner)
    except _PortInUse as exc:
        print(f"error=port_in_use kind={exc.kind} port={exc.port}", flush=True)
        return EXIT_PORT_IN_USE
    except _PortDenied as exc:
        print(f"error=port_denied kind={exc.kind} port={exc.port}", flush=True)
        return EXIT_PORT_IN_USE
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    _silence_stdout()
    _watch_parent(args.parent_pid)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()
    return 0


# --------------------------------------------------------------------------------------------
# Parent side
# --------------------------------------------------------------------------------------------
def _read_lines(stream: IO[bytes], count: int, timeout: float) -> list[str]:
    """Read up to ``count`` lines from a pipe within ``timeout`` seconds (fewer at EOF)."""
    lines: list[str] = []
    buf = b""
    deadline = time.monotonic() + timeout
    fd = stream.fileno()
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while len(lines) < count:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not sel.select(remaining):
                break
            chunk = os.read(fd, 4096)
            if not chunk:
                break
            buf += chunk
            *done, buf = buf.split(b"\n")
            lines.extend(line.decode("utf-8", "replace").strip() for line in done)
    return lines


def _fields(line: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in line.split() if "=" in item)


class MeshcatServer:
    """A meshcat server process bound to 127.0.0.1, owned by this process.

    Use it as a context manager, or call :meth:`start` and :meth:`stop`. The server runs in
    its own process group (so a Ctrl-C in the terminal reaches only this process, which then
    stops the server), is stopped at interpreter exit, and on Linux dies with this process even
    when this process is killed with SIGKILL.

    Note:
        ``PR_SET_PDEATHSIG`` fires when the *thread* that started the server ends. Start the
        server from a thread that outlives it (normally the main thread).

    Args:
        port: Web port. ``None`` tries :data:`DEFAULT_WEB_PORT` and the following ports until
            one is free; an explicit port is used as given or the start fails.
        zmq_port: First ZMQ port tried; the next free one is taken.
        first_port: First web port tried when ``port`` is ``None``.
        banner: HTML put at the top of the viewer page's body (the scene's legend), or "".

    Attributes:
        zmq_url: ``tcp://127.0.0.1:PORT`` once started.
        web_url: ``http://127.0.0.1:PORT/static/`` once started.
        web_port: The web port once started.
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        zmq_port: int = DEFAULT_ZMQ_PORT,
        first_port: int = DEFAULT_WEB_PORT,
        banner: str = "",
    ) -> None:
        for name, value in (("port", port), ("zmq_port", zmq_port), ("first_port", first_port)):
            if value is not None and not (isinstance(value, int) and 1 <= value <= 65535):
                raise ViewerError(f"{name} must be an integer in 1..65535, got {value!r}")
        self.port = port
        self.zmq_port = zmq_port
        self.first_port = first_port
        self.banner = banner
        self.zmq_url: str | None = None
        self.web_url: str | None = None
        self.web_port: int | None = None
        self._proc: subprocess.Popen[bytes] | None = None

    @property
    def pid(self) -> int | None:
        """Process id of the running server, or ``None``."""
        return None if self._proc is None else self._proc.pid

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> MeshcatServer:
        """Start the server and wait until it listens.

        Returns:
            ``self``.

        Raises:
            ViewerError: The requested port is taken, no port is free, or the server did not
                come up within :data:`STARTUP_TIMEOUT` seconds.
        """
        if self._proc is not None:
            raise ViewerError("this MeshcatServer is already started")
        web_port = self.first_port if self.port is None else self.port
        cmd = [
            sys.executable,
            "-u",
            "-m",
            "pru_upr._meshcat_server",
            "--parent-pid",
            str(os.getpid()),
            "--web-port",
            str(web_port),
            "--zmq-port",
            str(self.zmq_port),
        ]
        if self.port is not None:
            cmd.append("--fixed-port")
        banner_dir = None
        if self.banner:
            banner_dir = tempfile.TemporaryDirectory(prefix="pru-upr-banner-")
            banner_file = Path(banner_dir.name) / "banner.html"
            banner_file.write_text(self.banner, encoding="utf-8")
            cmd += ["--banner-file", str(banner_file)]
        env = dict(os.environ)
        src = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH", "")) if p)
        stderr = tempfile.TemporaryFile()
        try:
            proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=stderr,
                env=env,
                start_new_session=True,  # own session and process group
            )
        except OSError as exc:
            stderr.close()
            raise ViewerError(f"cannot start the meshcat server ({' '.join(cmd)}): {exc}") from exc
        self._proc = proc
        atexit.register(self.stop)
        stdout = cast(IO[bytes], proc.stdout)  # stdout=PIPE above
        lines = _read_lines(stdout, 2, STARTUP_TIMEOUT)
        stdout.close()
        if banner_dir is not None:  # the child has read it once it reports its URLs (or has failed)
            banner_dir.cleanup()
        info: dict[str, str] = {}
        for line in lines:
            info.update(_fields(line))
        if "zmq_url" in info and "web_url" in info:
            stderr.close()
            self.zmq_url, self.web_url = info["zmq_url"], info["web_url"]
            self.web_port = int(self.web_url.rsplit(":", 1)[1].split("/", 1)[0])
            logger.info("meshcat server (pid %d) listening on %s", proc.pid, self.web_url)
            return self
        self.stop()
        stderr.seek(0)
        tail = stderr.read().decode("utf-8", "replace").strip()[-2000:]
        stderr.close()
        if info.get("error") == "port_denied":
            port = info.get("port", str(web_port))
            raise ViewerError(
                f"cannot start the viewer: no permission to bind {info.get('kind', 'web')} port {port} on {HOST} "
                "(ports below 1024 need root or CAP_NET_BIND_SERVICE); pass a port from 1024 up, or none"
            )
        if info.get("error") == "port_in_use":
            port = info.get("port", str(web_port))
            hint = "pass another port, or none to take the next free one" if self.port else ""
            raise ViewerError(
                f"cannot start the viewer: {info.get('kind', 'web')} port {port} on {HOST} is in use"
                + (f"; {hint}" if hint else "")
            )
        raise ViewerError(
            f"the meshcat server did not start within {STARTUP_TIMEOUT:.0f} s "
            f"(exit status {proc.returncode}); its error output was:\n{tail or '<empty>'}"
        )

    def stop(self) -> None:
        """Stop the server: SIGTERM to its process group, SIGKILL if it lingers. Idempotent."""
        proc, self._proc = self._proc, None
        atexit.unregister(self.stop)
        if proc is None:
            return
        if proc.poll() is None:
            self._signal(proc, signal.SIGTERM)
            try:
                proc.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                logger.warning("meshcat server (pid %d) ignored SIGTERM; killing it", proc.pid)
                self._signal(proc, signal.SIGKILL)
                proc.wait()
            logger.info("meshcat server (pid %d) stopped", proc.pid)
        if proc.stdout is not None:
            proc.stdout.close()

    @staticmethod
    def _signal(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
        # The child leads its own process group (start_new_session), so its pid is the group id.
        try:
            if hasattr(os, "killpg"):
                os.killpg(proc.pid, sig)
            else:  # pragma: no cover - Windows
                proc.terminate() if sig == signal.SIGTERM else proc.kill()
        except ProcessLookupError:
            pass

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = f"pid {self.pid}, {self.web_url}" if self.running else "stopped"
        return f"MeshcatServer({state})"


if __name__ == "__main__":
    sys.exit(main())
