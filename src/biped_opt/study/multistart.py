"""Multi-start polishing of a finished study: each case keeps its best verified optimum.

Modules: :mod:`~biped_opt.study.starts` (verification, candidate starts, the ``starts``
bookkeeping), :mod:`~biped_opt.study.polish` (one case), :mod:`~biped_opt.study.promote` (the
best result into ``results/<case id>/``); this module runs the rounds.

The continuation sweep (:func:`biped_opt.study.sweep.run_sweep`) follows one branch of local
optima along each chain.  :func:`run_multistart` then solves every case of the study again from
several starts and keeps the cheapest *verified* one:

- ``"cold"``: the default initial guess (``warm_start=None``; a soft gait is then seeded by the
  rigid gait, as :func:`~biped_opt.gaits.solve.solve_gait` does);
- ``"speed <v>"``: warm from the current best result of a speed neighbour (same gait,
  actuation and clearance; previous and next speed of the grid) [m/s];
- ``"clearance <f_h>"``: warm from the current best result of a clearance neighbour (same gait,
  actuation and speed; next looser and next stricter f_h of the grid) [m].

The chain's own result is the incumbent.  A result is *verified* (:func:`is_verified`) when its
status is converged (:func:`~biped_opt.vocabulary.is_converged`), its local re-simulation drift
is known and at most :data:`DRIFT_LIMIT`, and its closed-loop check did not fail.  A verified
start replaces the current best when its CoT is lower by more than ``min_gain`` (relative), or
when the current best is not verified.  Warm starts come only from verified neighbours.

Records
    The case record ``cases/<case id>.json`` gains ``starts``: one entry per start tried, the
    chain first, each with ``origin``, ``source`` (neighbour case id or None), ``status``,
    ``cot`` [-], ``verified``, ``improved_by`` (relative CoT gain over the chain's result, None
    when the chain's result is not verified), ``resim_drift_local``, ``solve_time_s`` [s] and
    ``round``; and
    ``best_start`` (index into ``starts``).  When a start wins, the record's solver fields
    (``status``, ``cot``, ``stiffness``, ``kzz``, verification, ...) become the winner's, the
    chain's original fields are kept under ``chain_record``, ``warm_start_from`` names the
    neighbour the winner started from (None: cold) and ``multistart_origin`` its origin.
    ``wall_time_s`` then counts the chain's solve and every start's.

Result folders
    A winning start is saved to ``results/<case id>/starts/<nn>-<origin>/`` (a new folder,
    written in full before it is named); before the first replacement the chain's result is
    copied to ``results/<case id>/starts/chain/``.  Non-winning starts are recorded as numbers
    only.  After each round the winner's files are copied into ``results/<case id>/`` (each
    file atomically; ``promoted`` in the record says when that is done), so the figures, the
    payload pointer of the sweep and ``biped-opt play`` see the best result.  Warm starts read
    the immutable ``starts/`` folder of a neighbour's best, never a folder being rewritten.

Resume and interruption
    The record is rewritten atomically before each start (the entry with status
    ``"started"``) and after it.  A start is identified by its origin and the neighbour's best
    at the time (``key``); a run on the same folder skips the starts already tried, so a killed
    run resumes without redoing them.  A start found ``"started"`` was interrupted: it is
    solved again, and after :data:`MAX_INTERRUPTIONS` interruptions recorded as an error.
    Replacements not yet copied into ``results/<case id>/`` are completed first.  Since a new
    best of a case is a new start for its neighbours, rounds repeat (at most ``rounds``) until
    one improves no case.

Parallelism
    Cases of one round run in local worker processes (a ``ProcessPoolExecutor`` with the
    ``spawn`` start method, cloudpickled tasks and one BLAS / OpenMP thread per worker), or in
    this process with ``workers=1``.  The
    sweep's chain scheduler is not reused: it is built around chains and their crash
    bookkeeping, while here the unit is one case.  Each worker writes only its own case's
    record; results are copied into ``results/<case id>/`` by this process between rounds.
    Dask is not supported here.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import statistics
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.results import GaitResult
from biped_opt.study.analysis import relaxation_violations
from biped_opt.study.case_files import case_path
from biped_opt.study.chain import error_status
from biped_opt.study.folder_lock import folder_lock
from biped_opt.study.grid import Case
from biped_opt.study.polish import CaseOutcome, CaseTask, LoadResult, SolveCase, polish_case
from biped_opt.study.promote import promote
from biped_opt.study.starts import (
    DRIFT_LIMIT,
    MAX_INTERRUPTIONS,
    SAME_AS_COLD,
    best_dir,
    candidate_starts,
    chain_cot,
    finite,
    is_verified,
)
from biped_opt.study.table import Table
from biped_opt.study.workers import dumps, set_worker_threads, worker_init

__all__ = [
    "DRIFT_LIMIT",
    "MAX_INTERRUPTIONS",
    "CaseOutcome",
    "CaseTask",
    "best_dir",
    "candidate_starts",
    "chain_table",
    "is_verified",
    "multistart_summary",
    "polish_case",
    "promote",
    "run_multistart",
]


def _run_blob(blob: bytes) -> CaseOutcome:
    return polish_case(pickle.loads(blob))


def _round(
    tasks: list[CaseTask], pool: ProcessPoolExecutor | None
) -> list[CaseOutcome | BaseException]:
    if pool is None:
        return [polish_case(t) for t in tasks]
    futures = [pool.submit(_run_blob, dumps(t)) for t in tasks]
    results: list[CaseOutcome | BaseException] = []
    for future in futures:
        try:
            results.append(future.result())
        except Exception as exc:  # noqa: BLE001 - reported after the round
            results.append(exc)
    return results


def _check(cases: list[Case], out: Path, rounds: int, workers: int | None, min_gain: float) -> None:
    if not isinstance(rounds, int) or isinstance(rounds, bool) or rounds < 1:
        raise ProblemDefinitionError(f"rounds must be a positive integer, got {rounds!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ProblemDefinitionError(f"workers must be a positive integer, got {workers!r}")
    if not (0.0 <= min_gain < 1.0):
        raise ProblemDefinitionError(f"min_gain must be in [0, 1), got {min_gain!r}")
    missing = [c.id for c in cases if not case_path(out, c).exists()]
    if missing:
        raise ProblemDefinitionError(
            f"{len(missing)} case(s) have no record in {out} (e.g. {missing[0]}); run the sweep "
            "of the study first, the multi-start pass polishes finished cases"
        )


def run_multistart(
    cases: Iterable[Case],
    solve_case: SolveCase,
    out_dir: str | os.PathLike,
    rounds: int = 2,
    workers: int | None = 1,
    load_result: LoadResult | None = None,
    min_gain: float = 1e-4,
    progress: bool | str = False,
    mp_context: str = "spawn",
) -> dict[str, Any]:
    """Polish every finished case of a study from several starts (see the module docstring).

    Args:
        cases: the cases of the study, all with a record in ``out_dir/cases/``; the starts of
            each are taken among them (:func:`candidate_starts`).
        solve_case: the sweep's ``solve_case(case, warm_start) -> CaseResult``; the payload
            must have ``save(folder)`` (a :class:`~biped_opt.results.GaitResult`).  Only
            verified results count, so the records need ``resim_drift_local``: a study
            solved without verification (``StudySettings(verify=False)``) keeps its chain.
        out_dir: the study folder.
        rounds: at most this many passes over the cases; stops after a pass that improves none.
        workers: local worker processes (None: CPU count); 1 solves in this process.  Before
            the workers start, ``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` default to 1
            (:func:`~biped_opt.study.workers.set_worker_threads`).
        load_result: reads a saved result folder as a warm start (default
            :meth:`GaitResult.load <biped_opt.results.GaitResult.load>`).
        min_gain: relative CoT gain [-] a start needs to replace a verified best.
        progress: print one line per round (any true value).
        mp_context: multiprocessing start method of the workers.

    Returns:
        ``{"rounds_run", "starts_solved", "improved_cases", "wall_time_s"}`` of this run
        (the whole history is in the records: :func:`multistart_summary`).

    Raises:
        ProblemDefinitionError: invalid arguments or cases without a record.
        SolverError: another sweep or pass holds the folder, or a worker failed outside the
            solve function (the starts finished before are kept).
    """
    t0 = time.perf_counter()
    cases = sorted(dict.fromkeys(cases), key=Case.sort_key)
    out = Path(out_dir)
    _check(cases, out, rounds, workers, min_gain)
    load = load_result or GaitResult.load
    n = workers or os.cpu_count() or 1
    starts = {c.id: candidate_starts(c, cases) for c in cases}
    summary: dict[str, Any] = {"rounds_run": 0, "starts_solved": 0, "improved_cases": []}
    with folder_lock(out):
        for case in cases:  # complete replacements that an interrupted run left half done
            promote(out, case)
        pool = _pool(n, len(cases), mp_context)
        clean = False
        try:
            for r in range(1, rounds + 1):
                parent = os.getpid() if pool is not None else None
                tasks = [
                    CaseTask(c, starts[c.id], solve_case, str(out), load, r, min_gain, parent)
                    for c in cases
                ]
                outcomes = _round(tasks, pool)
                for case in cases:
                    promote(out, case)
                if not _tally(summary, r, tasks, outcomes, progress):
                    break
            clean = True
        finally:
            if pool is not None:  # on an interruption, do not wait for the running starts
                pool.shutdown(wait=clean, cancel_futures=True)
        Table.from_case_files(out, cases).to_csv(out / "summary.csv")
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary


def _pool(n: int, n_cases: int, mp_context: str) -> ProcessPoolExecutor | None:
    """The worker pool of the pass (None: solve in this process)."""
    if n <= 1 or n_cases <= 1:
        return None
    set_worker_threads()  # before the first worker process starts
    return ProcessPoolExecutor(
        max_workers=min(n, n_cases),
        mp_context=multiprocessing.get_context(mp_context),
        initializer=worker_init,
        initargs=(os.getpid(),),
    )


def _tally(
    summary: dict[str, Any],
    r: int,
    tasks: list[CaseTask],
    outcomes: list[CaseOutcome | BaseException],
    progress: bool,
) -> bool:
    """Add a round's outcomes to ``summary``; True when a case improved (another round helps).

    Raises:
        SolverError: a case failed outside the solve function.
    """
    errors = [
        (t.case.id, o) for t, o in zip(tasks, outcomes, strict=True) if isinstance(o, BaseException)
    ]
    if errors:
        raise SolverError(
            f"{len(errors)} case(s) could not be polished (their finished starts are "
            f"kept; run again to resume): "
            + "; ".join(f"{cid}: {error_status(e)}" for cid, e in errors)
        ) from errors[0][1]
    done = [o for o in outcomes if isinstance(o, CaseOutcome)]
    summary["rounds_run"] = r
    summary["starts_solved"] += sum(o.solved for o in done)
    improved = [o.case_id for o in done if o.improved]
    summary["improved_cases"] += [c for c in improved if c not in summary["improved_cases"]]
    if progress:
        print(
            f"multi-start round {r}: {sum(o.solved for o in done)} starts solved, "
            f"{len(improved)} case(s) improved",
            flush=True,
        )
    return bool(improved)


# ----------------------------------------------------------------------------------------------
# What the pass did


def chain_table(records: Iterable[Mapping[str, Any]]) -> Table:
    """The results table as the continuation sweep left it (each polished record's
    ``chain_record``, the record itself otherwise)."""
    return Table.from_records(r.get("chain_record") or r for r in records)


def multistart_summary(
    records: Mapping[str, Mapping[str, Any]], tolerance: float = 0.01
) -> dict[str, Any]:
    """The multi-start numbers of a study from its case records (by case id).

    Keys: ``polished_cases`` (records with ``starts``), ``starts_solved`` (starts beyond the
    chain's, without those recorded as the cold start's repeats), ``improved_cases``
    (verified chain result replaced by a cheaper one),
    ``rescued_cases`` (chain result not verified, replaced by a verified one),
    ``gains`` (``{case id: relative CoT gain [-]}`` of the improved cases), ``max_gain``,
    ``median_gain`` [-] or None, and ``violations_before``: the relaxation violations
    (:func:`~biped_opt.study.analysis.relaxation_violations`) of :func:`chain_table`.
    """
    gains: dict[str, float] = {}
    rescued: list[str] = []
    polished = 0
    solved = 0
    for cid, rec in sorted(records.items()):
        starts = rec.get("starts")
        if not isinstance(starts, list):
            continue
        polished += 1
        solved += sum(1 for s in starts[1:] if s.get("status") != SAME_AS_COLD)
        if not int(rec.get("best_start") or 0):
            continue
        chain_value, cot = chain_cot(rec), finite(rec.get("cot"))
        if chain_value and cot is not None:
            gains[cid] = (chain_value - cot) / chain_value
        else:
            rescued.append(cid)
    values = sorted(gains.values())
    return {
        "polished_cases": polished,
        "starts_solved": solved,
        "improved_cases": sorted(gains),
        "rescued_cases": rescued,
        "gains": gains,
        "max_gain": values[-1] if values else None,
        "median_gain": statistics.median(values) if values else None,
        "violations_before": relaxation_violations(chain_table(records.values()), tolerance),
    }
