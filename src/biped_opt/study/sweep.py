"""The sweep engine: solve many cases by continuation, in parallel, resumably.

:func:`run_sweep` takes the cases of a study and a per-case solve function
``solve_case(case, warm_start) -> CaseResult``; it knows nothing about gaits.

Continuation
    Cases with the same (robot, gait, actuation, clearance) form a chain ordered by speed
    (:func:`biped_opt.study.grid.chains`).  Each case is warm-started from the payload of the
    last converged case before it in its chain (status in
    :data:`~biped_opt.study.table.CONVERGED_STATUSES`; failed cases in between are skipped), or
    from the default guess (``warm_start=None``) when there is none.  A warm-started solve that
    fails (exception or non-converged status) is retried once from the default guess.

Parallelism
    Chains run in parallel, one chain per task: in local worker processes
    (``concurrent.futures.ProcessPoolExecutor``; ``workers=1`` runs in this process), or on a
    Dask cluster (``scheduler`` = address or ``dask.distributed.Client``), through the same chain
    function :func:`run_chain`.  Workers write the case files themselves, so a Dask cluster must
    share ``out_dir`` (a shared file system) with the client.

Nothing lost
    Each finished case is written at once, atomically, as ``out_dir/cases/<case id>.json`` (and
    its payload as ``<case id>.payload<suffix>`` when one is given and serialises).  A case file
    is created only if absent (hard link of a fsynced temp file), never rewritten.  A sweep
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

import contextlib
import json
import math
import multiprocessing
import os
import pickle
import threading
import time
import traceback
from collections import Counter, deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.study.grid import Case, chains
from biped_opt.study.table import Table, fsync_dir, is_converged, read_record

__all__ = [
    "CaseResult",
    "PayloadIO",
    "DATA_PAYLOAD",
    "PICKLE_PAYLOAD",
    "run_sweep",
    "run_chain",
    "case_path",
    "payload_path",
    "finished_cases",
]

CASES_DIR = "cases"
LOCK_FILE = ".sweep.lock"
_TMP_MARK = ".tmp-"


@dataclass
class CaseResult:
    """What a solve function returns for one case.

    Attributes:
        record: JSON-able mapping; must hold ``status`` (a solver status string; ``"optimal"`` and
            ``"acceptable"`` count as converged).  Usual fields: ``cot`` [-], ``stiffness``
            [N m/rad] (list, with ``joint_names``, or mapping; ``None`` when rigid), ``kzz`` =
            ``{"mean", "min", "max"}`` [N/m], ``iterations``, ``solve_time_s`` [s]; anything else
            is kept in the case file.  numpy scalars/arrays are converted; non-finite floats
            become ``null``.
        payload: optional warm start for the next case of the chain (e.g. the solution object);
            it stays in the worker process, and is saved with the ``PayloadIO`` of the sweep.
    """

    record: dict[str, Any]
    payload: Any = None


SolveCase = Callable[[Case, Any], CaseResult]


def _data_save(payload: Any, path: Path) -> None:
    """Write a numpy array, a JSON-able value or a mapping of both to an ``.npz`` file."""
    import numpy as np

    arrays: dict[str, Any] = {}
    if isinstance(payload, np.ndarray):
        arrays["array"] = payload
    elif isinstance(payload, Mapping):
        rest = {}
        for key, value in payload.items():
            if isinstance(value, np.ndarray):
                arrays[f"array:{key}"] = value
            else:
                rest[str(key)] = value
        arrays["mapping"] = np.array(json.dumps(_jsonable(rest), allow_nan=False))
    else:
        arrays["json"] = np.array(json.dumps(_jsonable(payload), allow_nan=False))
    with open(path, "wb") as fh:
        np.savez(fh, allow_pickle=False, **arrays)


def _data_load(path: Path) -> Any:
    """Inverse of :func:`_data_save`; never unpickles (``allow_pickle=False``)."""
    import numpy as np

    with np.load(path, allow_pickle=False) as data:
        files = {k: data[k] for k in data.files}
    if "array" in files:
        return files["array"]
    if "mapping" in files:
        out: dict[str, Any] = json.loads(str(files["mapping"]))
        out.update({k[len("array:") :]: v for k, v in files.items() if k.startswith("array:")})
        return out
    return json.loads(str(files["json"]))


def _pickle_save(payload: Any, path: Path) -> None:
    with open(path, "wb") as fh:
        pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)


def _pickle_load(path: Path) -> Any:
    with open(path, "rb") as fh:
        return pickle.load(fh)


@dataclass(frozen=True)
class PayloadIO:
    """How warm-start payloads are saved and loaded.

    ``save(payload, path)`` must write a file at exactly ``path`` (which ends with ``suffix``);
    ``load(path)`` returns the payload.  Both must be picklable (module-level functions).
    A payload file is read back when a folder is resumed, so ``load`` must be safe on files
    written by someone else: :data:`DATA_PAYLOAD` (the default) is.
    """

    save: Callable[[Any, Path], None]
    load: Callable[[Path], Any]
    suffix: str = ".npz"


#: Default: payloads (numpy arrays, JSON-able values, or mappings of both) as
#: ``<case id>.payload.npz``, read with ``allow_pickle=False``: loading runs no code.
DATA_PAYLOAD = PayloadIO(_data_save, _data_load, ".npz")

#: Opt-in: any picklable payload as ``<case id>.payload.pkl``.  UNSAFE for folders you did not
#: write yourself: unpickling a file runs whatever code it holds.
PICKLE_PAYLOAD = PayloadIO(_pickle_save, _pickle_load, ".pkl")


def case_path(out_dir: str | os.PathLike, case: Case) -> Path:
    """``out_dir/cases/<case id>.json``."""
    return Path(out_dir) / CASES_DIR / f"{case.id}.json"


def payload_path(out_dir: str | os.PathLike, case: Case, payload_io: PayloadIO) -> Path:
    """``out_dir/cases/<case id>.payload<suffix>``."""
    return Path(out_dir) / CASES_DIR / f"{case.id}.payload{payload_io.suffix}"


def finished_cases(out_dir: str | os.PathLike, cases: Iterable[Case]) -> list[Case]:
    """The cases that already have a record in ``out_dir``."""
    return [c for c in cases if case_path(out_dir, c).exists()]


def failed_cases(out_dir: str | os.PathLike, cases: Iterable[Case]) -> list[Case]:
    """The cases whose record in ``out_dir`` has a non-converged status."""
    return [
        c
        for c in cases
        if case_path(out_dir, c).exists()
        and not is_converged(read_record(case_path(out_dir, c)).get("status"))
    ]


# ----------------------------------------------------------------------------------------------
# Serialisation helpers


def _jsonable(obj: Any) -> Any:
    """Convert to plain JSON types: numpy -> Python, non-finite floats -> None, else str()."""
    if obj is None or isinstance(obj, (bool, str, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if callable(tolist):
        try:
            return _jsonable(tolist())
        except Exception:  # noqa: BLE001 - fall back to text below
            pass
    if isinstance(obj, (set, frozenset)):
        return [_jsonable(v) for v in sorted(obj, key=repr)]
    return str(obj)


def _tmp_name(folder: Path, name: str, suffix: str = "") -> Path:
    return folder / f".{name}{_TMP_MARK}{os.getpid()}-{os.urandom(4).hex()}{suffix}"


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _create_exclusive(tmp: Path, final: Path) -> bool:
    """Move a complete temp file to ``final`` only if ``final`` does not exist.

    Returns False (and discards ``tmp``) when ``final`` already exists.
    """
    try:
        try:
            os.link(tmp, final)
        except FileExistsError:
            return False
        except OSError:  # file system without hard links
            if final.exists():
                return False
            os.replace(tmp, final)
        return True
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        fsync_dir(final.parent)


def _write_record(path: Path, record: Mapping[str, Any]) -> bool:
    data = json.dumps(_jsonable(record), indent=1, sort_keys=True, allow_nan=False) + "\n"
    tmp = _tmp_name(path.parent, path.name)
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return _create_exclusive(tmp, path)


def _save_payload(payload: Any, path: Path, payload_io: PayloadIO) -> None:
    tmp = _tmp_name(path.parent, path.name, payload_io.suffix)
    try:
        payload_io.save(payload, tmp)
        _fsync_file(tmp)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    fsync_dir(path.parent)


# ----------------------------------------------------------------------------------------------
# The chain function (runs in a worker: a local process, a Dask worker, or this process)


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


def _parent_gone(task: ChainTask) -> bool:
    return task.parent_pid is not None and os.getppid() != task.parent_pid


def _error_status(exc: BaseException) -> str:
    message = str(exc).strip().replace("\n", " ")
    return f"error: {type(exc).__name__}: {message}" if message else f"error: {type(exc).__name__}"


def _attempt(solve_case: SolveCase, case: Case, warm_start: Any) -> tuple[dict[str, Any], Any]:
    """One solve: the record (with ``status``) and the payload; exceptions become statuses."""
    t0 = time.perf_counter()
    try:
        result = solve_case(case, warm_start)
    except Exception as exc:  # noqa: BLE001 - any failure of a case is recorded
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return {
            "status": _error_status(exc),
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
    folder = Path(task.out_dir) / CASES_DIR
    folder.mkdir(parents=True, exist_ok=True)
    done: list[tuple[str, str]] = []
    prev_case: Case | None = None  # the last converged case so far
    prev_payload: Any = _NOT_LOADED
    for case in task.cases:
        path = case_path(task.out_dir, case)
        if path.exists():
            if is_converged(read_record(path).get("status")):
                prev_case, prev_payload = case, _NOT_LOADED
            continue
        if _parent_gone(task):
            os._exit(3)
        warm, warm_from = None, None
        if prev_case is not None:
            if prev_payload is _NOT_LOADED:
                prev_payload = _load_payload(task, prev_case)
            if prev_payload is not None:
                warm, warm_from = prev_payload, prev_case.id
        t0 = time.perf_counter()
        attempts: list[dict[str, Any]] = []
        crashes = task.crashed.get(case.id, 0)
        if crashes and warm is not None:
            # This case killed its worker before: do not repeat the warm start that crashed.
            attempts.append({"warm_start_from": warm_from, "status": _crash_status(crashes)})
            record, payload = _attempt(task.solve_case, case, None)
            attempts.append({"warm_start_from": None, "status": record["status"]})
            cold_retry, warm_from = True, None
        else:
            record, payload = _attempt(task.solve_case, case, warm)
            attempts.append({"warm_start_from": warm_from, "status": record["status"]})
            cold_retry = False
            if warm is not None and not is_converged(record["status"]):
                record, payload = _attempt(task.solve_case, case, None)
                attempts.append({"warm_start_from": None, "status": record["status"]})
                cold_retry, warm_from = True, None
        record.update(case.to_dict())
        record.update(
            case_id=case.id,
            warm_start_from=warm_from,
            cold_retry=cold_retry,
            attempts=attempts,
            wall_time_s=time.perf_counter() - t0,
            finished_at=time.time(),
            payload_file=None,
        )
        if _parent_gone(task):
            os._exit(3)
        if payload is not None and task.payload_io is not None:
            ppath = payload_path(task.out_dir, case, task.payload_io)
            try:
                _save_payload(payload, ppath, task.payload_io)
                record["payload_file"] = ppath.name
            except Exception as exc:  # noqa: BLE001 - the record matters more than the payload
                record["payload_error"] = _error_status(exc)
        if not _write_record(path, record):  # written meanwhile by another worker: keep that one
            record = read_record(path)
        if is_converged(record["status"]):
            prev_case, prev_payload = case, payload
        done.append((case.id, record["status"]))
        if notify is not None:
            notify(case.id, record["status"])
    return done


def _run_chain_blob(blob: bytes) -> list[tuple[str, str]]:
    return run_chain(pickle.loads(blob))


def _crash_status(crashes: int) -> str:
    times = "once" if crashes == 1 else f"{crashes} times"
    return f"error: WorkerCrash: the worker process died while solving this case ({times})"


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(3)
        time.sleep(0.2)


def _worker_init(parent_pid: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _dumps(obj: Any) -> bytes:
    try:
        import cloudpickle  # dask's dependency: allows closures and lambdas as solve functions
    except ImportError:  # pragma: no cover - dask[distributed] brings it
        return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return cloudpickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


# ----------------------------------------------------------------------------------------------
# Progress and locking


class _Progress:
    """Counts finished cases from the case files (works for every backend)."""

    def __init__(self, out_dir: Path, cases: Sequence[Case], enabled: bool) -> None:
        self.folder = out_dir / CASES_DIR
        self.remaining = {f"{c.id}.json": c for c in cases}
        self.failed = 0
        self.done = 0
        self.bar = None
        self._scan(update=False)
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=len(cases), initial=self.done, unit="case", desc="sweep")
            self._postfix()

    def _count(self, status: object) -> None:
        self.done += 1
        if not is_converged(status):
            self.failed += 1

    def _postfix(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failed, remaining=len(self.remaining), refresh=False)

    def _scan(self, update: bool = True) -> None:
        try:
            names = {e.name for e in os.scandir(self.folder)}
        except FileNotFoundError:
            return
        new = [n for n in self.remaining if n in names]
        for name in new:
            del self.remaining[name]
            try:
                status = read_record(self.folder / name).get("status")
            except Exception:  # noqa: BLE001 - counted as failed; the table will say why
                status = None
            self._count(status)
        if update and new and self.bar is not None:
            self._postfix()
            self.bar.update(len(new))

    def mark(self, case_id: str, status: str) -> None:
        name = f"{case_id}.json"
        if name in self.remaining:
            del self.remaining[name]
            self._count(status)
            if self.bar is not None:
                self._postfix()
                self.bar.update(1)

    def scan(self) -> None:
        self._scan(update=True)

    def close(self) -> None:
        if self.bar is not None:
            self._postfix()
            self.bar.refresh()
            self.bar.close()


@contextlib.contextmanager
def _folder_lock(out_dir: Path):
    """Exclusive lock of ``out_dir`` for one sweep process (released by the kernel on death)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fh = open(out_dir / LOCK_FILE, "a+")  # noqa: SIM115 - held for the whole sweep
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise SolverError(
                f"another sweep (pid {holder}) is running on {out_dir}; wait for it to finish or "
                "use another output folder"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        fh.close()


def _remove_stale_temps(folder: Path) -> None:
    for entry in os.scandir(folder):
        if entry.name.startswith(".") and _TMP_MARK in entry.name:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(entry.path)


# ----------------------------------------------------------------------------------------------
# Backends


class _LocalSlot:
    """One worker process (a single-process executor), restarted when it dies."""

    def __init__(self, context: Any) -> None:
        self.context = context
        self.executor = self._new()

    def _new(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=1,
            mp_context=self.context,
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )

    def submit(self, task: ChainTask) -> Any:
        return self.executor.submit(_run_chain_blob, _dumps(task))

    def restart(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._new()

    def close(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


def _is_crash(exc: BaseException) -> bool:
    if isinstance(exc, BrokenProcessPool):
        return True
    try:
        from distributed import KilledWorker
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, KilledWorker)


def _dask_client(scheduler: Any) -> tuple[Any, bool]:
    """(client, owned): a Client for an address string, or the given Client."""
    if isinstance(scheduler, str):
        from distributed import Client

        try:
            return Client(scheduler, timeout="30s"), True
        except Exception as exc:  # noqa: BLE001
            raise SolverError(
                f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}; give the address "
                "printed by `dask scheduler` (e.g. tcp://host:8786)"
            ) from exc
    if callable(getattr(scheduler, "submit", None)):
        return scheduler, False
    raise ProblemDefinitionError(
        f"scheduler must be None (local processes), a Dask scheduler address string or a "
        f"dask.distributed.Client, got {type(scheduler).__name__}"
    )


# ----------------------------------------------------------------------------------------------
# The sweep


def run_sweep(
    cases: Iterable[Case],
    solve_case: SolveCase,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool = True,
    payload_io: PayloadIO | None = DATA_PAYLOAD,
    max_crashes: int = 2,
    mp_context: str = "spawn",
    poll_interval: float = 0.2,
    retry_failed: bool = False,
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
            ``1`` solves in this process.  Ignored with a Dask ``scheduler``.
        scheduler: ``None`` for local processes, or a Dask scheduler address, or a
            ``dask.distributed.Client`` (one task per chain; ``out_dir`` must be shared).
        progress: show a tqdm bar of cases done, failed and remaining.
        payload_io: how payloads are saved and loaded (default :data:`DATA_PAYLOAD`: arrays and
            JSON, no pickle; :data:`PICKLE_PAYLOAD` is an unsafe opt-in); ``None``: not saved (a
            resumed sweep then starts the first unfinished case of a chain from the default
            guess).
        max_crashes: worker deaths on one case before it is recorded as failed.
        mp_context: multiprocessing start method of local workers.
        poll_interval: seconds between checks of running chains [s].
        retry_failed: solve again the cases of ``cases`` whose record has a non-converged
            status; their old records are moved to ``out_dir/cases/retried/``.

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
    chain_list = chains(cases)
    with _folder_lock(out):
        _remove_stale_temps(out / CASES_DIR)
        if retry_failed:
            retire_failed(out, cases)
        bar = _Progress(out, cases, progress)
        try:
            if scheduler is not None:
                client, owned = _dask_client(scheduler)
                try:
                    errors = _drive(
                        chain_list,
                        solve_case,
                        out,
                        payload_io,
                        max_crashes,
                        bar,
                        poll_interval,
                        dask_client=client,
                    )
                finally:
                    if owned:
                        client.close()
            elif workers == 1 or (workers is None and (os.cpu_count() or 1) == 1):
                errors = []
                for chain in chain_list:
                    task = ChainTask(chain, solve_case, str(out), payload_io)
                    try:
                        run_chain(task, notify=bar.mark)
                    except Exception as exc:  # noqa: BLE001 - reported after the other chains
                        errors.append((chain, exc))
            else:
                n = min(workers or os.cpu_count() or 1, max(len(chain_list), 1))
                errors = _drive(
                    chain_list,
                    solve_case,
                    out,
                    payload_io,
                    max_crashes,
                    bar,
                    poll_interval,
                    n_slots=n,
                    context=multiprocessing.get_context(mp_context),
                )
            bar.scan()
        finally:
            bar.close()
        if errors:
            details = "; ".join(
                f"chain {chain[0].id}..: {_error_status(exc)}" for chain, exc in errors
            )
            raise SolverError(
                f"{len(errors)} chain(s) could not run (their solved cases are kept; fix the "
                f"cause and run the sweep again): {details}"
            ) from errors[0][1]
        table = Table.from_case_files(out, cases)
        table.to_csv(out / "summary.csv")
    return table


RETRIED_DIR = "retried"
"""Sub-folder of ``cases/`` that keeps the records of failed cases solved again."""


def retire_failed(out_dir: str | os.PathLike, cases: Iterable[Case]) -> list[Case]:
    """Make the failed cases of ``out_dir`` unfinished so that a sweep solves them again.

    Each record with a non-converged status is moved (with its payload, if any) to
    ``out_dir/cases/retried/<case id>.<n>.json`` (n counts earlier retries), so no record is
    lost.  Returns the cases retired.
    """
    out = Path(out_dir)
    keep = out / CASES_DIR / RETRIED_DIR
    retired = []
    for case in failed_cases(out, cases):
        path = case_path(out, case)
        keep.mkdir(parents=True, exist_ok=True)
        n = 0
        while (keep / f"{case.id}.{n}.json").exists():
            n += 1
        for old in path.parent.glob(f"{case.id}.payload*"):
            os.replace(old, keep / f"{case.id}.{n}.{old.name[len(case.id) + 1 :]}")
        os.replace(path, keep / f"{case.id}.{n}.json")
        retired.append(case)
    if retired:
        fsync_dir(keep)
        fsync_dir(out / CASES_DIR)
    return retired


def _first_unfinished(out: Path, chain: Sequence[Case]) -> int | None:
    for i, case in enumerate(chain):
        if not case_path(out, case).exists():
            return i
    return None


def _drive(
    chain_list: list[tuple[Case, ...]],
    solve_case: SolveCase,
    out: Path,
    payload_io: PayloadIO | None,
    max_crashes: int,
    bar: _Progress,
    poll_interval: float,
    n_slots: int = 0,
    context: Any = None,
    dask_client: Any = None,
) -> list[tuple[tuple[Case, ...], BaseException]]:
    """Run chains on local slots or on Dask; handle crashes; return non-crash chain errors."""
    crashes: Counter[str] = Counter()
    errors: list[tuple[tuple[Case, ...], BaseException]] = []
    todo = [c for c in chain_list if _first_unfinished(out, c) is not None]
    # Longest remaining chains first: better load balance.
    todo.sort(key=lambda c: -(len(c) - (_first_unfinished(out, c) or 0)))
    pending: deque[tuple[Case, ...]] = deque(todo)
    parent_pid = os.getpid() if dask_client is None else None
    slots = [_LocalSlot(context) for _ in range(n_slots)] if dask_client is None else []
    free = list(range(len(slots)))
    running: dict[Any, tuple[tuple[Case, ...], int | None]] = {}

    def make_task(chain: tuple[Case, ...]) -> ChainTask:
        crashed = {c.id: crashes[c.id] for c in chain if crashes[c.id]}
        return ChainTask(chain, solve_case, str(out), payload_io, crashed, parent_pid)

    try:
        while pending or running:
            while pending and (dask_client is not None or free):
                chain = pending.popleft()
                task = make_task(chain)
                if dask_client is not None:
                    future = dask_client.submit(run_chain, task, pure=False)
                    running[future] = (chain, None)
                else:
                    slot = free.pop()
                    running[slots[slot].submit(task)] = (chain, slot)
            time.sleep(poll_interval)
            bar.scan()
            for future in [f for f in running if f.done()]:
                chain, slot = running.pop(future)
                try:
                    exc = future.exception()
                except BaseException as cancel:  # noqa: BLE001 - cancelled future
                    exc = cancel
                if exc is not None and _is_crash(exc):
                    if slot is not None:
                        slots[slot].restart()
                    i = _first_unfinished(out, chain)
                    if i is not None:
                        culprit = chain[i]
                        crashes[culprit.id] += 1
                        if crashes[culprit.id] >= max_crashes:
                            record = culprit.to_dict()
                            record.update(
                                case_id=culprit.id,
                                status=_crash_status(crashes[culprit.id]),
                                warm_start_from=None,
                                cold_retry=False,
                                attempts=[],
                                finished_at=time.time(),
                                payload_file=None,
                            )
                            _write_record(case_path(out, culprit), record)
                        if _first_unfinished(out, chain) is not None:
                            pending.appendleft(chain)
                elif exc is not None:
                    errors.append((chain, exc))
                elif _first_unfinished(out, chain) is not None:  # pragma: no cover - defensive
                    errors.append(
                        (chain, SolverError("the chain returned with cases left unsolved"))
                    )
                if slot is not None:
                    free.append(slot)
    finally:
        for slot in slots:
            slot.close()
        for future in running:
            with contextlib.suppress(Exception):
                future.cancel()
    return errors
