"""The benchmark logic on one small rigid point: schema and consistency of the numbers."""

from __future__ import annotations

import json

import pytest

from biped_opt.bench import BenchConfig, format_table, run_benchmark
from biped_opt.gaits.builder import GaitOptions


@pytest.fixture(scope="module")
def report():
    cfg = BenchConfig(
        repeats=2,
        options=GaitOptions(intervals=(10, 4)),
        points=(("walk", "rigid"),),
        comparisons=False,
        cache=False,
    )
    return run_benchmark(cfg, log=lambda m: None)


def test_schema_and_consistency(report):
    json.dumps(report)  # JSON-able
    assert set(report) >= {"machine", "points", "comparisons", "cache"}
    assert report["machine"]["cores"] >= 1 and report["machine"]["casadi"]
    (p,) = report["points"]
    for key in ("variables", "constraints", "jac_nnz", "hess_nnz"):
        assert isinstance(p[key], int) and p[key] > 0
    # a Jacobian row per constraint at least; the triangular Hessian has at most n(n+1)/2
    assert p["jac_nnz"] >= p["constraints"]
    assert p["hess_nnz"] <= p["variables"] * (p["variables"] + 1) // 2
    assert p["status"] == "optimal" and p["iterations"] > 0
    assert 0 < p["min_solve_s"] <= p["median_solve_s"] <= max(p["solve_times_s"])
    assert p["build_s"] >= p["solver_setup_s"] > 0
    assert 0.0 <= p["eval_fraction"] <= 1.0
    assert p["time_per_iter_s"] == pytest.approx(p["median_solve_s"] / p["iterations"])
    split = p["split_s"]
    assert all(v >= 0 for v in split.values())
    evals = sum(split[k] for k in ("objective_s", "constraints_s", "jacobian_s", "hessian_s"))
    assert evals / (evals + split["ipopt_s"]) == pytest.approx(p["eval_fraction"], abs=0.05)
    # warm start from the 0.38 m/s neighbour: converges in fewer iterations than the cold solve
    assert p["warm_status"] == "optimal" and 0 < p["warm_solve_s"]
    assert p["warm_iterations"] < p["iterations"]
    assert "walk/rigid" in format_table(report)
