"""The compiled element library: built with the C compiler into its cache, loaded by a new
solver instead of compiled again, rebuilt after a damaged or stale entry, and the virtual
machine when there is no compiler.  Each case checks the exact optimum of a small OCP."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil

import casadi as ca
import pytest

from biped_opt.ocp import (
    BoundaryConstraint,
    FreeDuration,
    Phase,
    Problem,
    SolverOptions,
    solve,
    transcribe,
)
from biped_opt.ocp.codegen import CC_ENV, COMPILE_ENV
from biped_opt.ocp.solver import clear_solver_cache, solver_setup

N = 8
OPTS = SolverOptions(tol=1e-10, constr_viol_tol=1e-10, compile="wait")


def _rest_to_rest(distance: float, duration: float):
    """min int u^2 dt, x'' = u, rest to rest over ``distance`` in a free duration fixed by the
    total duration; optimum 12 d^2 / T^3 * N^2 / (N^2 - 1) with u constant per interval."""
    x, xd = ca.SX.sym("x", 2), ca.SX.sym("xd", 2)
    z, u, p = ca.SX.sym("z", 0), ca.SX.sym("u", 1), ca.SX.sym("p", 0)
    phase = Phase(
        "move",
        ca.Function("F", [x, xd, z, u, p], [xd - ca.vertcat(x[1], u)]),
        intervals=N,
        duration=FreeDuration(0.1, 10.0, 1.0),
        cost=ca.Function("L", [x, u, z, p], [ca.sumsqr(u)]),
        start_constraints=[
            BoundaryConstraint("start", ca.Function("b", [x, p], [x]), [0, 0], [0, 0])
        ],
        end_constraints=[
            BoundaryConstraint("end", ca.Function("e", [x, p], [x]), [distance, 0], [distance, 0])
        ],
    )
    return transcribe(Problem([phase], total_duration=duration))


def _optimum(distance: float, duration: float) -> float:
    return 12.0 * distance**2 / duration**3 * N**2 / (N**2 - 1)


def _solve_fresh(distance: float = 1.0, duration: float = 1.5):
    clear_solver_cache()
    nlp = _rest_to_rest(distance, duration)
    sol = solve(nlp, OPTS)
    assert sol.success
    assert sol.cost == pytest.approx(_optimum(distance, duration), rel=1e-8)
    return solver_setup(nlp)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BIPED_OPT_CACHE", str(tmp_path))
    monkeypatch.delenv(COMPILE_ENV, raising=False)
    yield tmp_path / "compiled"
    clear_solver_cache()


def _replace(path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".new")
    tmp.write_bytes(data)
    os.replace(tmp, path)


needs_cc = pytest.mark.skipif(
    shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler on PATH"
)


@needs_cc
def test_library_is_built_then_loaded(cache) -> None:
    assert _solve_fresh()["compiled"]
    (lib,) = cache.glob("*.so")
    stamp = lib.stat().st_mtime_ns
    assert _solve_fresh(2.0, 1.2)["compiled"]
    assert lib.stat().st_mtime_ns == stamp  # loaded, not built again


@needs_cc
@pytest.mark.parametrize("damage", ["library", "manifest", "stale"])
def test_damaged_or_stale_entry_is_rebuilt(cache, damage) -> None:
    assert _solve_fresh()["compiled"]
    (lib,) = cache.glob("*.so")
    manifest = lib.with_suffix(".json")
    clear_solver_cache()
    # damage by a new file (as a writer would): a loaded library must not change in place
    if damage == "library":
        _replace(lib, lib.read_bytes()[:100])
    elif damage == "manifest":
        _replace(manifest, b"{not json")
    else:
        meta = json.loads(manifest.read_text())
        _replace(manifest, json.dumps(dict(meta, casadi="0.0.0")).encode())
    assert _solve_fresh()["compiled"]
    assert json.loads(manifest.read_text())["casadi"] == ca.__version__
    assert lib.stat().st_size > 1000


def test_without_compiler_the_virtual_machine_is_used(cache, monkeypatch) -> None:
    monkeypatch.setenv(CC_ENV, "no-such-c-compiler")
    setup = _solve_fresh()
    assert setup["engine"] == "elements" and not setup["compiled"]
    assert not list(cache.glob("*.so"))


def test_compilation_switched_off(cache) -> None:
    off = dataclasses.replace(OPTS, compile="off")
    clear_solver_cache()
    nlp = _rest_to_rest(1.0, 1.5)
    sol = solve(nlp, off)
    assert sol.cost == pytest.approx(_optimum(1.0, 1.5), rel=1e-8)
    assert not solver_setup(nlp)["compiled"] and not list(cache.glob("*.so"))
