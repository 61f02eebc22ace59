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
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp.collocation import DirectCollocation, Graph
from biped_opt.ocp.elements import Element, check_elements, rest_element
from biped_opt.ocp.interval import interval_function
from biped_opt.ocp.layout import Block, ConstraintBlock, PhaseLayout, VariableBlock
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.nlp_builder import Builder, default_guess, in_window
from biped_opt.ocp.phase_elements import interval_element, path_elements
from biped_opt.ocp.problem import Continuity, FreeDuration, Impact, PathNodes, Phase, Problem

__all__ = ["NLP", "Block", "ConstraintBlock", "VariableBlock", "transcribe"]


@dataclass
class _Graph:
    """What the row builders share: the builder, the parameter vector p (symbolic) and the
    decision-vector indices of its entries, and the element list (None: no elements)."""

    bld: Builder
    p_sym: Any
    p_index: np.ndarray
    elements: list[Element] | None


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
    bld = Builder(nlp)
    _lay_out(nlp, bld)
    sym = ca.SX if method.graph is Graph.SX else ca.MX
    bld.sym = sym
    bld.w = nlp.w = sym.sym("w", bld.n)
    # constants: objective scale, then 1 / duration guess of each free-duration phase
    n_c = 1 + sum(isinstance(ph.duration, FreeDuration) for ph in problem.phases)
    nlp.c = sym.sym("c", n_c)
    bld.c_sym = nlp.c
    objective_scale = bld.add_const(problem.objective_scale)
    blocks = [nlp.parameter_block(par) for par in problem.parameters]
    p_parts = [bld.mat(b) for b in blocks]
    graph = _Graph(
        bld,
        ca.vertcat(*p_parts) if p_parts else sym(0, 1),
        np.concatenate([np.zeros(0, dtype=np.int64)] + [b.indices.ravel() for b in blocks]),
        [],
    )
    cost_terms = []
    x_ends: dict[str, tuple[Any, Any]] = {}
    for ph in problem.phases:
        cost, x_start, x_end = _phase_rows(graph, ph)
        cost_terms.append(cost)
        x_ends[ph.name] = (x_start, x_end)
    _transition_rows(graph, x_ends)
    x_first, x_last = x_ends[problem.phases[0].name][0], x_ends[problem.phases[-1].name][1]
    _cycle_rows(graph, x_first, x_last)
    if len(bld.c_value) != n_c:
        raise AssertionError(f"transcribe: {len(bld.c_value)} constants for {n_c} slots")
    if graph.elements is not None and method.graph is Graph.MX:
        _finish_elements(nlp, bld, graph.elements)
    _store(nlp, bld, objective_scale, cost_terms)
    nlp.build_time_s = time.perf_counter() - t_start
    return nlp


def _store(nlp: NLP, bld: Builder, objective_scale: Any, cost_terms: list) -> None:
    """Write the accumulated expressions, bounds and guess into ``nlp``."""
    sym = bld.sym
    nlp.c_value = np.asarray(bld.c_value, dtype=float)
    nlp.f = objective_scale * ca.sum1(ca.vertcat(*cost_terms)) if cost_terms else sym(0)
    nlp.g = ca.vertcat(*bld.g) if bld.g else sym(0, 1)
    nlp.lbx = np.concatenate(bld.lb) if bld.lb else np.zeros(0)
    nlp.ubx = np.concatenate(bld.ub) if bld.ub else np.zeros(0)
    nlp.guess = np.concatenate(bld.x0).astype(float) if bld.x0 else np.zeros(0)
    nlp.lbg = np.concatenate(bld.lbg) if bld.lbg else np.zeros(0)
    nlp.ubg = np.concatenate(bld.ubg) if bld.ubg else np.zeros(0)


def _lay_out(nlp: NLP, bld: Builder) -> None:
    """The decision vector: the blocks of each phase, then impulses, then parameters."""
    problem, c = nlp.problem, int(nlp.method.degree)
    tau_c = nlp.method.tau
    for ph in problem.phases:
        n = ph.intervals
        tau_x = np.arange(n + 1) / n
        tau_xc = (np.arange(n)[:, None] + tau_c[None, :]) / n
        tau_u = (np.arange(n) + 0.5) / n
        xg = default_guess(ph.x_lower, ph.x_upper)
        vx = bld.add_var(ph.name, Block.X, (n + 1, ph.nx), ph.x_lower, ph.x_upper, xg, tau_x)
        vxc = bld.add_var(ph.name, Block.XC, (n, c, ph.nx), ph.x_lower, ph.x_upper, xg, tau_xc)
        zg = default_guess(ph.z_lower, ph.z_upper)
        vz = bld.add_var(ph.name, Block.Z, (n, c, ph.nz), ph.z_lower, ph.z_upper, zg, tau_xc)
        ug = default_guess(ph.u_lower, ph.u_upper)
        vu = bld.add_var(ph.name, Block.U, (n, ph.nu), ph.u_lower, ph.u_upper, ug, tau_u)
        vd = None
        if isinstance(ph.duration, FreeDuration):
            d = ph.duration
            lo, hi, gs = np.array([d.lower]), np.array([d.upper]), np.array([d.initial])
            vd = bld.add_var(ph.name, Block.DURATION, (1,), lo, hi, gs)
        nlp._phases[ph.name] = PhaseLayout(ph, vx, vxc, vz, vu, vd)
    for tr in problem.transitions:
        if isinstance(tr, Impact):
            if tr.impulse_bounds is None:
                lo, hi = np.full(tr.n_impulse, -np.inf), np.full(tr.n_impulse, np.inf)
            else:
                lo = np.broadcast_to(np.asarray(tr.impulse_bounds[0], float), (tr.n_impulse,))
                hi = np.broadcast_to(np.asarray(tr.impulse_bounds[1], float), (tr.n_impulse,))
            gs = (
                default_guess(lo, hi)
                if tr.impulse_guess is None
                else np.broadcast_to(np.asarray(tr.impulse_guess, float), (tr.n_impulse,))
            )
            bld.add_var(tr.label, Block.IMPULSE, (tr.n_impulse,), lo, hi, np.clip(gs, lo, hi))
    for par in problem.parameters:
        lo, hi, gs = par.arrays()
        bld.add_var(par.name, Block.PARAMETER, (par.size,), lo, hi, gs)


def _phase_rows(graph: _Graph, ph: Phase) -> tuple[Any, Any, Any]:
    """Dynamics, continuity, path and boundary rows of one phase; returns its cost term and
    its first and last boundary states."""
    bld, nlp = graph.bld, graph.bld.nlp
    lay = nlp.phase_layout(ph)
    n = ph.intervals
    x_mat, xc_mat, z_mat, u_mat = bld.mat(lay.x), bld.mat(lay.xc), bld.mat(lay.z), bld.mat(lay.u)
    dur = bld.mat(lay.duration) if lay.duration is not None else float(ph.duration)
    h = dur / n
    # row scaling of the dynamics by T / T_guess (> 0, 1 for a fixed duration): keeps the
    # residual's derivative w.r.t. a free duration nonzero at a zero-state guess
    scale = dur * bld.add_const(1.0 / ph.duration_guess) if lay.duration is not None else 1.0
    c_dur = len(bld.c_value) - 1 if lay.duration is not None else None
    n_p = nlp.problem.n_p
    try:
        fint = interval_function(ph, nlp.method, n_p, ca.SX)
    except RuntimeError:  # user functions without SX evaluation: keep MX, no elements
        fint = interval_function(ph, nlp.method, n_p, ca.MX)
        graph.elements = None
    args = (x_mat[:, :n], xc_mat, z_mat, u_mat, x_mat[:, 1:], h, scale, graph.p_sym)
    if nlp.method.graph is Graph.SX:
        res, cont, cost = fint.map(n)(*args)
    else:
        res, cont, cost = fint.map(n, "serial")(*args)
    row0 = bld.rows
    bld.add_con(f"{ph.name}/dynamics", ph.name, res, 0.0, 0.0)
    row1 = bld.rows
    bld.add_con(f"{ph.name}/continuity", ph.name, cont, 0.0, 0.0)
    if graph.elements is not None:
        fixed = None if lay.duration is not None else float(ph.duration)
        graph.elements.append(
            interval_element(fint, lay, n, graph.p_index, (0, c_dur), (row0, row1), fixed)
        )
        bld.covered.update({f"{ph.name}/dynamics", f"{ph.name}/continuity"})
    # path constraints at collocation points (and boundary states)
    c = int(nlp.method.degree)
    rep_u = ca.DM(np.kron(np.eye(n), np.ones((1, c))))  # n x nc
    u_at_c = ca.mtimes(u_mat, rep_u) if ph.nu else bld.sym(0, n * c)
    for pc in ph.path_constraints:
        _path_rows(graph, ph, pc, (x_mat, xc_mat, z_mat, u_mat, u_at_c))
    for bc in ph.start_constraints:
        _add_boundary(bld, ph.name, "start", bc, x_mat[:, 0], graph.p_sym)
    for bc in ph.end_constraints:
        _add_boundary(bld, ph.name, "end", bc, x_mat[:, n], graph.p_sym)
    return ca.sum2(cost), x_mat[:, 0], x_mat[:, n]


def _boundary_nodes(nlp: NLP, n: int) -> np.ndarray:
    """Interval-boundary states that are not collocation points (Radau: the phase start)."""
    return np.array([0]) if nlp.method.endpoint_coincides else np.arange(n + 1)


def _path_rows(graph: _Graph, ph: Phase, pc: Any, mats: tuple) -> None:
    """The rows of one path constraint at its collocation points (and boundary states);
    ``mats``: the phase's x, xc, z, u and u-at-the-collocation-points matrices."""
    bld, nlp = graph.bld, graph.bld.nlp
    method, sym, lay = nlp.method, bld.sym, nlp.phase_layout(ph)
    n, c = ph.intervals, int(method.degree)
    x_mat, xc_mat, z_mat, u_mat, u_at_c = mats
    kb = _boundary_nodes(nlp, n)
    m = pc.function.size1_out(0)
    lo = np.broadcast_to(np.asarray(-np.inf if pc.lower is None else pc.lower, float), (m,))
    hi = np.broadcast_to(np.asarray(np.inf if pc.upper is None else pc.upper, float), (m,))
    cols = np.flatnonzero(in_window(lay.xc.tau.reshape(-1), pc.window))
    xs, us, zs = [xc_mat[:, cols.tolist()]], [u_at_c[:, cols.tolist()]], [z_mat[:, cols.tolist()]]
    kk = kb[in_window(kb / n, pc.window)]
    if pc.nodes is PathNodes.ALL and kk.size:
        xs.append(x_mat[:, kk.tolist()])
        us.append(u_mat[:, np.minimum(kk, n - 1).tolist()] if ph.nu else sym(0, kk.size))
        ext = np.zeros((n * c, kk.size))
        a0, a1 = method.algebraic_extrapolation(0.0), method.algebraic_extrapolation(1.0)
        for col, k in enumerate(kk):
            if k < n:
                ext[k * c : (k + 1) * c, col] = a0
            else:
                ext[(n - 1) * c : n * c, col] = a1
        zs.append(ca.mtimes(z_mat, ca.DM(ext)) if ph.nz else sym(0, kk.size))
    xe, ue, ze = ca.horzcat(*xs), ca.horzcat(*us), ca.horzcat(*zs)
    ne = xe.size2()
    if ne == 0:
        return
    val = pc.function.map(ne)(xe, ue, ze, ca.repmat(graph.p_sym, 1, ne))
    first_row = bld.rows
    bld.add_con(f"{ph.name}/path:{pc.name}", ph.name, val, np.tile(lo, ne), np.tile(hi, ne))
    if graph.elements is not None and _sx_callable(pc.function):
        nodes = [int(k) for k in kk] if pc.nodes is PathNodes.ALL else []
        ext = (method.algebraic_extrapolation(0.0), method.algebraic_extrapolation(1.0))
        label = f"{ph.name}_path_{pc.name}"
        graph.elements += path_elements(
            label, pc.function, lay, cols, nodes, ext, graph.p_index, first_row
        )
        bld.covered.add(f"{ph.name}/path:{pc.name}")


def _transition_rows(graph: _Graph, x_ends: dict[str, tuple[Any, Any]]) -> None:
    """Continuity or impact rows between consecutive phases (eq. (9))."""
    bld = graph.bld
    for tr in bld.nlp.problem.transitions:
        xa = x_ends[tr.before.name][1]
        xb = x_ends[tr.after.name][0]
        if isinstance(tr, Continuity):
            bld.add_con(f"{tr.label}/continuity", tr.label, xb - xa, 0.0, 0.0)
        else:
            lam = bld.mat(bld.nlp.variables(tr.label, Block.IMPULSE))
            r = tr.residual(xa, xb, lam, graph.p_sym)
            bld.add_con(f"{tr.label}/impact", tr.label, r, 0.0, 0.0)


def _cycle_rows(graph: _Graph, x_first: Any, x_last: Any) -> None:
    """Periodicity (eq. (10)), cycle constraints and the total duration."""
    bld = graph.bld
    problem = bld.nlp.problem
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
        val = cc.function(x_first, x_last, graph.p_sym)
        lo = np.broadcast_to(np.asarray(-np.inf if cc.lower is None else cc.lower, float), (m,))
        hi = np.broadcast_to(np.asarray(np.inf if cc.upper is None else cc.upper, float), (m,))
        bld.add_con(f"cycle:{cc.name}", "problem", val, lo, hi)
    if problem.total_duration is not None and any(ph.free_duration for ph in problem.phases):
        total = 0
        for ph in problem.phases:
            lay = bld.nlp.phase_layout(ph)
            total = total + (
                bld.mat(lay.duration) if lay.duration is not None else float(ph.duration)
            )
        td = float(problem.total_duration)
        bld.add_con("total_duration", "problem", total, td, td)


def _sx_callable(fn: ca.Function) -> bool:
    try:
        fn(*(ca.SX.sym("s", fn.sparsity_in(i)) for i in range(fn.n_in())))
    except RuntimeError:
        return False
    return True


def _finish_elements(nlp: NLP, bld: Builder, elements: list[Element]) -> None:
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


def _add_boundary(bld: Builder, owner: str, where: str, bc: Any, x: Any, p: Any) -> None:
    m = bc.function.size1_out(0)
    lo = np.broadcast_to(np.asarray(-np.inf if bc.lower is None else bc.lower, float), (m,))
    hi = np.broadcast_to(np.asarray(np.inf if bc.upper is None else bc.upper, float), (m,))
    bld.add_con(f"{owner}/{where}:{bc.name}", owner, bc.function(x, p), lo, hi)
