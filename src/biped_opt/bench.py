"""Performance benchmark of gait solves: sizes, timings, side-by-side variants, build cache.

Everything here measures; nothing changes the gait formulation.  The entry points are
:func:`run_benchmark` (the whole benchmark as a JSON-able dict), :func:`format_table` and the
start-up probe of the derivative cache :func:`startup_probe`.

Timings come from IPOPT through casadi's ``record_time`` (:class:`biped_opt.ocp.Timings`):
``t_wall_total`` is the wall time of one ``nlpsol`` call [s]; the function-evaluation times
(objective, constraints, gradient, Jacobian, Hessian) are included in it, IPOPT's own work
(linear algebra, line search) is the rest.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.gaits.builder import GaitOptions, GaitProblem, build_gait
from biped_opt.gaits.guess import soft_guess_from_rigid
from biped_opt.gaits.solve import (
    DEFAULT_SOLVER,
    GaitRequest,
    solve_gait,
    stage_solver_options,
    staged_solve,
)
from biped_opt.ocp import DirectCollocation, Solution, SolverOptions, transcribe
from biped_opt.ocp.collocation import Graph
from biped_opt.ocp.solver import CACHE_ENV, _nlpsol, _solver, cached_solver, install_solver

STANDARD_POINTS: tuple[tuple[str, str], ...] = (
    ("walk", "rigid"),
    ("walk", "soft"),
    ("run", "rigid"),
    ("run", "soft"),
)
"""(gait, actuation) of the four standard points of issue 7 (v = 0.4 m/s, f_h = 0.01 m)."""


@dataclass(frozen=True)
class BenchConfig:
    """What the benchmark runs.

    Attributes:
        robot: robot name or URDF path passed to :func:`biped_opt.load_robot`.
        speed: forward speed of the standard points [m/s].
        neighbour_speed: speed whose solution warm-starts ``warm_solve_s`` [m/s].
        clearance: swing-foot clearance f_h [m].
        repeats: solves per point from the default guess (median and minimum reported).
        options: gait modelling options (mesh, degree).
        soft_max_iter: IPOPT iteration cap of soft solves (they are slow / unreliable).
        points: (gait, actuation) pairs to measure.
        comparisons: run the side-by-side variants on the rigid walk point.
        codegen: include the C code generation variant (gcc on the expanded NLP functions; on
            the standard mesh the compile takes many minutes, so it is opt-in).
        cache: measure cold vs warm start-up of the build cache in two fresh subprocesses.
    """

    robot: str = "softlegs"
    speed: float = 0.4
    neighbour_speed: float = 0.38
    clearance: float = 0.01
    repeats: int = 3
    options: GaitOptions = field(default_factory=GaitOptions)
    soft_max_iter: int = 1500
    points: tuple[tuple[str, str], ...] = STANDARD_POINTS
    comparisons: bool = True
    codegen: bool = False
    cache: bool = True


def machine_info() -> dict[str, Any]:
    """Cores, platform and the versions of Python, casadi and pinocchio."""
    try:
        import pinocchio

        pin_version = str(pinocchio.__version__)
    except ImportError:  # pragma: no cover - pinocchio is a dependency
        pin_version = None
    return {
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "pinocchio": pin_version,
    }


def solver_options(actuation: str, cfg: BenchConfig) -> SolverOptions:
    """The gait solver options of a point: :data:`DEFAULT_SOLVER`, soft capped at
    ``cfg.soft_max_iter`` iterations."""
    if actuation == "soft":
        return replace(DEFAULT_SOLVER, max_iter=int(cfg.soft_max_iter))
    return DEFAULT_SOLVER


def nlp_size(nlp, options: SolverOptions = DEFAULT_SOLVER, warm: bool = False) -> dict[str, int]:
    """Variables, constraints and the non-zeros of the constraint Jacobian and of the
    Lagrangian Hessian (upper triangle, as IPOPT stores it) from the nlpsol's own functions.

    The solver must exist already in this thread (after a solve of an NLP of the same
    structure with ``options``).
    """
    solver = cached_solver(nlp, options, warm) or cached_solver(nlp, None, warm)
    if solver is None:
        raise RuntimeError("nlp_size: no solver of this NLP structure and options exists yet")
    jac = solver.get_function("nlp_jac_g")
    out = {"variables": int(nlp.n_w), "constraints": int(nlp.n_g)}
    out["jac_nnz"] = int(jac.sparsity_out(jac.name_out().index("jac_g_x")).nnz())
    try:
        hess = solver.get_function("nlp_hess_l")
        out["hess_nnz"] = int(hess.sparsity_out(0).nnz())
    except RuntimeError:  # limited-memory Hessian: no nlp_hess_l
        out["hess_nnz"] = 0
    return out


def timing_split(solution: Solution) -> dict[str, float]:
    """Solver wall time split into function evaluations and IPOPT's own work [s]."""
    t = solution.timings
    evals = t.function_evaluations
    return {
        "objective_s": t.nlp_f + t.nlp_grad_f,
        "constraints_s": t.nlp_g,
        "jacobian_s": t.nlp_jac_g,
        "hessian_s": t.nlp_hess_l,
        "ipopt_s": max(t.t_wall_total - evals, 0.0),
    }


def _summary(solutions: list[Solution]) -> dict[str, Any]:
    times = [s.timings.t_wall_total for s in solutions]
    last = solutions[-1]
    its = int(last.iterations)
    split = {
        k: float(np.median([timing_split(s)[k] for s in solutions])) for k in timing_split(last)
    }
    fractions = [s.timings.function_evaluation_fraction for s in solutions]
    return {
        "median_solve_s": float(statistics.median(times)),
        "min_solve_s": float(min(times)),
        "solve_times_s": [float(t) for t in times],
        "iterations": its,
        "time_per_iter_s": float(statistics.median(times)) / max(its, 1),
        "eval_fraction": float(np.clip(np.median(fractions), 0.0, 1.0)),
        "split_s": split,
        "status": last.status.value,
        "statuses": [s.status.value for s in solutions],
        "cost": float(last.cost),
    }


def _build(robot, gait: str, actuation: str, speed: float, cfg: BenchConfig, options=None):
    opts = options or cfg.options
    t0 = time.perf_counter()
    gp = build_gait(robot, gait, actuation, speed, cfg.clearance, opts)
    return gp, time.perf_counter() - t0


def _repeat(gp: GaitProblem, options: SolverOptions, repeats: int) -> list[Solution]:
    """``repeats`` staged solves (:func:`biped_opt.gaits.solve.staged_solve`) from the
    problem's guess; the first creates the solvers (later ones find them in the cache)."""
    return [staged_solve(gp, options, stages=[]) for _ in range(max(int(repeats), 1))]


def bench_point(robot, gait: str, actuation: str, cfg: BenchConfig) -> dict[str, Any]:
    """Measure one standard point (see the module docstring and issue 7 part 1).

    Each repeat is the gait solver's staged solve of the point from its default guess (soft:
    from the rigid-to-soft lift of the rigid solution of the same stride, solved once and
    reported as ``rigid_seed_s``); ``median_solve_s`` is the IPOPT wall time summed over the
    stages of one repeat.  ``build_s`` = transcription + creation of the solvers (the first
    repeat's; later repeats reuse them).
    """
    sopts = solver_options(actuation, cfg)
    gp, build_s = _build(robot, gait, actuation, cfg.speed, cfg)
    extra: dict[str, Any] = {}
    if actuation == "soft":
        rigid, _ = _build(robot, gait, "rigid", cfg.speed, cfg)
        seed = staged_solve(rigid, DEFAULT_SOLVER, stages=[])
        extra = {
            "rigid_seed_s": float(seed.timings.t_wall_total),
            "rigid_seed_status": seed.status.value,
            "rigid_seed_iterations": int(seed.iterations),
        }
        if seed.success:
            soft_guess_from_rigid(gp, seed)
    sols = _repeat(gp, sopts, cfg.repeats)
    setup = sols[0].timings.solver_setup
    out = {"gait": gait, "actuation": actuation, "speed": cfg.speed, "clearance": cfg.clearance}
    out.update(nlp_size(gp.nlp, sopts))
    out.update(
        transcription_s=float(build_s),
        solver_setup_s=float(setup),
        build_s=float(build_s + setup),
    )
    out.update(_summary(sols))
    out.update(extra)
    out.update(warm_start(robot, gait, actuation, cfg, sopts))
    return out


def warm_start(robot, gait: str, actuation: str, cfg: BenchConfig, sopts) -> dict[str, Any]:
    """Solve at ``cfg.neighbour_speed`` with :func:`solve_gait`, then the point itself warm
    started from it (``solve_gait(..., warm_start=...)``, primal and dual)."""
    req_n = GaitRequest(gait, actuation, cfg.neighbour_speed, cfg.clearance)
    neighbour = solve_gait(robot, req_n, cfg.options, sopts, verify=False)
    if not neighbour.solution.success:
        return {"warm_solve_s": None, "warm_status": "neighbour " + neighbour.solution.status.value}
    req = GaitRequest(gait, actuation, cfg.speed, cfg.clearance)
    res = solve_gait(robot, req, cfg.options, sopts, warm_start=neighbour, verify=False)
    sol = res.solution
    return {
        "warm_solve_s": float(sol.timings.t_wall_total),
        "warm_iterations": int(sol.iterations),
        "warm_status": sol.status.value,
        "warm_setup_s": float(sol.timings.solver_setup),
    }


# ------------------------------------------------------------------------- variants


def explicit_variant(gp: GaitProblem) -> GaitProblem:
    """The same gait problem with explicit phase dynamics (ABA/KKT solve).

    Every phase's implicit residual ``F(x, xdot, w, u, p)`` is replaced by
    ``[xdot - f(x, u, p); w - w(x, u, p)]`` with ``(f, w)`` = :attr:`ConstrainedDynamics.explicit`
    (same rows, same variables, same guess), and the problem is transcribed again.  The
    GaitProblem is modified in place and returned.
    """
    for ph in gp.phases:
        f = gp.dynamics[ph.name].explicit
        x = ca.SX.sym("x", ph.nx)
        xdot = ca.SX.sym("xdot", ph.nx)
        z = ca.SX.sym("w", ph.nz)
        u = ca.SX.sym("u", ph.nu)
        p = ca.SX.sym("p", f.size1_in(2))
        fx, fw = f(x, u, p)
        r = ca.vertcat(xdot - fx, z - fw)
        ph.dynamics = ca.Function("F_explicit", [x, xdot, z, u, p], [r])
    return _retranscribe(gp, gp.nlp.method)


def graph_variant(gp: GaitProblem, graph: Graph) -> GaitProblem:
    """The same gait problem transcribed with another expression graph (MX or SX)."""
    return _retranscribe(gp, replace(gp.nlp.method, graph=graph))


def _retranscribe(gp: GaitProblem, method: DirectCollocation) -> GaitProblem:
    old = gp.nlp
    new = transcribe(gp.problem, method)
    if new.signature() != old.signature():  # pragma: no cover - same problem, same layout
        raise RuntimeError("re-transcription changed the NLP layout")
    new.guess = old.guess.copy()
    new.build_time_s += old.build_time_s
    gp.nlp = new
    return gp


def _accuracy(gp: GaitProblem, sol: Solution) -> dict[str, Any]:
    if not sol.success:
        return {"resim_drift_local": None, "fine_defect_max": None}
    from biped_opt.gaits.verify import verify_gait

    v = verify_gait(gp, sol)
    return {
        "resim_drift_local": float(v["resim_drift_local"]),
        "fine_defect_max": float(v["fine_defect_max"]),
    }


def _variant_row(name: str, gp, build_s: float, sopts, cfg, accuracy: bool) -> dict[str, Any]:
    sols = _repeat(gp, sopts, cfg.repeats)
    row = {"name": name}
    row.update(nlp_size(gp.nlp, sopts))
    row["build_s"] = float(build_s + sols[0].timings.solver_setup)
    row["solver_setup_s"] = float(sols[0].timings.solver_setup)
    row.update(_summary(sols))
    if accuracy:
        row.update(_accuracy(gp, sols[-1]))
    return row


def run_comparisons(robot, cfg: BenchConfig, log=print) -> list[dict[str, Any]]:
    """Side-by-side variants on the rigid walk point (issue 7 part 2), ratios to the default."""
    gait, act = "walk", "rigid"
    base = cfg.options
    n1, n2 = base.phase_intervals(_gait(gait))
    rows = []

    def run(name, make, sopts=DEFAULT_SOLVER, accuracy=False):
        log(f"  comparison {name} ...")
        t0 = time.perf_counter()
        gp = make()
        rows.append(_variant_row(name, gp, time.perf_counter() - t0, sopts, cfg, accuracy))

    def plain(options=base):
        return lambda: build_gait(robot, gait, act, cfg.speed, cfg.clearance, options)

    run(f"default (implicit, MX, mumps, c={base.degree}, N={n1}+{n2})", plain(), accuracy=True)
    run("explicit dynamics (ABA/KKT)", lambda: explicit_variant(plain()()))
    run("SX graph", lambda: graph_variant(plain()(), Graph.SX))
    run("spral", plain(), replace(DEFAULT_SOLVER, linear_solver="spral"))
    for deg in (2, 4):
        if deg != base.degree:
            run(f"degree {deg}", plain(replace(base, degree=deg)), accuracy=True)
    for fac in (0.5, 1.5):
        n = (max(2, round(n1 * fac)), max(2, round(n2 * fac)))
        run(f"N={n[0]}+{n[1]}", plain(replace(base, intervals=n)), accuracy=True)
    if cfg.codegen:
        log("  comparison codegen (gcc -O1) ...")
        t0 = time.perf_counter()
        gp = plain()()
        build = time.perf_counter() - t0
        _, info = compiled_solver(gp.nlp, DEFAULT_SOLVER)
        row = _variant_row("codegen C (gcc -O1)", gp, build, DEFAULT_SOLVER, cfg, False)
        row["build_s"] = float(build + info["setup_s"])
        row["codegen"] = info
        rows.append(row)
    ref = rows[0]["median_solve_s"]
    for r in rows:
        r["ratio_to_default"] = float(r["median_solve_s"] / ref) if ref > 0 else None
    return rows


def _gait(name: str):
    from biped_opt.gaits.stride import Gait

    return Gait(name)


# ------------------------------------------------------------------------- build cache


def compiled_solver(
    nlp,
    options: SolverOptions = DEFAULT_SOLVER,
    cache_dir: Path | str | None = None,
    compile_timeout: float = 3600.0,
) -> tuple[ca.Function, dict[str, Any]]:
    """The IPOPT solver of ``nlp`` with its functions generated as C and compiled with
    ``gcc -O1`` into a shared library (kept in ``cache_dir`` by the NLP's structure key and
    loaded from there when present).  The library is installed in this thread's solver cache
    for every IPOPT setting a staged solve with ``options`` uses (first attempt, monotone
    retry, switch-time steps; cold and warm), so :func:`biped_opt.gaits.solve.staged_solve`
    runs on compiled code throughout.

    Returns:
        ``(solver, info)``; info has ``hit`` (bool), ``key``, ``setup_s`` (create or load [s])
        and, on a miss, ``generate_s``, ``compile_s`` and the sizes [bytes].
    """
    folder = Path(cache_dir or os.environ.get("TMPDIR", "/tmp")) / "biped_opt_codegen"
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    key = nlp.structure_key()
    path = folder / f"{key}.so"
    info: dict[str, Any] = {"hit": path.exists(), "key": key, "kind": "so"}
    if not path.exists():
        solver = _nlpsol(nlp, options, False)
        c_file = folder / f"{key}.c"
        t_gen = time.perf_counter()
        solver.generate_dependencies(c_file.name, {"with_header": False})
        Path(c_file.name).replace(c_file)
        info["generate_s"] = time.perf_counter() - t_gen
        info["c_bytes"] = c_file.stat().st_size
        tmp = folder / f".{key}.{os.getpid()}.so"
        t_cc = time.perf_counter()
        subprocess.run(
            ["gcc", "-O1", "-fPIC", "-shared", "-w", str(c_file), "-o", str(tmp)],
            check=True,
            timeout=compile_timeout,
        )
        info["compile_s"] = time.perf_counter() - t_cc
        c_file.unlink()
        tmp.replace(path)
        info["bytes"] = path.stat().st_size
    variants = {options, *(o for o in stage_solver_options(options) if o is not None)}
    for opts in variants:
        for warm in (False, True):
            ipopt_opts = {
                "ipopt": opts.ipopt(warm),
                "print_time": False,
                "record_time": True,
                "error_on_fail": False,
            }
            solver = ca.nlpsol("ipopt_solver", "ipopt", str(path), ipopt_opts)
            install_solver(nlp, opts, warm, solver)
            if opts == options and not warm:
                cold = solver
    info["setup_s"] = time.perf_counter() - t0
    return cold, info


def startup_probe(
    gait: str = "walk",
    actuation: str = "rigid",
    intervals: tuple[int, int] | None = None,
    cache_dir: str | None = None,
    robot: str = "softlegs",
) -> dict[str, Any]:
    """What a fresh process pays before and during its first solve, with the derivative cache
    ``$BIPED_OPT_CACHE`` set to ``cache_dir``.

    Returns import, build (symbolic + transcription), solver (derivatives generated or loaded,
    nlpsol created) and staged-solve wall times [s], where the derivatives came from and the
    solve status.
    """
    if cache_dir is not None:
        os.environ[CACHE_ENV] = str(cache_dir)
    t0 = time.perf_counter()
    import biped_opt

    t_import = time.perf_counter() - t0
    rob = biped_opt.load_robot(robot)
    t1 = time.perf_counter()
    gp = build_gait(rob, gait, actuation, 0.4, 0.01, GaitOptions(intervals=intervals))
    t_build = time.perf_counter() - t1
    t2 = time.perf_counter()
    _solver(gp.nlp, DEFAULT_SOLVER, False, np.clip(gp.nlp.guess, gp.nlp.lbx, gp.nlp.ubx))
    t_solver = time.perf_counter() - t2
    source = gp.nlp.solver_setup.get("source")
    sol = staged_solve(gp, DEFAULT_SOLVER, stages=[])
    folder = Path(cache_dir) if cache_dir else None
    size = sum(f.stat().st_size for f in folder.glob("*.casadi")) if folder else None
    return {
        "import_s": t_import,
        "build_s": t_build,
        "solver_s": t_solver,
        "solve_s": float(sol.timings.t_wall_total),
        "first_solution_s": time.perf_counter() - t0,
        "hit": source == "disk",
        "source": source,
        "status": sol.status.value,
        "iterations": int(sol.iterations),
        "cache_bytes": size,
    }


def measure_cache(
    cache_dir: Path | str,
    intervals: tuple[int, int] | None = None,
    robot: str = "softlegs",
    timeout: float = 1800.0,
) -> dict[str, Any]:
    """Cold then warm start-up of the rigid walk in two fresh Python processes sharing
    ``cache_dir`` (which should be empty for the cold run)."""
    code = (
        "import json, sys; from biped_opt.bench import startup_probe; "
        "a = json.loads(sys.argv[1]); print(json.dumps(startup_probe(**a)))"
    )
    args = json.dumps(
        {
            "intervals": list(intervals) if intervals else None,
            "cache_dir": str(cache_dir),
            "robot": robot,
        }
    )
    out = {}
    for label in ("cold", "warm"):
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", code, args],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=True,
        )
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        res["process_s"] = time.perf_counter() - t0
        out[label] = res
    out["speedup_first_solution"] = (
        out["cold"]["first_solution_s"] / out["warm"]["first_solution_s"]
    )
    return out


# ------------------------------------------------------------------------- driver


def run_benchmark(cfg: BenchConfig | None = None, log=print) -> dict[str, Any]:
    """Run the benchmark; returns ``{"machine", "config", "points", "comparisons", "cache"}``."""
    import biped_opt

    cfg = cfg or BenchConfig()
    robot = biped_opt.load_robot(cfg.robot)
    t_start = time.perf_counter()
    points = []
    for gait, act in cfg.points:
        log(f"point {gait}/{act} ...")
        points.append(bench_point(robot, gait, act, cfg))
    comparisons = run_comparisons(robot, cfg, log) if cfg.comparisons else []
    cache: dict[str, Any] = {}
    if cfg.cache:
        import tempfile

        log("build cache: cold and warm start-up in fresh processes ...")
        with tempfile.TemporaryDirectory(prefix="biped_opt_cache_") as tmp:
            cache = measure_cache(tmp, cfg.options.intervals, cfg.robot)
        cache["kind"] = (
            "derivative functions (Function.save) in $BIPED_OPT_CACHE, keyed by the sha256 of"
            " the NLP graph"
        )
    return {
        "machine": machine_info(),
        "config": {
            "robot": cfg.robot,
            "speed": cfg.speed,
            "neighbour_speed": cfg.neighbour_speed,
            "clearance": cfg.clearance,
            "repeats": cfg.repeats,
            "intervals": cfg.options.intervals,
            "degree": cfg.options.degree,
            "soft_max_iter": cfg.soft_max_iter,
        },
        "points": points,
        "comparisons": comparisons,
        "cache": cache,
        "total_s": time.perf_counter() - t_start,
    }


def _f(v, fmt="{:.3g}") -> str:
    return "-" if v is None else fmt.format(v)


def format_table(report: dict[str, Any]) -> str:
    """The benchmark as plain-text tables (points, comparisons, cache)."""
    lines = []
    hdr = (
        f"{'point':<12}{'vars':>6}{'cons':>6}{'jac_nz':>8}{'hess_nz':>8}{'build':>7}"
        f"{'median':>8}{'min':>8}{'iter':>6}{'s/iter':>8}{'eval':>6}{'warm':>7}  status"
    )
    lines += ["Standard points (times [s], eval = function-evaluation share)", hdr]
    for p in report["points"]:
        lines.append(
            f"{p['gait'] + '/' + p['actuation']:<12}{p['variables']:>6}{p['constraints']:>6}"
            f"{p['jac_nnz']:>8}{p['hess_nnz']:>8}{_f(p['build_s']):>7}"
            f"{_f(p['median_solve_s']):>8}{_f(p['min_solve_s']):>8}{p['iterations']:>6}"
            f"{_f(p['time_per_iter_s']):>8}{_f(p['eval_fraction'], '{:.2f}'):>6}"
            f"{_f(p.get('warm_solve_s')):>7}  {p['status']}"
            + (f" (rigid seed {_f(p['rigid_seed_s'])} s)" if "rigid_seed_s" in p else "")
        )
    lines.append("")
    lines.append(
        "Split of the median solve [s]: objective / constraints / Jacobian / Hessian / IPOPT"
    )
    for p in report["points"]:
        s = p["split_s"]
        lines.append(
            f"{p['gait'] + '/' + p['actuation']:<12}"
            + " / ".join(
                _f(s[k], "{:.3f}")
                for k in ("objective_s", "constraints_s", "jacobian_s", "hessian_s", "ipopt_s")
            )
        )
    if report["comparisons"]:
        lines += ["", "Comparisons on walk/rigid (ratio = median / default median)"]
        lines.append(
            f"{'variant':<44}{'build':>7}{'median':>8}{'ratio':>7}{'iter':>6}{'eval':>6}"
            f"{'drift':>10}{'defect':>10}  status"
        )
        for c in report["comparisons"]:
            lines.append(
                f"{c['name']:<44}{_f(c['build_s']):>7}{_f(c['median_solve_s']):>8}"
                f"{_f(c['ratio_to_default'], '{:.2f}'):>7}{c['iterations']:>6}"
                f"{_f(c['eval_fraction'], '{:.2f}'):>6}"
                f"{_f(c.get('resim_drift_local'), '{:.2e}'):>10}"
                f"{_f(c.get('fine_defect_max'), '{:.2e}'):>10}  {c['status']}"
            )
    cache = report.get("cache") or {}
    if cache:
        lines += ["", "Build cache: fresh process, rigid walk, until the first solution [s]"]
        for label in ("cold", "warm"):
            r = cache[label]
            lines.append(
                f"{label:<6} import {r['import_s']:.2f}  build {r['build_s']:.2f}  solver "
                f"{r['solver_s']:.2f}  solve {r['solve_s']:.2f}  first solution "
                f"{r['first_solution_s']:.2f}  (process {r['process_s']:.2f}, hit {r['hit']})"
            )
    return "\n".join(lines)
