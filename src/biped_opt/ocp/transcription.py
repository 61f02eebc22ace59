"""Transcription of a multi-phase OCP into an NLP by direct collocation (paper eqs. (12)-(13)).

For each phase one ``casadi.Function`` evaluates the constraints and the cost of one interval;
it is applied to all N intervals at once with ``Function.map(N)``, so the build cost does not grow
with the number of symbolic nodes of the dynamics times N.

Decision vector layout (block-major inside each phase, phases in time order, then impulses of
the impact transitions, then parameters):

* ``x``  : interval boundary states, indices shape (N + 1, nx)
* ``xc`` : collocation states, shape (N, c, nx)
* ``z``  : algebraic variables at the collocation points, shape (N, c, nz)
* ``u``  : piecewise-constant controls, shape (N, nu)
* ``duration`` : the phase duration [s] when free, shape (1,)
* ``impulse`` : impulse variables of an Impact, shape (n_impulse,)
* ``parameter`` : a static parameter, shape (size,)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.collocation import DirectCollocation, Graph
from biped_opt.ocp.elements import Element, check_elements, rest_element
from biped_opt.ocp.phase_elements import interval_element, path_elements
from biped_opt.ocp.problem import (
    Continuity,
    FreeDuration,
    Impact,
    Parameter,
    PathNodes,
    Phase,
    Problem,
)

__all__ = ["NLP", "Block", "ConstraintBlock", "VariableBlock", "transcribe"]

_WINDOW_TOL = 1e-9


class Block(str, Enum):
    """Names of the variable blocks of the decision vector."""

    X = "x"
    XC = "xc"
    Z = "z"
    U = "u"
    DURATION = "duration"
    IMPULSE = "impulse"
    PARAMETER = "parameter"


@dataclass(frozen=True)
class VariableBlock:
    """One named block of the decision vector.

    Attributes:
        owner: name of the phase, transition or parameter owning it.
        block: which :class:`Block`.
        indices: indices into the decision vector, numpy shape (nodes..., size).
        tau: normalised phase time of each node (x: (N+1,), xc/z: (N, c), u: interval
            midpoints (N,)); None for duration / impulse / parameter.
    """

    owner: str
    block: Block
    indices: np.ndarray
    tau: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Number of scalar decision variables in the block."""
        return int(self.indices.size)


@dataclass(frozen=True)
class ConstraintBlock:
    """A named group of rows of g: ``lbg[rows] <= g[rows] <= ubg[rows]``."""

    name: str
    owner: str
    rows: slice
    equality: bool

    @property
    def size(self) -> int:
        """Number of rows."""
        return self.rows.stop - self.rows.start


@dataclass
class _PhaseLayout:
    phase: Phase
    x: VariableBlock
    xc: VariableBlock
    z: VariableBlock
    u: VariableBlock
    duration: VariableBlock | None


class NLP:
    """An inspectable NLP (13): ``min f(w)  s.t.  lbg <= g(w) <= ubg,  lbx <= w <= ubx``.

    Built by :func:`transcribe`; solved by :func:`biped_opt.ocp.solve`.

    Attributes:
        problem, method: what was transcribed and how.
        w, f, g: casadi symbol / expressions (MX or SX, see ``method.graph``); f and g depend
            on w and on the constant vector ``c``.
        c, c_value: casadi symbol and numpy value of the NLP's numeric constants (objective scale,
            inverse duration guesses).  Keeping them out of the graph makes the graph depend only
            on the problem's structure, so problems that differ in these numbers (and in bounds)
            share derivatives and solvers (see :meth:`structure_key`).
        lbx, ubx, guess: numpy vectors of the decision vector bounds and initial guess.
        lbg, ubg: numpy vectors of the constraint bounds.
        constraints: list of :class:`ConstraintBlock` in row order.
        build_time_s: wall time spent in :func:`transcribe` [s].
        elements, element_order: the same f and g as :class:`~biped_opt.ocp.elements.Element`
            s (None when a user function cannot be evaluated on SX) and the permutation of
            their stacked rows into g.
    """

    def __init__(self, problem: Problem, method: DirectCollocation) -> None:
        self.problem = problem
        self.method = method
        self.w: Any = None
        self.f: Any = None
        self.g: Any = None
        self.c: Any = None
        self.c_value = np.zeros(0)
        self.lbx = np.zeros(0)
        self.ubx = np.zeros(0)
        self.guess = np.zeros(0)
        self.lbg = np.zeros(0)
        self.ubg = np.zeros(0)
        self.constraints: list[ConstraintBlock] = []
        self.build_time_s = 0.0
        self._blocks: dict[tuple[str, Block], VariableBlock] = {}
        self._phases: dict[str, _PhaseLayout] = {}
        self._fg: ca.Function | None = None
        self._jac: ca.Function | None = None
        self._structure_key: str | None = None
        self.solver_setup: dict[str, Any] = {}
        self.elements: list[Element] | None = None
        self.element_order: np.ndarray | None = None

    # ------------------------------------------------------------------ layout access
    @property
    def n_w(self) -> int:
        """Number of decision variables."""
        return int(self.lbx.size)

    @property
    def n_g(self) -> int:
        """Number of constraint rows."""
        return int(self.lbg.size)

    @property
    def blocks(self) -> list[VariableBlock]:
        """All variable blocks in layout order."""
        return list(self._blocks.values())

    def signature(self) -> list[tuple[str, str, int]]:
        """(owner, block, size) of every block plus ('g', 'rows', n_g): identifies the layout."""
        sig = [(b.owner, b.block.value, b.size) for b in self._blocks.values()]
        return sig + [("g", "rows", self.n_g)]

    @staticmethod
    def _owner_name(owner: Phase | Continuity | Impact | Parameter | str) -> str:
        if isinstance(owner, Phase | Parameter):
            return owner.name
        if isinstance(owner, Continuity | Impact):
            return owner.label
        if isinstance(owner, str):
            return owner
        raise ProblemDefinitionError(
            f"owner must be a Phase, Impact, Parameter or their name, got {type(owner).__name__}"
        )

    def variables(
        self,
        owner: Phase | Impact | Parameter | str,
        block: Block | str | None = None,
    ) -> VariableBlock:
        """The variable block of ``owner`` (a phase needs ``block``: x, xc, z, u, duration)."""
        name = self._owner_name(owner)
        if block is None:
            hits = [b for (o, _), b in self._blocks.items() if o == name]
            if isinstance(owner, Parameter):
                hits = [b for b in hits if b.block is Block.PARAMETER]
            elif isinstance(owner, Impact):
                hits = [b for b in hits if b.block is Block.IMPULSE]
            if len(hits) == 1:
                return hits[0]
            raise ProblemDefinitionError(
                f"owner {name!r} has blocks {[b.block.value for b in hits]}; give one of them"
            )
        try:
            key = (name, Block(block))
        except ValueError:
            raise ProblemDefinitionError(
                f"unknown block {block!r}; valid: {[b.value for b in Block]}"
            ) from None
        if key not in self._blocks:
            have = sorted(f"{o}/{b.value}" for o, b in self._blocks)
            raise ProblemDefinitionError(f"no variable block {name}/{key[1].value}; have: {have}")
        return self._blocks[key]

    def phase_layout(self, phase: Phase | str) -> _PhaseLayout:
        """Blocks of one phase."""
        name = self._owner_name(phase)
        if name not in self._phases:
            raise ProblemDefinitionError(f"unknown phase {name!r}; phases: {list(self._phases)}")
        return self._phases[name]

    def constraint(self, name: str) -> ConstraintBlock:
        """The constraint block called ``name``."""
        for c in self.constraints:
            if c.name == name:
                return c
        raise ProblemDefinitionError(
            f"unknown constraint block {name!r}; blocks: {[c.name for c in self.constraints]}"
        )

    # ------------------------------------------------------------------ values of a vector
    def value(self, w: np.ndarray, owner: Any, block: Block | str | None = None) -> np.ndarray:
        """Values of one block in the vector ``w`` (shape of the block's indices)."""
        return np.asarray(w, dtype=float)[self.variables(owner, block).indices]

    def durations(self, w: np.ndarray) -> dict[str, float]:
        """Phase durations [s] at ``w``."""
        out = {}
        for name, lay in self._phases.items():
            if lay.duration is None:
                out[name] = float(lay.phase.duration)
            else:
                out[name] = float(np.asarray(w)[lay.duration.indices[0]])
        return out

    def node_times(
        self, phase: Phase | str, block: Block | str, w: np.ndarray | None = None
    ) -> np.ndarray:
        """Phase-local times [s] of the nodes of a block, with the durations at ``w``
        (default: the current guess)."""
        lay = self.phase_layout(phase)
        vb = self.variables(lay.phase, block)
        if vb.tau is None:
            raise ProblemDefinitionError(f"block {vb.block.value!r} has no time nodes")
        dur = self.durations(self.guess if w is None else w)[lay.phase.name]
        return vb.tau * dur

    # ------------------------------------------------------------------ initial guess
    def set_guess(
        self,
        owner: Phase | Impact | Parameter | str,
        block: Block | str | None,
        values: float | np.ndarray | Callable[[float], Any],
    ) -> None:
        """Set the guess of one block from an array (broadcast to the block's shape) or from a
        function of phase-local time t [s] returning the value at one node."""
        vb = self.variables(owner, block)
        if callable(values):
            if vb.tau is None:
                raise ProblemDefinitionError(
                    f"block {vb.block.value!r} of {vb.owner!r} has no time nodes; give an array"
                )
            times = self.node_times(vb.owner, vb.block)
            size = vb.indices.shape[-1]
            vals = np.array(
                [np.asarray(values(float(t)), dtype=float).reshape(size) for t in times.ravel()]
            ).reshape(vb.indices.shape)
        else:
            try:
                vals = np.broadcast_to(np.asarray(values, dtype=float), vb.indices.shape)
            except ValueError:
                raise ProblemDefinitionError(
                    f"guess for {vb.owner}/{vb.block.value} has shape {np.shape(values)}; expected"
                    f" one broadcastable to {vb.indices.shape}"
                ) from None
        self.guess[vb.indices] = vals

    def set_phase_guess(
        self,
        phase: Phase | str,
        states: np.ndarray | Callable[[float], Any] | None = None,
        controls: np.ndarray | Callable[[float], Any] | None = None,
        algebraic: np.ndarray | Callable[[float], Any] | None = None,
        duration: float | None = None,
    ) -> None:
        """Convenience: the duration guess [s] first, then states (x and xc from the same
        function of time, or a constant vector), controls and algebraic variables."""
        lay = self.phase_layout(phase)
        if duration is not None:
            if lay.duration is None:
                raise ProblemDefinitionError(
                    f"phase {lay.phase.name!r} has a fixed duration; no duration guess to set"
                )
            self.guess[lay.duration.indices] = float(duration)
        if states is not None:
            if callable(states):
                self.set_guess(lay.phase, Block.X, states)
                self.set_guess(lay.phase, Block.XC, states)
            else:
                arr = np.asarray(states, dtype=float)
                if arr.ndim != 1:
                    raise ProblemDefinitionError(
                        "states guess must be a function of time or a constant state vector"
                    )
                self.set_guess(lay.phase, Block.X, arr)
                self.set_guess(lay.phase, Block.XC, arr)
        if controls is not None:
            self.set_guess(lay.phase, Block.U, controls)
        if algebraic is not None:
            self.set_guess(lay.phase, Block.Z, algebraic)

    # ------------------------------------------------------------------ numerical evaluation
    def structure_key(self) -> str:
        """sha256 of the serialized expression graph of (f, g) in (w, c) and of the casadi version.

        Two NLPs with the same key have the same functions and derivatives; they may differ in
        bounds, guesses and the constants ``c_value`` (for a gait: speed, clearance value,
        stride).  Computed once per NLP."""
        if self._structure_key is None:
            import hashlib

            h = hashlib.sha256(ca.__version__.encode())
            h.update(ca.Function("nlp", [self.w, self.c], [self.f, self.g]).serialize().encode())
            self._structure_key = h.hexdigest()
        return self._structure_key

    def _fg_function(self) -> ca.Function:
        if self._fg is None:
            self._fg = ca.Function("nlp_fg", [self.w, self.c], [self.f, self.g])
        return self._fg

    def evaluate(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        """Cost and constraint values at ``w``."""
        f, g = self._fg_function()(np.asarray(w, dtype=float), self.c_value)
        return float(f), np.asarray(g, dtype=float).reshape(-1)

    def constraint_violations(self, w: np.ndarray, g: np.ndarray | None = None) -> dict[str, float]:
        """Largest violation of each constraint block at ``w`` (``bounds`` for lbx/ubx)."""
        w = np.asarray(w, dtype=float)
        if g is None:
            _, g = self.evaluate(w)
        viol = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        out = {c.name: float(viol[c.rows].max()) if c.size else 0.0 for c in self.constraints}
        vb = np.maximum(np.maximum(self.lbx - w, w - self.ubx), 0.0)
        out["bounds"] = float(vb.max()) if vb.size else 0.0
        return out

    def max_constraint_violation(self, w: np.ndarray, g: np.ndarray | None = None) -> float:
        """Largest violation over all constraints and bounds at ``w``."""
        return max(self.constraint_violations(w, g).values(), default=0.0)

    def equality_jacobian(self, w: np.ndarray, drop_fixed_variables: bool = True) -> np.ndarray:
        """Dense Jacobian of the equality rows of g (lbg == ubg) at ``w``; columns of variables
        fixed by their bounds (lbx == ubx) are dropped by default (IPOPT removes them)."""
        if self._jac is None:
            self._jac = ca.Function("nlp_jac_g", [self.w, self.c], [ca.jacobian(self.g, self.w)])
        jac = np.asarray(ca.DM(self._jac(np.asarray(w, dtype=float), self.c_value)).full())
        rows = self.lbg == self.ubg
        cols = ~(self.lbx == self.ubx) if drop_fixed_variables else np.ones(self.n_w, dtype=bool)
        return jac[np.ix_(rows, cols)]

    def equality_rows(self) -> list[tuple[str, int]]:
        """(block name, row) of each equality row, in the row order of
        :meth:`equality_jacobian`."""
        out = []
        for c in self.constraints:
            for r in range(c.rows.start, c.rows.stop):
                if self.lbg[r] == self.ubg[r]:
                    out.append((c.name, r))
        return out


# ---------------------------------------------------------------------- building
class _Builder:
    def __init__(self, nlp: NLP) -> None:
        self.nlp = nlp
        self.n = 0
        self.lb: list[np.ndarray] = []
        self.ub: list[np.ndarray] = []
        self.x0: list[np.ndarray] = []
        self.g: list[Any] = []
        self.lbg: list[np.ndarray] = []
        self.ubg: list[np.ndarray] = []
        self.rows = 0
        self.c_value: list[float] = []
        self.c_sym = None
        self.covered: set[str] = set()

    def add_const(self, value: float) -> Any:
        """A numeric constant of the NLP: an entry of the symbol ``c`` (set by :func:`transcribe`
        before the graph is built) whose value lives in ``nlp.c_value``."""
        self.c_value.append(float(value))
        return self.c_sym[len(self.c_value) - 1]

    def add_var(
        self,
        owner: str,
        block: Block,
        shape: tuple[int, ...],
        lower: np.ndarray,
        upper: np.ndarray,
        guess: np.ndarray,
        tau: np.ndarray | None = None,
    ) -> VariableBlock:
        size = int(np.prod(shape))
        idx = np.arange(self.n, self.n + size).reshape(shape)
        self.n += size
        self.lb.append(np.broadcast_to(lower, shape).ravel())
        self.ub.append(np.broadcast_to(upper, shape).ravel())
        self.x0.append(np.broadcast_to(guess, shape).ravel())
        vb = VariableBlock(owner, block, idx, tau)
        self.nlp._blocks[(owner, block)] = vb
        return vb

    def add_con(
        self, name: str, owner: str, expr: Any, lower: np.ndarray, upper: np.ndarray
    ) -> None:
        n = int(expr.numel())
        lower = np.broadcast_to(np.asarray(lower, dtype=float), (n,)).copy()
        upper = np.broadcast_to(np.asarray(upper, dtype=float), (n,)).copy()
        if n == 0:
            return
        if any(c.name == name for c in self.nlp.constraints):
            raise ProblemDefinitionError(f"duplicate constraint block name {name!r}")
        self.g.append(ca.vec(expr))
        self.lbg.append(lower)
        self.ubg.append(upper)
        eq = bool(np.all(lower == upper))
        self.nlp.constraints.append(
            ConstraintBlock(name, owner, slice(self.rows, self.rows + n), eq)
        )
        self.rows += n


def _default_guess(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    lo, hi = np.broadcast_arrays(lo, hi)
    g = np.zeros(lo.shape)
    both = np.isfinite(lo) & np.isfinite(hi)
    g[both] = 0.5 * (lo[both] + hi[both])
    return np.clip(g, lo, hi)


def _interval_function(phase: Phase, method: DirectCollocation, n_p: int, sym: type) -> ca.Function:
    """Constraint residuals and cost of one interval (eq. (12)) as a casadi.Function."""
    c = int(method.degree)
    nx, nu, nz = phase.nx, phase.nu, phase.nz
    xk = sym.sym("xk", nx)
    xc = sym.sym("xc", nx, c)
    zc = sym.sym("zc", nz, c)
    uk = sym.sym("uk", nu)
    xk1 = sym.sym("xk1", nx)
    h = sym.sym("h")
    scale = sym.sym("scale")
    p = sym.sym("p", n_p)
    pts = ca.horzcat(xk, xc)  # nx x (c+1)
    dx = ca.mtimes(pts, ca.DM(method.derivative_matrix))  # h * xdot at the points, nx x c
    u_rep = ca.repmat(uk, 1, c)
    affine = _affine_in_xdot(phase.dynamics)
    if affine is not None:
        # F(x, xdot) = F0(x) + E(x) xdot, so h F = h F0 + E dx: no 1/h in the NLP (with a free
        # duration the 1/h form has curvature ~ 1/h^3 in h).  Not a cure on its own: with the
        # durations free from the start a rigid (24, 8) walk took 672 iterations in this form
        # and 258 in the 1/h form; the gait solver fixes the durations first (staged_solve).
        f0, e = affine
        cols = []
        for j in range(c):
            args = (xc[:, j], zc[:, j], uk, p)
            cols.append(h * f0(*args) + ca.mtimes(e(*args), dx[:, j]))
        res = scale * ca.horzcat(*cols)
    else:
        res = scale * phase.dynamics.map(c)(xc, dx / h, zc, u_rep, ca.repmat(p, 1, c))
    cont = ca.mtimes(pts, ca.DM(method.end_weights)) - xk1
    if phase.cost is not None:
        lc = phase.cost.map(c)(xc, u_rep, zc, ca.repmat(p, 1, c))  # 1 x c
        cost = h * ca.mtimes(lc, ca.DM(method.quadrature_weights))
    else:
        cost = sym(0)
    return ca.Function(
        f"interval_{phase.name}",
        [xk, xc, zc, uk, xk1, h, scale, p],
        [res, cont, cost],
        ["xk", "xc", "zc", "uk", "xk1", "h", "scale", "p"],
        ["res", "cont", "cost"],
    )


def _affine_in_xdot(dynamics: ca.Function) -> tuple[ca.Function, ca.Function] | None:
    """``(F0, E)`` with ``F(x, xdot, z, u, p) = F0(x, z, u, p) + E(x, z, u, p) xdot`` when the
    implicit dynamics are affine in xdot (mechanics always are), else None."""
    x, xd, z, u, p = (
        ca.SX.sym(n, dynamics.size1_in(i)) for i, n in enumerate("x xd z u p".split())
    )
    try:
        r = dynamics(x, xd, z, u, p)
    except Exception:  # noqa: BLE001 - a dynamics not callable on SX: keep the general form
        return None
    e = ca.jacobian(r, xd)
    if ca.depends_on(e, xd):
        return None
    f0 = ca.substitute(r, xd, ca.SX.zeros(xd.shape))
    return (
        ca.Function("F0", [x, z, u, p], [ca.cse(f0)]),
        ca.Function("E", [x, z, u, p], [ca.cse(e)]),
    )


def _in_window(tau: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    if window is None:
        return np.ones(tau.shape, dtype=bool)
    return (tau >= window[0] - _WINDOW_TOL) & (tau <= window[1] + _WINDOW_TOL)


def transcribe(problem: Problem, method: DirectCollocation | None = None) -> NLP:
    """Transcribe ``problem`` with ``method`` (default Radau, degree 3, MX graph) into an NLP.

    Equality rows: per phase ``dynamics`` (eq. (12) at the collocation points, (nx + nz) c N
    rows), ``continuity`` (x_{k+1} = polynomial end value, nx N rows), start / end constraints;
    the transitions (continuity or impact residual, eq. (9)); ``periodicity`` (eq. (10));
    cycle constraints; ``total_duration``. Inequality rows: path constraints (eq. (11)).
    """
    t_start = time.perf_counter()
    method = method or DirectCollocation()
    if not isinstance(problem, Problem):
        raise ProblemDefinitionError(f"problem must be a Problem, got {type(problem).__name__}")
    if not isinstance(method, DirectCollocation):
        raise ProblemDefinitionError(
            f"method must be a DirectCollocation, got {type(method).__name__}"
        )
    nlp = NLP(problem, method)
    bld = _Builder(nlp)
    c = int(method.degree)
    tau_c = method.tau
    n_p = problem.n_p

    # ---- layout of the decision vector
    for ph in problem.phases:
        n = ph.intervals
        tau_x = np.arange(n + 1) / n
        tau_xc = (np.arange(n)[:, None] + tau_c[None, :]) / n
        tau_u = (np.arange(n) + 0.5) / n
        xg = _default_guess(ph.x_lower, ph.x_upper)
        vx = bld.add_var(ph.name, Block.X, (n + 1, ph.nx), ph.x_lower, ph.x_upper, xg, tau_x)
        vxc = bld.add_var(ph.name, Block.XC, (n, c, ph.nx), ph.x_lower, ph.x_upper, xg, tau_xc)
        vz = bld.add_var(
            ph.name,
            Block.Z,
            (n, c, ph.nz),
            ph.z_lower,
            ph.z_upper,
            _default_guess(ph.z_lower, ph.z_upper),
            tau_xc,
        )
        vu = bld.add_var(
            ph.name,
            Block.U,
            (n, ph.nu),
            ph.u_lower,
            ph.u_upper,
            _default_guess(ph.u_lower, ph.u_upper),
            tau_u,
        )
        vd = None
        if isinstance(ph.duration, FreeDuration):
            d = ph.duration
            vd = bld.add_var(
                ph.name,
                Block.DURATION,
                (1,),
                np.array([d.lower]),
                np.array([d.upper]),
                np.array([d.initial]),
            )
        nlp._phases[ph.name] = _PhaseLayout(ph, vx, vxc, vz, vu, vd)
    for tr in problem.transitions:
        if isinstance(tr, Impact):
            if tr.impulse_bounds is None:
                lo, hi = np.full(tr.n_impulse, -np.inf), np.full(tr.n_impulse, np.inf)
            else:
                lo = np.broadcast_to(np.asarray(tr.impulse_bounds[0], float), (tr.n_impulse,))
                hi = np.broadcast_to(np.asarray(tr.impulse_bounds[1], float), (tr.n_impulse,))
            gs = (
                _default_guess(lo, hi)
                if tr.impulse_guess is None
                else np.broadcast_to(np.asarray(tr.impulse_guess, float), (tr.n_impulse,))
            )
            bld.add_var(tr.label, Block.IMPULSE, (tr.n_impulse,), lo, hi, np.clip(gs, lo, hi))
    for par in problem.parameters:
        lo, hi, gs = par.arrays()
        bld.add_var(par.name, Block.PARAMETER, (par.size,), lo, hi, gs)

    sym = ca.SX if method.graph is Graph.SX else ca.MX
    w = sym.sym("w", bld.n)
    nlp.w = w
    # constants: objective scale, then 1 / duration guess of each free-duration phase
    n_c = 1 + sum(isinstance(ph.duration, FreeDuration) for ph in problem.phases)
    nlp.c = sym.sym("c", n_c)
    bld.c_sym = nlp.c
    objective_scale = bld.add_const(problem.objective_scale)

    def mat(vb: VariableBlock) -> Any:
        """Symbolic block as a (size x nodes) matrix, nodes in column order."""
        i0 = int(vb.indices.flat[0]) if vb.size else 0
        size = vb.indices.shape[-1] if vb.indices.ndim else 1
        ncols = vb.size // size if size else int(np.prod(vb.indices.shape[:-1]))
        if vb.size == 0:
            return sym(size, ncols)
        return ca.reshape(w[i0 : i0 + vb.size], size, ncols)

    p_parts = [mat(nlp._blocks[(par.name, Block.PARAMETER)]) for par in problem.parameters]
    p_sym = ca.vertcat(*p_parts) if p_parts else sym(0, 1)
    p_index = np.concatenate(
        [np.zeros(0, dtype=np.int64)]
        + [nlp._blocks[(par.name, Block.PARAMETER)].indices.ravel() for par in problem.parameters]
    )
    elements: list[Element] | None = []

    cost_terms = []
    x_first = x_last = None
    x_ends: dict[str, tuple[Any, Any]] = {}
    for ph in problem.phases:
        lay = nlp._phases[ph.name]
        n = ph.intervals
        x_mat, xc_mat, z_mat, u_mat = mat(lay.x), mat(lay.xc), mat(lay.z), mat(lay.u)
        dur = mat(lay.duration) if lay.duration is not None else float(ph.duration)
        h = dur / n
        # row scaling of the dynamics by T / T_guess (> 0, 1 for a fixed duration): keeps the
        # residual's derivative w.r.t. a free duration nonzero at a zero-state guess
        scale = dur * bld.add_const(1.0 / ph.duration_guess) if lay.duration is not None else 1.0
        c_dur = len(bld.c_value) - 1 if lay.duration is not None else None
        try:
            fint = _interval_function(ph, method, n_p, ca.SX)
        except RuntimeError:  # user functions without SX evaluation: keep MX, no elements
            fint = _interval_function(ph, method, n_p, ca.MX)
            elements = None
        if method.graph is Graph.SX:
            res, cont, cost = fint.map(n)(
                x_mat[:, :n], xc_mat, z_mat, u_mat, x_mat[:, 1:], h, scale, p_sym
            )
        else:
            res, cont, cost = fint.map(n, "serial")(
                x_mat[:, :n], xc_mat, z_mat, u_mat, x_mat[:, 1:], h, scale, p_sym
            )
        row0 = bld.rows
        bld.add_con(f"{ph.name}/dynamics", ph.name, res, 0.0, 0.0)
        row1 = bld.rows
        bld.add_con(f"{ph.name}/continuity", ph.name, cont, 0.0, 0.0)
        cost_terms.append(ca.sum2(cost))
        if elements is not None:
            fixed = None if lay.duration is not None else float(ph.duration)
            elements.append(
                interval_element(fint, lay, n, p_index, (0, c_dur), (row0, row1), fixed)
            )
            bld.covered.update({f"{ph.name}/dynamics", f"{ph.name}/continuity"})

        # path constraints at collocation points (and boundary states)
        rep_u = ca.DM(np.kron(np.eye(n), np.ones((1, c))))  # n x nc
        u_at_c = ca.mtimes(u_mat, rep_u) if ph.nu else sym(0, n * c)
        tau_xc = lay.xc.tau.reshape(-1)
        if method.endpoint_coincides:
            kb = np.array([0])
        else:
            kb = np.arange(n + 1)
        tau_b = kb / n
        for pc in ph.path_constraints:
            m = pc.function.size1_out(0)
            lo = np.broadcast_to(np.asarray(-np.inf if pc.lower is None else pc.lower, float), (m,))
            hi = np.broadcast_to(np.asarray(np.inf if pc.upper is None else pc.upper, float), (m,))
            cols = np.flatnonzero(_in_window(tau_xc, pc.window))
            xs, us, zs = (
                [xc_mat[:, cols.tolist()]],
                [u_at_c[:, cols.tolist()]],
                [z_mat[:, cols.tolist()]],
            )
            if pc.nodes is PathNodes.ALL:
                kk = kb[_in_window(tau_b, pc.window)]
                if kk.size:
                    xs.append(x_mat[:, kk.tolist()])
                    us.append(
                        u_mat[:, np.minimum(kk, n - 1).tolist()] if ph.nu else sym(0, kk.size)
                    )
                    ext = np.zeros((n * c, kk.size))
                    a0 = method.algebraic_extrapolation(0.0)
                    a1 = method.algebraic_extrapolation(1.0)
                    for col, k in enumerate(kk):
                        if k < n:
                            ext[k * c : (k + 1) * c, col] = a0
                        else:
                            ext[(n - 1) * c : n * c, col] = a1
                    zs.append(ca.mtimes(z_mat, ca.DM(ext)) if ph.nz else sym(0, kk.size))
            xe, ue, ze = ca.horzcat(*xs), ca.horzcat(*us), ca.horzcat(*zs)
            ne = xe.size2()
            if ne == 0:
                continue
            val = pc.function.map(ne)(xe, ue, ze, ca.repmat(p_sym, 1, ne))
            first_row = bld.rows
            bld.add_con(f"{ph.name}/path:{pc.name}", ph.name, val, np.tile(lo, ne), np.tile(hi, ne))
            if elements is not None and _sx_callable(pc.function):
                nodes = [int(k) for k in kb[_in_window(tau_b, pc.window)]]
                if pc.nodes is not PathNodes.ALL:
                    nodes = []
                ext = (method.algebraic_extrapolation(0.0), method.algebraic_extrapolation(1.0))
                label = f"{ph.name}_path_{pc.name}"
                elements += path_elements(
                    label, pc.function, lay, cols, nodes, ext, p_index, first_row
                )
                bld.covered.add(f"{ph.name}/path:{pc.name}")
        for bc in ph.start_constraints:
            _add_boundary(bld, ph.name, "start", bc, x_mat[:, 0], p_sym)
        for bc in ph.end_constraints:
            _add_boundary(bld, ph.name, "end", bc, x_mat[:, n], p_sym)
        if x_first is None:
            x_first = x_mat[:, 0]
        x_last = x_mat[:, n]
        x_ends[ph.name] = (x_mat[:, 0], x_mat[:, n])

    for tr in problem.transitions:
        xa = x_ends[tr.before.name][1]
        xb = x_ends[tr.after.name][0]
        if isinstance(tr, Continuity):
            bld.add_con(f"{tr.label}/continuity", tr.label, xb - xa, 0.0, 0.0)
        else:
            lam = mat(nlp._blocks[(tr.label, Block.IMPULSE)])
            r = tr.residual(xa, xb, lam, p_sym)
            bld.add_con(f"{tr.label}/impact", tr.label, r, 0.0, 0.0)

    per = problem.periodicity
    if per is not None:
        nx = problem.phases[0].nx
        excl = set(int(i) for i in per.excluded)
        sel = [i for i in range(nx) if i not in excl]
        pi = np.eye(nx) if per.permutation is None else np.asarray(per.permutation, float)
        if pi.shape[0] == nx:
            r = (x_first - ca.mtimes(ca.DM(pi), x_last))[sel]
        else:
            r = x_first[sel] - ca.mtimes(ca.DM(pi), x_last[sel])
        if per.projection is not None:
            r = ca.mtimes(ca.DM(np.asarray(per.projection, float)).T, r)
        bld.add_con("periodicity", "problem", r, 0.0, 0.0)
    for cc in problem.cycle_constraints:
        m = cc.function.size1_out(0)
        val = cc.function(x_first, x_last, p_sym)
        lo = np.broadcast_to(np.asarray(-np.inf if cc.lower is None else cc.lower, float), (m,))
        hi = np.broadcast_to(np.asarray(np.inf if cc.upper is None else cc.upper, float), (m,))
        bld.add_con(f"cycle:{cc.name}", "problem", val, lo, hi)
    if problem.total_duration is not None and any(ph.free_duration for ph in problem.phases):
        total = 0
        for ph in problem.phases:
            lay = nlp._phases[ph.name]
            total = total + (mat(lay.duration) if lay.duration is not None else float(ph.duration))
        td = float(problem.total_duration)
        bld.add_con("total_duration", "problem", total, td, td)

    if len(bld.c_value) != n_c:
        raise AssertionError(f"transcribe: {len(bld.c_value)} constants for {n_c} slots")
    if elements is not None and method.graph is Graph.MX:
        _finish_elements(nlp, bld, elements)
    nlp.c_value = np.asarray(bld.c_value, dtype=float)
    nlp.f = objective_scale * ca.sum1(ca.vertcat(*cost_terms)) if cost_terms else sym(0)
    nlp.g = ca.vertcat(*bld.g) if bld.g else sym(0, 1)
    nlp.lbx = np.concatenate(bld.lb) if bld.lb else np.zeros(0)
    nlp.ubx = np.concatenate(bld.ub) if bld.ub else np.zeros(0)
    nlp.guess = np.concatenate(bld.x0).astype(float) if bld.x0 else np.zeros(0)
    nlp.lbg = np.concatenate(bld.lbg) if bld.lbg else np.zeros(0)
    nlp.ubg = np.concatenate(bld.ubg) if bld.ubg else np.zeros(0)
    nlp.build_time_s = time.perf_counter() - t_start
    return nlp


def _sx_callable(fn: ca.Function) -> bool:
    try:
        fn(*(ca.SX.sym("s", fn.sparsity_in(i)) for i in range(fn.n_in())))
    except RuntimeError:
        return False
    return True


def _finish_elements(nlp: NLP, bld: _Builder, elements: list[Element]) -> None:
    """Add the element of the rows no phase element fills, then check the row cover."""
    rest = [(cb, expr) for cb, expr in zip(nlp.constraints, bld.g, strict=True)]
    rest = [(cb, expr) for cb, expr in rest if cb.name not in bld.covered]
    if rest:
        rows = np.concatenate([np.arange(cb.rows.start, cb.rows.stop) for cb, _ in rest])
        expr = ca.vertcat(*(e for _, e in rest))
        try:
            el = rest_element("boundary", nlp.w, nlp.c, expr, rows, bld.n)
        except RuntimeError:  # a user function without SX evaluation: no elements
            return
        if el is not None:
            elements.append(el)
    nlp.element_order = check_elements(elements, bld.n, bld.rows)
    nlp.elements = elements


def _add_boundary(bld: _Builder, owner: str, where: str, bc: Any, x: Any, p: Any) -> None:
    m = bc.function.size1_out(0)
    lo = np.broadcast_to(np.asarray(-np.inf if bc.lower is None else bc.lower, float), (m,))
    hi = np.broadcast_to(np.asarray(np.inf if bc.upper is None else bc.upper, float), (m,))
    bld.add_con(f"{owner}/{where}:{bc.name}", owner, bc.function(x, p), lo, hi)
