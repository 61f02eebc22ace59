"""Figures on an Agg canvas without pyplot: no global state, no backend selection needed.

Every figure is a ``matplotlib.figure.Figure`` with its own ``FigureCanvasAgg``, so importing
this package never selects a matplotlib backend and works without a display.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from biped_opt.viz._errors import VisualizationError

__all__ = ["GROUND_LABEL", "axes_or_new", "new_axes", "save_figure"]

#: label of the ground line of robot drawings (the underscore keeps it out of legends)
GROUND_LABEL = "_ground"


def new_axes(figsize: tuple[float, float] = (6.0, 4.0), ncols: int = 1) -> Any:
    """A new figure on an Agg canvas; returns one Axes (ncols == 1) or an array of Axes."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return axes[0] if ncols == 1 else axes


def save_figure(fig: Figure, path: str | os.PathLike, formats: Sequence[str] = ("png", "pdf")):
    """Write ``fig`` as ``<path without suffix>.<fmt>`` for each format; returns the paths.

    Args:
        fig: the figure (``ax.figure`` of an Axes returned by the plot functions).
        path: output path; its suffix, if any, is replaced by each format.
        formats: file formats understood by matplotlib (default PNG at 200 dpi and PDF).
    """
    base = Path(path)
    if base.suffix.lower().lstrip(".") in ("png", "pdf", "svg", "eps"):
        base = base.with_suffix("")
    if not base.parent.exists():
        raise VisualizationError(f"cannot save {base}: folder {base.parent} does not exist")
    out = []
    for fmt in formats:
        target = base.with_name(f"{base.name}.{fmt}")
        fig.savefig(target, format=fmt, dpi=200)
        out.append(target)
    return out


def axes_or_new(ax: Axes | None, figsize: tuple[float, float] = (6.0, 4.0)) -> Axes:
    """``ax``, or the Axes of a new figure of ``figsize`` [in] when it is None."""
    return new_axes(figsize) if ax is None else ax
