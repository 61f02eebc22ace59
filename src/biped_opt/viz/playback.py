"""Meshcat playback of a gait: a live server on localhost, or one standalone HTML file.

The scene is built by :mod:`.scene`, written as HTML by :mod:`.html_export` and served by
:mod:`.live_server`; this module gathers them.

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

from biped_opt.viz.html_export import _RecordingWindow as _RecordingWindow
from biped_opt.viz.html_export import check_html_path, write_html
from biped_opt.viz.live_server import _SERVERS as _SERVERS
from biped_opt.viz.live_server import SERVER_START_TIMEOUT_S, serve, stop_server
from biped_opt.viz.scene import (
    DEFAULT_FPS,
    DEFAULT_HALF_CYCLES,
    CameraView,
    PlaybackScene,
    build_scene,
    playback_frames,
)

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HALF_CYCLES",
    "SERVER_START_TIMEOUT_S",
    "CameraView",
    "PlaybackScene",
    "build_scene",
    "check_html_path",
    "playback_frames",
    "serve",
    "stop_server",
    "write_html",
]
