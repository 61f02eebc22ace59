"""The threads of casadi's OpenBLAS: one by default, as asked by $OPENBLAS_NUM_THREADS, and
set on the copy of the library that IPOPT's MUMPS uses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from biped_opt.errors import SolverError
from biped_opt.ocp.blas_threads import BLAS_THREADS_ENV, blas_threads, limit_blas_threads

pytestmark = [
    pytest.mark.skipif(blas_threads() is None, reason="this casadi has no bundled OpenBLAS"),
    pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="needs /proc"),
]

_SCRIPT = textwrap.dedent(
    """
    import json
    import casadi as ca
    from biped_opt.ocp import SolverOptions, solve
    from biped_opt.ocp.blas_threads import blas_threads
    from tests.test_solver_cache import _rest_to_rest

    before = blas_threads()
    sol = solve(_rest_to_rest(1.0, 1.0, 1.0, guess=0.7), SolverOptions())
    maps = sorted({line.split()[-1] for line in open("/proc/self/maps")
                   if "libcasadi-tp-openblas" in line})
    print(json.dumps({"before": before, "after": blas_threads(), "maps": maps,
                      "success": bool(sol.success)}))
    """
)


def _run(env_value: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in (BLAS_THREADS_ENV, "OMP_NUM_THREADS")}
    if env_value is not None:
        env[BLAS_THREADS_ENV] = env_value
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(os.cpu_count() == 1, reason="OpenBLAS starts with one thread anyway")
def test_a_solve_runs_with_one_blas_thread_on_the_library_mumps_uses():
    got = _run(None)
    assert got["before"] > 1  # OpenBLAS's own default: a thread per core
    assert got["after"] == 1 and got["success"]
    assert len(got["maps"]) == 1, got["maps"]  # one copy: the one MUMPS uses


def test_the_environment_variable_sets_the_count():
    got = _run("3")
    assert got["after"] == 3 and got["success"]


def test_a_bad_count_is_refused_with_the_variable_named(monkeypatch):
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(BLAS_THREADS_ENV, bad)
        with pytest.raises(SolverError, match=f"{BLAS_THREADS_ENV} must be a positive integer"):
            limit_blas_threads()
    monkeypatch.delenv(BLAS_THREADS_ENV)
    assert limit_blas_threads() == 1 and blas_threads() == 1
