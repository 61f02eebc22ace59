"""Multi-start polishing of a finished study: each case keeps its best verified optimum.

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
status is converged (:func:`~biped_opt.study.table.is_converged`), its local re-simulation drift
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
    ``spawn`` start method and cloudpickled tasks), or in this process with ``workers=1``.  The
    sweep's chain scheduler is not reused: it is built around chains and their crash
    bookkeeping, while here the unit is one case.  Each worker writes only its own case's
    record; results are copied into ``results/<case id>/`` by this process between rounds.
    Dask is not supported here.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import pickle
import shutil
import statistics
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.study.grid import Case
from biped_opt.study.runner import DRIFT_LIMIT
from biped_opt.study.sweep import CaseResult, _folder_lock, _watch_parent, case_path
from biped_opt.study.table import Table, atomic_write_bytes, fsync_dir, is_converged, read_record

__all__ = [
    "DRIFT_LIMIT",
    "MAX_INTERRUPTIONS",
    "candidate_starts",
    "chain_table",
    "is_verified",
    "multistart_summary",
    "polish_case",
    "run_multistart",
]

#: A start interrupted this many times is recorded as an error instead of being solved again.
MAX_INTERRUPTIONS = 2
RESULTS_DIR = "results"
STARTS_DIR = "starts"
CHAIN = "chain"
COLD = "cold"
STARTED = "started"

# Keys of the chain's record kept when a start's record replaces its solver fields.
_CASE_KEYS = ("gait", "actuation", "speed", "clearance", "robot", "case_id", "payload_file")
_BOOK_KEYS = ("starts", "best_start", "chain_record", "promoted", "multistart_origin")

SolveCase = Callable[[Case, Any], CaseResult]
LoadResult = Callable[[Path], Any]


def _finite(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(x) else None


def is_verified(record: Mapping[str, Any]) -> bool:
    """Whether a record is a verified optimum: converged status, finite CoT, local drift known
    and <= :data:`DRIFT_LIMIT`, and ``loops_closed`` not False (absent: no loop check)."""
    drift = _finite(record.get("resim_drift_local"))
    return (
        is_converged(record.get("status"))
        and _finite(record.get("cot")) is not None
        and drift is not None
        and drift <= DRIFT_LIMIT
        and record.get("loops_closed") is not False
    )


def candidate_starts(case: Case, cases: Iterable[Case]) -> list[tuple[str, Case | None]]:
    """The starts of a case: ``[(origin, neighbour case or None), ...]``.

    Cold first, then the previous and next speed [m/s] of the same (robot, gait, actuation,
    clearance), then the next looser and next stricter clearance f_h [m] of the same (robot,
    gait, actuation, speed), each when present in ``cases``.
    """
    pool = list(cases)
    same = [
        c for c in pool if (c.robot, c.gait, c.actuation) == (case.robot, case.gait, case.actuation)
    ]
    starts: list[tuple[str, Case | None]] = [(COLD, None)]
    by_speed = sorted((c for c in same if c.clearance == case.clearance), key=lambda c: c.speed)
    by_clear = sorted((c for c in same if c.speed == case.speed), key=lambda c: c.clearance)
    for label, line, value in (
        ("speed", by_speed, lambda c: c.speed),
        ("clearance", by_clear, lambda c: c.clearance),
    ):
        ids = [c.id for c in line]
        if case.id not in ids:
            continue
        i = ids.index(case.id)
        for j in (i - 1, i + 1):
            if 0 <= j < len(line):
                starts.append((f"{label} {value(line[j]):g}", line[j]))
    return starts


# ----------------------------------------------------------------------------------------------
# Record bookkeeping


def _chain_entry(record: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "key": CHAIN,
        "origin": CHAIN,
        "source": record.get("warm_start_from"),
        "status": record.get("status"),
        "cot": _finite(record.get("cot")),
        "verified": is_verified(record),
        "improved_by": 0.0 if is_verified(record) else None,
        "resim_drift_local": _finite(record.get("resim_drift_local")),
        "solve_time_s": _finite(record.get("solve_time_s")),
        "start_wall_time_s": _finite(record.get("wall_time_s")),
        "round": 0,
    }


def _total_wall(record: Mapping[str, Any]) -> float:
    """The chain's case wall time plus every start's [s]."""
    return sum(_finite(s.get("start_wall_time_s")) or 0.0 for s in record.get("starts") or [])


def _init_record(record: dict[str, Any]) -> dict[str, Any]:
    """Add the chain's start entry and ``best_start`` to a sweep record (idempotent)."""
    if not isinstance(record.get("starts"), list):
        record["starts"] = [_chain_entry(record)]
        record["best_start"] = 0
        record["promoted"] = True
    return record


def _best_tag(record: Mapping[str, Any]) -> str:
    best = int(record.get("best_start") or 0)
    return CHAIN if best == 0 else f"start {best}"


def _chain_cot(record: Mapping[str, Any]) -> float | None:
    starts = record.get("starts") or []
    first = starts[0] if starts else _chain_entry(record)
    return first["cot"] if first.get("verified") else None


def _write(out: Path, case: Case, record: Mapping[str, Any]) -> None:
    data = json.dumps(record, indent=1, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(case_path(out, case), data.encode("utf-8"))


def _clean(value: Any) -> Any:
    """JSON-able form of a solver record (numpy -> Python, non-finite floats -> None)."""
    return json.loads(json.dumps(value, default=_default), parse_constant=lambda _: None)


def _default(obj: Any) -> Any:
    tolist = getattr(obj, "tolist", None)
    return tolist() if callable(tolist) else str(obj)


def _slug(index: int, origin: str) -> str:
    return f"{index:02d}-" + origin.replace(" ", "-")


def best_dir(out: str | os.PathLike, case: Case | str, record: Mapping[str, Any]) -> Path:
    """The folder of a case's current best result: its ``starts/`` folder, or the chain's
    ``results/<case id>/`` while the chain's result is the best."""
    case_id = case if isinstance(case, str) else case.id
    best = int(record.get("best_start") or 0)
    starts = record.get("starts") or []
    if best and best < len(starts) and starts[best].get("result_dir"):
        return Path(out) / starts[best]["result_dir"]
    chain_copy = Path(out) / RESULTS_DIR / case_id / STARTS_DIR / CHAIN
    # The copy is named only once complete; before it exists, results/<id>/ is the chain's.
    return chain_copy if chain_copy.is_dir() else Path(out) / RESULTS_DIR / case_id


# ----------------------------------------------------------------------------------------------
# One case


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
    starts: list[tuple[str, Case | None]]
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


def _error_status(exc: BaseException) -> str:
    message = str(exc).strip().replace("\n", " ")
    return f"error: {type(exc).__name__}: {message}" if message else f"error: {type(exc).__name__}"


def _solve(task: CaseTask, warm: Any) -> tuple[dict[str, Any], Any]:
    t0 = time.perf_counter()
    try:
        result = task.solve_case(task.case, warm)
    except Exception as exc:  # noqa: BLE001 - a failed start is recorded, not raised
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return {"status": _error_status(exc), "traceback": "".join(tb[-6:])}, None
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
    return _clean(record), payload


def _source(task: CaseTask, neighbour: Case | None) -> tuple[str | None, Path | None]:
    """(key, warm-start folder) of a start; key None: the neighbour has no verified result
    (yet), so the start waits for a later round."""
    if neighbour is None:
        return COLD, None
    path = case_path(task.out_dir, neighbour)
    if not path.exists():
        return None, None
    record = _init_record(read_record(path))
    if not is_verified(record):
        return None, None
    key = f"{neighbour.id}:{_best_tag(record)}"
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
            _write(Path(task.out_dir), task.case, record)
            return None
    _write(Path(task.out_dir), task.case, record)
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
        warm_start_from=neighbour.id if neighbour is not None else None,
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
    out["wall_time_s"] = _total_wall(out)
    return out


def _run_start(task: CaseTask, record: dict[str, Any], origin: str, neighbour) -> tuple[dict, bool]:
    """Solve one start of the case if not tried yet; returns (record, solved)."""
    key, folder = _source(task, neighbour)
    if key is None:
        return record, False
    chain = record["starts"][0]
    if key == (f"{chain['source']}:{CHAIN}" if chain.get("source") else COLD):
        # The chain's own start (the same solve, deterministic): the chain entry stands for it.
        if chain.get("covers") != origin:
            chain["covers"] = origin
            _write(Path(task.out_dir), task.case, record)
        return record, False
    key = f"{origin}|{key}"
    i = _begin(task, record, origin, neighbour, key)
    if i is None:
        return record, False
    entry = record["starts"][i]
    warm = None
    try:
        if folder is not None:
            warm = task.load_result(folder)
    except Exception as exc:  # noqa: BLE001 - an unreadable neighbour: record why, go on
        new, payload = {"status": f"error: warm start unreadable: {_error_status(exc)}"}, None
    else:
        new, payload = _solve(task, warm)
    chain_cot = _chain_cot(record)
    cot = _finite(new.get("cot"))
    entry.update(
        status=new["status"],
        cot=cot,
        verified=is_verified(new),
        improved_by=(chain_cot - cot) / chain_cot if chain_cot and cot is not None else None,
        resim_drift_local=_finite(new.get("resim_drift_local")),
        solve_time_s=_finite(new.get("solve_time_s")),
        start_wall_time_s=_finite(new.get("start_wall_time_s")),
    )
    if not entry.get("interruptions"):
        entry.pop("interruptions", None)
    if payload is not None and _wins(record, new, task.min_gain):
        entry["result_dir"] = _save_start(Path(task.out_dir), task.case, _slug(i, origin), payload)
        record = _adopt(record, new, i, neighbour)
    else:
        record["wall_time_s"] = _total_wall(record)
    _write(Path(task.out_dir), task.case, record)
    return record, True


def polish_case(task: CaseTask) -> CaseOutcome:
    """Solve the untried starts of one case, keeping the best verified result in its record.

    The record (``cases/<case id>.json``) must exist (the sweep wrote it).  Each start is
    written before and after its solve (see the module docstring); a start whose neighbour has
    no verified result is left for a later round.  Returns how many starts were solved and
    whether the case's best changed.
    """
    out = Path(task.out_dir)
    record = _init_record(read_record(case_path(out, task.case)))
    before = int(record.get("best_start") or 0)
    outcome = CaseOutcome(task.case.id)
    for origin, neighbour in task.starts:
        if task.parent_pid is not None and os.getppid() != task.parent_pid:
            os._exit(3)
        record, solved = _run_start(task, record, origin, neighbour)
        outcome.solved += int(solved)
    outcome.improved = int(record.get("best_start") or 0) != before
    return outcome


# ----------------------------------------------------------------------------------------------
# Promotion: the best result into results/<case id>/


def _copy_folder_atomically(src: Path, dst: Path) -> None:
    """Copy the files of ``src`` to a new folder ``dst`` (named only once complete)."""
    tmp = dst.parent / f".{dst.name}.tmp-{os.getpid()}-{os.urandom(4).hex()}"
    try:
        tmp.mkdir(parents=True)
        for f in src.iterdir():
            if f.is_file():
                atomic_write_bytes(tmp / f.name, f.read_bytes())
        os.rename(tmp, dst)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    fsync_dir(dst.parent)


def promote(out_dir: str | os.PathLike, case: Case) -> bool:
    """Copy a case's best result into ``results/<case id>/`` if not done yet; True if copied.

    Before the first copy, the chain's result is kept as ``results/<case id>/starts/chain/``.
    Each file is replaced atomically, the JSON files last; then the record says ``promoted``.
    """
    out = Path(out_dir)
    path = case_path(out, case)
    record = read_record(path)
    if record.get("promoted", True) or not int(record.get("best_start") or 0):
        return False
    main = out / RESULTS_DIR / case.id
    chain_copy = main / STARTS_DIR / CHAIN
    if not chain_copy.is_dir() and main.is_dir():
        _copy_folder_atomically(main, chain_copy)
        record["starts"][0]["result_dir"] = str(chain_copy.relative_to(out))
    src = best_dir(out, case, record)
    files = sorted(
        (f for f in src.iterdir() if f.is_file()), key=lambda f: (f.suffix == ".json", f.name)
    )
    for f in files:
        atomic_write_bytes(main / f.name, f.read_bytes())
    record["promoted"] = True
    _write(out, case, record)
    return True


# ----------------------------------------------------------------------------------------------
# The pass


def _worker_init(parent_pid: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _run_blob(blob: bytes) -> CaseOutcome:
    return polish_case(pickle.loads(blob))


def _dumps(obj: Any) -> bytes:
    try:
        import cloudpickle
    except ImportError:  # pragma: no cover - dask[distributed] brings it
        return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return cloudpickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


def _round(
    tasks: list[CaseTask], pool: ProcessPoolExecutor | None
) -> list[CaseOutcome | BaseException]:
    if pool is None:
        return [polish_case(t) for t in tasks]
    futures = [pool.submit(_run_blob, _dumps(t)) for t in tasks]
    results: list[CaseOutcome | BaseException] = []
    for future in futures:
        try:
            results.append(future.result())
        except Exception as exc:  # noqa: BLE001 - reported after the round
            results.append(exc)
    return results


def _default_load(folder: Path) -> Any:
    from biped_opt.results import GaitResult

    return GaitResult.load(folder)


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
    progress: bool = False,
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
        workers: local worker processes (None: CPU count); 1 solves in this process.
        load_result: reads a saved result folder as a warm start (default
            :meth:`GaitResult.load <biped_opt.results.GaitResult.load>`).
        min_gain: relative CoT gain [-] a start needs to replace a verified best.
        progress: print one line per round.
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
    load = load_result or _default_load
    n = workers or os.cpu_count() or 1
    starts = {c.id: candidate_starts(c, cases) for c in cases}
    summary = {"rounds_run": 0, "starts_solved": 0, "improved_cases": []}
    with _folder_lock(out):
        for case in cases:  # complete replacements that an interrupted run left half done
            promote(out, case)
        pool = None
        if n > 1 and len(cases) > 1:
            ctx = multiprocessing.get_context(mp_context)
            pool = ProcessPoolExecutor(
                max_workers=min(n, len(cases)),
                mp_context=ctx,
                initializer=_worker_init,
                initargs=(os.getpid(),),
            )
        clean = False
        try:
            for r in range(1, rounds + 1):
                tasks = [
                    CaseTask(
                        c,
                        starts[c.id],
                        solve_case,
                        str(out),
                        load,
                        r,
                        min_gain,
                        os.getpid() if pool is not None else None,
                    )
                    for c in cases
                ]
                outcomes = _round(tasks, pool)
                for case in cases:
                    promote(out, case)
                errors = [
                    (t.case.id, o)
                    for t, o in zip(tasks, outcomes, strict=True)
                    if isinstance(o, BaseException)
                ]
                if errors:
                    raise SolverError(
                        f"{len(errors)} case(s) could not be polished (their finished starts are "
                        f"kept; run again to resume): "
                        + "; ".join(f"{cid}: {_error_status(e)}" for cid, e in errors)
                    ) from errors[0][1]
                done = [o for o in outcomes if isinstance(o, CaseOutcome)]
                summary["rounds_run"] = r
                summary["starts_solved"] += sum(o.solved for o in done)
                improved = [o.case_id for o in done if o.improved]
                summary["improved_cases"] += [
                    c for c in improved if c not in summary["improved_cases"]
                ]
                if progress:
                    print(
                        f"multi-start round {r}: {sum(o.solved for o in done)} starts solved, "
                        f"{len(improved)} case(s) improved",
                        flush=True,
                    )
                if not improved:
                    break
            clean = True
        finally:
            if pool is not None:  # on an interruption, do not wait for the running starts
                pool.shutdown(wait=clean, cancel_futures=True)
        Table.from_case_files(out, cases).to_csv(out / "summary.csv")
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary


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
    chain's), ``improved_cases`` (verified chain result replaced by a cheaper one),
    ``rescued_cases`` (chain result not verified, replaced by a verified one),
    ``gains`` (``{case id: relative CoT gain [-]}`` of the improved cases), ``max_gain``,
    ``median_gain`` [-] or None, and ``violations_before``: the relaxation violations
    (:func:`~biped_opt.study.analysis.relaxation_violations`) of :func:`chain_table`.
    """
    from biped_opt.study.analysis import relaxation_violations

    gains: dict[str, float] = {}
    rescued: list[str] = []
    polished = 0
    solved = 0
    for cid, rec in sorted(records.items()):
        starts = rec.get("starts")
        if not isinstance(starts, list):
            continue
        polished += 1
        solved += len(starts) - 1
        if not int(rec.get("best_start") or 0):
            continue
        chain_cot, cot = _chain_cot(rec), _finite(rec.get("cot"))
        if chain_cot and cot is not None:
            gains[cid] = (chain_cot - cot) / chain_cot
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
