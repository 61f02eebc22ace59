"""The worker pool of a sweep: chains on local worker processes or on a Dask cluster.

Every local chain runs in its own single-process executor (a slot), so a worker that dies
(segfault, out of memory) breaks only its chain, and the case it was solving is known: the
first case of the chain without a record.  The pool restarts that worker and resubmits the
chain; the case that crashed is then solved from the default guess, and after ``max_crashes``
crashes it is recorded with the status ``"error: WorkerCrash: ..."`` and the chain goes on.  On
Dask, a ``KilledWorker`` is handled the same way.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections import Counter, deque
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.study.case_files import case_path, write_record
from biped_opt.study.chain import ChainTask, SolveCase, crash_status, run_chain, run_chain_blob
from biped_opt.study.grid import Case
from biped_opt.study.payloads import PayloadIO
from biped_opt.study.progress import Progress
from biped_opt.study.workers import dumps, worker_init

__all__ = ["ChainPool", "dask_client", "first_unfinished"]

Chain = tuple[Case, ...]


class _LocalSlot:
    """One worker process (a single-process executor), restarted when it dies."""

    def __init__(self, context: Any) -> None:
        self.context = context
        self.executor = self._new()

    def _new(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=1,
            mp_context=self.context,
            initializer=worker_init,
            initargs=(os.getpid(),),
        )

    def submit(self, task: ChainTask) -> Any:
        return self.executor.submit(run_chain_blob, dumps(task))

    def restart(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._new()

    def close(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


def _is_crash(exc: BaseException) -> bool:
    if isinstance(exc, BrokenProcessPool):
        return True
    # Imported here: distributed is heavy to import and only needed with a Dask scheduler.
    try:
        from distributed import KilledWorker
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, KilledWorker)


def dask_client(scheduler: Any) -> tuple[Any, bool]:
    """(client, owned): a Client for an address string, or the given Client."""
    if isinstance(scheduler, str):
        # Imported here: distributed is heavy to import and only needed with a Dask scheduler.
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


def first_unfinished(out: Path, chain: Sequence[Case]) -> int | None:
    """Index of the first case of ``chain`` without a record in ``out`` (None: all finished)."""
    for i, case in enumerate(chain):
        if not case_path(out, case).exists():
            return i
    return None


class ChainPool:
    """Runs chains on ``n_slots`` local slots (``context``: multiprocessing context) or on a
    Dask client, handles worker crashes, and collects the other chain errors."""

    def __init__(
        self,
        solve_case: SolveCase,
        out: Path,
        payload_io: PayloadIO | None,
        max_crashes: int,
        bar: Progress,
        poll_interval: float,
        n_slots: int = 0,
        context: Any = None,
        dask_client: Any = None,
    ) -> None:
        self.solve_case, self.out, self.payload_io = solve_case, out, payload_io
        self.max_crashes, self.bar, self.poll_interval = max_crashes, bar, poll_interval
        self.client = dask_client
        self.parent_pid = os.getpid() if dask_client is None else None
        self.slots = [_LocalSlot(context) for _ in range(n_slots)] if dask_client is None else []
        self.free = list(range(len(self.slots)))
        self.crashes: Counter[str] = Counter()
        self.errors: list[tuple[Chain, BaseException]] = []
        self.pending: deque[Chain] = deque()
        self.running: dict[Any, tuple[Chain, int | None]] = {}

    def run(self, chain_list: list[Chain]) -> list[tuple[Chain, BaseException]]:
        """Solve the unfinished chains; returns the chains that failed outside a solve."""
        todo = [c for c in chain_list if first_unfinished(self.out, c) is not None]
        # Longest remaining chains first: better load balance.
        todo.sort(key=lambda c: -(len(c) - (first_unfinished(self.out, c) or 0)))
        self.pending = deque(todo)
        try:
            while self.pending or self.running:
                self._submit_pending()
                time.sleep(self.poll_interval)
                self.bar.scan()
                for future in [f for f in self.running if f.done()]:
                    self._collect(future)
        finally:
            for slot in self.slots:
                slot.close()
            for future in self.running:
                with contextlib.suppress(Exception):
                    future.cancel()
        return self.errors

    def _task(self, chain: Chain) -> ChainTask:
        crashed = {c.id: self.crashes[c.id] for c in chain if self.crashes[c.id]}
        return ChainTask(
            chain, self.solve_case, str(self.out), self.payload_io, crashed, self.parent_pid
        )

    def _submit_pending(self) -> None:
        while self.pending and (self.client is not None or self.free):
            chain = self.pending.popleft()
            task = self._task(chain)
            if self.client is not None:
                future = self.client.submit(run_chain, task, pure=False)
                self.running[future] = (chain, None)
            else:
                slot = self.free.pop()
                self.running[self.slots[slot].submit(task)] = (chain, slot)

    def _collect(self, future: Any) -> None:
        chain, slot = self.running.pop(future)
        try:
            exc = future.exception()
        except BaseException as cancel:  # noqa: BLE001 - cancelled future
            exc = cancel
        if exc is not None and _is_crash(exc):
            if slot is not None:
                self.slots[slot].restart()
            self._on_crash(chain)
        elif exc is not None:
            self.errors.append((chain, exc))
        elif first_unfinished(self.out, chain) is not None:  # pragma: no cover - defensive
            self.errors.append((chain, SolverError("the chain returned with cases left unsolved")))
        if slot is not None:
            self.free.append(slot)

    def _on_crash(self, chain: Chain) -> None:
        """Count the crash against the chain's unfinished case; resubmit the chain."""
        i = first_unfinished(self.out, chain)
        if i is None:
            return
        culprit = chain[i]
        self.crashes[culprit.id] += 1
        if self.crashes[culprit.id] >= self.max_crashes:
            record = culprit.to_dict()
            record.update(
                case_id=culprit.id,
                status=crash_status(self.crashes[culprit.id]),
                warm_start_from=None,
                cold_retry=False,
                attempts=[],
                finished_at=time.time(),
                payload_file=None,
            )
            write_record(case_path(self.out, culprit), record)
        if first_unfinished(self.out, chain) is not None:
            self.pending.appendleft(chain)
