"""Studies: grids of cases, the parallel resumable sweep engine, the results table, analysis.

What a user calls: :func:`run_study` with :class:`StudySettings` on the cases of
:func:`default_grid` or :func:`build_grid`; then the :class:`Table` (``summary.csv``), the
numbers of :func:`summarize`, a saved gait with :func:`load_case_result`, and
:func:`write_report`.  The engine and its plumbing live in the submodules:
:mod:`~biped_opt.study.sweep` (``run_sweep`` and its guarantees: continuation, parallel chains,
atomic case files, resume, crash isolation), :mod:`~biped_opt.study.multistart`,
:mod:`~biped_opt.study.analysis`, :mod:`~biped_opt.study.gait_case`, ...
"""

# Only the names in __all__ are the user API.  The others (redundant "as" aliases: explicit
# re-exports) stay importable from here for code written before the submodules held them; new
# code imports them from their submodules.
from biped_opt.study.analysis import Curve as Curve
from biped_opt.study.analysis import best_cot as best_cot
from biped_opt.study.analysis import best_over_gaits as best_over_gaits
from biped_opt.study.analysis import converged_speeds as converged_speeds
from biped_opt.study.analysis import max_walk_saving as max_walk_saving
from biped_opt.study.analysis import rigid_to_soft_speed as rigid_to_soft_speed
from biped_opt.study.analysis import summarize
from biped_opt.study.analysis import transition_speed as transition_speed
from biped_opt.study.analysis import walk_saving as walk_saving
from biped_opt.study.analysis import walk_to_run_speed as walk_to_run_speed
from biped_opt.study.chain import CaseResult as CaseResult
from biped_opt.study.gait_case import GAIT_PAYLOAD as GAIT_PAYLOAD
from biped_opt.study.gait_case import CaseSolver as CaseSolver
from biped_opt.study.gait_case import load_case_result
from biped_opt.study.gait_case import solve_case as solve_case
from biped_opt.study.grid import Case, build_grid, default_grid
from biped_opt.study.grid import chains as chains
from biped_opt.study.grid import speed_range as speed_range
from biped_opt.study.payloads import DATA_PAYLOAD as DATA_PAYLOAD
from biped_opt.study.payloads import PICKLE_PAYLOAD as PICKLE_PAYLOAD
from biped_opt.study.payloads import PayloadIO as PayloadIO
from biped_opt.study.report import write_report
from biped_opt.study.runner import run_study
from biped_opt.study.settings import StudySettings
from biped_opt.study.sweep import run_sweep as run_sweep
from biped_opt.study.table import CONVERGED_STATUSES as CONVERGED_STATUSES
from biped_opt.study.table import Table

__all__ = [
    "Case",
    "StudySettings",
    "Table",
    "build_grid",
    "default_grid",
    "load_case_result",
    "run_study",
    "summarize",
    "write_report",
]
