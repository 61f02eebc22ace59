"""Meshcat playback of a gait: a live server on localhost, or one standalone HTML file.

The input is one half gait cycle (times [s], configurations q (N x nq)) as the optimiser returns
it.  A few cycles are built from it by the gait symmetry (``trajectory.extend_by_symmetry``,
q(t + T_h) = Pi q(t) + L e_x with Pi of eq. (6)), resampled at a fixed frame rate and played as a
looping meshcat animation of the robot's visual geometry above a tiled ground plane.

The camera looks at the sagittal (x-z) plane from the -y side (x to the right, z up), slightly
from above, at a distance that frames the whole motion.  The scene is translated so that the
centre of the motion is at the world origin, because meshcat's orbit controls always look at
the origin.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import html
import io
import math
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import webbrowser
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import umsgpack
from meshcat.animation import Animation
from meshcat.servers.tree import SceneTree, find_node, walk

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.geometry import geometry_points, meshcat_material, meshcat_parts
from biped_opt.viz.trajectory import check_trajectory, extend_by_symmetry, resample

__all__ = [
    "CameraView",
    "DEFAULT_FPS",
    "DEFAULT_HALF_CYCLES",
    "PlaybackScene",
    "build_scene",
    "playback_frames",
    "serve",
    "stop_server",
    "write_html",
]

DEFAULT_FPS = 30.0
DEFAULT_HALF_CYCLES = 4
CAMERA_VERTICAL_FOV_DEG = 75.0  # meshcat's default perspective camera
CAMERA_MIN_ASPECT = 4.0 / 3.0  # the framing holds for windows at least this wide
CAMERA_ELEVATION_DEG = 8.0
GROUND_TILE = 0.25  # [m] tile length along x of the ground plane
SCENE_ROOT = "biped"
SERVER_START_TIMEOUT_S = 30.0


# --------------------------------------------------------------------------------------------
# frames


def _permutation(robot: Any, nq: int) -> np.ndarray:
    symmetry = getattr(robot, "symmetry", None)
    if symmetry is None:
        raise VisualizationError(
            "the robot has no symmetry map (robot.symmetry); pass half_cycles=1 to play the "
            "given trajectory alone"
        )
    perm = np.asarray(symmetry.permutation_q(), dtype=float)
    if perm.shape != (nq, nq):
        raise VisualizationError(
            f"robot.symmetry.permutation_q() has shape {perm.shape}; expected ({nq}, {nq})"
        )
    return perm


def playback_frames(
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    *,
    step_length: float | None = None,
    half_cycles: int = DEFAULT_HALF_CYCLES,
    fps: float = DEFAULT_FPS,
) -> tuple[np.ndarray, np.ndarray]:
    """Frames of the playback: ``half_cycles`` half cycles built by symmetry, resampled at fps.

    Args:
        robot: a loaded robot (``.model``, ``.symmetry``).
        times: sample times of one half cycle [s], shape (N,).
        qs: configurations, shape (N, nq).
        step_length: L [m]; None infers it from the data as q[-1, 0] - q[0, 0] (the base x
            advance over the half cycle, exact for a periodic gait since Pi maps x to itself).
        half_cycles: number of half cycles to play (1 plays the input alone).
        fps: frame rate [1/s].

    Returns:
        ``(frame_times, frame_qs)``, frame times starting at 0 [s].
    """
    model = robot.model
    t, q = check_trajectory(times, qs, model.nq)
    if half_cycles != 1:
        perm = _permutation(robot, model.nq)
        length = float(q[-1, 0] - q[0, 0]) if step_length is None else float(step_length)
        t, q = extend_by_symmetry(t, q, perm, length, half_cycles)
    ft, fq = resample(t - t[0], q, fps, model)
    return ft, fq


# --------------------------------------------------------------------------------------------
# scene


@dataclass(frozen=True)
class CameraView:
    """Where the playback camera is, in world coordinates [m] (after the scene shift).

    The camera looks at ``target`` (the world origin) from ``position``, with world z up and a
    vertical field of view ``fov_deg`` [deg].  ``scene_offset`` is the translation applied to the
    whole scene (robot and ground) so that the motion's centre is at the origin.
    """

    position: np.ndarray
    target: np.ndarray
    fov_deg: float
    scene_offset: np.ndarray


@dataclass(frozen=True)
class PlaybackScene:
    """What was put into a meshcat scene: frames, camera and geometry placements."""

    frame_times: np.ndarray  # [s]
    frame_qs: np.ndarray
    camera: CameraView
    bounds_min: np.ndarray  # world box of the robot over all frames, before the shift [m]
    bounds_max: np.ndarray
    geometry_paths: tuple[str, ...]


def _node_name(name: str, taken: set[str]) -> str:
    base = "".join(c if (c.isalnum() or c in "_-.") else "_" for c in name) or "geometry"
    out, k = base, 1
    while out in taken:
        k += 1
        out = f"{base}_{k}"
    taken.add(out)
    return out


def _placements(model: pin.Model, visual: pin.GeometryModel, qs: np.ndarray) -> np.ndarray:
    """World placements oMg of every visual geometry at every frame, shape (F, G, 4, 4)."""
    data = model.createData()
    gdata = pin.GeometryData(visual)
    out = np.empty((qs.shape[0], visual.ngeoms, 4, 4))
    for f, q in enumerate(qs):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, visual, gdata)
        for g in range(visual.ngeoms):
            out[f, g] = gdata.oMg[g].homogeneous
    return out


def _bounds(visual: pin.GeometryModel, placements: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for g, geom in enumerate(visual.geometryObjects):
        pts = geometry_points(geom)
        if pts is None:
            pts = np.zeros((1, 3))
        homog = np.column_stack([pts, np.ones(len(pts))])
        world = np.einsum("fij,pj->fpi", placements[:, g], homog)[..., :3]
        lo = np.minimum(lo, world.reshape(-1, 3).min(axis=0))
        hi = np.maximum(hi, world.reshape(-1, 3).max(axis=0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(3), np.zeros(3)
    return lo, hi


def _camera(lo: np.ndarray, hi: np.ndarray) -> CameraView:
    lo = np.minimum(lo, [np.inf, np.inf, 0.0])  # keep the ground line (z = 0) in view
    centre = 0.5 * (lo + hi)
    offset = np.array([-centre[0], 0.0, -centre[2]])
    half = 0.5 * (hi - lo)
    margin = 1.2
    hx = max(margin * half[0], 0.05)
    hz = max(margin * half[2], 0.05)
    tan_v = math.tan(math.radians(CAMERA_VERTICAL_FOV_DEG / 2.0))
    tan_h = tan_v * CAMERA_MIN_ASPECT
    # distance from the target to the nearest robot plane, plus the robot's depth in front of it
    distance = max(hz / tan_v, hx / tan_h) + max(abs(lo[1]), abs(hi[1]))
    el = math.radians(CAMERA_ELEVATION_DEG)
    position = np.array([0.0, -distance * math.cos(el), distance * math.sin(el)])
    return CameraView(position, np.zeros(3), CAMERA_VERTICAL_FOV_DEG, offset)


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _add_ground(vis: meshcat.Visualizer, lo: np.ndarray, hi: np.ndarray) -> None:
    x0 = GROUND_TILE * math.floor((lo[0] - 1.0) / GROUND_TILE)
    x1 = GROUND_TILE * math.ceil((hi[0] + 1.0) / GROUND_TILE)
    depth = max(1.0, 2.0 * max(abs(lo[1]), abs(hi[1])) + 0.5)
    thickness = 0.01
    colours = (0x8C8C8C, 0xB4B4B4)
    n = int(round((x1 - x0) / GROUND_TILE))
    for k in range(n):
        tile = vis[SCENE_ROOT]["ground"][f"tile{k:03d}"]
        box = mg.Box([GROUND_TILE, depth, thickness])
        idx = int(round(x0 / GROUND_TILE)) + k
        tile.set_object(box, mg.MeshLambertMaterial(color=colours[idx % 2]))
        centre = np.array([x0 + (k + 0.5) * GROUND_TILE, 0.0, -0.5 * thickness])
        tile.set_transform(_translation(centre))


def build_scene(
    vis: meshcat.Visualizer,
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    *,
    step_length: float | None = None,
    half_cycles: int = DEFAULT_HALF_CYCLES,
    fps: float = DEFAULT_FPS,
    robot_visible: bool = True,
) -> PlaybackScene:
    """Fill a meshcat visualiser with the ground, the robot and a looping animation.

    Args:
        vis: a meshcat visualiser (live or recording).
        robot: a loaded robot (``.model``, ``.visual_model``, ``.symmetry``).
        times, qs: one half cycle [s], (N x nq).
        step_length, half_cycles, fps: see ``playback_frames``.
        robot_visible: False leaves the robot out (same ground and camera), for comparisons.
    """
    visual = getattr(robot, "visual_model", None)
    if visual is None or visual.ngeoms == 0:
        raise VisualizationError(
            f"robot {getattr(robot, 'name', '?')!r} has no visual geometry to play; load it from "
            "a URDF with <visual> elements"
        )
    ft, fq = playback_frames(
        robot, times, qs, step_length=step_length, half_cycles=half_cycles, fps=fps
    )
    placements = _placements(robot.model, visual, fq)
    lo, hi = _bounds(visual, placements)
    camera = _camera(lo, hi)

    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis[SCENE_ROOT].set_transform(_translation(camera.scene_offset))
    _add_ground(vis, lo, hi)

    paths: list[str] = []
    taken: set[str] = set()
    robot_vis = vis[SCENE_ROOT]["robot"]
    nodes = []
    for g, geom in enumerate(visual.geometryObjects):
        name = _node_name(geom.name, taken)
        node = robot_vis[name]
        nodes.append((g, name))
        if robot_visible:
            material = meshcat_material(geom)
            for i, part in enumerate(meshcat_parts(geom)):
                node[f"part{i}"].set_object(part.geometry, material)
                node[f"part{i}"].set_transform(part.transform)
        node.set_transform(placements[0, g])
        paths.append(f"{SCENE_ROOT}/robot/{name}")

    animation = Animation(default_framerate=fps)
    for f, t in enumerate(ft):
        with animation.at_frame(vis, float(t * fps)) as frame:
            for g, name in nodes:
                frame[SCENE_ROOT]["robot"][name].set_transform(placements[f, g])
    vis.set_animation(animation, play=True, repetitions=math.inf)

    cam = vis["/Cameras/default/rotated/<object>"]
    # the camera's parent "rotated" maps its local (x, y, z) to world (x, -z, y)
    p = camera.position
    cam.set_property("position", [float(p[0]), float(p[2]), float(-p[1])])
    return PlaybackScene(ft, fq, camera, lo, hi, tuple(paths))


# --------------------------------------------------------------------------------------------
# standalone HTML


class _RecordingWindow:
    """A meshcat window that keeps the scene in memory instead of sending it to a server.

    It stores the packed commands in a scene tree the way meshcat's server does, so the static
    HTML holds the final state of each node.
    """

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.animation: bytes | None = None

    def send(self, command: Any) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        if kind == "set_animation":
            self.animation = packed
            return
        if kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        else:
            raise VisualizationError(f"unsupported meshcat command {kind!r} in a static scene")

    def commands(self) -> Iterator[bytes]:
        for node in walk(self.tree):
            if node.object is not None:
                yield node.object
            yield from node.properties
            if node.transform is not None:
                yield node.transform
        if self.animation is not None:  # last: every animated node exists by then
            yield self.animation


def _viewer_js() -> str:
    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VisualizationError(f"meshcat's viewer script is missing at {path}; reinstall meshcat")
    return path.read_text(encoding="utf-8")


def _static_html(window: _RecordingWindow, title: str) -> str:
    commands = ",\n".join(
        '"' + base64.b64encode(c).decode("ascii") + '"' for c in window.commands()
    )
    return f"""<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>
  html, body {{ margin: 0; height: 100%; overflow: hidden; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{_viewer_js()}
</script>
<script>
(function () {{
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  var commands = [
{commands}
  ];
  // decoded synchronously, in order, so that the animation finds every object it moves
  for (var i = 0; i < commands.length; i++) {{
    var raw = atob(commands[i]);
    var bytes = new Uint8Array(raw.length);
    for (var j = 0; j < raw.length; j++) bytes[j] = raw.charCodeAt(j);
    viewer.handle_command_bytearray(bytes);
  }}
  window.biped_opt_viewer = viewer;
}})();
</script>
</body>
</html>
"""


def write_html(
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    path: str | os.PathLike,
    *,
    step_length: float | None = None,
    half_cycles: int = DEFAULT_HALF_CYCLES,
    fps: float = DEFAULT_FPS,
    robot_visible: bool = True,
) -> Path:
    """Write one standalone HTML file that plays the gait in a loop, with no server.

    The file holds meshcat's viewer script and the scene; it autoplays the animation of
    ``half_cycles`` half cycles (built by symmetry from the given one) and repeats it forever.

    Args:
        robot: a loaded robot.
        times, qs: one half cycle [s], (N x nq).
        path: output file.
        step_length, half_cycles, fps: see ``playback_frames``.
        robot_visible: False writes the same scene and camera without the robot.

    Returns:
        The path written.
    """
    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    build_scene(
        vis,
        robot,
        times,
        qs,
        step_length=step_length,
        half_cycles=half_cycles,
        fps=fps,
        robot_visible=robot_visible,
    )
    out = check_html_path(path)
    title = f"biped_opt - {getattr(robot, 'name', 'robot')}"
    tmp = out.with_name(out.name + ".part")
    try:
        tmp.write_text(_static_html(window, title), encoding="utf-8")
        os.replace(tmp, out)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise VisualizationError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out


def check_html_path(path: str | Path) -> Path:
    """``path`` as the target of a standalone HTML file: not a folder, in an existing folder."""
    out = Path(path)
    if out.is_dir():
        raise VisualizationError(f"cannot write {out}: it is a folder; give a file name (.html)")
    if not out.parent.is_dir():
        raise VisualizationError(f"cannot write {out}: {out.parent} is not an existing folder")
    return out


# --------------------------------------------------------------------------------------------
# live server


@dataclass
class _Server:
    process: subprocess.Popen
    zmq_url: str
    web_url: str
    visualizer: meshcat.Visualizer | None = None


_SERVERS: dict[str, _Server] = {}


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


@atexit.register
def _stop_all() -> None:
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
        with _stop_signals():  # installed first: a signal at any point stops the server
            server = _serve_scene(robot, times, qs, open_browser, on_ready, scene)
            while server.process.poll() is None:
                time.sleep(0.2)
    except (KeyboardInterrupt, _StopSignal):
        pass
    finally:
        if server is not None and server.web_url in _SERVERS:
            stop_server(server.web_url)
    return server.web_url if server is not None else ""


def _serve_scene(robot, times, qs, open_browser, on_ready, scene) -> _Server:
    """Start a server, build the scene in it, announce its URL and open the browser."""
    server = _start_server()
    _SERVERS[server.web_url] = server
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


class _StopSignal(Exception):
    """Raised in the main thread by SIGTERM / SIGHUP while a blocking ``serve`` waits."""


@contextlib.contextmanager
def _stop_signals():
    """SIGTERM and SIGHUP raise :class:`_StopSignal` (main thread only; restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        raise _StopSignal(signum)

    wanted = [getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)]
    previous = {sig: signal.signal(sig, handler) for sig in wanted}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
