"""Visualisation: meshcat playback of gaits (live or standalone HTML) and paper figures."""

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.playback import serve, stop_server, write_html
from biped_opt.viz.trajectory import extend_by_symmetry, resample

__all__ = [
    "VisualizationError",
    "extend_by_symmetry",
    "resample",
    "serve",
    "stop_server",
    "write_html",
]
