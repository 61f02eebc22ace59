"""The paper's study wired to the gait solver: :func:`run_study`.

:func:`run_study` runs the sweep (:func:`biped_opt.study.sweep.run_sweep`) of the cases with
:class:`~biped_opt.study.gait_case.CaseSolver`, optionally the multi-start pass, and writes
``summary.csv``, ``study.json``, ``figures/`` and ``REPORT.md`` (see
:mod:`biped_opt.study.report`).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError
from biped_opt.study.analysis import summarize
from biped_opt.study.case_files import case_path, failed_cases, finished_cases
from biped_opt.study.conclusions import conclusions
from biped_opt.study.files import atomic_write_bytes, read_record
from biped_opt.study.gait_case import (
    CHECKPOINTS_DIR,
    DRIFT_LIMIT,
    GAIT_PAYLOAD,
    RESULTS_DIR,
    CaseSolver,
    case_record,
    load_case_result,
    result_dir,
    solve_case,
)
from biped_opt.study.grid import Case
from biped_opt.study.grid_file import read_grid_file, write_grid_file
from biped_opt.study.multistart import multistart_summary, run_multistart
from biped_opt.study.report import make_figures, write_report
from biped_opt.study.settings import SETTINGS_FILE, StudySettings, load_study_robot
from biped_opt.study.sweep import run_sweep
from biped_opt.study.table import Table
from biped_opt.vocabulary import is_converged

__all__ = [
    "DRIFT_LIMIT",
    "GAIT_PAYLOAD",
    "RESULTS_DIR",
    "SETTINGS_FILE",
    "CaseSolver",
    "StudySettings",
    "case_record",
    "load_case_result",
    "load_study_robot",
    "result_dir",
    "run_study",
    "solve_case",
]


def _check_settings_file(out: Path, settings: StudySettings) -> None:
    """Refuse to resume a folder that was started with other solve settings."""
    path = out / SETTINGS_FILE
    mine = settings.to_dict()
    if path.exists():
        try:
            theirs = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            theirs = None
        if isinstance(theirs, dict):
            # a folder written before a setting existed holds the value it was solved with
            # (the setting's default, or what from_dict reads for it)
            try:
                theirs = StudySettings.from_dict(theirs).to_dict()
            except (TypeError, ValueError, ProblemDefinitionError):
                pass
        if isinstance(theirs, dict) and theirs != mine:
            diff = {k: (theirs.get(k), mine.get(k)) for k in mine if theirs.get(k) != mine.get(k)}
            raise ProblemDefinitionError(
                f"{out} holds a study solved with other settings (setting: (folder, this run)) "
                f"{diff}; run with the folder's settings to resume, or use another --out folder"
            )
        if isinstance(theirs, dict):
            return
    atomic_write_bytes(path, (json.dumps(mine, indent=1, sort_keys=True) + "\n").encode())


def _records(out: Path, cases: Sequence[Case]) -> dict[str, dict[str, Any]]:
    return {c.id: read_record(case_path(out, c)) for c in cases}


def _finite(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


def _multistart_numbers(
    records: Mapping[str, Mapping[str, Any]], this_run: Mapping[str, Any] | None
) -> dict[str, Any]:
    """``{"multistart": ...}`` when a case has been polished (or the pass ran), else ``{}``."""
    if this_run is None and not any(isinstance(r.get("starts"), list) for r in records.values()):
        return {}
    numbers = multistart_summary(records)
    if this_run is not None:
        numbers["this_run"] = dict(this_run)
    return {"multistart": numbers}


def run_study(
    out_dir: str | os.PathLike,
    cases: Iterable[Case],
    settings: StudySettings | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool | str = True,
    retry_failed: bool = False,
    multistart: bool = False,
    rounds: int = 2,
    case_time_limit: float | None = None,
    warm_start_library: str | os.PathLike | None = None,
    chain: bool = True,
) -> dict[str, Any]:
    """Solve (or resume) a study and write its table, numbers, figures and report.

    Args:
        out_dir: study folder.  Outputs: ``cases/`` (one record per case, written as it
            finishes), ``results/<case id>/`` (the gaits), ``summary.csv``, ``study.json``,
            ``figures/`` (PNG + PDF), ``REPORT.md``, ``settings.json``, ``grid.json`` (every
            case the folder has been given, before solving: :mod:`~biped_opt.study.grid_file`).
        cases: the cases (e.g. :func:`biped_opt.study.grid.default_grid`), all of one robot.
        settings: solve settings (default :class:`StudySettings`).
        workers: local worker processes (None: CPU count); 1 solves in this process.  Each
            worker runs with one BLAS / OpenMP thread: before local workers start,
            ``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` default to 1 in this process's
            environment, which they inherit (:func:`~biped_opt.study.workers.set_worker_threads`;
            a value already set is kept).  Dask workers must be started with them.
        scheduler: Dask scheduler address or client (None: local processes).
        progress: True: a progress bar; ``"lines"``: one line per finished case (and per
            multi-start round); False: nothing (:func:`~biped_opt.study.sweep.run_sweep`).
        retry_failed: solve the failed cases of the folder again (their old records are kept
            in ``cases/retried/``).
        multistart: after the sweep, polish every case from several starts and keep its best
            verified optimum (:func:`biped_opt.study.multistart.run_multistart`, on ``workers``
            local processes also when ``scheduler`` is given; resumable).
        rounds: at most this many multi-start passes (stops after one that improves nothing).
        case_time_limit: wall time [s] the solver calls of one solve of a case may take (the
            chain's warm-started solve and the cold retry after a failed one each get it, as
            does each multi-start start); a case whose last solve spends it is recorded
            ``max_time`` (solved again with ``retry_failed``).  None: no limit.  Not a setting
            of the folder.
        warm_start_library: a folder of solved gaits (a study folder, ``biped-opt solve``
            outputs): a case that would start from the default guess starts from its nearest
            gait there first (:class:`~biped_opt.study.gait_case.CaseSolver`).  None: the
            default guess.  Not a setting of the folder.
        chain: warm-start each case from the previous converged speed of its chain (True), or
            solve every case from the default guess (or ``warm_start_library``), independently
            and spread over all workers (False; :func:`~biped_opt.study.sweep.run_sweep`).  Not
            a setting of the folder.

    Returns:
        The content of ``study.json``: the numbers of :func:`biped_opt.study.analysis.summarize`
        (``v_wr_rigid``, ``v_wr_soft``, ``v_rs`` [m/s] or None, ``max_walk_saving`` [-],
        ``max_walk_saving_speed`` [m/s], ``rigid_run_speeds``, ``soft_run_speeds`` [m/s],
        ``cases``, ``converged``), ``wall_time_s`` (this run) [s], ``case_wall_time_sum_s`` (sum
        of the cases' solve wall times, over all runs) [s], ``cases_without_wall_time``,
        ``solved_this_run``,
        ``inconsistent_cases`` (converged but ``resim_drift_local`` > :data:`DRIFT_LIMIT`),
        ``figures`` (produced files or the reason each was skipped), ``grid`` and ``settings``
        (a robot or SRDF file path as a path relative to ``out_dir``: the file holds no
        absolute path);
        ``relaxation_violations`` and ``relaxation_repaired`` (see ``summarize``), and
        ``multistart`` (:func:`~biped_opt.study.multistart.multistart_summary`, with
        ``this_run`` when the pass ran) when any case has been polished; ``conclusions``, the
        paper's conclusions judged on the table
        (:func:`~biped_opt.study.conclusions.conclusions`, as dicts).

    Raises:
        ProblemDefinitionError: no cases, cases of several robots, or a folder started with
            other settings.
        SolverError: see :func:`~biped_opt.study.sweep.run_sweep`.
    """
    t0 = time.perf_counter()
    settings = settings or StudySettings()
    cases = list(dict.fromkeys(cases))
    _one_robot(cases)  # refuse no cases or several robots before solving
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _check_settings_file(out, settings)
    write_grid_file(out, [*(read_grid_file(out) or []), *cases])  # the folder's cases grow
    before = len(finished_cases(out, cases))
    if retry_failed:
        before -= len(failed_cases(out, cases))
    library = None if warm_start_library is None else str(warm_start_library)
    solver = CaseSolver(settings, case_time_limit, library, str(out / CHECKPOINTS_DIR))
    table: Table = run_sweep(
        cases,
        solver,
        out,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        payload_io=GAIT_PAYLOAD,
        retry_failed=retry_failed,
        chain=chain,
    )
    ms_run = None
    if multistart:
        ms_run = run_multistart(  # each start is solved afresh: no checkpoints
            cases,
            replace(solver, checkpoints=None),
            out,
            rounds=rounds,
            workers=workers,
            progress=progress,
        )
        table = Table.from_case_files(out, cases)
    extra = {"solved_this_run": len(cases) - before}
    return write_outputs(out, cases, settings, table, t0, multistart_run=ms_run, extra=extra)


def write_outputs(
    out: Path,
    cases: Sequence[Case],
    settings: StudySettings,
    table: Table,
    t0: float,
    multistart_run: Mapping[str, Any] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write ``study.json``, ``figures/`` and ``REPORT.md`` of a folder whose case records
    are all on disk (``table`` is their table, already written as ``summary.csv``).

    ``t0`` is the ``time.perf_counter()`` at which the run began (for ``wall_time_s``);
    ``multistart_run`` the numbers of this run's multi-start pass (None: it did not run);
    ``extra`` further ``study.json`` entries (e.g. ``solved_this_run``).  Returns the content of
    ``study.json`` (see :func:`run_study`).
    """
    records = _records(out, cases)
    study = summarize(table)
    study.update(_multistart_numbers(records, multistart_run))
    study.update(extra or {})
    study["conclusions"] = [v.to_dict() for v in conclusions(table)]
    study.update(_case_numbers(records))
    robot_name = _one_robot(cases)
    study["grid"] = _grid(out, cases, robot_name)
    study["settings"] = _portable_settings(out, settings)
    study["figures"] = _figures(out, table, records, robot_name, settings)
    study["wall_time_s"] = time.perf_counter() - t0
    study["report"] = write_report(out, study, table, records).name  # relative to the folder
    study["wall_time_s"] = time.perf_counter() - t0
    data = json.dumps(study, indent=1, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(out / "study.json", data.encode("utf-8"))
    return study


def _one_robot(cases: Sequence[Case]) -> str:
    if not cases:
        raise ProblemDefinitionError("the study has no cases; give at least one")
    robots = sorted({c.robot for c in cases})
    if len(robots) > 1:
        raise ProblemDefinitionError(f"the cases name several robots {robots}; run one study each")
    return robots[0]


def _case_numbers(records: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Wall time summed over the cases (and the number of cases without one, e.g. imported
    from a table by a merge), and the converged cases that fail or lack the check."""
    converged = {cid: r for cid, r in records.items() if is_converged(r.get("status"))}
    return {
        "case_wall_time_sum_s": sum(_finite(r.get("wall_time_s")) or 0.0 for r in records.values()),
        "cases_without_wall_time": sum(
            _finite(r.get("wall_time_s")) is None for r in records.values()
        ),
        "inconsistent_cases": sorted(
            cid
            for cid, r in converged.items()
            if (_finite(r.get("resim_drift_local")) or 0.0) > DRIFT_LIMIT
        ),
        "unverified_cases": sorted(
            cid for cid, r in converged.items() if _finite(r.get("resim_drift_local")) is None
        ),
    }


def _relative(out: Path, value: str | None) -> str | None:
    """An absolute file path relative to the study folder; any other value unchanged."""
    if isinstance(value, str) and os.path.isabs(value):
        return os.path.relpath(value, out.resolve())
    return value


def _grid(out: Path, cases: Sequence[Case], robot: str) -> dict[str, Any]:
    return {
        "robot": _relative(out, robot),
        "gaits": sorted({c.gait.value for c in cases}),
        "actuations": sorted({c.actuation.value for c in cases}),
        "speeds": sorted({c.speed for c in cases}),
        "clearances": sorted({c.clearance for c in cases}),
    }


def _portable_settings(out: Path, settings: StudySettings) -> dict[str, Any]:
    """The settings as in ``study.json``: file paths relative to the study folder."""
    data = settings.to_dict()
    data["robot"] = _relative(out, data.get("robot"))
    data["srdf"] = _relative(out, data.get("srdf"))
    return data


def _figures(
    out: Path,
    table: Table,
    records: Mapping[str, Mapping[str, Any]],
    robot_name: str,
    settings: StudySettings,
) -> dict[str, dict[str, Any]]:
    robot = None
    try:
        robot = load_study_robot(robot_name, settings)
    except Exception as exc:  # noqa: BLE001 - the figures that need the robot say why they skip
        robot_error = f"the robot could not be loaded here: {exc}"
    else:
        robot_error = None
    return make_figures(out, table, records, robot, robot_error)
