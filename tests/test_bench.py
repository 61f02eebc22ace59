"""The benchmark logic on one small rigid point: schema and consistency of the numbers."""

from __future__ import annotations

import json

import pytest

from biped_opt.commands.benchmark import BenchConfig, format_table, process_walls, run_benchmark
from biped_opt.gaits.builder import GaitOptions

KEYS = (
    "gait",
    "actuation",
    "variables",
    "iterations",
    "solve_s",
    "warm_solve_s",
    "process_wall_s",
    "process_wall_cold_s",
    "eval_fraction",
    "s_per_iteration",
    "linear_solver_s",
    "status",
    "resim_drift_local",
    "ratio_vs_reference",
)


@pytest.fixture(scope="module")
def report():
    cfg = BenchConfig.quick(
        options=GaitOptions(intervals=(8, 4)), points=(("walk", "rigid"),), processes=()
    )
    return run_benchmark(cfg, log=lambda m: None)


def test_schema_and_consistency(report):
    json.dumps(report)  # JSON-able
    assert set(report) >= {"machine", "config", "points", "comparisons"}
    (p,) = report["points"]
    assert set(p) >= set(KEYS)
    assert p["status"] == "optimal" and p["iterations"] > 0 and p["variables"] > 0
    assert p["s_per_iteration"] == pytest.approx(p["solve_s"] / p["iterations"])
    assert 0.0 <= p["eval_fraction"] <= 1.0
    assert p["linear_solver_s"] == pytest.approx(p["solve_s"] * (1 - p["eval_fraction"]))
    assert p["resim_drift_local"] is not None and p["resim_drift_local"] >= 0
    ref = p["variants"]["reference"]
    # the same NLP: both engines reach the same optimum
    assert ref["status"] == "optimal" and ref["cost"] == pytest.approx(p["cost"], rel=1e-6)
    assert p["ratio_vs_reference"]["solve_s"] == pytest.approx(ref["solve_s"] / p["solve_s"])
    # warm start from the 0.38 m/s neighbour: fewer iterations than the cold solve
    assert p["warm_status"] == "optimal" and p["warm_iterations"] < p["iterations"]
    assert ref.get("warm_solve_s") is None  # the quick benchmark skips the reference's
    assert "walk/rigid" in format_table(report)


def test_process_walls_of_the_solve_command(tmp_path):
    """A fresh `biped-opt solve` process, cold and warm cache (small mesh)."""
    cfg = BenchConfig(options=GaitOptions(intervals=(6, 3)))
    walls = process_walls("walk", "rigid", "default", cfg)
    assert walls["process_exit_codes"] == [0, 0]
    assert walls["process_wall_cold_s"] > 0 and walls["process_wall_s"] > 0
