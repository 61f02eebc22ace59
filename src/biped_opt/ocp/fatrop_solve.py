"""Solve a transcribed NLP with fatrop, casadi's structure-exploiting interior-point solver.

fatrop factorises the KKT system by a Riccati recursion over the stages of an OCP, so the NLP is
first rewritten in stage form (:mod:`biped_opt.ocp.stage_form`); the derivatives are the element
derivatives of that form (:mod:`biped_opt.ocp.structured`), handed to fatrop through the
function cache of its nlpsol.  One solver is kept per NLP structure and options; the variable
and row bounds of every call are those of the NLP being solved (NLPs of one structure differ in
them, e.g. a gait's stride and total duration follow its speed).

Two differences to the IPOPT path:

* a row whose variables are all fixed by their bounds (the total-duration row while both
  durations are fixed) is a constant; fatrop's Riccati recursion treats it as a rank-deficient
  equality (dual regularisation at every iteration, 1500 iterations without convergence on the
  rigid walk's first stage), so such a row is released when the start satisfies it and makes
  the solve infeasible when it does not;
* fatrop takes no dual start values and no iteration callback (no stall rule; the progress
  lines are read from its iteration log);
  its ``acceptable`` exit is switched off, so a success is a solve to ``tol``;
* fatrop can fail to return (see :data:`SILENCE_S`), so each call runs in a forked child
  process that is killed when its iteration log falls silent or at its time limit (status
  ``max_time``).
"""

from __future__ import annotations

import ctypes
import os
import pickle
import select
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import SolverError
from biped_opt.ocp import progress, time_budget
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import SolverOptions
from biped_opt.ocp.solution import Timings
from biped_opt.ocp.stage_form import StageForm, stage_form
from biped_opt.ocp.structured import NlpFunctions, element_derivatives, nlp_functions
from biped_opt.vocabulary import Status

__all__ = ["FatropResult", "clear_fatrop_solvers", "fatrop_solve", "time_limit"]


@dataclass
class FatropResult:
    """What a fatrop call gives back in the original NLP's terms."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    status: Status
    return_status: str
    iterations: int
    timings: Timings


@dataclass
class _Entry:
    form: StageForm
    functions: NlpFunctions
    solver: ca.Function
    row_cols: list[np.ndarray]
    setup_s: float


_SOLVERS: dict[tuple, _Entry] = {}

TIMEOUT_BASE_S = 60.0
TIMEOUT_PER_ITERATION_S = 1.0
PACE_MARGIN = 2.0
SILENCE_S = 30.0
"""A fatrop call runs in a forked child process that is killed when it printed no iteration
line for ``SILENCE_S`` seconds or ran longer than :func:`time_limit` (``max_wall_time`` when set):
on the rigid walk with (12, 4) or (8, 4) intervals fatrop 1.1.8 does not return from its first
iteration and does not answer SIGINT, while with (24, 8) it converges in 33 iterations of 0.2 s
(and on the soft walk's (48, 16) degree-5 mesh in 56 iterations of 3 s)."""


def time_limit(options: SolverOptions, pace: float | None = None) -> float:
    """How long [s] a fatrop call may run: ``options.max_wall_time`` when set, else
    ``TIMEOUT_BASE_S`` plus ``max_iter`` iterations at ``TIMEOUT_PER_ITERATION_S`` or, once
    the log has shown the pace [s per iteration], at ``PACE_MARGIN`` times that pace when it
    is slower: a call that keeps iterating is not cut short on a large mesh, and one that
    stops printing is caught by ``SILENCE_S``."""
    if options.max_wall_time is not None:
        return float(options.max_wall_time)
    per = TIMEOUT_PER_ITERATION_S
    if pace is not None:
        per = max(per, PACE_MARGIN * pace)
    return TIMEOUT_BASE_S + per * int(options.max_iter)


def _line_buffered_stdout() -> ctypes.CDLL | None:
    """Make C's stdout line-buffered (a pipe is block-buffered: the log would come in 4 kB
    pieces, and its tail never); the C library, or None where it cannot be reached."""
    try:
        libc = ctypes.CDLL(None)
        stdout = ctypes.c_void_p.in_dll(libc, "stdout")
        libc.setvbuf(stdout, None, 1, 0)  # _IOLBF
    except (OSError, ValueError, AttributeError):
        return None
    return libc


def _guarded(
    call: Callable[[], Any],
    limit: Callable[[], float],
    echo: bool,
    on_log: Callable[[str], None] | None = None,
) -> tuple[str, Any]:
    """``call()`` in a forked child whose standard output (fatrop's iteration log) comes back
    through a pipe (to this process's stdout when ``echo``, and to ``on_log`` in chunks):
    ("ok", value), ("error", message), ("timeout", None) or ("silent", None).  ``limit()`` is
    the time allowed [s from the start], asked again after every piece of the log.  Without
    ``os.fork`` the call runs in this process."""
    if not hasattr(os, "fork"):
        try:
            return "ok", call()
        except RuntimeError as exc:
            return "error", str(exc)
    read_fd, write_fd = os.pipe()
    log_read, log_write = os.pipe()
    sys.stdout.flush()
    pid = os.fork()
    if pid == 0:  # child: run, send, leave without running the parent's exit handlers
        os.close(read_fd)
        os.close(log_read)
        os.dup2(log_write, 1)
        # casadi prints through Python's sys.stdout, C code through C's: both into the pipe
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
        libc = _line_buffered_stdout()
        try:
            payload = pickle.dumps(("ok", call()))
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            payload = pickle.dumps(("error", str(exc)))
        sys.stdout.flush()
        if libc is not None:
            libc.fflush(None)  # os._exit does not flush C's buffers
        with os.fdopen(write_fd, "wb") as out:
            out.write(payload)
        os._exit(0)
    os.close(write_fd)
    os.close(log_write)
    chunks: list[bytes] = []
    start = heard = time.monotonic()
    try:
        with os.fdopen(read_fd, "rb", buffering=0) as inp, os.fdopen(log_read, "rb", 0) as log:
            streams = [inp, log]
            while inp in streams:
                now = time.monotonic()
                deadline = start + limit()
                wait = min(deadline - now, heard + SILENCE_S - now)
                ready = select.select(streams, [], [], max(wait, 0.0))[0] if wait > 0 else []
                if not ready:
                    os.kill(pid, signal.SIGKILL)
                    timed_out = time.monotonic() >= deadline - 1e-3
                    return ("timeout" if timed_out else "silent"), None
                for stream in ready:
                    chunk = stream.read(1 << 20)
                    if not chunk:
                        streams.remove(stream)
                    elif stream is log:
                        heard = time.monotonic()
                        text = chunk.decode(errors="replace")
                        if echo:
                            sys.stdout.write(text)
                        if on_log is not None:
                            on_log(text)
                    else:
                        chunks.append(chunk)
    except BaseException:  # an interrupt while waiting: the child must not outlive us
        os.kill(pid, signal.SIGKILL)
        raise
    finally:
        os.waitpid(pid, 0)
    if not chunks:
        return "error", "the fatrop process ended without a result"
    return pickle.loads(b"".join(chunks))


def clear_fatrop_solvers() -> None:
    """Forget the fatrop solvers (and stage forms) of all NLP structures."""
    _SOLVERS.clear()


def fatrop_options(options: SolverOptions) -> dict[str, Any]:
    """The ``fatrop`` sub-dictionary of the nlpsol options (the IPOPT-only fields are
    ignored: linear solver, barrier strategy, multiplier step rule, warm-start pushes).  fatrop
    always prints its iteration log, into a pipe; it is shown when ``print_level`` > 0.
    :attr:`SolverOptions.bound_push` sets fatrop's ``bound_push`` and ``bound_frac``."""
    opts = {
        "tol": float(options.tol),
        "constr_viol_tol": float(options.constr_viol_tol),
        "max_iter": int(options.max_iter),
        "mu_init": float(options.mu_init),
        "acceptable_iter": 2**30,
        "print_level": 5,  # iteration lines: the child's sign of life (see SILENCE_S)
    }
    if options.bound_push is not None:
        opts.update(bound_push=float(options.bound_push), bound_frac=float(options.bound_push))
    return opts


def _hessian_function(fns: NlpFunctions) -> ca.Function:
    """fatrop's ``nlp_hess_l``: (x, p, lam_f, lam_g) -> (grad of the Lagrangian, full Hessian)."""
    x, p = fns.x, fns.p
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", fns.g.numel())
    grad = fns.grad_f(x, p)[1]
    jac = fns.jac_g(x, p)[1]
    upper = fns.hess_lag(x, p, lam_f, lam_g)
    full = upper + ca.triu(upper, False).T
    return ca.Function(
        "nlp_hess_l", [x, p, lam_f, lam_g], [lam_f * grad + ca.mtimes(jac.T, lam_g), full]
    )


def _entry(nlp: NLP, options: SolverOptions) -> _Entry:
    opts = fatrop_options(options)
    key = (nlp.structure_key(), tuple(sorted(opts.items())))
    entry = _SOLVERS.get(key)
    if entry is not None:
        return entry
    t0 = time.perf_counter()
    form = stage_form(nlp)
    derivs = [element_derivatives(e, f"st{i}") for i, e in enumerate(form.elements)]
    fns = nlp_functions(derivs, form.order, form.n_y, int(nlp.c.numel()), form.n_g)
    cache = {
        "nlp_grad_f": ca.Function("nlp_grad_f", [fns.x, fns.p], [fns.grad_f(fns.x, fns.p)[1]]),
        "nlp_jac_g": fns.jac_g,
        "nlp_hess_l": _hessian_function(fns),
    }
    nlp_opts = {
        "structure_detection": "manual",
        "N": len(form.nx) - 1,
        "nx": form.nx,
        "nu": form.nu,
        "ng": form.ng,
        "fatrop": opts,
        "cache": cache,
        "print_time": False,
        "error_on_fail": False,
    }
    problem = {"x": fns.x, "p": fns.p, "f": fns.f, "g": fns.g}
    try:
        solver = ca.nlpsol("fatrop_solver", "fatrop", problem, nlp_opts)
    except RuntimeError as exc:
        raise SolverError(f"could not create the fatrop solver: {exc}") from None
    jsp = fns.jac_g.sparsity_out(1).T
    ci, ri = jsp.colind(), jsp.row()
    row_cols = [np.asarray(ri[ci[r] : ci[r + 1]], dtype=np.int64) for r in range(form.n_g)]
    entry = _Entry(form, fns, solver, row_cols, time.perf_counter() - t0)
    _SOLVERS[key] = entry
    return entry


def _released_rows(entry: _Entry, lby, uby, lbg, ubg, g0, tol: float) -> tuple[np.ndarray, bool]:
    """Rows whose variables are all fixed: released (True) when ``g0`` satisfies them; the
    flag is False when one of them is violated (the NLP is infeasible as bounded)."""
    fixed = lby == uby
    release = np.zeros(lbg.size, dtype=bool)
    feasible = True
    for r, cols in enumerate(entry.row_cols):
        if cols.size and np.all(fixed[cols]):
            release[r] = True
            if not lbg[r] - tol <= g0[r] <= ubg[r] + tol:
                feasible = False
    return release, feasible


def fatrop_solve(
    nlp: NLP, options: SolverOptions, x0: np.ndarray, row_scale: np.ndarray
) -> FatropResult:
    """Solve ``nlp`` from ``x0`` with fatrop (``row_scale``: the row scaling of the original
    rows, see :func:`~biped_opt.ocp.solver.row_scaling`)."""
    entry = _entry(nlp, options)
    form = entry.form
    scale = form.row_scale(row_scale)
    p = np.concatenate([nlp.c_value, scale])
    lby, uby = form.bounds(nlp.lbx, nlp.ubx)
    y0 = np.clip(form.y_from_w(x0), lby, uby)
    lbg, ubg = form.row_bounds(nlp.lbg, nlp.ubg)  # this NLP's bounds, not the form's first
    lbg, ubg = lbg * scale, ubg * scale
    g0 = np.asarray(entry.functions.jac_g(y0, p)[0], dtype=float).ravel()
    release, feasible = _released_rows(entry, lby, uby, lbg, ubg, g0, options.constr_viol_tol)
    if not feasible:
        return _result(
            nlp,
            form,
            y0,
            None,
            None,
            Status.INFEASIBLE,
            "fixed rows violated",
            0,
            Timings(t_wall_total=0.0, solver_setup=entry.setup_s),
            scale,
        )
    lbg[release], ubg[release] = -np.inf, np.inf

    def call() -> tuple[dict[str, np.ndarray], dict]:
        res = entry.solver(x0=y0, p=p, lbx=lby, ubx=uby, lbg=lbg, ubg=ubg)
        arrays = {k: np.asarray(res[k], dtype=float).ravel() for k in ("x", "lam_x", "lam_g")}
        return arrays, _plain(entry.solver.stats())

    t0 = time.perf_counter()
    bounds = (lby, uby, lbg, ubg, np.ones(lbg.size))
    end, started = time_budget.deadline(), time.monotonic()
    with progress.observing("fatrop", *bounds):
        log = progress.LogLines()

        def budget() -> float:
            limit = time_limit(options, log.pace())
            # the end of the time budget the call runs in, if any, comes first
            return limit if end is None else min(limit, max(0.0, end - started))

        kind, value = _guarded(call, budget, int(options.print_level) > 0, log.feed)
    wall = time.perf_counter() - t0
    limit = budget()
    if kind != "ok":
        timings = Timings(t_wall_total=wall, solver_setup=entry.setup_s)
        status = Status.MAX_TIME if kind in ("timeout", "silent") else Status.FAILED
        message = {
            "timeout": f"fatrop killed after {limit:.0f} s",
            "silent": f"fatrop killed after {SILENCE_S:.0f} s without an iteration",
        }.get(kind, str(value))
        return _result(nlp, form, y0, None, None, status, message, 0, timings, scale)
    res, st = value
    fs = st.get("fatrop", {})
    # fatrop counts its iteration 0 too (1501 at a cap of 1500); IPOPT's count does not
    iterations = max(int(fs.get("iterations_count", st.get("iter_count", 0))) - 1, 0)
    flag = int(fs.get("return_flag", -1))
    if st.get("success", False) and flag == 0:
        status = Status.OPTIMAL
    elif iterations >= int(options.max_iter):
        status = Status.MAX_ITER
    else:
        status = Status.FAILED
    timings = Timings(
        t_wall_total=wall,
        nlp_f=float(fs.get("eval_obj_time", 0.0)),
        nlp_g=float(fs.get("eval_cv_time", 0.0)),
        nlp_grad_f=float(fs.get("eval_grad_time", 0.0)),
        nlp_jac_g=float(fs.get("eval_jac_time", 0.0)),
        nlp_hess_l=float(fs.get("eval_hess_time", 0.0)),
        solver_setup=entry.setup_s,
    )
    lam_g = res["lam_g"].copy()
    lam_g[release] = 0.0
    return _result(
        nlp,
        form,
        res["x"],
        res["lam_x"],
        lam_g,
        status,
        f"fatrop return flag {flag}",
        iterations,
        timings,
        scale,
    )


def _result(nlp, form, y, lam_y, lam_gy, status, rs, iterations, timings, scale):
    lam_x = np.zeros(nlp.n_w) if lam_y is None else np.asarray(lam_y)[form.home]
    lam_g = np.zeros(nlp.n_g)
    if lam_gy is not None:
        orig = form.row_src >= 0
        lam_g[form.row_src[orig]] = (form.sign * np.asarray(lam_gy) * scale)[orig]
    return FatropResult(form.w_from_y(y), lam_x, lam_g, status, rs, iterations, timings)


def _plain(value: Any) -> Any:
    """``value`` (a casadi stats dictionary) with only picklable Python values."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    return str(value)
