"""IPOPT options of :func:`biped_opt.ocp.solve` and the engine, cache and compiler choices.

Four options default to an environment variable, read when the options are resolved (by
:meth:`SolverOptions.resolved`, which :func:`~biped_opt.ocp.solve` calls when it gets the
solver), never at import: ``derivatives`` and ``compile`` (``$BIPED_OPT_ENGINE``; ``compile``
also ``$BIPED_OPT_COMPILE=0``), ``cache_dir`` (``$BIPED_OPT_CACHE``) and ``compiler``
(``$BIPED_OPT_CC``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from enum import Enum
from pathlib import Path
from typing import Any, Literal, get_args

from biped_opt.errors import SolverError
from biped_opt.ocp.codegen import CC_ENV, COMPILE_ENV
from biped_opt.ocp.stall import StallRule

__all__ = [
    "ALPHA_FOR_Y",
    "CACHE_ENV",
    "CC_ENV",
    "COMPILE_ENV",
    "ENGINE_ENV",
    "Hessian",
    "SolverOptions",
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

DERIVATIVES = ("elements", "expanded")
NLP_SOLVERS = ("ipopt", "fatrop")
COMPILE_MODES = ("background", "wait", "off")

ENGINE_ENV = "BIPED_OPT_ENGINE"
"""Environment variable with the default of :attr:`SolverOptions.derivatives` and, after a
comma, of :attr:`SolverOptions.compile` (e.g. ``expanded`` or ``elements,off``); unset:
``elements,background``."""

CACHE_ENV = "BIPED_OPT_CACHE"
"""Environment variable with the default of :attr:`SolverOptions.cache_dir`."""


def _engine_default(part: int) -> str:
    given = [v.strip() for v in os.environ.get(ENGINE_ENV, "").split(",")]
    defaults = ("elements", "background")
    return given[part] if len(given) > part and given[part] else defaults[part]


def _check_choice(name: str, value: Any, valid: tuple) -> None:
    if value is not None and value not in valid:
        raise SolverError(f"{name} must be one of {list(valid)}, got {value!r}")


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT options (all are passed to IPOPT; ``extra`` adds raw ones, e.g.
    ``(("mu_strategy", "adaptive"),)``) and the choices of derivative engine, caches and
    compiler (``derivatives``, ``compile``, ``cache_dir``, ``compiler``: None reads the
    environment variable named in the field's description when the solver is made).

    The ``warm_start_*`` values are used only when :func:`solve` gets dual values to start
    from (IPOPT's ``warm_start_init_point``).

    ``constraint_scaling`` equilibrates the rows of g at the first start point of the NLP (see
    :func:`~biped_opt.ocp.solver.row_scaling`; the duals a Solution reports are those of the
    unscaled g); ``objective_scaling`` is IPOPT's ``obj_scaling_factor``; ``alpha_for_y`` is
    IPOPT's step size rule for the constraint multipliers (one of :data:`ALPHA_FOR_Y`).
    """

    nlp_solver: Literal["ipopt", "fatrop"] = "ipopt"
    """``"ipopt"``, or ``"fatrop"``: casadi's Riccati-based interior-point solver on the NLP in
    stage form (:mod:`biped_opt.ocp.fatrop_solve`; it uses ``tol``, ``constr_viol_tol``,
    ``max_iter``, ``mu_init`` and ``print_level`` and ignores the IPOPT-only fields)."""
    linear_solver: Literal["mumps", "spral"] = "mumps"
    first_solver: Literal["ipopt", "fatrop"] | None = None
    """Solver of the first attempt of a staged solve started without a dual warm start
    (:attr:`~biped_opt.ocp.stage_attempts.StagedSettings.first_solver`; a single :func:`solve`
    ignores it).  None: the caller's default; gait solves start running with fatrop and walking with
    IPOPT (:data:`biped_opt.gaits.solve.FIRST_SOLVER`)."""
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
    bound_push: float | None = None
    """How far IPOPT moves a start without dual values into the interior of its bounds (its
    ``bound_push``, ``bound_frac`` and the slack variants, relative to max(1, |bound|)) [-].
    None: IPOPT's default, 1e-2.  A start that is a solution of a neighbouring problem (another
    mesh) is best pushed very little: at 1e-2 a clearance row of 0.01 m gets a slack of 0.01 m,
    which can move the solve to another local optimum (:data:`biped_opt.gaits.solve.
    PRIMAL_START_BOUND_PUSH`)."""
    max_wall_time: float | None = None
    expand: bool = True
    derivatives: Literal["elements", "expanded"] | None = None
    """``"elements"`` generates the derivatives per element of the NLP (one collocation
    interval, one path-constraint point, ...) and maps them (:mod:`biped_opt.ocp.structured`);
    ``"expanded"`` lets casadi differentiate the whole NLP graph, expanded to SX when
    ``expand`` (also the fallback of an NLP without elements).  None: the first part of
    ``$BIPED_OPT_ENGINE`` (:data:`ENGINE_ENV`), else ``"elements"``."""
    compile: Literal["background", "wait", "off"] | None = None
    """The element functions are compiled to C in a background process and used once in the
    cache (``"background"``), compiled before the solve (``"wait"``) or never (``"off"``); see
    :mod:`biped_opt.ocp.codegen`.  None: ``"off"`` when ``$BIPED_OPT_COMPILE`` is ``0``
    (:data:`COMPILE_ENV`), else the second part of ``$BIPED_OPT_ENGINE``, else
    ``"background"``."""
    cache_dir: str | Path | None = None
    """Folder of the caches kept between processes: the derivative functions of the expanded
    engine (in the folder itself) and the compiled element libraries (in ``compiled/``).  None:
    ``$BIPED_OPT_CACHE`` (:data:`CACHE_ENV`); when that is unset too the derivatives stay in
    memory and the libraries go to ``$XDG_CACHE_HOME/biped_opt/compiled`` (default
    ``~/.cache``)."""
    compiler: str | None = None
    """The C compiler of the element functions (a name on PATH or a path; ``""``: none, never
    compile).  None: ``""`` when ``$BIPED_OPT_COMPILE`` is ``0`` (the variable switches
    compilation off whatever ``compile`` says), else ``$BIPED_OPT_CC`` (:data:`CC_ENV`), else
    ``cc``, else ``gcc`` on PATH."""
    constraint_scaling: bool = False
    objective_scaling: float = 1.0
    stall: StallRule | None = None
    """Stop a call that has stopped making progress (:class:`~biped_opt.ocp.stall.StallRule`;
    its status is then ``stalled``); None: run to IPOPT's own termination."""
    extra: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        _check_choice("nlp_solver", self.nlp_solver, NLP_SOLVERS)
        _check_choice("first_solver", self.first_solver, NLP_SOLVERS)
        _check_choice("linear_solver", self.linear_solver, ("mumps", "spral"))
        _check_choice("mu_strategy", self.mu_strategy, ("monotone", "adaptive"))
        _check_choice("alpha_for_y", self.alpha_for_y, ALPHA_FOR_Y)
        _check_choice("derivatives", self.derivatives, DERIVATIVES)
        _check_choice("compile", self.compile, COMPILE_MODES)
        if self.stall is not None and not isinstance(self.stall, StallRule):
            raise SolverError(f"stall must be a StallRule or None, got {self.stall!r}")
        if self.bound_push is not None and not 0.0 < self.bound_push <= 0.5:
            raise SolverError(
                f"bound_push must lie in (0, 0.5] (a fraction of the bounds; None: IPOPT's "
                f"1e-2), got {self.bound_push!r}"
            )
        if not isinstance(self.hessian, Hessian):
            raise SolverError(
                f"hessian must be a Hessian member ({[h.name for h in Hessian]}),"
                f" got {self.hessian!r}"
            )

    def resolved(self) -> SolverOptions:
        """These options with ``derivatives``, ``compile``, ``cache_dir`` and ``compiler``
        given: the defaults of the fields left None are read from the environment now."""
        derivatives = self.derivatives or _engine_default(0)
        compile_mode = self.compile
        if compile_mode is None:
            off = os.environ.get(COMPILE_ENV, "").strip() == "0"
            compile_mode = "off" if off else _engine_default(1)
        cache = self.cache_dir
        if cache is None:
            env = os.environ.get(CACHE_ENV, "").strip()
            cache = env or None
        cc = self.compiler
        if cc is None and os.environ.get(COMPILE_ENV, "").strip() == "0":
            cc = ""
        elif cc is None:
            cc = os.environ.get(CC_ENV, "").strip() or None
        return replace(
            self,
            derivatives=derivatives,
            compile=compile_mode,
            cache_dir=Path(cache).expanduser() if cache is not None else None,
            compiler=cc,
        )

    def nlpsol_key(self) -> SolverOptions:
        """The options that shape an IPOPT nlpsol, as a cache key: :meth:`resolved`, with the
        fields only the callers read (``first_solver``, ``stall``, ``nlp_solver``) at their
        defaults, so options that differ only in them share one solver."""
        return replace(self.resolved(), first_solver=None, stall=None, nlp_solver="ipopt")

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
        if self.bound_push is not None:
            push = float(self.bound_push)
            opts.update(bound_push=push, bound_frac=push, slack_bound_push=push)
            opts.update(slack_bound_frac=push)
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
