"""One phase of a multi-phase optimal control problem: an implicit DAE on a time interval of
fixed or free length (paper eq. (8)), with its path and boundary constraints (eq. (11)).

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
    "FreeDuration",
    "PathConstraint",
    "PathNodes",
    "Phase",
    "check_function",
    "vector",
]


def vector(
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
    lo = vector(bounds[0], size, -np.inf, f"{what} lower")
    hi = vector(bounds[1], size, np.inf, f"{what} upper")
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise ProblemDefinitionError(f"{what}: lower > upper at indices {bad}")
    return lo, hi


def check_function(fn: ca.Function, sizes: Sequence[int], n_out: int | None, what: str) -> int:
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
        check_function(
            self.dynamics, (nx, nx, nz, nu, n_p), nx + nz, f"phase {self.name!r} dynamics"
        )
        if self.cost is not None:
            check_function(self.cost, (nx, nu, nz, n_p), 1, f"phase {self.name!r} cost")
        for c in self.path_constraints:
            check_function(c.function, (nx, nu, nz, n_p), None, f"path constraint {c.name!r}")
        for c in self.start_constraints + self.end_constraints:
            check_function(c.function, (nx, n_p), None, f"boundary constraint {c.name!r}")
