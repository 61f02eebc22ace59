"""The NLP in stage form: variables and rows ordered stage by stage, every row local to a stage.

A Riccati-based OCP solver (fatrop) needs the NLP as ``K`` stages with states ``x_s`` and
inputs ``u_s``, dynamics rows ``x_{s+1} - F_s(x_s, u_s) = 0`` (coefficient exactly one on
``x_{s+1}``) and path rows ``g_s(x_s, u_s)``, and a Lagrangian Hessian that is block diagonal
over the stages.  The transcription's NLP is not of that form: the phase durations and the
static parameters enter every interval, an impact couples both sides implicitly, and the
periodicity rows couple the last node to the first.  :func:`stage_form` rewrites it exactly:

* stage ``(phase, k)`` for each collocation interval: state ``x_k``, inputs the interval's
  collocation states, algebraic variables and controls; its continuity rows are its dynamics;
* a node stage at the end of each phase: state ``x_N``, inputs the impulses of the transition
  that follows; a continuity transition is its dynamics, an impact residual is a path row of it
  over copies of the next phase's first state, which the dynamics then pass on;
* the global variables (durations, parameters) and the entries of the first state that rows of
  a later stage use (periodicity) are carried as states through all stages with identity
  dynamics ``G_{s+1} = G_s``; their bounds are kept on the first stage's copy only, and the
  first stage's path rows tie the carried first state to the real one.

Every row of the original NLP is kept (one path or dynamics row of the stage form, dynamics
rows with the sign that makes the coefficient +1); the added rows are the identity dynamics and
the copy ties.  The decision vector of the original NLP is ``y[home]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.elements import Element, check_elements
from biped_opt.ocp.stage_rows import DYN, PATH, Deps, Row, Stages, classify, stages_of

__all__ = ["StageForm", "stage_form"]


@dataclass
class StageForm:
    """An NLP rewritten in stage form (see the module docstring).

    Attributes:
        nx, nu, ng: per stage (K of them) the number of states, inputs and path rows.
        src: original variable index of each entry of the stage vector y, shape (n_y,).
        home: position in y of each original variable, shape (n_w,).
        row_src: original row of each stage-form row (-1 for an added row), shape (n_g,).
        sign: +1 / -1 per stage-form row: the row is ``sign * g_original[row_src]``.
        elements, order: the stage-form NLP as elements and their row permutation.
    """

    nx: list[int]
    nu: list[int]
    ng: list[int]
    src: np.ndarray
    home: np.ndarray
    row_src: np.ndarray
    sign: np.ndarray
    elements: list[Element]
    order: np.ndarray

    @property
    def n_y(self) -> int:
        """Number of stage-form variables."""
        return int(self.src.size)

    @property
    def n_g(self) -> int:
        """Number of stage-form rows."""
        return int(self.row_src.size)

    def dynamics_rows(self) -> np.ndarray:
        """Boolean mask of the stage-form rows that are dynamics rows."""
        mask = np.zeros(self.n_g, dtype=bool)
        start = 0
        for s in range(len(self.nx)):
            if s + 1 < len(self.nx):
                mask[start : start + self.nx[s + 1]] = True
                start += self.nx[s + 1]
            start += self.ng[s]
        return mask

    def row_scale(self, scale: np.ndarray) -> np.ndarray:
        """The stage-form row scaling from one of the original rows: the original row's
        factor on a path row, 1 on a dynamics row (its coefficient on the next state must stay
        1) and on an added row."""
        out = np.ones(self.n_g)
        keep = (self.row_src >= 0) & ~self.dynamics_rows()
        out[keep] = np.asarray(scale, dtype=float)[self.row_src[keep]]
        return out

    def bounds(self, lbx: np.ndarray, ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of y from the original bounds: on the originals (a global's on its first
        copy); the other copies are free."""
        lby, uby = np.full(self.n_y, -np.inf), np.full(self.n_y, np.inf)
        lby[self.home], uby[self.home] = lbx, ubx
        return lby, uby

    def row_bounds(self, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the stage-form rows from the original row bounds ``lbg``, ``ubg`` (a row
        with sign -1 gets the negated, swapped bounds; an added row is an equality to 0).

        The form holds no bounds of its own: it is shared by every NLP of the same structure
        (:meth:`~biped_opt.ocp.nlp.NLP.structure_key`), and those differ in their row bounds
        (a gait's total duration and stride follow its speed, its clearance rows its clearance).
        """
        lo_s, hi_s = np.zeros(self.n_g), np.zeros(self.n_g)
        orig = self.row_src >= 0
        lo = np.asarray(lbg, dtype=float)[self.row_src[orig]]
        hi = np.asarray(ubg, dtype=float)[self.row_src[orig]]
        neg = self.sign[orig] < 0
        lo_s[orig] = np.where(neg, -hi, lo)
        hi_s[orig] = np.where(neg, -lo, hi)
        return lo_s, hi_s

    def y_from_w(self, w: np.ndarray) -> np.ndarray:
        """The stage vector of an original decision vector (copies take its values)."""
        return np.asarray(w, dtype=float)[self.src]

    def w_from_y(self, y: np.ndarray) -> np.ndarray:
        """The original decision vector of a stage vector."""
        return np.asarray(y, dtype=float)[self.home]


@dataclass
class _Layout:
    """Positions in the stage vector: originals (``home``), carried copies per stage
    (``carried[s]``, shape (n_carried,)) and next-state copies per stage (``copy[s][var]``)."""

    home: np.ndarray
    carried: np.ndarray
    copy: list[dict[int, int]]
    src: list[int]
    nx: list[int]
    nu: list[int]


def _lay_out(st: Stages, carried: np.ndarray, copies: list[list[int]], n_w: int) -> _Layout:
    n_stages = len(st.node)
    lay = _Layout(
        np.full(n_w, -1, dtype=np.int64),
        np.zeros((n_stages, carried.size), dtype=np.int64),
        [{} for _ in range(n_stages)],
        [],
        [],
        [],
    )
    for s in range(n_stages):
        start = len(lay.src)
        for v in st.node[s]:
            lay.home[v] = len(lay.src)
            lay.src.append(int(v))
        lay.carried[s] = len(lay.src) + np.arange(carried.size)
        for j, v in enumerate(carried):
            if lay.home[v] < 0:  # a global variable: its first copy holds it
                lay.home[v] = lay.carried[s][j]
        lay.src.extend(int(v) for v in carried)
        lay.nx.append(len(lay.src) - start)
        start = len(lay.src)
        for v in st.local[s]:
            lay.home[v] = len(lay.src)
            lay.src.append(int(v))
        for v in copies[s]:
            lay.copy[s][v] = len(lay.src)
            lay.src.append(int(v))
        lay.nu.append(len(lay.src) - start)
    if np.any(lay.home < 0):
        missing = np.flatnonzero(lay.home < 0)
        raise AssertionError(f"stage form: variables {missing[:5]} have no stage")
    return lay


def _copy_element(name: str, pairs: list[tuple[int, int]], rows: list[int]) -> Element:
    """``y[a] - y[b] = 0`` for each pair (a, b)."""
    a = ca.SX.sym("a", 2)
    fn = ca.Function(
        name, [a, ca.SX.sym("b", 0)], [a[0] - a[1], ca.SX(1, 1)], ["a", "b"], ["g", "f"]
    )
    return Element(
        name,
        fn,
        np.array(pairs, dtype=np.int64).reshape(-1, 2),
        np.zeros((len(pairs), 0), dtype=np.int64),
        np.array(rows, dtype=np.int64).reshape(-1, 1),
    )


def stage_form(nlp) -> StageForm:
    """``nlp`` (with elements, see :mod:`biped_opt.ocp.elements`) in stage form (see the
    module docstring); raises :class:`ProblemDefinitionError` when a row cannot be staged."""
    if nlp.elements is None:
        raise ProblemDefinitionError("stage form: the NLP has no elements (a non-SX function)")
    st = stages_of(nlp)
    n_stages = len(st.node)
    outputs, first, deps = classify(st, nlp.elements)
    glob = np.flatnonzero(st.of_var < 0)
    carried = np.concatenate([glob, np.asarray(first, dtype=np.int64)])
    dyn: dict[tuple[int, int], Row] = {}
    for o in outputs:
        if o.kind == DYN:
            if (o.stage, o.target) in dyn:
                raise ProblemDefinitionError(
                    f"stage form: two rows of stage {o.stage} fix the same next state"
                    f" (variable {o.target}); a Riccati solver needs one dynamics row per state"
                )
            dyn[(o.stage, o.target)] = o
    copies = [
        [int(v) for v in st.node[s + 1] if (s, int(v)) not in dyn] for s in range(n_stages - 1)
    ]
    copies.append([])
    lay = _lay_out(st, carried, copies, nlp.n_w)
    # rows: per stage the dynamics (ordered like the next state), then the path rows
    path_rows: list[list[Row]] = [[] for _ in range(n_stages)]
    for o in outputs:
        if o.kind == PATH and o.row >= 0:
            path_rows[o.stage].append(o)
    row_of: dict[tuple[int, int, int], int] = {}
    row_src: list[int] = []
    sign: list[float] = []
    copy_pairs: list[tuple[int, int]] = []
    copy_rows: list[int] = []
    ng: list[int] = []
    for s in range(n_stages):
        if s + 1 < n_stages:
            for v in st.node[s + 1]:
                o = dyn.get((s, int(v)))
                if o is not None:
                    row_of[(o.element, o.instance, o.row)] = len(row_src)
                    row_src.append(int(nlp.elements[o.element].rows[o.instance, o.row]))
                    sign.append(o.sign)
                else:
                    copy_pairs.append((int(lay.home[v]), lay.copy[s][int(v)]))
                    copy_rows.append(len(row_src))
                    row_src.append(-1)
                    sign.append(1.0)
            for j in range(carried.size):
                copy_pairs.append((int(lay.carried[s + 1][j]), int(lay.carried[s][j])))
                copy_rows.append(len(row_src))
                row_src.append(-1)
                sign.append(1.0)
        for o in path_rows[s]:
            row_of[(o.element, o.instance, o.row)] = len(row_src)
            row_src.append(int(nlp.elements[o.element].rows[o.instance, o.row]))
            sign.append(1.0)
        n_path = len(path_rows[s])
        if s == 0:
            for j, v in enumerate(first):
                copy_pairs.append((int(lay.carried[0][glob.size + j]), int(lay.home[v])))
                copy_rows.append(len(row_src))
                row_src.append(-1)
                sign.append(1.0)
            n_path += len(first)
        ng.append(n_path)
    elements = _staged_elements(nlp.elements, deps, outputs, st, lay, glob, first, row_of)
    if copy_pairs:
        elements.append(_copy_element("stage_copy", copy_pairs, copy_rows))
    n_y, n_g = len(lay.src), len(row_src)
    order = check_elements(elements, n_y, n_g)
    row_src_a, sign_a = np.asarray(row_src, dtype=np.int64), np.asarray(sign)
    src = np.asarray(lay.src, dtype=np.int64)
    return StageForm(lay.nx, lay.nu, ng, src, lay.home, row_src_a, sign_a, elements, order)


def _staged_elements(
    elements: list[Element],
    deps: list[Deps],
    outputs: list[Row],
    st: Stages,
    lay: _Layout,
    glob: np.ndarray,
    first: list[int],
    row_of: dict[tuple[int, int, int], int],
) -> list[Element]:
    """The original elements re-indexed into the stage vector: one element per (original
    element, kind, rows) group of instances."""
    glob_pos = {int(v): j for j, v in enumerate(glob)}
    first_pos = {int(v): glob.size + j for j, v in enumerate(first)}
    groups: dict[tuple[int, int, int, str], list[Row]] = {}
    for o in outputs:
        groups.setdefault((o.element, o.instance, o.stage, o.kind), []).append(o)
    by_pattern: dict[tuple, list[tuple[int, int, list[Row]]]] = {}
    for (ie, inst, s, kind), rows in groups.items():
        key = (ie, kind, tuple((o.row, o.sign) for o in rows))
        by_pattern.setdefault(key, []).append((inst, s, rows))
    out = []
    for n, ((ie, kind, pattern), members) in enumerate(by_pattern.items()):
        el, dep = elements[ie], deps[ie]
        g_rows = [r for r, _ in pattern if r >= 0]
        with_f = any(r < 0 for r, _ in pattern)
        used = set()
        for r, _ in pattern:
            used.update((dep.cols[r] if r >= 0 else dep.f_cols).tolist())
        used_a = np.array(sorted(used), dtype=np.int64)
        fn = _restricted(el.function, used_a, [(r, sg) for r, sg in pattern if r >= 0], with_f)
        w_rows, c_rows, r_rows = [], [], []
        for inst, s, _rows in members:
            vars_ = el.w_index[inst, used_a]
            w_rows.append([_position(int(v), s, kind, st, lay, glob_pos, first_pos) for v in vars_])
            c_rows.append(el.c_index[inst])
            r_rows.append([row_of[(ie, inst, r)] for r in g_rows])
        out.append(
            Element(
                f"{el.name}_s{n}",
                fn,
                np.array(w_rows, dtype=np.int64).reshape(len(members), used_a.size),
                np.array(c_rows, dtype=np.int64).reshape(len(members), el.c_index.shape[1]),
                np.array(r_rows, dtype=np.int64).reshape(len(members), len(g_rows)),
            )
        )
    return out


def _position(
    v: int, s: int, kind: str, st: Stages, lay: _Layout, glob_pos: dict, first_pos: dict
) -> int:
    h = int(st.of_var[v])
    if h < 0:
        return int(lay.carried[s][glob_pos[v]])
    if h == s or (h == s + 1 and kind == DYN):
        return int(lay.home[v])
    if h == s + 1 and v in lay.copy[s]:
        return lay.copy[s][v]
    if h == 0 and v in first_pos:
        return int(lay.carried[s][first_pos[v]])
    raise ProblemDefinitionError(f"stage form: variable {v} (stage {h}) used in stage {s}")


def _restricted(
    fn: ca.Function, used: np.ndarray, rows: list[tuple[int, float]], with_f: bool
) -> ca.Function:
    """``fn`` as a function of its inputs ``used`` only, with the outputs ``rows`` (times
    their signs) and its objective term when ``with_f``."""
    a = ca.SX.sym("a", used.size)
    b = ca.SX.sym("b", fn.sparsity_in(1))
    full = ca.SX.zeros(fn.size1_in(0))
    for k, i in enumerate(used):
        full[int(i)] = a[k]
    g, f = fn(full, b)
    g_out = ca.vertcat(*[sg * g[r] for r, sg in rows]) if rows else ca.SX(0, 1)
    f_out = f if with_f else ca.SX(1, 1)
    return ca.Function(fn.name() + "_staged", [a, b], [g_out, f_out], ["a", "b"], ["g", "f"])
