"""Continuous-time description of a multi-phase optimal control problem (paper eqs. (6)-(11)).

Nothing here knows a robot: the dynamics of a phase is an implicit DAE given as a
``casadi.Function`` ``F(x, xdot, z, u, p) -> r`` (eq. (8), :mod:`biped_opt.ocp.phase`),
transitions are either continuity or an implicit impact map ``R(x_minus, x_plus, Lambda, p) ->
r`` (eq. (5), (9)), and the periodicity under symmetry is eq. (6) projected as in eq. (10).

All vectors are column vectors; bounds are arrays that may hold ``±inf``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.phase import (
    BoundaryConstraint,
    FreeDuration,
    PathConstraint,
    PathNodes,
    Phase,
    check_function,
    vector,
)

__all__ = [
    "BoundaryConstraint",
    "Continuity",
    "CycleConstraint",
    "FreeDuration",
    "Impact",
    "Parameter",
    "PathConstraint",
    "PathNodes",
    "Periodicity",
    "Phase",
    "Problem",
    "Transition",
]


@dataclass(frozen=True, eq=False)
class CycleConstraint:
    """``lower <= g(x_first(0), x_last(T), p) <= upper`` linking both ends of the horizon.

    E.g. the step length ``x_last(T)[0] - x_first(0)[0] = L``.
    """

    name: str
    function: ca.Function
    lower: float | Sequence[float] | np.ndarray | None = 0.0
    upper: float | Sequence[float] | np.ndarray | None = 0.0


@dataclass(frozen=True, eq=False)
class Continuity:
    """Transition ``x_after(0) = x_before(T)`` (all states continuous)."""

    before: Phase
    after: Phase
    name: str | None = None

    @property
    def label(self) -> str:
        """Name of the transition (default ``"<before>-><after>"``)."""
        return self.name or f"{self.before.name}->{self.after.name}"


@dataclass(frozen=True, eq=False)
class Impact:
    """Impact transition, eq. (5), (9): ``R(x_minus, x_plus, Lambda, p) = 0``.

    Attributes:
        before, after: the phases before and after the impact.
        residual: ``casadi.Function`` with ``nx_after + n_impulse`` rows.
        n_impulse: number of impulse variables Lambda (e.g. the impulsive wrench [N s]).
        impulse_bounds: optional ``(lower, upper)``.
        impulse_guess: optional guess (scalar or array).
    """

    before: Phase
    after: Phase
    residual: ca.Function
    n_impulse: int
    impulse_bounds: tuple | None = None
    impulse_guess: float | Sequence[float] | np.ndarray | None = None
    name: str | None = None

    @property
    def label(self) -> str:
        """Name of the transition (default ``"<before>-><after>"``)."""
        return self.name or f"{self.before.name}->{self.after.name}"


Transition = Continuity | Impact


@dataclass(frozen=True, eq=False)
class Parameter:
    """A static decision variable shared by all phases (e.g. stiffness k [N m/rad])."""

    name: str
    size: int = 1
    lower: float | Sequence[float] | np.ndarray | None = None
    upper: float | Sequence[float] | np.ndarray | None = None
    guess: float | Sequence[float] | np.ndarray | None = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper, guess) as float vectors; the default guess is 0 clipped to the bounds."""
        lo = vector(self.lower, self.size, -np.inf, f"parameter {self.name!r} lower")
        hi = vector(self.upper, self.size, np.inf, f"parameter {self.name!r} upper")
        if np.any(lo > hi):
            raise ProblemDefinitionError(f"parameter {self.name!r}: lower > upper")
        g = vector(self.guess, self.size, 0.0, f"parameter {self.name!r} guess")
        return lo, hi, np.clip(g, lo, hi)


@dataclass(frozen=True, eq=False)
class Periodicity:
    """Periodicity under symmetry, eqs. (6) and (10).

    Imposes ``Z^T (x_first(0) - Pi x_last(T))[sel] = 0`` where ``sel`` are all state indices but
    ``excluded`` (the forward position). ``permutation`` is either ``nx x nx`` (acting on the full
    state before selection) or ``n_sel x n_sel`` (acting on the selected states); default identity.
    ``projection`` Z is ``n_sel x m`` (its columns span the imposed directions), default identity.
    """

    permutation: np.ndarray | None = None
    excluded: Sequence[int] = ()
    projection: np.ndarray | None = None


@dataclass(eq=False)
class Problem:
    """A multi-phase OCP: phases in time order, the transitions between consecutive phases,
    static parameters, optional periodicity / cycle constraints and total duration [s].

    ``objective_scale`` [-] multiplies the summed phase costs.  It and the total duration are
    numbers, not part of the NLP's expression graph (they enter as NLP parameters and bounds), so
    problems that differ only in them share one compiled solver."""

    phases: Sequence[Phase]
    transitions: Sequence[Transition] = ()
    parameters: Sequence[Parameter] = ()
    periodicity: Periodicity | None = None
    cycle_constraints: Sequence[CycleConstraint] = ()
    total_duration: float | None = None
    objective_scale: float = 1.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.objective_scale) or self.objective_scale <= 0:
            raise ProblemDefinitionError(
                f"objective_scale must be a finite number > 0, got {self.objective_scale!r}"
            )
        self.phases = tuple(self.phases)
        self.transitions = tuple(self.transitions)
        self.parameters = tuple(self.parameters)
        self.cycle_constraints = tuple(self.cycle_constraints)
        self._validate_names()
        n_p = self.n_p
        for ph in self.phases:
            ph._validate(n_p)
        self._validate_transitions(n_p)
        first, last = self.phases[0], self.phases[-1]
        if self.periodicity is not None:
            self._validate_periodicity(first.nx, last.nx)
        for c in self.cycle_constraints:
            check_function(
                c.function, (first.nx, last.nx, n_p), None, f"cycle constraint {c.name!r}"
            )
        self._validate_total_duration()

    def _validate_names(self) -> None:
        if not self.phases:
            raise ProblemDefinitionError("a Problem needs at least one Phase")
        for ph in self.phases:
            if not isinstance(ph, Phase):
                raise ProblemDefinitionError(f"phases must be Phase objects, got {type(ph)}")
        names = [ph.name for ph in self.phases]
        if len(set(names)) != len(names):
            raise ProblemDefinitionError(f"phase names must be unique, got {names}")
        pnames = [p.name for p in self.parameters]
        if len(set(pnames)) != len(pnames):
            raise ProblemDefinitionError(f"parameter names must be unique, got {pnames}")

    def _validate_transitions(self, n_p: int) -> None:
        if len(self.transitions) != len(self.phases) - 1:
            raise ProblemDefinitionError(
                f"{len(self.phases)} phases need {len(self.phases) - 1} transitions (one between"
                f" each consecutive pair), got {len(self.transitions)}"
            )
        for i, tr in enumerate(self.transitions):
            a, b = self.phases[i], self.phases[i + 1]
            if not isinstance(tr, Continuity | Impact):
                raise ProblemDefinitionError(
                    f"transition {i} must be Continuity or Impact, got {type(tr).__name__}"
                )
            if tr.before is not a or tr.after is not b:
                raise ProblemDefinitionError(
                    f"transition {tr.label!r} must link consecutive phases {a.name!r} ->"
                    f" {b.name!r}, got {tr.before.name!r} -> {tr.after.name!r}"
                )
            if isinstance(tr, Continuity) and a.nx != b.nx:
                raise ProblemDefinitionError(
                    f"Continuity {tr.label!r} needs equal state sizes, got {a.nx} and {b.nx};"
                    " use an Impact with a residual mapping the states"
                )
            if isinstance(tr, Impact):
                if tr.n_impulse < 0:
                    raise ProblemDefinitionError(f"Impact {tr.label!r}: n_impulse must be >= 0")
                check_function(
                    tr.residual,
                    (a.nx, b.nx, tr.n_impulse, n_p),
                    b.nx + tr.n_impulse,
                    f"impact {tr.label!r} residual",
                )
        labels = [t.label for t in self.transitions]
        if len(set(labels)) != len(labels):
            raise ProblemDefinitionError(f"transition names must be unique, got {labels}")

    def _validate_total_duration(self) -> None:
        if self.total_duration is None:
            return
        td = float(self.total_duration)
        if not td > 0:
            raise ProblemDefinitionError(f"total_duration must be > 0 [s], got {td}")
        if not any(ph.free_duration for ph in self.phases):
            s = sum(ph.duration_guess for ph in self.phases)
            if abs(s - td) > 1e-12 * max(1.0, td):
                raise ProblemDefinitionError(
                    f"all durations are fixed and sum to {s} [s] != total_duration {td} [s]"
                )

    def _validate_periodicity(self, nx0: int, nx1: int) -> None:
        per = self.periodicity
        if nx0 != nx1:
            raise ProblemDefinitionError(
                f"Periodicity needs equal state sizes of first and last phase, got {nx0}, {nx1}"
            )
        excl = sorted(set(int(i) for i in per.excluded))
        if any(i < 0 or i >= nx0 for i in excl):
            raise ProblemDefinitionError(f"Periodicity excluded indices {excl} outside [0, {nx0})")
        n_sel = nx0 - len(excl)
        if per.permutation is not None:
            pi = np.asarray(per.permutation, dtype=float)
            if pi.shape not in ((nx0, nx0), (n_sel, n_sel)):
                raise ProblemDefinitionError(
                    f"Periodicity permutation has shape {pi.shape}; expected ({nx0}, {nx0}) or"
                    f" ({n_sel}, {n_sel})"
                )
        if per.projection is not None:
            z = np.asarray(per.projection, dtype=float)
            if z.ndim != 2 or z.shape[0] != n_sel:
                raise ProblemDefinitionError(
                    f"Periodicity projection has shape {z.shape}; expected ({n_sel}, m)"
                )

    @property
    def n_p(self) -> int:
        """Total size of the concatenated parameter vector p."""
        return int(sum(p.size for p in self.parameters))

    def phase(self, phase: Phase | str) -> Phase:
        """The phase given by object or name."""
        for ph in self.phases:
            if ph is phase or ph.name == phase:
                return ph
        name = getattr(phase, "name", phase)
        raise ProblemDefinitionError(
            f"unknown phase {name!r}; phases: {[p.name for p in self.phases]}"
        )
