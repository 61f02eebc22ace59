"""Continuous-time description of a multi-phase optimal control problem (paper eqs. (6)-(11)).

Nothing here knows a robot: the dynamics of a phase is an implicit DAE given as a
``casadi.Function`` ``F(x, xdot, z, u, p) -> r`` (eq. (8)), transitions are either continuity
or an implicit impact map ``R(x_minus, x_plus, Lambda, p) -> r`` (eq. (5), (9)), and the
periodicity under symmetry is eq. (6) projected as in eq. (10).

All vectors are column vectors; bounds are arrays that may hold ``±inf``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError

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


def _vector(
    value: float | Sequence[float] | np.ndarray | None, size: int, default: float, what: str
) -> np.ndarray:
    """Broadcast a scalar / array / None to a float vector of length ``size``."""
    if value is None:
        return np.full(size, float(default))
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1 and size != 1:
        return np.full(size, float(arr[0]))
    if arr.size != size:
        raise ProblemDefinitionError(
            f"{what} has {arr.size} entries; expected {size} (or a scalar to broadcast)"
        )
    return arr.copy()


def _bounds(bounds: tuple | None, size: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    if bounds is None:
        return np.full(size, -np.inf), np.full(size, np.inf)
    if not isinstance(bounds, tuple | list) or len(bounds) != 2:
        raise ProblemDefinitionError(
            f"{what} must be a pair (lower, upper) of arrays or scalars, got {bounds!r}"
        )
    lo = _vector(bounds[0], size, -np.inf, f"{what} lower")
    hi = _vector(bounds[1], size, np.inf, f"{what} upper")
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise ProblemDefinitionError(f"{what}: lower > upper at indices {bad}")
    return lo, hi


def _check_function(fn: ca.Function, sizes: Sequence[int], n_out: int | None, what: str) -> int:
    """Check the input sizes of a casadi.Function (column vectors) and return its output rows."""
    if not isinstance(fn, ca.Function):
        raise ProblemDefinitionError(f"{what} must be a casadi.Function, got {type(fn).__name__}")
    if fn.n_in() != len(sizes):
        raise ProblemDefinitionError(
            f"{what} {fn.name()!r} takes {fn.n_in()} inputs; expected {len(sizes)}"
        )
    for i, s in enumerate(sizes):
        if fn.size_in(i) != (s, 1) and not (s == 0 and fn.numel_in(i) == 0):
            raise ProblemDefinitionError(
                f"{what} {fn.name()!r}: input {i} ({fn.name_in(i)}) has shape {fn.size_in(i)};"
                f" expected ({s}, 1)"
            )
    if fn.n_out() < 1 or fn.size2_out(0) != 1:
        raise ProblemDefinitionError(
            f"{what} {fn.name()!r}: first output must be a column vector, got {fn.size_out(0)}"
        )
    rows = fn.size1_out(0)
    if n_out is not None and rows != n_out:
        raise ProblemDefinitionError(f"{what} {fn.name()!r} returns {rows} rows; expected {n_out}")
    return rows


class PathNodes(Enum):
    """Where a path constraint is evaluated inside a phase."""

    #: every collocation point, plus every interval boundary state that is not a collocation
    #: point (all of them for Legendre, only the phase start for Radau)
    ALL = "all"
    #: only at collocation points
    COLLOCATION = "collocation"


@dataclass(frozen=True)
class FreeDuration:
    """A phase duration that is a decision variable.

    Attributes:
        lower: lower bound [s] (> 0).
        upper: upper bound [s].
        guess: initial guess [s], default the midpoint.
    """

    lower: float
    upper: float
    guess: float | None = None

    def __post_init__(self) -> None:
        if not (0.0 < self.lower <= self.upper < np.inf):
            raise ProblemDefinitionError(
                f"FreeDuration needs 0 < lower <= upper < inf, got [{self.lower}, {self.upper}]"
            )
        if self.guess is not None and not (self.lower <= self.guess <= self.upper):
            raise ProblemDefinitionError(
                f"FreeDuration guess {self.guess} outside [{self.lower}, {self.upper}]"
            )

    @property
    def initial(self) -> float:
        """The guess, or the midpoint of the bounds [s]."""
        return float(self.guess) if self.guess is not None else 0.5 * (self.lower + self.upper)


@dataclass(frozen=True, eq=False)
class PathConstraint:
    """Inequality (or equality) ``lower <= h(x, u, z, p) <= upper`` along a phase (eq. (11)).

    Attributes:
        name: unique within the phase.
        function: ``casadi.Function`` ``h(x, u, z, p) -> (m,)``.
        lower, upper: bounds (arrays of length m or scalars, may be ±inf).
        window: optional active window ``(tau_a, tau_b)`` in normalised phase time
            ``tau = t / T_phase`` in [0, 1]; the constraint is imposed only at nodes inside it
            (inclusive, to 1e-9). Used for the swing-foot clearance window.
        nodes: which nodes (see :class:`PathNodes`). At interval boundary states the control of
            the interval on the right (the last one at the phase end) is used and the algebraic
            variables are the Lagrange extrapolation of the interval's collocation values.
    """

    name: str
    function: ca.Function
    lower: float | Sequence[float] | np.ndarray | None = None
    upper: float | Sequence[float] | np.ndarray | None = None
    window: tuple[float, float] | None = None
    nodes: PathNodes = PathNodes.ALL

    def __post_init__(self) -> None:
        if self.window is not None:
            a, b = self.window
            if not (0.0 <= a <= b <= 1.0):
                raise ProblemDefinitionError(
                    f"path constraint {self.name!r}: window must satisfy 0 <= tau_a <= tau_b <= 1,"
                    f" got {self.window}"
                )
        if not isinstance(self.nodes, PathNodes):
            raise ProblemDefinitionError(
                f"path constraint {self.name!r}: nodes must be a PathNodes member, got"
                f" {self.nodes!r}; valid: {[m.name for m in PathNodes]}"
            )


@dataclass(frozen=True, eq=False)
class BoundaryConstraint:
    """``lower <= g(x, p) <= upper`` on the first (start) or last (end) state of a phase.

    The gait code places holonomic invariants (4b) and guards (foot height = 0) here.
    """

    name: str
    function: ca.Function
    lower: float | Sequence[float] | np.ndarray | None = 0.0
    upper: float | Sequence[float] | np.ndarray | None = 0.0


@dataclass(frozen=True, eq=False)
class CycleConstraint:
    """``lower <= g(x_first(0), x_last(T), p) <= upper`` linking both ends of the horizon.

    E.g. the step length ``x_last(T)[0] - x_first(0)[0] = L``.
    """

    name: str
    function: ca.Function
    lower: float | Sequence[float] | np.ndarray | None = 0.0
    upper: float | Sequence[float] | np.ndarray | None = 0.0


@dataclass(eq=False)
class Phase:
    """One contact phase: an implicit DAE on a time interval of fixed or free length (eq. (8)).

    Attributes:
        name: unique name of the phase.
        dynamics: ``F(x, xdot, z, u, p) -> r`` with ``nx + nz`` rows (implicit DAE, the
            algebraic variables z are e.g. contact wrenches / Lagrange multipliers).
        nx, nu, nz: sizes (inferred from ``dynamics`` when None).
        intervals: number N of collocation intervals (uniform mesh).
        duration: fixed duration [s] or a :class:`FreeDuration`.
        x_bounds, u_bounds, z_bounds: ``(lower, upper)`` pairs (arrays or scalars, ±inf allowed),
            applied to every state / control / algebraic variable of the phase.
        cost: Lagrange term ``L(x, u, z, p) -> scalar`` integrated with the collocation
            quadrature (eq. (7)).
        path_constraints, start_constraints, end_constraints: see the respective classes.
    """

    name: str
    dynamics: ca.Function
    nx: int | None = None
    nu: int | None = None
    nz: int | None = None
    intervals: int = 20
    duration: float | FreeDuration = 1.0
    x_bounds: tuple | None = None
    u_bounds: tuple | None = None
    z_bounds: tuple | None = None
    cost: ca.Function | None = None
    path_constraints: Sequence[PathConstraint] = field(default_factory=tuple)
    start_constraints: Sequence[BoundaryConstraint] = field(default_factory=tuple)
    end_constraints: Sequence[BoundaryConstraint] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not isinstance(self.dynamics, ca.Function) or self.dynamics.n_in() != 5:
            raise ProblemDefinitionError(
                f"phase {self.name!r}: dynamics must be a casadi.Function F(x, xdot, z, u, p)"
                " with 5 inputs"
            )
        f = self.dynamics
        inferred = (f.size1_in(0), f.size1_in(2), f.size1_in(3))
        for attr, val in zip(("nx", "nz", "nu"), inferred, strict=True):
            if getattr(self, attr) is None:
                setattr(self, attr, int(val))
        self.nx, self.nu, self.nz = int(self.nx), int(self.nu), int(self.nz)
        if self.nx < 1:
            raise ProblemDefinitionError(f"phase {self.name!r}: nx must be >= 1, got {self.nx}")
        if int(self.intervals) != self.intervals or self.intervals < 1:
            raise ProblemDefinitionError(
                f"phase {self.name!r}: intervals must be a positive integer, got {self.intervals}"
            )
        if not isinstance(self.duration, FreeDuration):
            d = float(self.duration)
            if not (0.0 < d < np.inf):
                raise ProblemDefinitionError(
                    f"phase {self.name!r}: duration must be > 0 [s] or a FreeDuration, got {d}"
                )
            self.duration = d
        self.x_lower, self.x_upper = _bounds(
            self.x_bounds, self.nx, f"phase {self.name!r} x_bounds"
        )
        self.u_lower, self.u_upper = _bounds(
            self.u_bounds, self.nu, f"phase {self.name!r} u_bounds"
        )
        self.z_lower, self.z_upper = _bounds(
            self.z_bounds, self.nz, f"phase {self.name!r} z_bounds"
        )
        self.path_constraints = tuple(self.path_constraints)
        self.start_constraints = tuple(self.start_constraints)
        self.end_constraints = tuple(self.end_constraints)
        for group in (self.path_constraints, self.start_constraints, self.end_constraints):
            names = [c.name for c in group]
            if len(set(names)) != len(names):
                raise ProblemDefinitionError(
                    f"phase {self.name!r}: duplicate constraint names in {names}"
                )

    @property
    def free_duration(self) -> bool:
        """True when the duration is a decision variable."""
        return isinstance(self.duration, FreeDuration)

    @property
    def duration_guess(self) -> float:
        """Fixed duration, or the guess of a free one [s]."""
        d = self.duration
        return d.initial if isinstance(d, FreeDuration) else float(d)

    def _validate(self, n_p: int) -> None:
        """Check every function against the sizes (called by :class:`Problem`)."""
        nx, nu, nz = self.nx, self.nu, self.nz
        _check_function(
            self.dynamics, (nx, nx, nz, nu, n_p), nx + nz, f"phase {self.name!r} dynamics"
        )
        if self.cost is not None:
            _check_function(self.cost, (nx, nu, nz, n_p), 1, f"phase {self.name!r} cost")
        for c in self.path_constraints:
            _check_function(c.function, (nx, nu, nz, n_p), None, f"path constraint {c.name!r}")
        for c in self.start_constraints + self.end_constraints:
            _check_function(c.function, (nx, n_p), None, f"boundary constraint {c.name!r}")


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
        lo = _vector(self.lower, self.size, -np.inf, f"parameter {self.name!r} lower")
        hi = _vector(self.upper, self.size, np.inf, f"parameter {self.name!r} upper")
        if np.any(lo > hi):
            raise ProblemDefinitionError(f"parameter {self.name!r}: lower > upper")
        g = _vector(self.guess, self.size, 0.0, f"parameter {self.name!r} guess")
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
        n_p = self.n_p
        for ph in self.phases:
            ph._validate(n_p)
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
                _check_function(
                    tr.residual,
                    (a.nx, b.nx, tr.n_impulse, n_p),
                    b.nx + tr.n_impulse,
                    f"impact {tr.label!r} residual",
                )
        labels = [t.label for t in self.transitions]
        if len(set(labels)) != len(labels):
            raise ProblemDefinitionError(f"transition names must be unique, got {labels}")
        first, last = self.phases[0], self.phases[-1]
        if self.periodicity is not None:
            self._validate_periodicity(first.nx, last.nx)
        for c in self.cycle_constraints:
            _check_function(
                c.function, (first.nx, last.nx, n_p), None, f"cycle constraint {c.name!r}"
            )
        if self.total_duration is not None:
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
