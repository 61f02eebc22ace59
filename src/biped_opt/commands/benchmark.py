"""Performance benchmark of the solver engine on the four standard points (``biped-opt bench``).

It uses the public API only: :func:`biped_opt.gaits.solve.solve_gait`,
:class:`biped_opt.ocp.SolverOptions`, :func:`biped_opt.ocp.solver.clear_solver_cache` (each
variant starts without cached solvers) and, for the fresh-process figures, the environment
variable ``$BIPED_OPT_ENGINE`` (:data:`biped_opt.ocp.solver.ENGINE_ENV`) that selects the engine
of a ``biped-opt solve`` subprocess.

Each point (walk / run, rigid / soft, v = 0.4 m/s, f_h = 0.01 m) is solved with
:func:`biped_opt.gaits.solve.solve_gait` from its default guess (a soft gait seeded by the
rigid gait of the same stride, as ``biped-opt solve`` does) by two engine variants in the same
run: ``default`` (the package's defaults: element derivatives, compiled when the library is in
the cache; fatrop first in running solves) and ``reference`` (whole-NLP derivatives on the
expanded graph and IPOPT first in every solve,
``SolverOptions(derivatives="expanded", first_solver="ipopt")``).  Every figure of the default
is also given as the ratio reference / default.

Figures of a point (times [s]):

* ``solve_s``: IPOPT wall time summed over all stages of one solve, rigid seed included
  (median over the repeats); ``iterations``: their iteration count; ``s_per_iteration``.
* ``eval_fraction``: share of the IPOPT time spent in casadi function evaluations (measured
  on the stages after the rigid seed); ``linear_solver_s``: the rest of ``solve_s`` (IPOPT's
  own work: MUMPS factorisations and solves, line search).
* ``warm_solve_s``: IPOPT time of the point warm-started from the solved 0.38 m/s neighbour.
* ``process_wall_s`` / ``process_wall_cold_s``: wall time of ``biped-opt solve`` for the point
  in a fresh process with a warm / an empty cache folder (``$BIPED_OPT_CACHE``).
* ``resim_drift_local``: the re-simulation drift of :func:`biped_opt.gaits.verify.verify_gait`.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import pinocchio

from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import DEFAULT_SOLVER, GaitRequest, solve_gait
from biped_opt.model import Robot, load_robot
from biped_opt.ocp import Solution, SolverOptions
from biped_opt.ocp.solver import ENGINE_ENV, clear_solver_cache
from biped_opt.vocabulary import Actuation, Gait

STANDARD_POINTS: tuple[tuple[str, str], ...] = (
    (Gait.WALK, Actuation.RIGID),
    (Gait.WALK, Actuation.SOFT),
    (Gait.RUN, Actuation.RIGID),
    (Gait.RUN, Actuation.SOFT),
)
"""(gait, actuation) of the four standard points (v = 0.4 m/s, f_h = 0.01 m)."""

VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    "reference": {"derivatives": "expanded", "first_solver": "ipopt"},
}
"""Engine variants: SolverOptions fields changed from :data:`DEFAULT_SOLVER`."""

COMPARISONS: dict[str, dict[str, Any]] = {
    "virtual machine (compile off)": {"compile": "off"},
    "MUMPS ordering AMD": {"extra": (("mumps_pivot_order", 0),)},
    "MUMPS ordering QAMD": {"extra": (("mumps_pivot_order", 6),)},
    "MUMPS ordering METIS": {"extra": (("mumps_pivot_order", 5),)},
    "SPRAL": {"linear_solver": "spral"},
}
"""Further variants of the full benchmark, run on the soft walk."""


@dataclass(frozen=True)
class BenchConfig:
    """What the benchmark runs.

    Attributes:
        robot: robot name or URDF path.
        speed, neighbour_speed: point speed and the warm-start neighbour's [m/s].
        clearance: swing-foot clearance f_h [m].
        repeats: solves per point and variant (median reported).
        options: gait modelling options (mesh, degree).
        points: (gait, actuation) pairs.
        variants: names from :data:`VARIANTS` (``default`` first).
        comparisons: names from :data:`COMPARISONS`, run on the soft walk.
        processes: variants whose fresh-process wall times are measured.
        warm: variants whose warm-started neighbour solve is measured.
    """

    robot: str = "softlegs"
    speed: float = 0.4
    neighbour_speed: float = 0.38
    clearance: float = 0.01
    repeats: int = 3
    options: GaitOptions = field(default_factory=GaitOptions)
    points: tuple[tuple[str, str], ...] = STANDARD_POINTS
    variants: tuple[str, ...] = ("default", "reference")
    comparisons: tuple[str, ...] = tuple(COMPARISONS)
    processes: tuple[str, ...] = ("default", "reference")
    warm: tuple[str, ...] = ("default", "reference")

    @classmethod
    def quick(cls, **kw: Any) -> BenchConfig:
        """The quick benchmark: one repeat, no comparisons, reference processes and warm
        starts skipped."""
        base = {"repeats": 1, "comparisons": (), "processes": ("default",), "warm": ("default",)}
        return cls(**{**base, **kw})


def machine_info() -> dict[str, Any]:
    """Cores, platform, load and the versions of Python, casadi and pinocchio."""
    return {
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "pinocchio": str(pinocchio.__version__),
        "load_average": list(os.getloadavg()),
    }


def variant_options(changes: dict[str, Any]) -> SolverOptions:
    """:data:`DEFAULT_SOLVER` with ``changes``."""
    return replace(DEFAULT_SOLVER, **changes)


def _figures(sol: Solution, meta: dict) -> dict[str, Any]:
    t = sol.timings
    seed = meta.get("homotopy") or {}
    solve_s = float(t.t_wall_total) + float(seed.get("rigid_solve_time_s", 0.0))
    its = int(sol.iterations) + int(seed.get("rigid_iterations", 0))
    frac = float(t.function_evaluations) / float(t.t_wall_total) if t.t_wall_total > 0 else 0.0
    return {
        "solve_s": solve_s,
        "iterations": its,
        "seed_iterations": int(seed.get("rigid_iterations", 0)),
        "seed_solve_s": float(seed.get("rigid_solve_time_s", 0.0)),
        "eval_fraction": frac,
        "linear_solver_s": solve_s * (1.0 - frac),
        "setup_s": float(t.solver_setup),
        "status": sol.status.value,
        "cost": float(sol.cost),
    }


def bench_variant(
    robot: Robot, gait: str, actuation: str, sopts: SolverOptions, cfg: BenchConfig
) -> dict:
    """Repeated solves of one point with one variant; median figures."""
    request = GaitRequest(gait, actuation, cfg.speed, cfg.clearance)
    runs, drift = [], None
    clear_solver_cache()
    for k in range(max(int(cfg.repeats), 1)):
        t0 = time.perf_counter()
        res = solve_gait(robot, request, cfg.options, sopts, verify=k == 0)
        fig = _figures(res.solution, res.meta)
        fig["wall_s"] = time.perf_counter() - t0
        if k == 0:
            drift = (res.meta.get("verification") or {}).get("resim_drift_local")
            fig["first_wall_s"] = fig["wall_s"]
        runs.append(fig)
    out = dict(runs[-1])
    for key in ("solve_s", "linear_solver_s", "wall_s"):
        out[key] = float(statistics.median(r[key] for r in runs))
    out["solve_times_s"] = [r["solve_s"] for r in runs]
    out["first_wall_s"] = runs[0]["first_wall_s"]
    out["setup_s"] = runs[0]["setup_s"]
    out["s_per_iteration"] = out["solve_s"] / max(out["iterations"], 1)
    out["eval_fraction"] = float(statistics.median(r["eval_fraction"] for r in runs))
    out["resim_drift_local"] = None if drift is None else float(drift)
    out["variables"] = int(res.meta["nlp"]["variables"])
    return out


def warm_solve(
    robot: Robot, gait: str, actuation: str, sopts: SolverOptions, cfg: BenchConfig
) -> dict:
    """IPOPT time of the point warm-started from the solved neighbour speed."""
    req_n = GaitRequest(gait, actuation, cfg.neighbour_speed, cfg.clearance)
    neighbour = solve_gait(robot, req_n, cfg.options, sopts, verify=False)
    if not neighbour.solution.success:
        return {"warm_solve_s": None, "warm_status": "neighbour " + neighbour.solution.status.value}
    req = GaitRequest(gait, actuation, cfg.speed, cfg.clearance)
    sol = solve_gait(robot, req, cfg.options, sopts, warm_start=neighbour, verify=False).solution
    return {
        "warm_solve_s": float(sol.timings.t_wall_total),
        "warm_iterations": int(sol.iterations),
        "warm_status": sol.status.value,
    }


def _solve_command(gait: str, actuation: str, cfg: BenchConfig, out: Path) -> list[str]:
    cmd = [sys.executable, "-m", "biped_opt.cli", "solve", "--robot", cfg.robot]
    cmd += ["--gait", gait, "--actuation", actuation, "--speed", str(cfg.speed)]
    cmd += ["--clearance", str(cfg.clearance), "--out", str(out)]
    if cfg.options.intervals is not None:
        cmd += ["--intervals", *map(str, cfg.options.intervals)]
    return cmd + ["--degree", str(cfg.options.degree)]


def _wait_for_builds(folder: Path, timeout: float = 1800.0) -> None:
    """Wait until no background compilation is running in the cache ``folder``."""
    end = time.time() + timeout
    while time.time() < end and list((folder / "compiled").glob("*.building")):
        time.sleep(2.0)


def process_walls(gait: str, actuation: str, variant: str, cfg: BenchConfig) -> dict[str, float]:
    """``biped-opt solve`` of the point in a fresh process: with an empty cache folder (cold),
    then, once the cache is filled (background builds finished), again (warm) [s]."""
    # the subprocess's engine: SolverOptions.derivatives of the variant, by its environment
    engine = "expanded" if VARIANTS[variant].get("derivatives") == "expanded" else "elements"
    with tempfile.TemporaryDirectory(prefix="biped_opt_bench_") as tmp:
        env = dict(os.environ, BIPED_OPT_CACHE=tmp, **{ENGINE_ENV: engine})
        walls, codes = {}, {}
        for label in ("cold", "warm"):
            cmd = _solve_command(gait, actuation, cfg, Path(tmp) / f"out-{label}")
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, check=False, timeout=3600)
            walls[label], codes[label] = time.perf_counter() - t0, proc.returncode
            _wait_for_builds(Path(tmp))
    return {
        "process_wall_cold_s": walls["cold"],
        "process_wall_s": walls["warm"],
        "process_exit_codes": [codes["cold"], codes["warm"]],
    }


_RATIO_KEYS = ("solve_s", "s_per_iteration", "warm_solve_s", "process_wall_s")


def bench_point(robot: Robot, gait: str, actuation: str, cfg: BenchConfig, log=print) -> dict:
    """All variants of one point; the default's figures at the top level, each variant under
    ``variants`` and ``ratio_vs_reference`` = reference / default per figure."""
    variants = {}
    for name in cfg.variants:
        log(f"point {gait}/{actuation}: {name} ...")
        sopts = variant_options(VARIANTS[name])
        row = bench_variant(robot, gait, actuation, sopts, cfg)
        if name in cfg.warm:
            row.update(warm_solve(robot, gait, actuation, sopts, cfg))
        if name in cfg.processes:
            row.update(process_walls(gait, actuation, name, cfg))
        variants[name] = row
    point = {"gait": gait, "actuation": actuation, "speed": cfg.speed, "clearance": cfg.clearance}
    point.update({k: None for k in ("warm_solve_s", "process_wall_s", "process_wall_cold_s")})
    point.update(variants[cfg.variants[0]])
    point["variants"] = variants
    ref = variants.get("reference")
    point["ratio_vs_reference"] = {
        key: (ref[key] / point[key]) if ref and ref.get(key) and point.get(key) else None
        for key in _RATIO_KEYS
    }
    return point


def run_comparisons(robot: Robot, cfg: BenchConfig, log=print) -> list[dict[str, Any]]:
    """The :data:`COMPARISONS` variants on the soft walk, with the default's ratio."""
    rows = []
    for name in cfg.comparisons:
        log(f"comparison {name} ...")
        row = bench_variant(
            robot, Gait.WALK, Actuation.SOFT, variant_options(COMPARISONS[name]), cfg
        )
        rows.append({"name": name, **row})
    return rows


def run_benchmark(
    cfg: BenchConfig | None = None, log=print, partial: Path | None = None
) -> dict[str, Any]:
    """Run the benchmark; returns ``{"machine", "config", "points", "comparisons", "total_s"}``
    (also written to ``partial`` after each point, when given)."""
    cfg = cfg or BenchConfig()
    robot = load_robot(cfg.robot)
    t0 = time.perf_counter()
    points: list[dict] = []
    comparisons: list[dict] = []
    for g, a in cfg.points:
        points.append(bench_point(robot, g, a, cfg, log))
        if partial is not None:
            partial.write_text(json.dumps(_report(cfg, points, comparisons, t0), default=str))
    comparisons = run_comparisons(robot, cfg, log)
    return _report(cfg, points, comparisons, t0)


def _report(cfg: BenchConfig, points: list, comparisons: list, t0: float) -> dict[str, Any]:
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
            "variants": {n: VARIANTS[n] for n in cfg.variants},
        },
        "points": points,
        "comparisons": comparisons,
        "total_s": time.perf_counter() - t0,
    }


def _f(v, fmt="{:.3g}") -> str:
    return "-" if v is None else fmt.format(v)


def format_table(report: dict[str, Any]) -> str:
    """The benchmark as plain-text tables."""
    cols = (
        ("solve_s", "solve"),
        ("iterations", "iter"),
        ("s_per_iteration", "s/iter"),
        ("eval_fraction", "eval"),
        ("linear_solver_s", "ipopt"),
        ("warm_solve_s", "warm"),
        ("process_wall_s", "proc"),
        ("process_wall_cold_s", "cold"),
        ("resim_drift_local", "drift"),
    )
    lines = ["Standard points (times [s]; ratio = reference / default)"]
    lines.append(f"{'point':<12}{'variant':<11}" + "".join(f"{h:>9}" for _, h in cols) + "  status")
    for p in report["points"]:
        for name, row in p["variants"].items():
            vals = "".join(f"{_f(row.get(k)):>9}" for k, _ in cols)
            lines.append(f"{p['gait'] + '/' + p['actuation']:<12}{name:<11}{vals}  {row['status']}")
        ratio = p["ratio_vs_reference"]
        vals = "".join(f"{_f(ratio.get(k), '{:.2f}x'):>9}" for k, _ in cols)
        lines.append(f"{'':<12}{'ratio':<11}{vals}")
    if report.get("comparisons"):
        lines += ["", "Variants on walk/soft"]
        for c in report["comparisons"]:
            vals = "".join(f"{_f(c.get(k)):>9}" for k, _ in cols[:5])
            lines.append(f"{c['name']:<34}{vals}  {c['status']}")
    return "\n".join(lines)
