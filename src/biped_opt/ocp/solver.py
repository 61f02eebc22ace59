"""Solve a transcribed NLP with IPOPT through ``casadi.nlpsol`` (paper section 2.6)."""

from __future__ import annotations

import os
import threading
import time
import warnings
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Literal, get_args

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError, SolverError
from biped_opt.ocp import progress
from biped_opt.ocp.element_set import ElementSet
from biped_opt.ocp.solution import PhaseTrajectory, Solution, Status, Timings
from biped_opt.ocp.transcription import NLP, Block

__all__ = [
    "CACHE_ENV",
    "ENGINE_ENV",
    "Hessian",
    "SolverOptions",
    "cache_dir",
    "cached_solver",
    "clear_solver_cache",
    "guess_from_solution",
    "install_solver",
    "solve",
]


class Hessian(Enum):
    """Hessian of the Lagrangian used by IPOPT."""

    EXACT = "exact"
    LIMITED_MEMORY = "limited-memory"


AlphaForY = Literal[
    "primal", "bound-mult", "min", "max", "full", "min-dual-infeas", "safer-min-dual-infeas"
]
ALPHA_FOR_Y: tuple[str, ...] = get_args(AlphaForY)
"""IPOPT's step sizes for the constraint multipliers (option ``alpha_for_y``)."""


ENGINE_ENV = "BIPED_OPT_ENGINE"
"""Environment variable with the default of :attr:`SolverOptions.derivatives` and, after a
comma, of :attr:`SolverOptions.compile` (e.g. ``expanded`` or ``elements,off``); unset:
``elements,background``."""


def _env_default(part: int) -> str:
    given = [v.strip() for v in os.environ.get(ENGINE_ENV, "").split(",")]
    defaults = ("elements", "background")
    return given[part] if len(given) > part and given[part] else defaults[part]


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT options (all are passed to IPOPT; ``extra`` adds raw ones, e.g.
    ``(("mu_strategy", "adaptive"),)``).

    The ``warm_start_*`` values are used only when :func:`solve` gets dual values to start
    from (IPOPT's ``warm_start_init_point``).

    ``derivatives``: ``"elements"`` generates the derivatives per element of the NLP (one
    collocation interval, one path-constraint point, ...) and maps them
    (:mod:`biped_opt.ocp.structured`); ``"expanded"`` lets casadi differentiate the whole NLP
    graph, expanded to SX when ``expand`` (the engine before the element derivatives; also the
    fallback of an NLP without elements).  ``compile``: the element functions are compiled to C
    in a background process and used once in the cache (``"background"``), compiled before the
    solve (``"wait"``) or never (``"off"``); see :mod:`biped_opt.ocp.codegen`.  Both defaults
    come from ``$BIPED_OPT_ENGINE`` (see :data:`ENGINE_ENV`).

    ``constraint_scaling`` equilibrates the rows of g at the first start point of the NLP (see
    :func:`row_scaling`; the duals a Solution reports are those of the unscaled g);
    ``objective_scaling`` is IPOPT's ``obj_scaling_factor``; ``alpha_for_y`` is IPOPT's step
    size rule for the constraint multipliers (one of :data:`ALPHA_FOR_Y`).
    """

    linear_solver: Literal["mumps", "spral"] = "mumps"
    max_iter: int = 3000
    tol: float = 1e-8
    acceptable_tol: float = 1e-6
    acceptable_iter: int = 15
    constr_viol_tol: float = 1e-8
    print_level: int = 0
    hessian: Hessian = Hessian.EXACT
    mu_init: float = 0.1
    mu_strategy: Literal["monotone", "adaptive"] = "monotone"
    alpha_for_y: AlphaForY = "primal"
    warm_start_mu_init: float = 1e-6
    warm_start_bound_push: float = 1e-9
    warm_start_mult_bound_push: float = 1e-9
    max_wall_time: float | None = None
    expand: bool = True
    derivatives: Literal["elements", "expanded"] = field(default_factory=lambda: _env_default(0))
    compile: Literal["background", "wait", "off"] = field(default_factory=lambda: _env_default(1))
    constraint_scaling: bool = False
    objective_scaling: float = 1.0
    extra: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.linear_solver not in ("mumps", "spral"):
            raise SolverError(
                f"linear_solver must be 'mumps' or 'spral', got {self.linear_solver!r}"
            )
        if self.mu_strategy not in ("monotone", "adaptive"):
            raise SolverError(
                f"mu_strategy must be 'monotone' or 'adaptive', got {self.mu_strategy!r}"
            )
        if self.alpha_for_y not in ALPHA_FOR_Y:
            raise SolverError(
                f"alpha_for_y must be one of {list(ALPHA_FOR_Y)}, got {self.alpha_for_y!r}"
            )
        if self.derivatives not in ("elements", "expanded"):
            raise SolverError(
                f"derivatives must be 'elements' or 'expanded', got {self.derivatives!r}"
            )
        if self.compile not in ("background", "wait", "off"):
            raise SolverError(
                f"compile must be 'background', 'wait' or 'off', got {self.compile!r}"
            )
        if not isinstance(self.hessian, Hessian):
            raise SolverError(
                f"hessian must be a Hessian member ({[h.name for h in Hessian]}),"
                f" got {self.hessian!r}"
            )

    def ipopt(self, warm: bool) -> dict[str, Any]:
        """The ``ipopt`` sub-dictionary of the nlpsol options."""
        opts: dict[str, Any] = {
            "linear_solver": self.linear_solver,
            "max_iter": int(self.max_iter),
            "tol": float(self.tol),
            "acceptable_tol": float(self.acceptable_tol),
            "acceptable_iter": int(self.acceptable_iter),
            "constr_viol_tol": float(self.constr_viol_tol),
            "print_level": int(self.print_level),
            "hessian_approximation": self.hessian.value,
            "mu_init": float(self.mu_init),
            "mu_strategy": self.mu_strategy,
            "alpha_for_y": self.alpha_for_y,
            "obj_scaling_factor": float(self.objective_scaling),
            "sb": "yes",
        }
        if self.max_wall_time is not None:
            opts["max_wall_time"] = float(self.max_wall_time)
        if warm:
            opts.update(
                warm_start_init_point="yes",
                mu_init=float(self.warm_start_mu_init),
                warm_start_bound_push=float(self.warm_start_bound_push),
                warm_start_mult_bound_push=float(self.warm_start_mult_bound_push),
                warm_start_slack_bound_push=float(self.warm_start_bound_push),
                warm_start_bound_frac=float(self.warm_start_bound_push),
                warm_start_slack_bound_frac=float(self.warm_start_bound_push),
            )
        opts.update(dict(self.extra))
        return opts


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


_CACHE_SIZE = 8


class _Caches(threading.local):
    """Per-thread caches (a casadi Function's work memory is not shared between threads).

    ``solvers``: IPOPT solvers by (NLP structure, options, warm).  Problems of one structure (a
    gait at another speed or clearance value) reuse the solver, whose creation (mostly the
    derivatives' generation) costs about 9 s for a (24, 8) walk, while a warm-started solve
    takes well under a second.  ``derivatives``: gradient, constraint Jacobian and Hessian of
    the Lagrangian by NLP structure, reused by a solver with other IPOPT options (cold vs warm
    start)."""

    def __init__(self) -> None:
        self.solvers: dict[tuple, ca.Function] = {}
        self.derivatives: dict[tuple, Any] = {}
        self.elements: dict[str, ElementSet] = {}
        self.compiled: dict[tuple, bool] = {}


_CACHES = _Caches()


def _remember(cache: dict, key: tuple, value: Any) -> None:
    cache.pop(key, None)
    cache[key] = value
    while len(cache) > _CACHE_SIZE:
        cache.pop(next(iter(cache)))


def cached_solver(
    nlp: NLP, options: SolverOptions | None = None, warm: bool = False
) -> ca.Function | None:
    """The IPOPT solver this thread keeps for ``nlp``'s structure and ``options`` (any options
    when None; None if no solver was created yet); its functions (``nlp_jac_g``,
    ``nlp_hess_l``) give the NLP's sparsity."""
    key = nlp.structure_key()
    if options is not None:
        return _CACHES.solvers.get((key, options, warm))
    for (structure, _, w), solver in reversed(_CACHES.solvers.items()):
        if structure == key and w == warm:
            return solver
    return None


def install_solver(nlp: NLP, options: SolverOptions, warm: bool, solver: ca.Function) -> None:
    """Make :func:`solve` use ``solver`` (same inputs as the solvers made here: ``p = [c; D]``)
    for ``nlp``'s structure with ``options`` in this thread (e.g. a compiled one)."""
    _remember(_CACHES.solvers, (nlp.structure_key(), options, warm), solver)


def clear_solver_cache() -> None:
    """Forget the solvers and derivative functions this thread keeps."""
    _CACHES.solvers.clear()
    _CACHES.derivatives.clear()
    _CACHES.elements.clear()
    _CACHES.compiled.clear()


def _solver(
    nlp: NLP, options: SolverOptions, warm: bool, x0: np.ndarray
) -> tuple[ca.Function, np.ndarray, float]:
    """The IPOPT solver of ``nlp`` and its row scaling vector; the last value is the time spent
    getting both [s] (near 0 when the solver came from the cache and the scaling is known).

    The solver's parameter vector is ``[c; D]``: the NLP constants and the row scaling D, so
    the same solver serves every NLP of the same structure with its own constants and scaling.
    """
    t0 = time.perf_counter()
    solver = _nlpsol(nlp, options, warm)
    if options.constraint_scaling and nlp.n_g:
        scale = getattr(nlp, "_row_scale", None)
        if scale is None:
            jac = solver.get_function("nlp_jac_g") if solver.has_function("nlp_jac_g") else None
            scale = row_scaling(nlp, x0, jac)
            nlp._row_scale = scale
    else:
        scale = np.ones(nlp.n_g)
    return solver, scale, time.perf_counter() - t0


def _nlpsol(nlp: NLP, options: SolverOptions, warm: bool) -> ca.Function:
    """The nlpsol of the NLP's structure, from this thread's cache, the disk cache or new."""
    t0 = time.perf_counter()
    structure = nlp.structure_key()
    key = (structure, options, warm)
    if options.derivatives == "elements" and nlp.elements is not None:
        return _element_nlpsol(nlp, options, warm, key, t0)
    solver = _CACHES.solvers.get(key)
    if solver is not None:
        nlp.solver_setup = {
            "source": "memory",
            "engine": "expanded",
            "setup_s": time.perf_counter() - t0,
        }
        return solver
    opts: dict[str, Any] = {
        "ipopt": options.ipopt(warm),
        "print_time": False,
        "record_time": True,
        "error_on_fail": False,
        "expand": bool(options.expand),
        "iteration_callback": progress.iteration_callback(
            nlp.n_w, nlp.n_g, nlp.c.numel() + nlp.n_g
        ),
    }
    dkey = (structure, bool(options.expand), options.hessian)
    derivatives = _CACHES.derivatives.get(dkey)
    source = "memory"
    if derivatives is None:
        derivatives = _load_derivatives(dkey)
        source = "disk"
    if derivatives is not None:
        opts.update(derivatives)
    else:
        source = "generated"
        progress.note(f"creating the IPOPT solver of a new NLP ({nlp.n_w} variables)")
    d = type(nlp.w).sym("row_scale", nlp.n_g)
    problem = {"x": nlp.w, "p": ca.vertcat(nlp.c, d), "f": nlp.f, "g": nlp.g * d}
    try:
        solver = ca.nlpsol("ipopt_solver", "ipopt", problem, opts)
    except RuntimeError as exc:
        raise SolverError(f"could not create the IPOPT solver: {exc}") from None
    if derivatives is None:
        names = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g"}
        if options.hessian is Hessian.EXACT:
            names["hess_lag"] = "nlp_hess_l"
        derivatives = {
            opt: solver.get_function(fn) for opt, fn in names.items() if solver.has_function(fn)
        }
        _save_derivatives(dkey, derivatives)
    _remember(_CACHES.derivatives, dkey, derivatives)
    _remember(_CACHES.solvers, key, solver)
    nlp.solver_setup = {"source": source, "engine": "expanded", "setup_s": time.perf_counter() - t0}
    return solver


def _nlpsol_options(nlp: NLP, options: SolverOptions, warm: bool) -> dict[str, Any]:
    return {
        "ipopt": options.ipopt(warm),
        "print_time": False,
        "record_time": True,
        "error_on_fail": False,
        "iteration_callback": progress.iteration_callback(
            nlp.n_w, nlp.n_g, nlp.c.numel() + nlp.n_g
        ),
    }


def _element_nlpsol(
    nlp: NLP, options: SolverOptions, warm: bool, key: tuple, t0: float
) -> ca.Function:
    """The nlpsol over the element derivatives of ``nlp`` (compiled ones when in the cache)."""
    structure = key[0]
    elements = _CACHES.elements.get(structure)
    source = "memory"
    if elements is None:
        elements = ElementSet(nlp)
        _remember(_CACHES.elements, structure, elements)
        source = "generated"
    elements.refresh(options.compile)
    compiled = elements.compiled(options.compile)
    solver = _CACHES.solvers.get(key)
    if solver is not None and _CACHES.compiled.get(key) == compiled:
        nlp.solver_setup = {
            "source": "memory",
            "engine": "elements",
            "compiled": compiled,
            "setup_s": time.perf_counter() - t0,
        }
        return solver
    fns = elements.functions(options.compile)
    opts = _nlpsol_options(nlp, options, warm)
    opts.update(grad_f=fns.grad_f, jac_g=fns.jac_g)
    if options.hessian is Hessian.EXACT:
        opts["hess_lag"] = fns.hess_lag
    problem = {"x": fns.x, "p": fns.p, "f": fns.f, "g": fns.g}
    try:
        solver = ca.nlpsol("ipopt_solver", "ipopt", problem, opts)
    except RuntimeError as exc:
        raise SolverError(f"could not create the IPOPT solver: {exc}") from None
    _remember(_CACHES.solvers, key, solver)
    _remember(_CACHES.compiled, key, compiled)
    nlp.solver_setup = {
        "source": source,
        "engine": "elements",
        "compiled": compiled,
        "setup_s": time.perf_counter() - t0,
        "derivatives_s": elements.generate_s,
    }
    return solver


CACHE_ENV = "BIPED_OPT_CACHE"
"""Environment variable naming a folder where the derivative functions of every NLP structure
are kept between processes (unset: only in memory).  Measured on the rigid (24, 8) walk:
generating them takes about 10 s, loading them 4 s; they take about 0.5 GB per structure."""


def cache_dir() -> Path | None:
    """The folder of the derivative cache (``$BIPED_OPT_CACHE``), or None when it is unset."""
    env = os.environ.get(CACHE_ENV, "").strip()
    return Path(env).expanduser() if env else None


def _cache_files(dkey: tuple) -> dict[str, Path] | None:
    folder = cache_dir()
    if folder is None:
        return None
    structure, expand, hessian = dkey
    stem = f"{structure}-{'sx' if expand else 'mx'}-{hessian.value}"
    names = ("grad_f", "jac_g") + (("hess_lag",) if hessian is Hessian.EXACT else ())
    return {n: folder / f"{stem}.{n}.casadi" for n in names}


def _load_derivatives(dkey: tuple) -> dict[str, ca.Function] | None:
    files = _cache_files(dkey)
    if files is None or not all(f.exists() for f in files.values()):
        return None
    try:
        return {n: ca.Function.load(str(f)) for n, f in files.items()}
    except RuntimeError:  # a truncated or foreign file: regenerate (and overwrite)
        return None


def _save_derivatives(dkey: tuple, derivatives: dict[str, ca.Function]) -> None:
    files = _cache_files(dkey)
    if files is None or set(files) != set(derivatives):
        return
    folder = next(iter(files.values())).parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name, path in files.items():
            tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
            derivatives[name].save(str(tmp))
            os.replace(tmp, path)  # atomic: a reader never sees a partial file
    except OSError as exc:
        warnings.warn(f"could not write the derivative cache in {folder}: {exc}", stacklevel=3)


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
        options: :class:`SolverOptions` (default MUMPS, exact Hessian).
        initial_guess: None (``nlp.guess``), a full decision vector, or a :class:`Solution`
            (resampled if its discretisation differs, see :func:`guess_from_solution`).
        warm_start: a :class:`Solution` of the same NLP layout: its primal values (unless
            ``initial_guess`` is given) and, when present, its duals ``lam_x``, ``lam_g`` are
            used with IPOPT's ``warm_start_init_point``.
    """
    options = options or SolverOptions()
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
    warm = lam_x0 is not None and lam_g0 is not None
    x0 = np.clip(x0, nlp.lbx, nlp.ubx)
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
    try:
        with progress.observing(label, nlp.lbx, nlp.ubx, nlp.lbg, nlp.ubg, scale):
            res = solver(**args)
    except RuntimeError as exc:  # evaluation error inside the solve: report, do not raise
        wall = time.perf_counter() - t0
        return _solution(
            nlp,
            x0,
            None,
            None,
            Status.FAILED,
            f"exception: {exc}",
            0,
            Timings(t_wall_total=wall, solver_setup=setup),
        )
    wall = time.perf_counter() - t0
    st = solver.stats()
    rs = str(st.get("return_status", "unknown"))
    if rs in ("Invalid_Option", "Invalid_Problem_Definition"):
        raise SolverError(f"IPOPT refused to run ({rs}); check SolverOptions {options}")
    timings = Timings(
        t_wall_total=float(st.get("t_wall_total", wall)),
        nlp_f=float(st.get("t_wall_nlp_f", 0.0)),
        nlp_g=float(st.get("t_wall_nlp_g", 0.0)),
        nlp_grad_f=float(st.get("t_wall_nlp_grad_f", 0.0)),
        nlp_jac_g=float(st.get("t_wall_nlp_jac_g", 0.0)),
        nlp_hess_l=float(st.get("t_wall_nlp_hess_l", 0.0)),
        solver_setup=setup,
    )
    w = np.asarray(res["x"], dtype=float).reshape(-1)
    return _solution(
        nlp,
        w,
        np.asarray(res["lam_x"], dtype=float).reshape(-1),
        np.asarray(res["lam_g"], dtype=float).reshape(-1) * scale,
        Status.from_ipopt(rs),
        rs,
        int(st.get("iter_count", 0)),
        timings,
    )
