"""`biped-opt play`: the URL is printed as soon as the server listens, and no server of ours is
left listening after the viewer is stopped by SIGTERM, SIGHUP or even SIGKILL."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from biped_opt import FootSpec, load_robot
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import GaitRequest, solve_gait

POINTFOOT = Path(__file__).parent / "data" / "pointfoot_biped.urdf"
pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="finds the server processes through /proc"
)


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    robot = load_robot(
        POINTFOOT,
        feet=[FootSpec("left", "foot_a"), FootSpec("right", "foot_b")],
        joint_pairs=[("hip_a", "hip_b"), ("knee_a", "knee_b")],
    )
    result = solve_gait(
        robot, GaitRequest("walk", "rigid", 0.4, 0.01), GaitOptions(intervals=(6, 3)), verify=False
    )
    return result.save(tmp_path_factory.mktemp("viewer") / "walk")


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _server_pids(parent: int) -> list[int]:
    """Processes running our loopback server for viewer process ``parent``."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if b"biped_opt.viz._loopback_server" in cmd and str(parent).encode() in cmd:
            if state != "Z":
                out.append(int(entry.name))
    return out


def _start_viewer(folder: Path) -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "biped_opt.cli", "play", str(folder), "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        m = re.search(r"serving at http://127\.0\.0\.1:(\d+)/static/", line)
        if m:
            return proc, int(m.group(1))
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"no URL printed; stderr: {proc.stderr.read()}")


def _gone(pids: list[int], port: int, timeout: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = [p for p in pids if Path(f"/proc/{p}").exists() and _server_pids_alive(p)]
        if not alive and not _listening(port):
            return True
        time.sleep(0.2)
    return False


def _server_pids_alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGKILL])
def test_url_printed_while_serving_and_server_stops_with_the_viewer(result_dir, sig):
    proc, port = _start_viewer(result_dir)
    try:
        assert proc.poll() is None  # the URL came while the viewer is still serving
        assert _listening(port)
        servers = _server_pids(proc.pid)
        assert len(servers) == 1
        os.kill(proc.pid, sig)
        proc.wait(timeout=30)
        assert _gone(servers, port), f"server {servers} still alive or port {port} listening"
        if sig != signal.SIGKILL:
            assert proc.returncode == 0
            assert "server stopped" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
