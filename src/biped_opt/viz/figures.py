"""Figures of gaits and studies like the paper's (matplotlib, Agg canvas, PNG and PDF).

Robot drawings (:mod:`.robot_drawings`) are side views of the sagittal plane; study figures
(:mod:`.study_plots`) read a table of cases whose schema that module documents.  Every plotting
function draws into ``ax`` (or a new figure on its own Agg canvas when ``ax`` is None,
:mod:`.canvas`: no pyplot, no backend selection) and returns the Axes; ``save_figure`` writes
PNG and PDF.  This module gathers them.
"""

from __future__ import annotations

from biped_opt.viz.canvas import GROUND_LABEL, new_axes, save_figure
from biped_opt.viz.robot_drawings import plot_snapshots, plot_stance_leg_poses, robot_outline
from biped_opt.viz.study_plots import (
    ACTUATIONS,
    CONVERGED_STATUSES,
    GAITS,
    TABLE_COLUMNS,
    plot_best_cot,
    plot_cot_vs_speed,
    plot_kzz_vs_speed,
)

__all__ = [
    "ACTUATIONS",
    "CONVERGED_STATUSES",
    "GAITS",
    "GROUND_LABEL",
    "TABLE_COLUMNS",
    "new_axes",
    "plot_best_cot",
    "plot_cot_vs_speed",
    "plot_kzz_vs_speed",
    "plot_snapshots",
    "plot_stance_leg_poses",
    "robot_outline",
    "save_figure",
]
