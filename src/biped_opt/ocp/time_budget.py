"""A wall-time budget shared by every solver call made inside it.

A gait solve is many solver calls (the stages of a staged solve, their retries, the switching
time steps, the rounds of a mesh refinement); a study case is one gait solve.  Inside
``with time_budget(seconds):`` each IPOPT call stops at the budget's end (its iteration callback
asks IPOPT to stop; status ``max_time``), each fatrop call is killed at it, and a call that would
start after it returns ``max_time`` at once.  So a case that cannot converge ends when its budget
is spent instead of running every attempt to its iteration cap, and the budget never changes a
solver's options (no new IPOPT solver is made for it).  Budgets nest: the inner one ends no later
than the outer one.  The budget belongs to the thread that opened it.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator

from biped_opt.errors import SolverError

__all__ = ["check_seconds", "deadline", "remaining", "time_budget"]


class _State(threading.local):
    def __init__(self) -> None:
        self.deadline: float | None = None


_STATE = _State()


def check_seconds(seconds: float | None) -> None:
    """Refuse a budget that is not a positive finite number of seconds [s] or None.

    Raises:
        SolverError: naming the value and what is valid.
    """
    if seconds is not None and not (
        isinstance(seconds, (int, float))
        and not isinstance(seconds, bool)
        and math.isfinite(seconds)
        and seconds > 0
    ):
        raise SolverError(
            f"a time budget must be a positive number of seconds or None, got {seconds!r}"
        )


@contextlib.contextmanager
def time_budget(seconds: float | None) -> Iterator[None]:
    """Limit the solver calls of this thread inside the block to ``seconds`` of wall time in
    all (None: no limit of its own; an enclosing budget still holds).

    Raises:
        SolverError: ``seconds`` is not a positive finite number or None.
    """
    check_seconds(seconds)
    previous = _STATE.deadline
    if seconds is not None:
        end = time.monotonic() + float(seconds)
        _STATE.deadline = end if previous is None else min(previous, end)
    try:
        yield
    finally:
        _STATE.deadline = previous


def deadline() -> float | None:
    """The end of this thread's budget on the ``time.monotonic`` clock [s] (None: no budget)."""
    return _STATE.deadline


def remaining() -> float | None:
    """Seconds left in this thread's budget (0 when spent; None: no budget)."""
    end = _STATE.deadline
    return None if end is None else max(0.0, end - time.monotonic())
