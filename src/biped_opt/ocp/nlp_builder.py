"""Accumulation of an NLP's variables, constants and rows during :func:`transcribe`."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.layout import Block, ConstraintBlock, VariableBlock
from biped_opt.ocp.nlp import NLP

__all__ = ["Builder", "default_guess", "in_window"]

_WINDOW_TOL = 1e-9


class Builder:
    """Accumulates the variables, constants and constraint rows of an NLP being transcribed;
    :meth:`mat` gives a variable block as a symbolic matrix of the decision vector ``w``
    (set with the graph type ``sym`` once the layout is complete)."""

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
        self.w: Any = None
        self.sym: Any = None

    def mat(self, vb: VariableBlock) -> Any:
        """Symbolic block as a (size x nodes) matrix, nodes in column order."""
        i0 = int(vb.indices.flat[0]) if vb.size else 0
        size = vb.indices.shape[-1] if vb.indices.ndim else 1
        ncols = vb.size // size if size else int(np.prod(vb.indices.shape[:-1]))
        if vb.size == 0:
            return self.sym(size, ncols)
        return ca.reshape(self.w[i0 : i0 + vb.size], size, ncols)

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


def default_guess(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    lo, hi = np.broadcast_arrays(lo, hi)
    g = np.zeros(lo.shape)
    both = np.isfinite(lo) & np.isfinite(hi)
    g[both] = 0.5 * (lo[both] + hi[both])
    return np.clip(g, lo, hi)


def in_window(tau: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    if window is None:
        return np.ones(tau.shape, dtype=bool)
    return (tau >= window[0] - _WINDOW_TOL) & (tau <= window[1] + _WINDOW_TOL)
