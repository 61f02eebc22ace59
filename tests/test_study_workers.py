"""Worker processes of a sweep run with one BLAS / OpenMP thread each."""

from __future__ import annotations

import json
import os

import pytest

from biped_opt.study.grid import build_grid
from biped_opt.study.sweep import CaseResult, run_sweep
from biped_opt.study.workers import THREAD_VARIABLES, set_worker_threads


def report_threads(case, warm_start):
    """solve_case that records the thread variables the worker process sees."""
    seen = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    return CaseResult({"status": "optimal", "cot": 1.0, "threads": seen, "pid": os.getpid()})


@pytest.fixture
def no_thread_variables(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)


def test_set_worker_threads_keeps_a_users_value(no_thread_variables, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert set_worker_threads() == {"OMP_NUM_THREADS": "3", "OPENBLAS_NUM_THREADS": "1"}


def test_local_workers_see_one_thread(no_thread_variables, tmp_path):
    cases = build_grid(["walk"], ["rigid", "soft"], [0.2], [0.0])  # two chains: two workers
    table = run_sweep(cases, report_threads, tmp_path, workers=2, progress=False)
    assert len(table) == 2
    for case in cases:
        record = json.loads((tmp_path / "cases" / f"{case.id}.json").read_text())
        assert record["pid"] != os.getpid()
        assert record["threads"] == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
