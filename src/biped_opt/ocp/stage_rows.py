"""Which stage each row of an NLP belongs to (:mod:`biped_opt.ocp.stage_form`).

The stages of the original variables: one per collocation interval (its node state; its
collocation states, algebraic variables and controls) and one per phase end (its node state; the
impulses of the transition that follows).  Each output of each element instance (a row of g or
an objective term) is classified by the stages of the variables it depends on: local to one
stage (a path row), a dynamics row (one next-stage state with a constant coefficient of +-1), a
path row over the next stage's states (through copies), or a row of a later stage over the
first state (through carried copies).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.elements import Element
from biped_opt.ocp.layout import Block
from biped_opt.ocp.problem import Impact

__all__ = ["DYN", "PATH", "Deps", "Row", "Stages", "classify", "dependencies", "stages_of"]

PATH, DYN = "path", "dyn"


@dataclass
class Stages:
    """The stages of the original variables: node states and local inputs per stage, and the
    stage of each original variable (-1: global)."""

    node: list[np.ndarray] = field(default_factory=list)
    local: list[np.ndarray] = field(default_factory=list)
    of_var: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def add(self, node: np.ndarray, local: np.ndarray) -> None:
        s = len(self.node)
        self.node.append(np.asarray(node, dtype=np.int64).reshape(-1))
        self.local.append(np.asarray(local, dtype=np.int64).reshape(-1))
        self.of_var[self.node[-1]] = s
        self.of_var[self.local[-1]] = s


def stages_of(nlp) -> Stages:
    problem = nlp.problem
    st = Stages(of_var=np.full(nlp.n_w, -1, dtype=np.int64))
    names = [ph.name for ph in problem.phases]
    after: dict[str, object] = {}
    for tr in problem.transitions:
        i, j = names.index(tr.before.name), names.index(tr.after.name)
        if j != i + 1:
            raise ProblemDefinitionError(
                f"stage form: transition {tr.label} joins phase {i} to {j}; only consecutive"
                " phases in time order can be staged"
            )
        after[tr.before.name] = tr
    for ph in problem.phases:
        lay = nlp.phase_layout(ph)
        for k in range(ph.intervals):
            parts = (lay.xc.indices[k], lay.z.indices[k], lay.u.indices[k])
            st.add(lay.x.indices[k], np.concatenate([np.ravel(v) for v in parts]))
        tr = after.get(ph.name)
        imp = nlp.variables(tr.label, Block.IMPULSE).indices if isinstance(tr, Impact) else []
        st.add(lay.x.indices[ph.intervals], np.asarray(imp, dtype=np.int64))
    return st


@dataclass
class Row:
    """One output of one element instance: a row of its g (``row`` >= 0) or its objective
    term (``row`` = -1), with its stage, kind and, for a dynamics row, the next-stage variable
    it fixes and the sign that makes that variable's coefficient +1."""

    element: int
    instance: int
    row: int
    stage: int
    kind: str
    target: int = -1
    sign: float = 1.0


@dataclass
class Deps:
    """What one element function's outputs depend on."""

    cols: list[np.ndarray]
    f_cols: np.ndarray | None
    g: ca.SX
    a: ca.SX


def dependencies(fn: ca.Function) -> Deps:
    a = ca.SX.sym("a", fn.sparsity_in(0))
    b = ca.SX.sym("b", fn.sparsity_in(1))
    g, f = fn(a, b)
    jt = ca.jacobian(g, a).sparsity().T
    ci, ri = jt.colind(), jt.row()
    cols = [np.array(ri[ci[r] : ci[r + 1]], dtype=np.int64) for r in range(g.numel())]
    f_cols = None
    if f.nnz() and not f.is_zero():
        f_cols = np.array(ca.jacobian(f, a).sparsity().get_col(), dtype=np.int64)
    return Deps(cols, f_cols, g, a)


def unit_coefficient(deps: Deps, r: int, col: int) -> float:
    """The constant coefficient +-1 of input ``col`` in row ``r``, else 0."""
    d = ca.jacobian(deps.g[r], deps.a[col])
    if not d.is_constant():
        return 0.0
    v = float(ca.DM(d))
    return v if abs(v) == 1.0 else 0.0


def classify(st: Stages, elements: list[Element]) -> tuple[list[Row], list[int], list[Deps]]:
    """Stage and kind of every output; the first-state variables later stages use; the
    dependencies of each element function."""
    out: list[Row] = []
    first_used: set[int] = set()
    node_sets = [set(n.tolist()) for n in st.node]
    all_deps = [dependencies(el.function) for el in elements]
    for ie, (el, deps) in enumerate(zip(elements, all_deps, strict=True)):
        items = list(enumerate(deps.cols))
        if deps.f_cols is not None:
            items.append((-1, deps.f_cols))
        unit: dict[tuple[int, int], float] = {}
        for inst in range(el.instances):
            for r, c in items:
                v = el.w_index[inst, c]
                hs = st.of_var[v]
                loc = hs[hs >= 0]
                if loc.size == 0:
                    out.append(Row(ie, inst, r, 0, PATH))
                    continue
                lo, hi = int(loc.min()), int(loc.max())
                if lo == hi:
                    out.append(Row(ie, inst, r, lo, PATH))
                elif hi == lo + 1:
                    nxt = v[hs == hi]
                    row = Row(ie, inst, r, lo, PATH)
                    if r >= 0 and nxt.size == 1 and int(nxt[0]) in node_sets[hi]:
                        key = (r, int(c[np.flatnonzero(v == nxt[0])[0]]))
                        if key not in unit:
                            unit[key] = unit_coefficient(deps, *key)
                        if unit[key] != 0.0:
                            row = Row(ie, inst, r, lo, DYN, int(nxt[0]), unit[key])
                    out.append(row)
                elif lo == 0 and set(v[hs == 0].tolist()) <= node_sets[0]:
                    first_used.update(int(i) for i in v[hs == 0])
                    out.append(Row(ie, inst, r, hi, PATH))
                else:
                    raise ProblemDefinitionError(
                        f"stage form: a row of element {el.name} couples stages {lo} and {hi}"
                    )
    return out, sorted(first_used), all_deps
