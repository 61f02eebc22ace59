"""The sweep engine, end to end with a real (cheap) optimisation per case.

Each case minimises a scaled Rosenbrock function with BFGS (scipy); its minimiser depends on the
speed and clearance, so the previous case's solution is a good warm start.  The solve functions
live at module level so worker processes (spawn) can import them.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize, rosen, rosen_der

from biped_opt.errors import SolverError
from biped_opt.study import Table, build_grid, summarize
from biped_opt.study.crossing import transition_speed
from biped_opt.study.grid import chains
from biped_opt.study.sweep import CaseResult, PayloadIO, case_path, run_sweep

DIM = 4
TESTS_DIR = Path(__file__).resolve().parent


def base_cot(gait: str, actuation: str, v: float, f: float) -> float:
    """The known CoT of the toy study: the solver adds its (tiny) optimal objective."""
    if gait == "walk":
        cot = 0.2 + v**2 + 4 * f
        return cot * (1.075 - 0.5 * v) if actuation == "soft" else cot
    cot = 0.35 + 0.1 * v + 4 * f
    return cot * 0.8 if actuation == "soft" else cot


class ToySolver:
    """solve_case: BFGS on rosen(x / s), s = 1 + v + 2 f_h; payload = the minimiser x.

    ``raise_at``: case ids that raise; ``infeasible_at``: ids that return status "infeasible";
    ``fail_warm_at``: ids that fail when warm-started only; ``crash_at``: ids that kill the
    worker process (SIGSEGV); ``crash_warm_at``: ids that kill it when warm-started only.
    """

    def __init__(
        self,
        sleep: float = 0.0,
        raise_at=(),
        infeasible_at=(),
        fail_warm_at=(),
        crash_at=(),
        crash_warm_at=(),
    ):
        self.sleep = sleep
        self.raise_at = set(raise_at)
        self.infeasible_at = set(infeasible_at)
        self.fail_warm_at = set(fail_warm_at)
        self.crash_at = set(crash_at)
        self.crash_warm_at = set(crash_warm_at)

    def __call__(self, case, warm_start):
        if self.sleep:
            time.sleep(self.sleep)
        if case.id in self.crash_at or (case.id in self.crash_warm_at and warm_start is not None):
            os.kill(os.getpid(), signal.SIGSEGV)
        if case.id in self.raise_at:
            raise RuntimeError(f"restoration failed at {case.speed} m/s")
        s = 1.0 + case.speed + 2.0 * case.clearance
        x0 = np.zeros(DIM) if warm_start is None else np.asarray(warm_start, dtype=float)
        res = minimize(
            lambda x: rosen(x / s),
            x0,
            jac=lambda x: rosen_der(x / s) / s,
            method="BFGS",
            options={"gtol": 1e-9, "maxiter": 2000},
        )
        status = "optimal" if res.success else "failed"
        if case.id in self.infeasible_at or (
            case.id in self.fail_warm_at and warm_start is not None
        ):
            status = "infeasible"
        soft = case.actuation == "soft"
        record = {
            "status": status,
            "cot": base_cot(case.gait, case.actuation, case.speed, case.clearance) + res.fun,
            "stiffness": [10.0 * s, 20.0 * s] if soft else None,
            "joint_names": ["hip", "knee"],
            "kzz": {"mean": 1e3 / s, "min": 5e2 / s, "max": 2e3 / s} if soft else None,
            "iterations": int(res.nit),
            "x0": x0,
            "x": res.x,
        }
        return CaseResult(record, payload=res.x)


def save_npz(payload, path):
    np.savez(path, x=np.asarray(payload))


def load_npz(path):
    with np.load(path) as data:
        return data["x"]


NPZ = PayloadIO(save_npz, load_npz, ".npz")

GRID = build_grid(["walk", "run"], ["rigid", "soft"], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.0, 0.02])
KILL_GRID = build_grid(["walk"], ["rigid", "soft"], [0.1 * i for i in range(1, 9)], [0.01])


def _comparable(table: Table) -> list[dict]:
    """Rows without the timing column (the only thing that may differ between runs)."""
    return [{k: v for k, v in r.items() if k != "solve_time_s"} for r in table.rows]


def _records(out) -> dict[str, dict]:
    folder = Path(out) / "cases"
    return {p.stem: json.loads(p.read_text()) for p in folder.glob("*.json")}


@pytest.fixture(scope="module")
def process_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("process_run")
    t0 = time.perf_counter()
    table = run_sweep(GRID, ToySolver(), out, workers=2, progress=False)
    return out, table, time.perf_counter() - t0


def test_process_sweep_end_to_end(process_run):
    out, table, _ = process_run
    assert len(table) == len(GRID)
    assert [r["case_id"] for r in table] == [c.id for c in GRID]
    assert all(r["status"] == "optimal" for r in table)
    df = pd.read_csv(out / "summary.csv")
    assert len(df) == len(GRID)
    assert list(df["case_id"]) == [c.id for c in GRID]
    assert Table.from_csv(out / "summary.csv") == table
    soft = df[df["actuation"] == "soft"]
    np.testing.assert_allclose(soft["k_hip"], 10 * (1 + soft["speed"] + 2 * soft["clearance"]))
    assert df[df["actuation"] == "rigid"]["k_hip"].isna().all()
    assert (df["iterations"] > 0).all()
    # The analysis of the swept table matches the known curves (best clearance is f_h = 0).
    v = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    for act in ("rigid", "soft"):
        walk = [base_cot("walk", act, s, 0.0) for s in v]
        run = [base_cot("run", act, s, 0.0) for s in v]
        assert summarize(table)[f"v_wr_{act}"] == pytest.approx(
            transition_speed(v, walk, v, run), abs=1e-6
        )


def test_warm_start_chaining_passes_the_predecessor_payload(process_run):
    out, _, _ = process_run
    records = _records(out)
    by_chain = {}
    for case in GRID:
        by_chain.setdefault(case.chain_key, []).append(case)
    for chain in by_chain.values():
        first = records[chain[0].id]
        assert first["warm_start_from"] is None and first["x0"] == [0.0] * DIM
        for prev, case in zip(chain, chain[1:], strict=False):
            rec = records[case.id]
            assert rec["warm_start_from"] == prev.id
            assert rec["x0"] == records[prev.id]["x"]  # exactly the predecessor's solution
            assert rec["cold_retry"] is False and len(rec["attempts"]) == 1
            # A warm start near the solution needs fewer iterations than the cold start.
            assert rec["iterations"] < first["iterations"]
        s = 1 + chain[-1].speed + 2 * chain[-1].clearance
        np.testing.assert_allclose(records[chain[-1].id]["x"], s, rtol=1e-6)
    assert all((out / "cases" / f"{c.id}.payload.npz").exists() for c in GRID)


def test_unchained_cases_each_start_from_the_default_guess(tmp_path):
    cases = build_grid(["walk"], ["rigid"], [0.1, 0.2, 0.3], [0.0])  # one chain of three
    assert len(chains(cases)) == 1 and len(chains(cases, linked=False)) == 3
    seen = []

    def solve(case, warm_start):
        seen.append((case.id, warm_start))
        return CaseResult({"status": "optimal", "cot": 1.0 + case.speed}, payload=[case.speed])

    table = run_sweep(cases, solve, tmp_path, workers=1, progress=False, chain=False)

    assert [r["status"] for r in table] == ["optimal"] * 3
    assert seen == [(c.id, None) for c in cases]  # no case got a neighbour's payload
    records = _records(tmp_path)
    assert all(records[c.id]["warm_start_from"] is None for c in cases)


def test_an_unfinished_warm_case_that_kept_its_progress_is_not_retried_cold(tmp_path):
    cases = build_grid(["walk"], ["rigid"], [0.1, 0.2, 0.3, 0.4], [0.0])  # one chain of four
    cut, plain = "walk-rigid-v0.200-f0.000", "walk-rigid-v0.300-f0.000"
    seen = []

    def solve(case, warm_start):
        seen.append((case.id, warm_start))
        if case.id == cut:  # time limit spent, progress kept on disk: a later run goes on
            return CaseResult({"status": "max_time", "resumable": True})
        if case.id == plain and warm_start is not None:  # spent, nothing kept
            return CaseResult({"status": "max_time"})
        return CaseResult({"status": "optimal", "cot": 1.0}, payload=[case.speed])

    run_sweep(cases, solve, tmp_path, workers=1, progress=False)

    first = cases[0].id
    assert seen == [
        (first, None),
        (cut, [0.1]),  # warm from 0.1 m/s, not followed by a solve from the default guess
        (plain, [0.1]),  # the last converged case before it
        (plain, None),  # nothing was kept: the default guess
        (cases[3].id, [0.3]),
    ]
    records = _records(tmp_path)
    assert records[cut]["cold_retry"] is False and len(records[cut]["attempts"]) == 1
    assert records[plain]["cold_retry"] is True


def test_failures_are_recorded_and_do_not_stop_the_others(tmp_path, capsys):
    cases = build_grid(["walk"], ["rigid", "soft"], [0.1, 0.2, 0.3, 0.4], [0.0])
    solver = ToySolver(
        raise_at={"walk-rigid-v0.200-f0.000"},
        infeasible_at={"walk-soft-v0.400-f0.000"},
        fail_warm_at={"walk-soft-v0.300-f0.000"},
    )
    table = run_sweep(cases, solver, tmp_path, workers=2, progress=True)
    err = capsys.readouterr().err
    assert "8/8" in err and "failed=2" in err and "remaining=0" in err
    status = {r["case_id"]: r["status"] for r in table}
    assert status == {
        "walk-rigid-v0.100-f0.000": "optimal",
        "walk-rigid-v0.200-f0.000": "error: RuntimeError: restoration failed at 0.2 m/s",
        "walk-rigid-v0.300-f0.000": "optimal",
        "walk-rigid-v0.400-f0.000": "optimal",
        "walk-soft-v0.100-f0.000": "optimal",
        "walk-soft-v0.200-f0.000": "optimal",
        "walk-soft-v0.300-f0.000": "optimal",
        "walk-soft-v0.400-f0.000": "infeasible",
    }
    records = _records(tmp_path)
    # The raising case was retried once from the default guess (it was warm-started).
    failed = records["walk-rigid-v0.200-f0.000"]
    assert [a["warm_start_from"] for a in failed["attempts"]] == ["walk-rigid-v0.100-f0.000", None]
    assert "RuntimeError" in failed["traceback"]
    # After a failed predecessor, the next case starts from the last converged one before it.
    after = records["walk-rigid-v0.300-f0.000"]
    assert after["warm_start_from"] == "walk-rigid-v0.100-f0.000"
    np.testing.assert_allclose(after["x0"], records["walk-rigid-v0.100-f0.000"]["x"])
    # Failing when warm-started only: the cold retry converged.
    retried = records["walk-soft-v0.300-f0.000"]
    assert retried["cold_retry"] is True and retried["x0"] == [0.0] * DIM
    assert [a["status"] for a in retried["attempts"]] == ["infeasible", "optimal"]
    # A resumed sweep does not solve failed cases again (nor anything else).
    before = {p.name: p.read_bytes() for p in (tmp_path / "cases").glob("*.json")}
    again = run_sweep(cases, ToySolver(), tmp_path, workers=1, progress=False)
    assert _comparable(again) == _comparable(table)
    assert {p.name: p.read_bytes() for p in (tmp_path / "cases").glob("*.json")} == before
    # --retry-failed: the two failed cases are solved again (now they converge), warm-started
    # from their last converged predecessors; their old records are kept under retried/.
    fixed = run_sweep(cases, ToySolver(), tmp_path, workers=1, progress=False, retry_failed=True)
    status = {r["case_id"]: r["status"] for r in fixed}
    assert set(status.values()) == {"optimal"}
    records = _records(tmp_path)
    assert records["walk-rigid-v0.200-f0.000"]["warm_start_from"] == "walk-rigid-v0.100-f0.000"
    assert records["walk-soft-v0.400-f0.000"]["warm_start_from"] == "walk-soft-v0.300-f0.000"
    kept = sorted(p.name for p in (tmp_path / "cases" / "retried").iterdir())
    assert kept == [
        "walk-rigid-v0.200-f0.000.0.json",
        "walk-soft-v0.400-f0.000.0.json",
        "walk-soft-v0.400-f0.000.0.payload.npz",
    ]
    old = json.loads((tmp_path / "cases" / "retried" / kept[0]).read_text())
    assert old["status"].startswith("error: RuntimeError")
    # the converged cases were not touched
    for name, data in before.items():
        if not name.startswith(("walk-rigid-v0.200", "walk-soft-v0.400")):
            assert (tmp_path / "cases" / name).read_bytes() == data


def test_worker_crash_is_isolated_and_recorded(tmp_path):
    cases = build_grid(["walk"], ["rigid", "soft"], [0.1, 0.2, 0.3, 0.4], [0.0])
    solver = ToySolver(
        crash_at={"walk-rigid-v0.200-f0.000"}, crash_warm_at={"walk-soft-v0.300-f0.000"}
    )
    table = run_sweep(cases, solver, tmp_path, workers=2, progress=False, poll_interval=0.05)
    status = {r["case_id"]: r["status"] for r in table}
    assert status.pop("walk-rigid-v0.200-f0.000").startswith("error: WorkerCrash:")
    assert set(status.values()) == {"optimal"}
    records = _records(tmp_path)
    # the case after the crashed one is warm-started from the last converged case before it
    assert records["walk-rigid-v0.300-f0.000"]["warm_start_from"] == "walk-rigid-v0.100-f0.000"
    crashed_once = records["walk-soft-v0.300-f0.000"]  # re-solved from the default guess
    assert crashed_once["cold_retry"] is True and crashed_once["x0"] == [0.0] * DIM
    assert crashed_once["attempts"][0]["status"].startswith("error: WorkerCrash:")
    assert records["walk-soft-v0.400-f0.000"]["warm_start_from"] == "walk-soft-v0.300-f0.000"


def _subprocess_sweep(out: str) -> None:
    """Entry point of the killed sweep (run with ``python -c``)."""
    run_sweep(KILL_GRID, ToySolver(sleep=0.3), out, workers=2, progress=False, payload_io=NPZ)


def test_killed_sweep_resumes_without_loss_or_duplicates(tmp_path):
    clean = run_sweep(
        KILL_GRID, ToySolver(), tmp_path / "clean", workers=1, progress=False, payload_io=NPZ
    )
    out = tmp_path / "killed"
    code = (
        f"import sys; sys.path.insert(0, {str(TESTS_DIR)!r}); import test_study_sweep as t; "
        f"t._subprocess_sweep({str(out)!r})"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=False)
    folder = out / "cases"
    deadline = time.monotonic() + 30
    try:
        while time.monotonic() < deadline:
            if folder.exists() and len(list(folder.glob("*.json"))) >= 5:
                break
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.02)
        else:
            pytest.fail("the sweep wrote no case files in 30 s")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    time.sleep(0.6)  # orphaned workers notice their parent is gone within 0.2 s and exit
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.glob("*.json")}
    assert 5 <= len(before) < len(KILL_GRID)
    resumed = run_sweep(KILL_GRID, ToySolver(), out, workers=2, progress=False, payload_io=NPZ)
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.glob("*.json")}
    assert len(after) == len(KILL_GRID)
    assert {k: after[k] for k in before} == before  # untouched
    assert not [p for p in folder.iterdir() if ".tmp-" in p.name]
    assert _comparable(resumed) == _comparable(clean)
    # The resumed cases were warm-started from the saved payloads of their predecessors.
    for rec in _records(out).values():
        assert (
            rec["warm_start_from"] is None
            or rec["x0"] == _records(out)[rec["warm_start_from"]]["x"]
        )


def test_dask_cluster_gives_the_same_table(process_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, process_table, _ = process_run
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            table = run_sweep(
                GRID, ToySolver(), tmp_path / "client", scheduler=client, progress=False
            )
        assert _comparable(table) == _comparable(process_table)
        sub = [c for c in GRID if c.speed < 0.35]  # a chain may start anywhere
        by_address = run_sweep(
            sub,
            ToySolver(),
            tmp_path / "address",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
        ids = {c.id for c in sub}
        expected = [r for r in _comparable(process_table) if r["case_id"] in ids]
        assert _comparable(by_address) == expected


def test_corrupt_case_file_and_busy_folder_are_reported(tmp_path):
    cases = build_grid(["walk"], ["rigid", "soft"], [0.1, 0.2], [0.0])
    (tmp_path / "cases").mkdir()
    case_path(tmp_path, cases[0]).write_text("{")
    with pytest.raises(SolverError, match="not valid JSON"):
        run_sweep(cases, ToySolver(), tmp_path, workers=1, progress=False)
    # The other chain finished anyway.
    assert all(case_path(tmp_path, c).exists() for c in cases if c.actuation == "soft")
    with open(tmp_path / ".sweep.lock", "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(SolverError, match="another sweep"):
            run_sweep(cases, ToySolver(), tmp_path, workers=1, progress=False)


class _MarkerProbe(ToySolver):
    """ToySolver that records, at each solve, which cases have a running marker."""

    def __init__(self, out):
        super().__init__()
        self.out = Path(out)
        self.seen: list[tuple[str, list[str], str]] = []

    def __call__(self, case, warm_start):
        from biped_opt.study.progress import Progress
        from biped_opt.study.running import running_cases

        bar = Progress(self.out, [case], enabled=False)
        self.seen.append((case.id, sorted(running_cases(self.out / "cases")), bar.running()))
        return super().__call__(case, warm_start)


def test_running_cases_are_marked_while_solved_and_named_by_the_progress_bar(tmp_path):
    """A case has its cases/<id>.running marker exactly while it is solved (the progress bar
    names it with its time so far); markers left by an interrupted run are removed when the
    next sweep of the folder starts, and the bar never names a finished case."""
    from biped_opt.study.progress import Progress, _elapsed
    from biped_opt.study.running import mark_running, running_cases

    grid = build_grid(["walk"], ["rigid"], [0.1, 0.2], [0.01])
    stale = build_grid(["run"], ["soft"], [0.5], [0.0])[0]
    (tmp_path / "cases").mkdir()
    mark_running(tmp_path, stale)  # left by a killed run
    assert list(running_cases(tmp_path / "cases")) == [stale.id]
    probe = _MarkerProbe(tmp_path)
    run_sweep(grid, probe, tmp_path, workers=1, progress=False)
    assert [s[0] for s in probe.seen] == [c.id for c in grid]
    for case_id, marked, shown in probe.seen:
        assert marked == [case_id]
        assert shown.startswith(f"{case_id} ") and shown.endswith("s")
    assert running_cases(tmp_path / "cases") == {}
    # a marker of a case whose file exists is not shown; times read as s, m, h
    mark_running(tmp_path, grid[0])
    assert Progress(tmp_path, grid, enabled=False).running() == ""
    assert [_elapsed(t) for t in (5, 125, 7500)] == ["5s", "2m", "2h05"]


@pytest.mark.parametrize("workers", [1, 2])
def test_log_lines_name_each_finished_case(tmp_path, capsys, workers):
    """progress="lines": one line per case as it finishes (status, CoT when converged, wall
    time, counts), from this process (one worker) or from the case files (two)."""
    cases = build_grid(["walk"], ["rigid", "soft"], [0.1, 0.2], [0.0])
    solver = ToySolver(infeasible_at={"walk-soft-v0.200-f0.000"})
    run_sweep(cases, solver, tmp_path, workers=workers, progress="lines")
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    assert len(lines) == 4
    by_case = {ln.split()[1].rstrip(":"): ln for ln in lines}
    assert sorted(by_case) == sorted(c.id for c in cases)
    ok = by_case["walk-rigid-v0.100-f0.000"]
    assert ": optimal, CoT 0.21" in ok and "s (" in ok
    bad = by_case["walk-soft-v0.200-f0.000"]
    assert ": infeasible," in bad and "CoT" not in bad
    assert lines[-1].endswith("(4 of 4 finished, 1 failed)")
    # a resumed sweep has nothing new to report
    run_sweep(cases, solver, tmp_path, workers=workers, progress="lines")
    assert capsys.readouterr().out.strip() == ""
