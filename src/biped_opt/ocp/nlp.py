"""The transcribed NLP (paper eq. (13)): symbols, bounds, guess and the named blocks."""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.collocation import DirectCollocation
from biped_opt.ocp.elements import Element
from biped_opt.ocp.layout import Block, ConstraintBlock, PhaseLayout, VariableBlock
from biped_opt.ocp.problem import Continuity, Impact, Parameter, Phase, Problem

__all__ = ["NLP"]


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
        self._phases: dict[str, PhaseLayout] = {}
        self._fg: ca.Function | None = None
        self._jac: ca.Function | None = None
        self._structure_key: str | None = None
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

    def phase_layout(self, phase: Phase | str) -> PhaseLayout:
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

    # ------------------------------------------------------------------ bounds of named blocks
    def block(
        self, owner: Phase | Impact | Parameter | str, block: Block | str | None = None
    ) -> VariableBlock:
        """Alias of :meth:`variables`: the variable block of ``owner``."""
        return self.variables(owner, block)

    def duration_block(self, phase: Phase | str) -> VariableBlock:
        """The duration variable of a phase with a free duration (error for a fixed one)."""
        lay = self.phase_layout(phase)
        if lay.duration is None:
            raise ProblemDefinitionError(f"phase {lay.phase.name!r} has a fixed duration")
        return lay.duration

    def parameter_block(self, parameter: Parameter | str) -> VariableBlock:
        """The variable block of a static parameter, by object or name."""
        return self.variables(parameter, Block.PARAMETER)

    def bounds_of(self, block: VariableBlock) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the (lower, upper) bounds of ``block`` (shape of its indices)."""
        return self.lbx[block.indices].copy(), self.ubx[block.indices].copy()

    def set_bounds(self, block: VariableBlock, lower: Any, upper: Any) -> None:
        """Set the bounds of ``block`` (arrays broadcast to the block's shape, or scalars)."""
        self.lbx[block.indices] = lower
        self.ubx[block.indices] = upper

    def fix(self, block: VariableBlock, value: Any) -> None:
        """Fix ``block`` at ``value`` by equal lower and upper bounds."""
        for i, v in zip(
            block.indices.ravel(),
            np.broadcast_to(np.asarray(value, dtype=float), block.indices.shape).ravel(),
            strict=True,
        ):
            self.lbx[i] = self.ubx[i] = float(v)

    @contextlib.contextmanager
    def kept_bounds(self, blocks: Iterable[VariableBlock]) -> Iterator[None]:
        """Restore the bounds of ``blocks`` as they are now when the block exits (also on an
        exception): inside it they may be fixed (:meth:`fix`) and released at will."""
        saved = [(b, *self.bounds_of(b)) for b in blocks]
        try:
            yield
        finally:
            for b, lo, hi in saved:
                self.set_bounds(b, lo, hi)

    @contextlib.contextmanager
    def fixed(self, values: Mapping[VariableBlock, Any]) -> Iterator[None]:
        """Fix each block of ``values`` at its value inside the ``with`` block; the previous
        bounds come back on exit (also on an exception)."""
        with self.kept_bounds(values):
            for b, v in values.items():
                self.fix(b, v)
            yield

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
