"""A gait playback as one standalone HTML file: meshcat's viewer script and the recorded scene."""

from __future__ import annotations

import base64
import contextlib
import html
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import meshcat
import numpy as np
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.scene import DEFAULT_FPS, DEFAULT_HALF_CYCLES, build_scene

__all__ = ["check_html_path", "write_html"]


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
