"""Solve a transcribed NLP with IPOPT through ``casadi.nlpsol`` (paper section 2.6).

The options are :class:`~biped_opt.ocp.options.SolverOptions`; the solvers of NLP structures
and what the solver keeps about each NLP live in :mod:`biped_opt.ocp.solver_cache` (names
re-exported here).
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.ocp import progress, time_budget
from biped_opt.ocp.fatrop_solve import fatrop_solve
from biped_opt.ocp.layout import Block
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import ALPHA_FOR_Y, CACHE_ENV, ENGINE_ENV, Hessian, SolverOptions
from biped_opt.ocp.solution import PhaseTrajectory, Solution, Status, Timings
from biped_opt.ocp.solver_cache import (
    SolverState,
    cache_dir,
    cached_solver,
    clear_solver_cache,
    clear_solver_states,
    install_solver,
    nlpsol,
    solver_setup,
    solver_state,
)

__all__ = [
    "ALPHA_FOR_Y",
    "CACHE_ENV",
    "ENGINE_ENV",
    "Hessian",
    "SolverOptions",
    "SolverState",
    "cache_dir",
    "cached_solver",
    "clear_solver_cache",
    "clear_solver_states",
    "guess_from_solution",
    "install_solver",
    "row_scaling",
    "solve",
    "solver_setup",
    "solver_state",
]

_SPENT = "time budget spent (biped_opt.ocp.time_budget)"

_nlpsol = nlpsol  # the name the engine tests use


def row_scaling(nlp: NLP, w: np.ndarray, jac_g: ca.Function | None = None) -> np.ndarray:
    """Row equilibration of the constraints: ``D_i = 1 / ||dg_i/dw||`` at ``w`` (clipped to
    [1e-6, 1e3]; 1 for empty rows).  Scaling the rows of ``g`` changes neither the feasible set
    nor the optimum, only the conditioning IPOPT sees.

    ``jac_g``: the solver's own Jacobian function ``(x, p) -> (g, J)`` with ``p = [c; D]``
    (evaluated at D = 1); default: a Jacobian function built here."""
    w = np.asarray(w, dtype=float)
    if jac_g is not None:
        J = jac_g(w, np.concatenate([nlp.c_value, np.ones(nlp.n_g)]))[1]
    else:
        J = ca.Function("jac_g_scaling", [nlp.w, nlp.c], [ca.jacobian(nlp.g, nlp.w)])(
            w, nlp.c_value
        )
    J = J.sparse().tocsr()
    norms = np.sqrt(np.asarray(J.multiply(J).sum(axis=1)).ravel())
    scale = np.ones(nlp.n_g)
    nz = norms > 0
    scale[nz] = 1.0 / np.clip(norms[nz], 1e-3, 1e6)
    return scale


def guess_from_solution(nlp: NLP, solution: Solution) -> np.ndarray:
    """A primal guess for ``nlp`` from a solution of a possibly different discretisation.

    Same layout: the raw vector. Otherwise phases are matched by name and resampled at the
    nodes' normalised times (states: polynomial, controls: piecewise constant, algebraic:
    Lagrange), durations, impulses and parameters copied by name; what has no counterpart keeps
    the NLP's guess.
    """
    if list(map(tuple, solution.signature)) == nlp.signature():
        return np.asarray(solution.w, dtype=float).copy()
    w = nlp.guess.copy()
    for ph in nlp.problem.phases:
        if ph.name not in solution.phases:
            continue
        tr: PhaseTrajectory = solution.phases[ph.name]
        if tr.x.shape[1] != ph.nx or tr.u.shape[1] != ph.nu or tr.z.shape[2] != ph.nz:
            raise ProblemDefinitionError(
                f"phase {ph.name!r}: solution sizes (nx, nu, nz) = ({tr.x.shape[1]},"
                f" {tr.u.shape[1]}, {tr.z.shape[2]}) differ from ({ph.nx}, {ph.nu}, {ph.nz})"
            )
        lay = nlp.phase_layout(ph)
        if lay.duration is not None:
            w[lay.duration.indices] = np.clip(tr.duration, ph.duration.lower, ph.duration.upper)
        for vb, attr in ((lay.x, "x"), (lay.xc, "x"), (lay.z, "z"), (lay.u, "u")):
            if vb.size == 0:
                continue
            s = tr.sample(np.clip(vb.tau.ravel(), 0.0, 1.0) * tr.duration)
            w[vb.indices] = getattr(s, attr).reshape(vb.indices.shape)
    for par in nlp.problem.parameters:
        if par.name in solution.parameters and solution.parameters[par.name].size == par.size:
            w[nlp.variables(par).indices] = solution.parameters[par.name]
    for b in nlp.blocks:
        if b.block is Block.IMPULSE and b.owner in solution.impulses:
            v = solution.impulses[b.owner]
            if v.size == b.size:
                w[b.indices] = v
    return w


# IPOPT stops before its first iteration with these statuses and leaves iter_count unset.
_BEFORE_FIRST_ITERATION = frozenset(
    {"Not_Enough_Degrees_Of_Freedom", "Invalid_Problem_Definition", "Invalid_Option"}
)


def _solution(
    nlp: NLP,
    w: np.ndarray,
    lam_x: np.ndarray | None,
    lam_g: np.ndarray | None,
    status: Status,
    return_status: str,
    iterations: int,
    timings: Timings,
) -> Solution:
    if return_status in _BEFORE_FIRST_ITERATION or not 0 <= iterations < 2**31 - 1:
        iterations = 0
    f, g = nlp.evaluate(w)
    viol = nlp.constraint_violations(w, g)
    durations = nlp.durations(w)
    phases = {}
    t0 = 0.0
    for ph in nlp.problem.phases:
        lay = nlp.phase_layout(ph)
        phases[ph.name] = PhaseTrajectory(
            name=ph.name,
            t0=t0,
            duration=durations[ph.name],
            degree=int(nlp.method.degree),
            scheme=nlp.method.scheme.value,
            tau=nlp.method.tau.copy(),
            x=w[lay.x.indices],
            xc=w[lay.xc.indices],
            z=w[lay.z.indices],
            u=w[lay.u.indices],
        )
        t0 += durations[ph.name]
    return Solution(
        status=status,
        return_status=return_status,
        iterations=int(iterations),
        cost=f,
        max_constraint_violation=max(viol.values(), default=0.0),
        constraint_violations=viol,
        timings=timings,
        w=w,
        lam_x=lam_x,
        lam_g=lam_g,
        g=g,
        phases=phases,
        parameters={p.name: w[nlp.variables(p).indices] for p in nlp.problem.parameters},
        durations=durations,
        impulses={b.owner: w[b.indices] for b in nlp.blocks if b.block is Block.IMPULSE},
        signature=nlp.signature(),
    )


def _start_point(
    nlp: NLP, initial_guess: Solution | np.ndarray | None, warm_start: Solution | None
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The primal start (clipped to the bounds) and the duals of a warm start (or None)."""
    if initial_guess is None:
        x0 = nlp.guess.copy() if warm_start is None else None
    elif isinstance(initial_guess, Solution):
        x0 = guess_from_solution(nlp, initial_guess)
    else:
        x0 = np.asarray(initial_guess, dtype=float).reshape(-1)
        if x0.size != nlp.n_w:
            raise ProblemDefinitionError(
                f"initial_guess has {x0.size} entries; the NLP has {nlp.n_w} variables"
            )
    lam_x0 = lam_g0 = None
    if warm_start is not None:
        if list(map(tuple, warm_start.signature)) != nlp.signature():
            raise ProblemDefinitionError(
                "warm_start solution has a different NLP layout; use initial_guess=solution to"
                " resample it instead"
            )
        if x0 is None:
            x0 = np.asarray(warm_start.w, dtype=float).copy()
        lam_x0, lam_g0 = warm_start.lam_x, warm_start.lam_g
    return np.clip(x0, nlp.lbx, nlp.ubx), lam_x0, lam_g0


def _solver(
    nlp: NLP, options: SolverOptions, warm: bool, x0: np.ndarray
) -> tuple[ca.Function, np.ndarray, float]:
    """The IPOPT solver of ``nlp`` and its row scaling vector; the last value is the time spent
    getting both [s] (near 0 when the solver came from the cache and the scaling is known).

    The solver's parameter vector is ``[c; D]``: the NLP constants and the row scaling D, so
    the same solver serves every NLP of the same structure with its own constants and scaling.
    """
    t0 = time.perf_counter()
    solver = nlpsol(nlp, options, warm)
    jac = solver.get_function("nlp_jac_g") if solver.has_function("nlp_jac_g") else None
    return solver, _row_scale(nlp, options, x0, jac), time.perf_counter() - t0


def _row_scale(
    nlp: NLP, options: SolverOptions, x0: np.ndarray, jac: ca.Function | None
) -> np.ndarray:
    """The NLP's row scaling: ones without ``constraint_scaling``, else computed once per NLP
    (at the first start point) and kept in its :class:`SolverState`."""
    if not (options.constraint_scaling and nlp.n_g):
        return np.ones(nlp.n_g)
    state = solver_state(nlp)
    if state.row_scale is None:
        state.row_scale = row_scaling(nlp, x0, jac)
    return state.row_scale


def _timings(stats: dict, wall: float, setup: float) -> Timings:
    return Timings(
        t_wall_total=float(stats.get("t_wall_total", wall)),
        nlp_f=float(stats.get("t_wall_nlp_f", 0.0)),
        nlp_g=float(stats.get("t_wall_nlp_g", 0.0)),
        nlp_grad_f=float(stats.get("t_wall_nlp_grad_f", 0.0)),
        nlp_jac_g=float(stats.get("t_wall_nlp_jac_g", 0.0)),
        nlp_hess_l=float(stats.get("t_wall_nlp_hess_l", 0.0)),
        solver_setup=setup,
    )


def solve(
    nlp: NLP,
    options: SolverOptions | None = None,
    initial_guess: Solution | np.ndarray | None = None,
    warm_start: Solution | None = None,
) -> Solution:
    """Solve ``nlp`` with IPOPT. Never raises because IPOPT did not converge: look at
    ``solution.status``. Raises :class:`SolverError` only if the solver cannot be run.

    Args:
        nlp: from :func:`biped_opt.ocp.transcribe`.
        options: :class:`SolverOptions` (default MUMPS, exact Hessian); the defaults it takes
            from the environment are read now (:meth:`SolverOptions.resolved`).
        initial_guess: None (``nlp.guess``), a full decision vector, or a :class:`Solution`
            (resampled if its discretisation differs, see :func:`guess_from_solution`).
        warm_start: a :class:`Solution` of the same NLP layout: its primal values (unless
            ``initial_guess`` is given) and, when present, its duals ``lam_x``, ``lam_g`` are
            used with IPOPT's ``warm_start_init_point``.
    """
    options = (options or SolverOptions()).resolved()
    x0, lam_x0, lam_g0 = _start_point(nlp, initial_guess, warm_start)
    if time_budget.remaining() == 0.0:  # the budget this call runs in is spent: do not start
        return _solution(nlp, x0, None, None, Status.MAX_TIME, _SPENT, 0, Timings(0.0))
    if options.nlp_solver == "fatrop":
        return _fatrop(nlp, options, x0)
    warm = lam_x0 is not None and lam_g0 is not None
    solver, scale, setup = _solver(nlp, options, warm, x0)
    args: dict[str, Any] = dict(
        x0=x0,
        p=np.concatenate([nlp.c_value, scale]),
        lbx=nlp.lbx,
        ubx=nlp.ubx,
        lbg=nlp.lbg * scale,
        ubg=nlp.ubg * scale,
    )
    if warm:
        args.update(lam_x0=lam_x0, lam_g0=np.asarray(lam_g0) / scale)
    t0 = time.perf_counter()
    label = f"{'warm' if warm else 'cold'}, {options.mu_strategy}"
    bounds = (nlp.lbx, nlp.ubx, nlp.lbg, nlp.ubg, scale)
    end = time_budget.deadline()
    try:
        with progress.observing(label, *bounds, stall=options.stall, deadline=end) as observation:
            res = solver(**args)
    except RuntimeError as exc:  # evaluation error inside the solve: report, do not raise
        timings = Timings(t_wall_total=time.perf_counter() - t0, solver_setup=setup)
        return _solution(nlp, x0, None, None, Status.FAILED, f"exception: {exc}", 0, timings)
    wall = time.perf_counter() - t0
    st = solver.stats()
    rs = str(st.get("return_status", "unknown"))
    if rs in ("Invalid_Option", "Invalid_Problem_Definition"):
        raise SolverError(f"IPOPT refused to run ({rs}); check SolverOptions {options}")
    status = Status.from_ipopt(rs)
    if observation.stalled and rs == "User_Requested_Stop":
        status = Status.STALLED
        rs = f"{rs} (stalled: {options.stall})"
    elif observation.timed_out and rs == "User_Requested_Stop":
        status = Status.MAX_TIME
        rs = f"{rs} ({_SPENT})"
    return _solution(
        nlp,
        np.asarray(res["x"], dtype=float).reshape(-1),
        np.asarray(res["lam_x"], dtype=float).reshape(-1),
        np.asarray(res["lam_g"], dtype=float).reshape(-1) * scale,
        status,
        rs,
        int(st.get("iter_count", 0)),
        _timings(st, wall, setup),
    )


def _fatrop(nlp: NLP, options: SolverOptions, x0: np.ndarray) -> Solution:
    """:func:`solve` with fatrop (primal start only; see :mod:`biped_opt.ocp.fatrop_solve`)."""
    r = fatrop_solve(nlp, options, x0, _row_scale(nlp, options, x0, None))
    return _solution(nlp, r.w, r.lam_x, r.lam_g, r.status, r.return_status, r.iterations, r.timings)
