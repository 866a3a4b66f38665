"""`pru-upr view` as a user runs it: the printed URL, loopback only, and nothing left behind."""

import signal
import socket
import subprocess
import sys
import time

import psutil
import pytest

from pru_upr.cli import main

#: Seconds the command gets to print its URL (imports, solving, server start).
READY_TIMEOUT = 60.0
#: Seconds it gets to exit after a signal.
EXIT_TIMEOUT = 15.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> list:
    return [c for c in psutil.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN and c.laddr.port == port]


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_view_serves_on_loopback_and_stops_cleanly(sig, status):
    port = _free_port()
    cmd = [sys.executable, "-m", "pru_upr.cli", "view", "--samples", "61", "--loop", "--no-wait", "--port", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + READY_TIMEOUT
        line = ""
        while time.monotonic() < deadline and "viewer at" not in line:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                pytest.fail(f"view exited early: {proc.stderr.read()}")
        assert f"http://127.0.0.1:{port}/static/" in line
        listeners = _listening(port)
        assert listeners and all(c.laddr.ip == "127.0.0.1" for c in listeners)
        server_pids = {c.pid for c in listeners}
        time.sleep(0.3)
        proc.send_signal(sig)
        assert proc.wait(EXIT_TIMEOUT) == status, proc.stderr.read()
        deadline = time.monotonic() + EXIT_TIMEOUT
        while time.monotonic() < deadline and (_listening(port) or any(psutil.pid_exists(p) for p in server_pids)):
            time.sleep(0.05)
        assert not _listening(port), "the server outlived `pru-upr view`"
        for pid in server_pids:
            assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    finally:
        if proc.poll() is None:
            proc.kill()


def test_view_refuses_a_bad_trajectory_before_serving(tmp_path, capsys):
    import pru_upr

    traj = pru_upr.paper_helix(samples=11)
    path = tmp_path / "t.csv"
    traj.to_csv(path)
    lines = path.read_text().splitlines()
    fields = lines[4].split(",")
    fields[1] = "0.5"
    lines[4] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    port = _free_port()
    assert main(["view", "--trajectory", str(path), "--port", str(port), "--no-wait"]) == 2
    assert "sample 3" in capsys.readouterr().err
    assert not _listening(port)


def test_view_export(tmp_path, capsys):
    out = tmp_path / "v.html"
    assert main(["view", "--samples", "31", "--export", str(out)]) == 0
    text = out.read_text()
    assert "<html" in text.lower() and len(text) > 100_000


def test_view_export_with_the_dme_ellipse(tmp_path):
    plain, dme = tmp_path / "plain.html", tmp_path / "dme.html"
    assert main(["view", "--samples", "31", "--no-forces", "--export", str(plain)]) == 0
    assert main(["view", "--samples", "31", "--no-forces", "--dme", "translation", "--export", str(dme)]) == 0
    # the ellipse adds one animated object: a mesh and 31 keyframes of its pose
    assert len(dme.read_bytes()) > len(plain.read_bytes()) + 1000


def test_exported_page_names_the_overlay_colours(tmp_path):
    out = tmp_path / "v.html"
    assert main(["view", "--samples", "31", "--dme", "translation", "--export", str(out)]) == 0
    text = out.read_text()
    key = text[text.index('<div id="pru-upr-legend"') :][:2000]
    for label, colour in (("screw actuator forces", "e7298a"), ("pinocchio actuator forces", "17becf")):
        assert label in key and f"background:#{colour}" in key
    assert "tool-point path" in key and "manipulability ellipsoid" in key
