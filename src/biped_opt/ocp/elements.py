"""The NLP as a sum of elements: one small SX function applied to many index sets.

Every constraint row and every objective term of a transcribed NLP comes from an element: a
function ``F(a, b) -> (g_e, f_e)`` of a few decision variables ``a = w[w_index[i]]`` and NLP
constants ``b = c[c_index[i]]``, evaluated for each instance ``i`` (an interval, a collocation
point, ...); ``g_e`` fills the rows ``rows[i]`` of g and ``f_e`` adds to the objective.  The
derivatives of the NLP are then those of the elements, scattered into the NLP's sparsity
(:mod:`biped_opt.ocp.structured`), so their cost does not grow with the number of intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError

__all__ = ["Element", "check_elements", "rest_element"]


@dataclass(frozen=True)
class Element:
    """One element of the NLP (see the module docstring).

    Attributes:
        name: a label (phase and constraint it comes from).
        function: SX ``Function(a[na], b[nb]) -> (g[ng], f[1])``.
        w_index: decision-variable indices, shape (instances, na), no repeats in a row.
        c_index: constant indices, shape (instances, nb).
        rows: rows of g filled by each instance, shape (instances, ng).
    """

    name: str
    function: ca.Function
    w_index: np.ndarray
    c_index: np.ndarray
    rows: np.ndarray

    def __post_init__(self) -> None:
        n = self.w_index.shape[0]
        fn = self.function
        shapes = (
            (self.w_index, fn.size1_in(0)),
            (self.c_index, fn.size1_in(1)),
            (self.rows, fn.size1_out(0)),
        )
        for arr, width in shapes:
            if arr.ndim != 2 or arr.shape != (n, width):
                raise ProblemDefinitionError(
                    f"element {self.name}: index array of shape {arr.shape},"
                    f" expected ({n}, {width})"
                )
        for row in self.w_index:
            if np.unique(row).size != row.size:
                raise ProblemDefinitionError(f"element {self.name}: a variable appears twice")

    @property
    def instances(self) -> int:
        """Number of applications of the function."""
        return int(self.w_index.shape[0])


def _as_index(values: list[np.ndarray], width: int) -> np.ndarray:
    arr = np.array([np.asarray(v, dtype=np.int64).reshape(-1) for v in values], dtype=np.int64)
    return arr.reshape(len(values), width)


def make_element(
    name: str,
    function: ca.Function,
    w_rows: list[np.ndarray],
    c_rows: list[np.ndarray],
    g_rows: list[np.ndarray],
) -> Element:
    """An :class:`Element` from per-instance index lists."""
    return Element(
        name,
        function,
        _as_index(w_rows, function.size1_in(0)),
        _as_index(c_rows, function.size1_in(1)),
        _as_index(g_rows, function.size1_out(0)),
    )


def rest_element(
    name: str, w: ca.MX, c: ca.MX, expr: ca.MX, rows: np.ndarray, n_w: int
) -> Element | None:
    """The element of the rows not covered by any other (boundary, transition, periodicity
    constraints): ``expr(w, c)`` expanded to SX and restricted to the variables it depends on.
    None when ``expr`` is empty."""
    if expr.numel() == 0:
        return None
    full = ca.Function("rest_full", [w, c], [expr]).expand()
    used = np.unique(np.array(full.sparsity_jac(0, 0).get_col(), dtype=np.int64))
    a = ca.SX.sym("a", used.size)
    b = ca.SX.sym("b", c.numel())
    w_full = ca.SX.zeros(n_w)
    for k, i in enumerate(used):
        w_full[int(i)] = a[k]
    g = full(w_full, b)
    fn = ca.Function(name, [a, b], [g, ca.SX(1, 1)], ["a", "b"], ["g", "f"])
    return make_element(name, fn, [used], [np.arange(c.numel())], [np.asarray(rows)])


def check_elements(elements: list[Element], n_w: int, n_g: int) -> np.ndarray:
    """Row permutation of the elements' stacked outputs into g (``g = stacked[perm]``);
    raises unless every row of g is filled exactly once and the indices are in range."""
    rows = np.concatenate([e.rows.reshape(-1) for e in elements]) if elements else np.zeros(0)
    if rows.size != n_g or not np.array_equal(np.sort(rows), np.arange(n_g)):
        raise ProblemDefinitionError(
            f"elements fill {rows.size} rows ({np.unique(rows).size} distinct) of {n_g}"
        )
    for e in elements:
        if e.w_index.size and (e.w_index.min() < 0 or e.w_index.max() >= n_w):
            raise ProblemDefinitionError(f"element {e.name}: variable index out of range")
    return np.argsort(rows, kind="stable")
