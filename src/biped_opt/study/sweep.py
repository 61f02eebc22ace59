"""The sweep engine: solve many cases by continuation, in parallel, resumably.

:func:`run_sweep` takes the cases of a study and a per-case solve function
``solve_case(case, warm_start) -> CaseResult``; it knows nothing about gaits.

Continuation
    Cases with the same (robot, gait, actuation, clearance) form a chain ordered by speed
    (:func:`biped_opt.study.grid.chains`).  Each case is warm-started from the payload of the
    last converged case before it in its chain (:func:`biped_opt.vocabulary.is_converged`;
    failed cases in between are skipped), or
    from the default guess (``warm_start=None``) when there is none.  A warm-started solve that
    fails (exception or non-converged status) is retried once from the default guess.  With
    ``chain=False`` every case is a chain of its own: each starts from the default guess, and
    the cases spread over all workers.

Parallelism
    Chains run in parallel, one chain per task: in local worker processes
    (``concurrent.futures.ProcessPoolExecutor``; ``workers=1`` runs in this process), or on a
    Dask cluster (``scheduler`` = address or ``dask.distributed.Client``), through the same chain
    function :func:`~biped_opt.study.chain.run_chain` (:mod:`biped_opt.study.pool`).  Workers
    write the case files themselves, so a Dask cluster must share ``out_dir`` (a shared file
    system) with the client.  Local workers run with one BLAS / OpenMP thread each
    (:func:`~biped_opt.study.workers.set_worker_threads`, set before they start).

Nothing lost
    Each finished case is written at once, atomically, as ``out_dir/cases/<case id>.json`` (and
    its payload as ``<case id>.payload<suffix>`` when one is given and serialises).  A case file
    is created only if absent (hard link of a fsynced temp file), never rewritten
    (:mod:`biped_opt.study.case_files`).  A sweep
    started again on the same folder skips finished cases (failed ones included) and warm-starts
    from the saved payload of a finished predecessor.  An exception or a failed status of one
    case is recorded as that case's status and does not stop the others.  ``retry_failed``
    solves the failed cases of a folder again (after a solver improvement, say): their records
    are first moved to ``out_dir/cases/retried/`` (kept, never deleted), which makes them
    unfinished.

Crashes
    Every local chain runs in its own single-process executor, so a worker that dies (segfault,
    out of memory) breaks only its chain, and the case it was solving is known: the first case of
    the chain without a record.  The engine restarts that worker and resubmits the chain; the
    case that crashed is then solved from the default guess, and after ``max_crashes`` crashes it
    is recorded with the status ``"error: WorkerCrash: ..."`` and the chain goes on.  On Dask, a
    ``KilledWorker`` is handled the same way.  Workers stop as soon as the sweep process dies.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.study.case_files import (
    CASES_DIR,
    RETRIED_DIR,
    case_path,
    failed_cases,
    finished_cases,
    payload_path,
    remove_stale_temps,
    retire_failed,
)
from biped_opt.study.chain import CaseResult, ChainTask, SolveCase, error_status, run_chain
from biped_opt.study.folder_lock import LOCK_FILE, folder_lock
from biped_opt.study.grid import Case, chains
from biped_opt.study.payloads import DATA_PAYLOAD, PICKLE_PAYLOAD, PayloadIO
from biped_opt.study.pool import Chain, ChainPool, dask_client
from biped_opt.study.progress import Progress
from biped_opt.study.running import remove_running
from biped_opt.study.table import Table
from biped_opt.study.workers import set_worker_threads

__all__ = [
    "CASES_DIR",
    "DATA_PAYLOAD",
    "LOCK_FILE",
    "PICKLE_PAYLOAD",
    "RETRIED_DIR",
    "CaseResult",
    "PayloadIO",
    "case_path",
    "failed_cases",
    "finished_cases",
    "payload_path",
    "retire_failed",
    "run_chain",
    "run_sweep",
]

ChainErrors = list[tuple[Chain, BaseException]]


def run_sweep(
    cases: Iterable[Case],
    solve_case: SolveCase,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool | str = True,
    payload_io: PayloadIO | None = DATA_PAYLOAD,
    max_crashes: int = 2,
    mp_context: str = "spawn",
    poll_interval: float = 0.2,
    retry_failed: bool = False,
    chain: bool = True,
) -> Table:
    """Solve every case (skipping those already recorded in ``out_dir``); return the table.

    Args:
        cases: the cases of the study (e.g. :func:`biped_opt.study.grid.default_grid`).
        solve_case: ``solve_case(case, warm_start) -> CaseResult``; ``warm_start`` is the payload
            of the predecessor in the chain, or ``None`` for the default initial guess.  Must be
            picklable for worker processes (cloudpickle is used, so closures work).
        out_dir: output folder; case files go to ``out_dir/cases/``, the table to
            ``out_dir/summary.csv``.
        workers: local worker processes (default: CPU count, at most the number of chains);
            ``1`` solves in this process.  Ignored with a Dask ``scheduler``.  Before local
            workers start, ``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` default to 1 in
            this process's environment, which the workers inherit
            (:func:`~biped_opt.study.workers.set_worker_threads`).
        scheduler: ``None`` for local processes, or a Dask scheduler address, or a
            ``dask.distributed.Client`` (one task per chain; ``out_dir`` must be shared).
        progress: True: a tqdm bar of cases done, failed and remaining; ``"lines"``
            (:data:`~biped_opt.study.progress.LINES`): one line per finished case on stdout
            (status, CoT, wall time, counts), for a log file; False: nothing.
        payload_io: how payloads are saved and loaded (default :data:`DATA_PAYLOAD`: arrays and
            JSON, no pickle; :data:`PICKLE_PAYLOAD` is an unsafe opt-in); ``None``: not saved (a
            resumed sweep then starts the first unfinished case of a chain from the default
            guess).
        max_crashes: worker deaths on one case before it is recorded as failed.
        mp_context: multiprocessing start method of local workers.
        poll_interval: seconds between checks of running chains [s].
        retry_failed: solve again the cases of ``cases`` whose record has a non-converged
            status; their old records are moved to ``out_dir/cases/retried/``.
        chain: warm-start each case from its chain's previous converged case (True), or solve
            every case from the default guess, each a chain of its own (False).

    Returns:
        The results table of ``cases`` (also written to ``out_dir/summary.csv``).

    Raises:
        ProblemDefinitionError: invalid ``workers``, ``scheduler`` or ``max_crashes``.
        SolverError: another sweep holds the folder, the scheduler is unreachable, or a chain
            failed outside the solve function (e.g. its function could not be pickled, a case
            file is corrupt); raised after the other chains have finished.
    """
    cases = list(dict.fromkeys(cases))
    out = Path(out_dir)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ProblemDefinitionError(f"workers must be a positive integer, got {workers!r}")
    if max_crashes < 1:
        raise ProblemDefinitionError(f"max_crashes must be >= 1, got {max_crashes!r}")
    (out / CASES_DIR).mkdir(parents=True, exist_ok=True)
    chain_list = chains(cases, linked=chain)
    with folder_lock(out):
        remove_stale_temps(out / CASES_DIR)
        remove_running(out / CASES_DIR)
        if retry_failed:
            retire_failed(out, cases)
        bar = Progress(out, cases, progress)
        try:
            pool = dict(
                solve_case=solve_case,
                out=out,
                payload_io=payload_io,
                max_crashes=max_crashes,
                bar=bar,
                poll_interval=poll_interval,
            )
            if scheduler is not None:
                errors = _on_dask(chain_list, scheduler, pool)
            elif workers == 1 or (workers is None and (os.cpu_count() or 1) == 1):
                errors = _in_process(chain_list, solve_case, out, payload_io, bar)
            else:
                n = min(workers or os.cpu_count() or 1, max(len(chain_list), 1))
                set_worker_threads()  # before the first worker process starts
                context = multiprocessing.get_context(mp_context)
                errors = ChainPool(**pool, n_slots=n, context=context).run(chain_list)
            bar.scan()
        finally:
            bar.close()
        _raise_chain_errors(errors)
        table = Table.from_case_files(out, cases)
        table.to_csv(out / "summary.csv")
    return table


def _on_dask(chain_list: list[Chain], scheduler: Any, pool: dict[str, Any]) -> ChainErrors:
    client, owned = dask_client(scheduler)
    try:
        return ChainPool(**pool, dask_client=client).run(chain_list)
    finally:
        if owned:
            client.close()


def _in_process(
    chain_list: list[Chain],
    solve_case: SolveCase,
    out: Path,
    payload_io: PayloadIO | None,
    bar: Progress,
) -> ChainErrors:
    errors: ChainErrors = []
    for chain in chain_list:
        task = ChainTask(chain, solve_case, str(out), payload_io)
        try:
            run_chain(task, notify=bar.mark)
        except Exception as exc:  # noqa: BLE001 - reported after the other chains
            errors.append((chain, exc))
    return errors


def _raise_chain_errors(errors: ChainErrors) -> None:
    if errors:
        details = "; ".join(f"chain {chain[0].id}..: {error_status(exc)}" for chain, exc in errors)
        raise SolverError(
            f"{len(errors)} chain(s) could not run (their solved cases are kept; fix the "
            f"cause and run the sweep again): {details}"
        ) from errors[0][1]
