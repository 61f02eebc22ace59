"""The IPOPT solvers of NLP structures and what the solver keeps about each NLP.

Solvers, derivative functions and element sets are kept per thread (a casadi Function's work
memory is not shared between threads) by NLP structure (:meth:`NLP.structure_key`), so problems
of one structure (a gait at another speed or clearance value) reuse the solver, whose creation
(mostly the derivatives' generation) costs about 9 s for a (24, 8) walk, while a warm-started
solve takes well under a second.  What the solver learns about one NLP object (its row scaling,
how its last solver was obtained) is a :class:`SolverState` kept beside it, not on it, for as
long as the NLP lives.
"""

from __future__ import annotations

import os
import threading
import time
import warnings
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import SolverError
from biped_opt.ocp import progress
from biped_opt.ocp.blas_threads import limit_blas_threads
from biped_opt.ocp.element_set import ElementSet
from biped_opt.ocp.fatrop_solve import clear_fatrop_solvers
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import Hessian, SolverOptions

__all__ = [
    "SolverState",
    "cache_dir",
    "cached_solver",
    "clear_solver_cache",
    "clear_solver_states",
    "install_solver",
    "nlpsol",
    "solver_setup",
    "solver_state",
]

_CACHE_SIZE = 8


@dataclass
class SolverState:
    """What the solver keeps about one NLP object.

    Attributes:
        row_scale: the row equilibration of g computed at the NLP's first start point (None
            before a solve with ``constraint_scaling``); later solves of the NLP reuse it.
        setup: how the last solver of the NLP was obtained: ``source`` (memory | disk |
            generated), ``engine`` (elements | expanded), ``compiled`` (elements engine),
            ``setup_s`` [s] and, for newly generated element derivatives, ``derivatives_s`` [s].
    """

    row_scale: np.ndarray | None = None
    setup: dict[str, Any] = field(default_factory=dict)


_STATES: weakref.WeakKeyDictionary[NLP, SolverState] = weakref.WeakKeyDictionary()
_STATES_LOCK = threading.Lock()


def solver_state(nlp: NLP) -> SolverState:
    """The :class:`SolverState` of ``nlp`` (a new, empty one before its first solve)."""
    with _STATES_LOCK:
        state = _STATES.get(nlp)
        if state is None:
            state = _STATES[nlp] = SolverState()
        return state


def solver_setup(nlp: NLP) -> dict[str, Any]:
    """How the last solver of ``nlp`` was obtained (see :attr:`SolverState.setup`)."""
    return solver_state(nlp).setup


def clear_solver_states() -> None:
    """Forget the row scalings and setup records of all NLPs (a later solve of an NLP computes
    its row scaling again, at that solve's start point)."""
    with _STATES_LOCK:
        _STATES.clear()


class _Caches(threading.local):
    """Per-thread caches: ``solvers`` by (NLP structure, resolved options, warm);
    ``derivatives`` (gradient, constraint Jacobian, Lagrangian Hessian) by NLP structure,
    reused by a solver with other IPOPT options (cold vs warm start); ``elements`` by
    structure; ``compiled``: whether a cached solver uses the compiled library."""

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
        return _CACHES.solvers.get((key, options.nlpsol_key(), warm))
    for (structure, _, w), solver in reversed(_CACHES.solvers.items()):
        if structure == key and w == warm:
            return solver
    return None


def install_solver(nlp: NLP, options: SolverOptions, warm: bool, solver: ca.Function) -> None:
    """Make :func:`~biped_opt.ocp.solve` use ``solver`` (same inputs as the solvers made here:
    ``p = [c; D]``) for ``nlp``'s structure with ``options`` in this thread (e.g. a compiled
    one)."""
    _remember(_CACHES.solvers, (nlp.structure_key(), options.nlpsol_key(), warm), solver)


def clear_solver_cache() -> None:
    """Forget the solvers, derivative functions and element sets (with their compiled
    libraries) this thread keeps, and the fatrop solvers.  The per-NLP :class:`SolverState`
    stays (see :func:`clear_solver_states`)."""
    clear_fatrop_solvers()
    _CACHES.solvers.clear()
    _CACHES.derivatives.clear()
    _CACHES.elements.clear()
    _CACHES.compiled.clear()


def nlpsol(nlp: NLP, options: SolverOptions, warm: bool) -> ca.Function:
    """The nlpsol of the NLP's structure (``options`` resolved), from this thread's cache, the
    disk cache or new; records how in :func:`solver_setup`.  Sets the threads of casadi's
    OpenBLAS first (:func:`~biped_opt.ocp.blas_threads.limit_blas_threads`)."""
    t0 = time.perf_counter()
    limit_blas_threads()
    structure = nlp.structure_key()
    key = (structure, options.nlpsol_key(), warm)
    if options.derivatives == "elements" and nlp.elements is not None:
        return _element_nlpsol(nlp, options, warm, key, t0)
    solver = _CACHES.solvers.get(key)
    if solver is not None:
        _set_setup(nlp, source="memory", engine="expanded", setup_s=time.perf_counter() - t0)
        return solver
    opts = _nlpsol_options(nlp, options, warm)
    opts["expand"] = bool(options.expand)
    dkey = (structure, bool(options.expand), options.hessian)
    derivatives = _CACHES.derivatives.get(dkey)
    source = "memory"
    if derivatives is None:
        derivatives = _load_derivatives(dkey, options.cache_dir)
        source = "disk"
    if derivatives is not None:
        opts.update(derivatives)
    else:
        source = "generated"
        progress.note(f"creating the IPOPT solver of a new NLP ({nlp.n_w} variables)")
    d = type(nlp.w).sym("row_scale", nlp.n_g)
    problem = {"x": nlp.w, "p": ca.vertcat(nlp.c, d), "f": nlp.f, "g": nlp.g * d}
    solver = _create(problem, opts)
    if derivatives is None:
        names = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g"}
        if options.hessian is Hessian.EXACT:
            names["hess_lag"] = "nlp_hess_l"
        derivatives = {
            opt: solver.get_function(fn) for opt, fn in names.items() if solver.has_function(fn)
        }
        _save_derivatives(dkey, derivatives, options.cache_dir)
    _remember(_CACHES.derivatives, dkey, derivatives)
    _remember(_CACHES.solvers, key, solver)
    _set_setup(nlp, source=source, engine="expanded", setup_s=time.perf_counter() - t0)
    return solver


def _set_setup(nlp: NLP, **record: Any) -> None:
    solver_state(nlp).setup = record


def _create(problem: dict, opts: dict) -> ca.Function:
    try:
        return ca.nlpsol("ipopt_solver", "ipopt", problem, opts)
    except RuntimeError as exc:
        raise SolverError(f"could not create the IPOPT solver: {exc}") from None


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
    folder = _compiled_dir(options.cache_dir)
    elements.refresh(options.compile, folder, options.compiler)
    compiled = elements.compiled(options.compile)
    solver = _CACHES.solvers.get(key)
    if solver is not None and _CACHES.compiled.get(key) == compiled:
        setup_s = time.perf_counter() - t0
        _set_setup(nlp, source="memory", engine="elements", compiled=compiled, setup_s=setup_s)
        return solver
    fns = elements.functions(options.compile)
    opts = _nlpsol_options(nlp, options, warm)
    opts.update(grad_f=fns.grad_f, jac_g=fns.jac_g)
    if options.hessian is Hessian.EXACT:
        opts["hess_lag"] = fns.hess_lag
    solver = _create({"x": fns.x, "p": fns.p, "f": fns.f, "g": fns.g}, opts)
    _remember(_CACHES.solvers, key, solver)
    _remember(_CACHES.compiled, key, compiled)
    _set_setup(
        nlp,
        source=source,
        engine="elements",
        compiled=compiled,
        setup_s=time.perf_counter() - t0,
        derivatives_s=elements.generate_s,
    )
    return solver


def _compiled_dir(folder: Path | None) -> Path | None:
    """The compiled libraries' folder under a cache folder (None: codegen's default)."""
    return Path(folder) / "compiled" if folder is not None else None


def cache_dir(options: SolverOptions | None = None) -> Path | None:
    """The folder of the derivative cache: ``options.cache_dir`` resolved (by default
    ``$BIPED_OPT_CACHE``, see :data:`~biped_opt.ocp.options.CACHE_ENV`), or None when unset.
    Measured on the rigid (24, 8) walk: generating the derivatives takes about 10 s, loading
    them 4 s; they take about 0.5 GB per structure."""
    folder = (options or SolverOptions()).resolved().cache_dir
    return Path(folder) if folder is not None else None


def _cache_files(dkey: tuple, folder: Path | None) -> dict[str, Path] | None:
    if folder is None:
        return None
    folder = Path(folder)
    structure, expand, hessian = dkey
    stem = f"{structure}-{'sx' if expand else 'mx'}-{hessian.value}"
    names = ("grad_f", "jac_g") + (("hess_lag",) if hessian is Hessian.EXACT else ())
    return {n: folder / f"{stem}.{n}.casadi" for n in names}


def _load_derivatives(dkey: tuple, folder: Path | None) -> dict[str, ca.Function] | None:
    files = _cache_files(dkey, folder)
    if files is None or not all(f.exists() for f in files.values()):
        return None
    try:
        return {n: ca.Function.load(str(f)) for n, f in files.items()}
    except RuntimeError:  # a truncated or foreign file: regenerate (and overwrite)
        return None


def _save_derivatives(
    dkey: tuple, derivatives: dict[str, ca.Function], folder: Path | None
) -> None:
    files = _cache_files(dkey, folder)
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
