"""Live playback of a gait: a meshcat server subprocess on the loopback interface.

The server (``biped_opt.viz._loopback_server``) listens on 127.0.0.1 only and stops by itself
when this process is gone; :func:`stop_server` (and, at interpreter exit, every server this
process started) stops it earlier.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import webbrowser
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import meshcat
import numpy as np

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.scene import DEFAULT_FPS, DEFAULT_HALF_CYCLES, build_scene, playback_frames

__all__ = ["SERVER_START_TIMEOUT_S", "serve", "stop_server"]

SERVER_START_TIMEOUT_S = 30.0


@dataclass
class _Server:
    process: subprocess.Popen
    zmq_url: str
    web_url: str
    visualizer: meshcat.Visualizer | None = None


_SERVERS: dict[str, _Server] = {}
"""The running servers of this process by web URL (:func:`stop_server` removes one)."""


def _drain(stream: Any, keep: deque) -> None:
    for raw in iter(stream.readline, b""):
        keep.append(raw.decode("utf-8", "replace").rstrip())
    stream.close()


def _start_server() -> _Server:
    cmd = [sys.executable, "-u", "-m", "biped_opt.viz._loopback_server", str(os.getpid())]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    # both pipes are drained by daemon threads so the server can never block on a full pipe
    errors: deque = deque(maxlen=50)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_drain, args=(proc.stderr, errors), daemon=True).start()

    def forward() -> None:
        for raw in iter(proc.stdout.readline, b""):
            lines.put(raw.decode("utf-8", "replace").strip())
        proc.stdout.close()

    threading.Thread(target=forward, daemon=True).start()
    deadline = time.monotonic() + SERVER_START_TIMEOUT_S
    found: dict[str, str] = {}
    while len(found) < 2 and time.monotonic() < deadline and proc.poll() is None:
        try:
            line = lines.get(timeout=0.1)
        except queue.Empty:
            continue
        for key in ("zmq_url", "web_url"):
            if line.startswith(key + "="):
                found[key] = line[len(key) + 1 :]
    if len(found) < 2:
        proc.kill()
        proc.wait()
        time.sleep(0.1)
        raise VisualizationError(
            f"the meshcat server did not report its URLs within {SERVER_START_TIMEOUT_S} s "
            f"(exit code {proc.returncode}); its error output: " + " | ".join(errors)
        )
    return _Server(proc, found["zmq_url"], found["web_url"])


def stop_server(url: str) -> None:
    """Stop the playback server started by ``serve`` that answers at ``url``."""
    server = _SERVERS.pop(url, None)
    if server is None:
        raise VisualizationError(
            f"no playback server of this process at {url!r}; running: {sorted(_SERVERS)}"
        )
    if server.process.poll() is None:
        server.process.kill()
    server.process.wait()


def _stop_all() -> None:
    """Stop every server of this process (run at interpreter exit once a server started)."""
    for url in list(_SERVERS):
        with contextlib.suppress(Exception):
            stop_server(url)


def serve(
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    open_browser: bool = True,
    *,
    step_length: float | None = None,
    half_cycles: int = DEFAULT_HALF_CYCLES,
    fps: float = DEFAULT_FPS,
    block: bool = False,
    on_ready: Callable[[str], None] | None = None,
) -> str:
    """Serve a looping playback of the gait on http://127.0.0.1 and return its URL.

    The meshcat server (a subprocess) listens on the loopback interface only, for both its
    HTTP/WebSocket and ZeroMQ sockets.  It lives until ``stop_server(url)`` or the end of this
    Python process (it also stops by itself when this process is gone, even after SIGKILL).
    With ``block``, SIGTERM and SIGHUP end the wait like Ctrl-C (SIGINT) and stop the server.

    Args:
        robot: a loaded robot.
        times, qs: one half cycle [s], (N x nq).
        open_browser: open the URL in the default web browser.
        step_length, half_cycles, fps: see ``playback_frames``.
        block: wait (until Ctrl-C, SIGTERM or SIGHUP) and stop the server before returning.
        on_ready: called with the URL as soon as the scene is served (before blocking).

    Returns:
        The URL of the viewer page, ``http://127.0.0.1:<port>/static/``.
    """
    # validate before starting a process
    playback_frames(robot, times, qs, step_length=step_length, half_cycles=half_cycles, fps=fps)
    scene = {"step_length": step_length, "half_cycles": half_cycles, "fps": fps}
    if not block:
        return _serve_scene(robot, times, qs, open_browser, on_ready, scene).web_url
    server = None
    try:
        # installed first: a signal at any point stops the server (once the scene is built)
        with _stop_signals() as stop:
            server = _serve_scene(robot, times, qs, open_browser, on_ready, scene)
            while not stop.is_set() and server.process.poll() is None:
                stop.wait(0.2)
    except KeyboardInterrupt:  # outside the main thread, Ctrl-C keeps Python's own handler
        pass
    finally:
        if server is not None and server.web_url in _SERVERS:
            stop_server(server.web_url)
    return server.web_url if server is not None else ""


def _serve_scene(robot, times, qs, open_browser, on_ready, scene) -> _Server:
    """Start a server, build the scene in it, announce its URL and open the browser."""
    server = _start_server()
    _SERVERS[server.web_url] = server
    # registered by the first server, not at import; unregister first so it runs once
    atexit.unregister(_stop_all)
    atexit.register(_stop_all)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            server.visualizer = meshcat.Visualizer(zmq_url=server.zmq_url)
        build_scene(server.visualizer, robot, times, qs, **scene)
    except BaseException:
        stop_server(server.web_url)
        raise
    if on_ready is not None:
        on_ready(server.web_url)
    if open_browser:
        webbrowser.open(server.web_url, new=2)
    return server


@contextlib.contextmanager
def _stop_signals():
    """An event that SIGINT, SIGTERM and SIGHUP set while a blocking ``serve`` waits (main
    thread only; the previous handlers are restored after).

    The handlers only set the event: an exception raised by a handler can land inside
    ``Popen.poll`` and leave its wait lock held, after which stopping the server waits forever.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        stop.set()

    names = ("SIGINT", "SIGTERM", "SIGHUP")
    wanted = [getattr(signal, n) for n in names if hasattr(signal, n)]
    previous = {sig: signal.signal(sig, handler) for sig in wanted}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
