"""The polish of one case: solve its untried starts and keep the best verified result.

Runs in a worker process of the multi-start pass (or in its own process); writes only the
record of its case (see :mod:`biped_opt.study.multistart` for the record and folder layout).
"""

from __future__ import annotations

import os
import shutil
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from biped_opt.study.case_files import case_path
from biped_opt.study.chain import CaseResult, error_status
from biped_opt.study.files import fsync_dir, read_record
from biped_opt.study.gait_case import RESULTS_DIR, ColdStart
from biped_opt.study.grid import Case
from biped_opt.study.starts import (
    CHAIN,
    COLD,
    MAX_INTERRUPTIONS,
    PRIMAL,
    SAME_AS_COLD,
    STARTED,
    STARTS_DIR,
    PrimalStart,
    Start,
    best_dir,
    best_tag,
    chain_cot,
    clean_record,
    finite,
    init_record,
    is_verified,
    slug,
    total_wall,
    write_case_record,
)

__all__ = ["CaseOutcome", "CaseTask", "LoadResult", "SolveCase", "polish_case"]

# Keys of the chain's record kept when a start's record replaces its solver fields.
_CASE_KEYS = ("gait", "actuation", "speed", "clearance", "robot", "case_id", "payload_file")
_BOOK_KEYS = ("starts", "best_start", "chain_record", "promoted", "multistart_origin")

SolveCase = Callable[[Case, Any], CaseResult]
LoadResult = Callable[[Path], Any]


@dataclass
class CaseTask:
    """The polish of one case in one round, as sent to a worker.

    Attributes:
        case: the case.
        starts: its candidate starts (:func:`candidate_starts`).
        solve_case: ``solve_case(case, warm_start) -> CaseResult`` (the sweep's solve function).
        out_dir: the study folder.
        load_result: reads a result folder (a warm start) written by the payload's ``save``.
        round: the round number (1-based).
        min_gain: relative CoT gain a start needs to replace a verified best [-].
        parent_pid: worker processes stop when this process is gone (None: no check).
    """

    case: Case
    starts: list[tuple[str, Start]]
    solve_case: SolveCase
    out_dir: str
    load_result: LoadResult
    round: int = 1
    min_gain: float = 1e-4
    parent_pid: int | None = None


@dataclass
class CaseOutcome:
    """What :func:`polish_case` did: starts solved and whether the best changed."""

    case_id: str
    solved: int = 0
    improved: bool = False


def _solve(task: CaseTask, warm: Any) -> tuple[dict[str, Any], Any]:
    t0 = time.perf_counter()
    try:
        result = task.solve_case(task.case, warm)
    except Exception as exc:  # noqa: BLE001 - a failed start is recorded, not raised
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return {"status": error_status(exc), "traceback": "".join(tb[-6:])}, None
    finally:
        elapsed = time.perf_counter() - t0
    if isinstance(result, CaseResult):
        record, payload = dict(result.record), result.payload
    else:
        record, payload = {"status": f"error: TypeError: solve_case returned {result!r}"}, None
    if not isinstance(record.get("status"), str):
        record["status"] = f"error: TypeError: the record has no status string ({record!r})"
    record.setdefault("solve_time_s", elapsed)
    record["start_wall_time_s"] = elapsed
    return clean_record(record), payload


def _source(task: CaseTask, neighbour: Case | None) -> tuple[str | None, Path | None]:
    """(key, warm-start folder) of a start; key None: the neighbour has no verified result
    (yet), so the start waits for a later round."""
    if neighbour is None:
        return COLD, None
    if isinstance(neighbour, ColdStart):
        return neighbour.label, None
    if isinstance(neighbour, PrimalStart):
        key, folder = _source(task, neighbour.case)
        return (None, None) if key is None else (f"{key} {PRIMAL}", folder)
    path = case_path(task.out_dir, neighbour)
    if not path.exists():
        return None, None
    record = init_record(read_record(path))
    if not is_verified(record):
        return None, None
    key = f"{neighbour.id}:{best_tag(record)}"
    return key, best_dir(task.out_dir, neighbour, record)


def _find(starts: list[dict[str, Any]], key: str) -> int | None:
    for i, entry in enumerate(starts):
        if entry.get("key") == key:
            return i
    return None


def _begin(task: CaseTask, record: dict[str, Any], origin: str, neighbour, key: str) -> int | None:
    """Write the ``started`` entry of a start; None when the start is done (or given up)."""
    starts = record["starts"]
    i = _find(starts, key)
    if i is not None and starts[i].get("status") != STARTED:
        return None
    entry = {"key": key, "origin": origin, "source": neighbour.id if neighbour else None}
    entry.update(status=STARTED, round=task.round, interruptions=0)
    if i is None:
        starts.append(entry)
        i = len(starts) - 1
    else:
        entry["interruptions"] = int(starts[i].get("interruptions", 0)) + 1
        starts[i] = entry
        if entry["interruptions"] >= MAX_INTERRUPTIONS:
            entry.update(
                status=f"error: interrupted {entry['interruptions']} times (the run stopped or "
                "its worker died while solving this start)",
                cot=None,
                verified=False,
                improved_by=None,
            )
            write_case_record(Path(task.out_dir), task.case, record)
            return None
    write_case_record(Path(task.out_dir), task.case, record)
    return i


def _wins(record: Mapping[str, Any], new: Mapping[str, Any], min_gain: float) -> bool:
    if not is_verified(new):
        return False
    if not is_verified(record):
        return True
    return float(new["cot"]) < float(record["cot"]) * (1.0 - min_gain)


def _save_start(out: Path, case: Case, slug: str, payload: Any) -> str:
    """Save a winning start's payload to ``results/<id>/starts/<slug>/``; its relative path."""
    folder = out / RESULTS_DIR / case.id / STARTS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    final = folder / slug
    tmp = folder / f".{slug}.tmp-{os.getpid()}-{os.urandom(4).hex()}"
    try:
        payload.save(tmp)
        for f in tmp.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        if final.exists():  # left by an interrupted earlier attempt of the same start
            shutil.rmtree(final)
        os.rename(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    fsync_dir(folder)
    return str(final.relative_to(out))


def _adopt(record: dict[str, Any], new: Mapping[str, Any], i: int, neighbour) -> dict[str, Any]:
    """The case record with the solver fields of start ``i`` (bookkeeping kept)."""
    chain = record.get("chain_record") or {k: v for k, v in record.items() if k not in _BOOK_KEYS}
    out = {k: chain[k] for k in _CASE_KEYS if k in chain}
    out.update((k, v) for k, v in new.items() if k != "start_wall_time_s")
    out.update(
        warm_start_from=neighbour.id if isinstance(neighbour, (Case, PrimalStart)) else None,
        cold_retry=False,
        multistart_origin=record["starts"][i]["origin"],
        chain_record=chain,
        starts=record["starts"],
        best_start=i,
        promoted=False,
    )
    for key in ("finished_at", "attempts"):
        if key in chain:
            out.setdefault(key, chain[key])
    out["wall_time_s"] = total_wall(out)
    return out


def _repeats_cold(task: CaseTask, start: ColdStart) -> bool:
    """Whether the solve function says ``start`` is the case's default cold start (its
    ``same_start(case, start)``, when it has one; a check that fails counts as no)."""
    same = getattr(task.solve_case, "same_start", None)
    if same is None:
        return False
    try:
        return bool(same(task.case, start))
    except Exception:  # noqa: BLE001 - cannot tell: the start is solved
        return False


def _record_repeat(task: CaseTask, record: dict[str, Any], origin: str, key: str) -> None:
    entry = {"key": key, "origin": origin, "source": None, "status": SAME_AS_COLD}
    entry.update(cot=None, verified=False, improved_by=None, round=task.round)
    record["starts"].append(entry)
    write_case_record(Path(task.out_dir), task.case, record)


def _run_start(task: CaseTask, record: dict[str, Any], origin: str, neighbour) -> tuple[dict, bool]:
    """Solve one start of the case if not tried yet; returns (record, solved)."""
    if isinstance(neighbour, ColdStart):
        key = f"{origin}|{neighbour.label}"  # the key the start is recorded under
        if _find(record["starts"], key) is None and _repeats_cold(task, neighbour):
            _record_repeat(task, record, origin, key)
            return record, False
    key, folder = _source(task, neighbour)
    if key is None:
        return record, False
    chain = record["starts"][0]
    if key == (f"{chain['source']}:{CHAIN}" if chain.get("source") else COLD):
        # The chain's own start (the same solve, deterministic): the chain entry stands for it.
        if chain.get("covers") != origin:
            chain["covers"] = origin
            write_case_record(Path(task.out_dir), task.case, record)
        return record, False
    key = f"{origin}|{key}"
    i = _begin(task, record, origin, neighbour, key)
    if i is None:
        return record, False
    entry = record["starts"][i]
    warm = neighbour if isinstance(neighbour, ColdStart) else None  # solve_case reads it
    try:
        if folder is not None:
            warm = task.load_result(folder)
            if isinstance(neighbour, PrimalStart):
                warm = warm.primal_only()  # the payload's result without its duals
    except Exception as exc:  # noqa: BLE001 - an unreadable neighbour: record why, go on
        new, payload = {"status": f"error: warm start unreadable: {error_status(exc)}"}, None
    else:
        new, payload = _solve(task, warm)
    chain_value = chain_cot(record)
    cot = finite(new.get("cot"))
    entry.update(
        status=new["status"],
        cot=cot,
        verified=is_verified(new),
        improved_by=(chain_value - cot) / chain_value if chain_value and cot is not None else None,
        resim_drift_local=finite(new.get("resim_drift_local")),
        solve_time_s=finite(new.get("solve_time_s")),
        start_wall_time_s=finite(new.get("start_wall_time_s")),
    )
    if not entry.get("interruptions"):
        entry.pop("interruptions", None)
    if payload is not None and _wins(record, new, task.min_gain):
        entry["result_dir"] = _save_start(Path(task.out_dir), task.case, slug(i, origin), payload)
        record = _adopt(record, new, i, neighbour)
    else:
        record["wall_time_s"] = total_wall(record)
    write_case_record(Path(task.out_dir), task.case, record)
    return record, True


def polish_case(task: CaseTask) -> CaseOutcome:
    """Solve the untried starts of one case, keeping the best verified result in its record.

    The record (``cases/<case id>.json``) must exist (the sweep wrote it).  Each start is
    written before and after its solve (see the module docstring); a start whose neighbour has
    no verified result is left for a later round.  Returns how many starts were solved and
    whether the case's best changed.
    """
    out = Path(task.out_dir)
    record = init_record(read_record(case_path(out, task.case)))
    before = int(record.get("best_start") or 0)
    outcome = CaseOutcome(task.case.id)
    for origin, neighbour in task.starts:
        if task.parent_pid is not None and os.getppid() != task.parent_pid:
            os._exit(3)
        record, solved = _run_start(task, record, origin, neighbour)
        outcome.solved += int(solved)
    outcome.improved = int(record.get("best_start") or 0) != before
    return outcome
