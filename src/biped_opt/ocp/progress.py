"""Progress lines of IPOPT solves: stage, iteration, objective, constraint violation.

Every solver made by :func:`biped_opt.ocp.solve` carries an IPOPT iteration callback (a
``casadi.Callback`` given as nlpsol's ``iteration_callback``, one per problem size).  It records
each iterate's objective and constraint violation in the call's :class:`Observation` (where a
:class:`~biped_opt.ocp.stall.StallRule` may stop the call) and prints them when a
:class:`ProgressPrinter` is active in the calling thread (a fatrop call, which takes no
callback, reports the lines of its iteration log through :class:`LogLines`)::

    with reporting(ProgressPrinter()):        # lines on stderr, at most one a second
        solve_gait(robot, request)

Each IPOPT call inside the block is a numbered stage; a line shows the stage, the iteration
within it, the objective and the largest constraint violation of the current iterate (bounds on
the variables and on the constraints, unscaled).  The creation of a new solver (the derivative
generation, seconds to a minute) is announced by a line of its own.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TextIO

import casadi as ca
import numpy as np

from biped_opt.ocp.stall import StallRule

__all__ = ["LogLines", "Observation", "ProgressPrinter", "iteration_callback", "note"]
__all__ += ["observing", "reporting"]


class ProgressPrinter:
    """Writes progress lines to ``stream`` at most once every ``interval`` [s].

    ``clock`` returns seconds (a monotonic clock by default)."""

    def __init__(
        self,
        stream: TextIO | None = None,
        interval: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.interval = float(interval)
        self.clock = clock
        self.t0 = clock()
        self.stage = 0
        self.label = ""
        self.lines = 0
        self._last: float | None = None

    def start(self, label: str) -> None:
        """A new IPOPT call begins (``label``: e.g. "cold, adaptive")."""
        self.stage += 1
        self.label = label

    def note(self, text: str) -> None:
        """A line about work without iterations (always printed)."""
        now = self.clock()
        self._last = now
        self.lines += 1
        print(f"[{now - self.t0:7.1f} s] {text} ...", file=self.stream, flush=True)

    def iteration(self, k: int, objective: float, violation: float) -> None:
        """Iteration ``k`` of the current call; printed when ``interval`` has passed."""
        now = self.clock()
        if self._last is not None and now - self._last < self.interval:
            return
        self._last = now
        self.lines += 1
        print(
            f"[{now - self.t0:7.1f} s] stage {self.stage} ({self.label}) iteration {k:4d}  "
            f"objective {objective:.6e}  constraint violation {violation:.2e}",
            file=self.stream,
            flush=True,
        )


@dataclass
class Observation:
    """One running IPOPT call: its bounds (to measure the violation of an iterate), the
    history of its iterates and, with a stall rule, whether it asked IPOPT to stop.

    Attributes:
        objective, violation: f and the largest constraint violation (unscaled) of each
            iterate seen so far, oldest first.
        stalled: the call was stopped by ``stall`` (:class:`~biped_opt.ocp.stall.StallRule`).
        deadline: the call stops at this ``time.monotonic`` time [s] (None: no limit), the end
            of the :mod:`~biped_opt.ocp.time_budget` it runs in; ``timed_out``: it did.
    """

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    scale: np.ndarray
    stall: StallRule | None = None
    objective: list[float] = field(default_factory=list)
    violation: list[float] = field(default_factory=list)
    stalled: bool = False
    deadline: float | None = None
    timed_out: bool = False

    def measure(self, x: np.ndarray, g: np.ndarray) -> float:
        """The largest violation of the bounds on x and on the unscaled g of an iterate."""
        gs = g / self.scale
        parts = [self.lbx - x, x - self.ubx, self.lbg - gs, gs - self.ubg, np.zeros(1)]
        return float(max(np.max(p) for p in parts if p.size))


class _State(threading.local):
    def __init__(self) -> None:
        self.printer: ProgressPrinter | None = None
        self.observation: Observation | None = None


_STATE = _State()


@contextlib.contextmanager
def reporting(printer: ProgressPrinter | None) -> Iterator[ProgressPrinter | None]:
    """Make ``printer`` receive the IPOPT iterations of this thread inside the block."""
    previous = _STATE.printer
    _STATE.printer = printer
    try:
        yield printer
    finally:
        _STATE.printer = previous


def note(text: str) -> None:
    """Tell the active printer (if any) about work without iterations, e.g. derivatives."""
    if _STATE.printer is not None:
        _STATE.printer.note(text)


@contextlib.contextmanager
def observing(
    label: str,
    lbx,
    ubx,
    lbg,
    ubg,
    scale,
    stall: StallRule | None = None,
    deadline: float | None = None,
) -> Iterator[Observation]:
    """Around one IPOPT call: a new stage of the active printer (if any) and the call's
    :class:`Observation` (its iterate history, and a stop when ``stall`` says it stalled or
    when the ``time.monotonic`` clock passes ``deadline``).

    ``lbg``/``ubg`` are the unscaled constraint bounds and ``scale`` the row scaling of the g
    the solver sees (``g_solver = scale * g``)."""
    printer = _STATE.printer
    if printer is not None:
        printer.start(label)
    arrays = (np.asarray(a, dtype=float).reshape(-1) for a in (lbx, ubx, lbg, ubg, scale))
    observation = Observation(*arrays, stall=stall, deadline=deadline)
    previous = _STATE.observation
    _STATE.observation = observation
    try:
        yield observation
    finally:
        _STATE.observation = previous


class LogLines:
    """Reads an iteration log (IPOPT-style table: iteration, objective, primal infeasibility,
    ...) given in chunks of text: counts its iteration lines, times them (:meth:`pace`) and
    feeds them to the printer active when it was made, if any; other lines are skipped.

    fatrop's primal infeasibility is that of the row-scaled constraints, so its lines show
    that, not the unscaled violation of the IPOPT lines."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.printer = _STATE.printer
        self.clock = clock
        self.count = 0
        self._first: float | None = None
        self._last: float | None = None
        self._tail = ""

    def feed(self, text: str) -> None:
        """Take the next chunk of the log."""
        lines = (self._tail + text).split("\n")
        self._tail = lines.pop()
        for line in lines:
            fields = line.split()
            if len(fields) < 3 or not fields[0].isdigit():
                continue
            try:
                objective, violation = float(fields[1]), float(fields[2])
            except ValueError:
                continue
            now = self.clock()
            self._first = now if self._first is None else self._first
            self._last = now
            self.count += 1
            if self.printer is not None:
                self.printer.iteration(int(fields[0]), objective, violation)

    def pace(self) -> float | None:
        """Seconds per iteration between the first and the last iteration line (None before
        two lines)."""
        if self.count < 2 or self._first is None or self._last is None:
            return None
        return (self._last - self._first) / (self.count - 1)


class _IterationCallback(ca.Callback):
    """nlpsol iteration callback: records (f, violation) in the running :class:`Observation`,
    forwards them to the active printer and asks IPOPT to stop (returns 1) when the
    observation's stall rule says so or its deadline has passed."""

    def __init__(self, n_x: int, n_g: int, n_p: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "f": 1, "lam_p": n_p}
        self.construct(f"progress_{n_x}_{n_g}_{n_p}", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg):
        printer, obs = _STATE.printer, _STATE.observation
        if obs is None:
            return [0]
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        values = dict(zip(names, arg, strict=True))
        x = np.asarray(values["x"], dtype=float).reshape(-1)
        g = np.asarray(values["g"], dtype=float).reshape(-1)
        f, violation = float(values["f"]), obs.measure(x, g)
        if printer is not None:
            printer.iteration(len(obs.objective), f, violation)
        obs.objective.append(f)
        obs.violation.append(violation)
        if obs.stall is not None and obs.stall.stalled(obs.objective, obs.violation):
            obs.stalled = True
            return [1]
        if obs.deadline is not None and time.monotonic() >= obs.deadline:
            obs.timed_out = True
            return [1]
        return [0]


# One callback per problem size for the whole process.  Deliberately never cleared: a
# casadi.Callback must outlive every nlpsol made with it (a solver cached anywhere, in any
# thread, would call a freed object), and there are only a few sizes.
_CALLBACKS: dict[tuple[int, int, int], _IterationCallback] = {}
_LOCK = threading.Lock()


def iteration_callback(n_x: int, n_g: int, n_p: int) -> ca.Function:
    """The iteration callback of nlpsols with these sizes (kept alive here, shared)."""
    key = (int(n_x), int(n_g), int(n_p))
    with _LOCK:
        if key not in _CALLBACKS:
            _CALLBACKS[key] = _IterationCallback(*key)
        return _CALLBACKS[key]
