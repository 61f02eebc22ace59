"""One continuation chain, solved in order: the function that runs in a sweep worker.

:func:`run_chain` runs in a local worker process, on a Dask worker, or in the sweep's own
process.  Each case is warm-started from the payload of the last converged case before it in
its chain, or from the default guess (``warm_start=None``) when there is none; a warm-started
solve that fails (exception or non-converged status) is retried once from the default guess,
unless its record says ``resumable`` (the solve stopped unfinished, e.g. at its time limit, and
kept its progress for a later run, which goes on from there).
"""

from __future__ import annotations

import os
import pickle
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.study.case_files import (
    CASES_DIR,
    case_path,
    payload_path,
    save_payload,
    write_record,
)
from biped_opt.study.files import read_record
from biped_opt.study.grid import Case
from biped_opt.study.payloads import DATA_PAYLOAD, PayloadIO
from biped_opt.study.running import clear_running, mark_running
from biped_opt.study.workers import parent_gone
from biped_opt.vocabulary import is_converged

__all__ = [
    "CaseResult",
    "ChainTask",
    "SolveCase",
    "crash_status",
    "error_status",
    "run_chain",
    "run_chain_blob",
]


@dataclass
class CaseResult:
    """What a solve function returns for one case.

    Attributes:
        record: JSON-able mapping; must hold ``status`` (a solver status string; converged
            statuses are those of :func:`biped_opt.vocabulary.is_converged`).  Usual fields:
            ``cot`` [-], ``stiffness`` [N m/rad] (list, with ``joint_names``, or mapping;
            ``None`` when rigid), ``kzz`` = ``{"mean", "min", "max"}`` [N/m], ``iterations``,
            ``solve_time_s`` [s]; anything else is kept in the case file.  numpy scalars/arrays
            are converted; non-finite floats become ``null``.
        payload: optional warm start for the next case of the chain (e.g. the solution object);
            it stays in the worker process, and is saved with the ``PayloadIO`` of the sweep.
    """

    record: dict[str, Any]
    payload: Any = None


SolveCase = Callable[[Case, Any], CaseResult]


@dataclass
class ChainTask:
    """One chain to solve, as sent to a worker."""

    cases: tuple[Case, ...]
    solve_case: SolveCase
    out_dir: str
    payload_io: PayloadIO | None = DATA_PAYLOAD
    crashed: dict[str, int] = field(default_factory=dict)  # case id -> crashes so far
    parent_pid: int | None = None  # local process worker: stop when this process is gone


_NOT_LOADED = object()


def error_status(exc: BaseException) -> str:
    """The status of a case whose solve raised ``exc``: ``"error: <type>: <message>"``."""
    message = str(exc).strip().replace("\n", " ")
    return f"error: {type(exc).__name__}: {message}" if message else f"error: {type(exc).__name__}"


def crash_status(crashes: int) -> str:
    """The status of a case whose worker died ``crashes`` times while solving it."""
    times = "once" if crashes == 1 else f"{crashes} times"
    return f"error: WorkerCrash: the worker process died while solving this case ({times})"


def _attempt(solve_case: SolveCase, case: Case, warm_start: Any) -> tuple[dict[str, Any], Any]:
    """One solve: the record (with ``status``) and the payload; exceptions become statuses."""
    t0 = time.perf_counter()
    try:
        result = solve_case(case, warm_start)
    except Exception as exc:  # noqa: BLE001 - any failure of a case is recorded
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return {
            "status": error_status(exc),
            "traceback": "".join(tb[-6:]),
            "solve_time_s": time.perf_counter() - t0,
        }, None
    elapsed = time.perf_counter() - t0
    if isinstance(result, CaseResult):
        record, payload = dict(result.record), result.payload
    elif isinstance(result, Mapping):
        record, payload = dict(result), None
    else:
        return {
            "status": f"error: TypeError: solve_case returned {type(result).__name__}, "
            "expected CaseResult",
            "solve_time_s": elapsed,
        }, None
    if not isinstance(record.get("status"), str):
        record["status"] = (
            f"error: TypeError: the record has no status string (got {record.get('status')!r})"
        )
        payload = None
    record.setdefault("solve_time_s", elapsed)
    return record, payload


def _load_payload(task: ChainTask, case: Case) -> Any:
    if task.payload_io is None:
        return None
    path = payload_path(task.out_dir, case, task.payload_io)
    if not path.exists():
        return None
    try:
        return task.payload_io.load(path)
    except Exception:  # noqa: BLE001 - an unreadable payload means: start from the default guess
        return None


def _solve_with_retry(
    task: ChainTask, case: Case, warm: Any, warm_from: str | None
) -> tuple[dict[str, Any], Any, dict[str, Any]]:
    """Solve a case warm (when given), then cold if that fails: (record, payload, bookkeeping)."""
    attempts: list[dict[str, Any]] = []
    crashes = task.crashed.get(case.id, 0)
    if crashes and warm is not None:
        # This case killed its worker before: do not repeat the warm start that crashed.
        attempts.append({"warm_start_from": warm_from, "status": crash_status(crashes)})
        record, payload = _attempt(task.solve_case, case, None)
        attempts.append({"warm_start_from": None, "status": record["status"]})
        cold_retry, warm_from = True, None
    else:
        record, payload = _attempt(task.solve_case, case, warm)
        attempts.append({"warm_start_from": warm_from, "status": record["status"]})
        cold_retry = False
        resumable = bool(record.get("resumable"))  # unfinished, its progress kept on disk
        if warm is not None and not is_converged(record["status"]) and not resumable:
            record, payload = _attempt(task.solve_case, case, None)
            attempts.append({"warm_start_from": None, "status": record["status"]})
            cold_retry, warm_from = True, None
    book = {"warm_start_from": warm_from, "cold_retry": cold_retry, "attempts": attempts}
    return record, payload, book


def _write_case(task: ChainTask, case: Case, record: dict[str, Any], payload: Any) -> dict:
    """Save the payload (when any) and create the case file; returns the record on disk."""
    if payload is not None and task.payload_io is not None:
        ppath = payload_path(task.out_dir, case, task.payload_io)
        try:
            save_payload(payload, ppath, task.payload_io)
            record["payload_file"] = ppath.name
        except Exception as exc:  # noqa: BLE001 - the record matters more than the payload
            record["payload_error"] = error_status(exc)
    path = case_path(task.out_dir, case)
    if not write_record(path, record):  # written meanwhile by another worker: keep that one
        record = read_record(path)
    return record


def run_chain(
    task: ChainTask, notify: Callable[[str, str], None] | None = None
) -> list[tuple[str, str]]:
    """Solve the unfinished cases of one chain in order; returns ``[(case id, status), ...]``.

    Finished cases (a record exists) are skipped.  The warm start is the payload of the last
    converged case before this one in the chain (loaded from disk when that case finished in
    an earlier run): a failed case in the middle of a chain does not send the cases after it
    back to the default guess.  ``notify(case_id, status)`` is called after each case is
    written.
    """
    (Path(task.out_dir) / CASES_DIR).mkdir(parents=True, exist_ok=True)
    done: list[tuple[str, str]] = []
    prev_case: Case | None = None  # the last converged case so far
    prev_payload: Any = _NOT_LOADED
    for case in task.cases:
        path = case_path(task.out_dir, case)
        if path.exists():
            if is_converged(read_record(path).get("status")):
                prev_case, prev_payload = case, _NOT_LOADED
            continue
        if parent_gone(task.parent_pid):
            os._exit(3)
        warm, warm_from = None, None
        if prev_case is not None:
            if prev_payload is _NOT_LOADED:
                prev_payload = _load_payload(task, prev_case)
            if prev_payload is not None:
                warm, warm_from = prev_payload, prev_case.id
        t0 = time.perf_counter()
        marker = mark_running(task.out_dir, case)
        try:
            record, payload, book = _solve_with_retry(task, case, warm, warm_from)
            record.update(case.to_dict())
            record.update(case_id=case.id, **book)
            record.update(wall_time_s=time.perf_counter() - t0, finished_at=time.time())
            record["payload_file"] = None
            if parent_gone(task.parent_pid):
                os._exit(3)
            record = _write_case(task, case, record, payload)
        finally:
            clear_running(marker)
        if is_converged(record["status"]):
            prev_case, prev_payload = case, payload
        done.append((case.id, record["status"]))
        if notify is not None:
            notify(case.id, record["status"])
    return done


def run_chain_blob(blob: bytes) -> list[tuple[str, str]]:
    """:func:`run_chain` of a pickled :class:`ChainTask` (what a local worker receives)."""
    return run_chain(pickle.loads(blob))
