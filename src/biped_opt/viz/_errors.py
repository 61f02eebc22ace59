"""Error raised by the visualisation layer."""

from __future__ import annotations

from biped_opt.errors import BipedOptError


class VisualizationError(BipedOptError):
    """A trajectory, robot or option given to a playback or figure function is invalid."""
