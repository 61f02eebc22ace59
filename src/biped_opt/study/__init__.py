"""Studies: grids of cases, the parallel resumable sweep engine, the results table, analysis.

See :mod:`biped_opt.study.sweep` for the engine's guarantees (continuation, parallel chains,
atomic case files, resume, crash isolation).
"""

from biped_opt.study.analysis import (
    Curve,
    best_cot,
    best_over_gaits,
    converged_speeds,
    max_walk_saving,
    rigid_to_soft_speed,
    summarize,
    transition_speed,
    walk_saving,
    walk_to_run_speed,
)
from biped_opt.study.grid import Case, build_grid, chains, default_grid, speed_range
from biped_opt.study.runner import (
    GAIT_PAYLOAD,
    CaseSolver,
    StudySettings,
    load_case_result,
    run_study,
    solve_case,
)
from biped_opt.study.sweep import (
    DATA_PAYLOAD,
    PICKLE_PAYLOAD,
    CaseResult,
    PayloadIO,
    run_sweep,
)
from biped_opt.study.table import CONVERGED_STATUSES, Table

__all__ = [
    "CONVERGED_STATUSES",
    "GAIT_PAYLOAD",
    "CaseSolver",
    "StudySettings",
    "load_case_result",
    "run_study",
    "solve_case",
    "DATA_PAYLOAD",
    "PICKLE_PAYLOAD",
    "Case",
    "CaseResult",
    "Curve",
    "PayloadIO",
    "Table",
    "best_cot",
    "best_over_gaits",
    "build_grid",
    "chains",
    "converged_speeds",
    "default_grid",
    "max_walk_saving",
    "rigid_to_soft_speed",
    "run_sweep",
    "speed_range",
    "summarize",
    "transition_speed",
    "walk_saving",
    "walk_to_run_speed",
]
