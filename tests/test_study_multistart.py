"""Multi-start polishing of a study and the relaxation property of the clearance.

Most tests use a fake solver with local optima ("basins"): a cold start lands in the basin the
test assigns to the case, a warm start in the basin of the result it starts from, and the CoT
is the case's base cost times the basin's factor.  Basin "C" is cheaper but fails the
re-simulation check.  A cold start with another stiffness guess (soft cases) lands in "B".
One test solves a small study of the point-foot robot for real.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from biped_opt.errors import ProblemDefinitionError
from biped_opt.study import Case, StudySettings, Table, build_grid, run_study
from biped_opt.study.analysis import relaxation_violations, repair_relaxation, summarize
from biped_opt.study.multistart import (
    MAX_INTERRUPTIONS,
    candidate_starts,
    is_verified,
    multistart_summary,
    run_multistart,
)
from biped_opt.study.starts import (
    SAME_AS_COLD,
    SOFT_STIFFNESS_GUESSES,
    ColdStart,
    PrimalStart,
)
from biped_opt.study.sweep import CaseResult, PayloadIO, case_path, run_sweep

FACTOR = {"A": 1.0, "B": 0.8, "C": 0.5}
DRIFT = {"A": 1e-4, "B": 1e-4, "C": 0.5}  # C: not dynamically consistent


@dataclass
class FakeResult:
    meta: dict

    @property
    def status(self) -> str:
        return self.meta["status"]

    def primal_only(self) -> FakeResult:
        return FakeResult(dict(self.meta, primal=True))

    def save(self, folder) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "result.json").write_text(json.dumps(self.meta))
        return folder


def load_fake(folder) -> FakeResult:
    return FakeResult(json.loads((Path(folder) / "result.json").read_text()))


def _save_fake(payload: FakeResult, path: Path) -> None:
    # As the gait payload: the result folder results/<case id>/ and a pointer file.
    payload.save(Path(path).resolve().parent.parent / "results" / payload.meta["case_id"])
    Path(path).write_text(json.dumps({"result_dir": f"results/{payload.meta['case_id']}"}))


def _load_fake(path: Path) -> FakeResult:
    pointer = json.loads(Path(path).read_text())
    return load_fake(Path(path).resolve().parent.parent / pointer["result_dir"])


FAKE_PAYLOAD = PayloadIO(_save_fake, _load_fake, ".json")


@dataclass
class BasinSolver:
    """Fake ``solve_case``: logs every call to ``log`` (one JSON line) and can be interrupted."""

    log: str
    cold: dict = field(default_factory=dict)  # case id -> basin of the cold start (default A)
    interrupt_at: int | None = None  # raise KeyboardInterrupt at this call (1-based) of the log

    def __call__(self, case: Case, warm) -> CaseResult:
        log = Path(self.log)
        calls = log.read_text().splitlines() if log.exists() else []
        if self.interrupt_at is not None and len(calls) + 1 == self.interrupt_at:
            raise KeyboardInterrupt
        source = None if warm is None else [warm.meta["case_id"], warm.meta["cot"]]
        with log.open("a") as fh:
            fh.write(json.dumps([case.id, source]) + "\n")
        basin = self.cold.get(case.id, "A") if warm is None else warm.meta["basin"]
        if warm is not None and warm.meta.get("primal"):
            basin = "B"  # a start without duals takes another path (fatrop first)
        cot = (1.0 + case.speed) * FACTOR[basin]
        record = {"status": "optimal", "cot": cot, "resim_drift_local": DRIFT[basin]}
        meta = dict(record, case_id=case.id, basin=basin)
        return CaseResult(record, FakeResult(meta))


CASES = build_grid(
    gaits=["walk"], actuations=["rigid"], speeds=[0.2, 0.3, 0.4], clearances=[0, 0.01]
)
ID = {(c.speed, c.clearance): c.id for c in CASES}
COLD = {ID[0.3, 0.0]: "C", ID[0.4, 0.01]: "B"}


def _swept(out: Path) -> BasinSolver:
    solver = BasinSolver(str(out / "calls.log"), COLD)
    run_sweep(CASES, solver, out, workers=1, progress=False, payload_io=FAKE_PAYLOAD)
    return solver


def _polish(out: Path, solver: BasinSolver, rounds: int, workers: int = 1) -> dict:
    return run_multistart(CASES, solver, out, rounds=rounds, workers=workers, load_result=load_fake)


def _records(out: Path) -> dict[str, dict]:
    return {c.id: json.loads(case_path(out, c).read_text()) for c in CASES}


def _calls(out: Path) -> list[str]:
    return (out / "calls.log").read_text().splitlines()


def test_candidate_starts_are_cold_speed_and_clearance_neighbours():
    middle = Case("walk", "rigid", 0.3, 0.0)
    starts = candidate_starts(middle, CASES)
    assert [(o, n.id if n else None) for o, n in starts] == [
        ("cold", None),
        ("speed 0.2", ID[0.2, 0.0]),
        ("speed 0.4", ID[0.3 + 0.1, 0.0]),
        ("clearance 0.01", ID[0.3, 0.01]),
    ]
    corner = Case("walk", "rigid", 0.4, 0.01)
    assert [o for o, _ in candidate_starts(corner, CASES)] == ["cold", "speed 0.3", "clearance 0"]


def test_is_verified_needs_convergence_drift_and_closed_loops():
    ok = {"status": "optimal", "cot": 1.0, "resim_drift_local": 1e-4}
    assert is_verified(ok)
    assert is_verified(dict(ok, status="acceptable"))
    assert not is_verified(dict(ok, status="max_iter"))
    assert not is_verified(dict(ok, resim_drift_local=0.5))
    assert not is_verified(dict(ok, resim_drift_local=None))
    assert not is_verified(dict(ok, loops_closed=False))
    assert not is_verified(dict(ok, cot=None))


def test_best_verified_start_wins_and_every_start_is_recorded(tmp_path):
    solver = _swept(tmp_path)
    run = _polish(tmp_path, solver, rounds=1)
    records = _records(tmp_path)
    winner = records[ID[0.4, 0.01]]
    # the cold start found the cheaper basin: it replaced the chain's result
    assert winner["cot"] == pytest.approx(1.4 * 0.8)
    assert winner["multistart_origin"] == "cold" and winner["warm_start_from"] is None
    assert winner["chain_record"]["cot"] == pytest.approx(1.4)
    # the chain's result was solved warm from speed 0.3: that start is the chain's entry
    assert [s["origin"] for s in winner["starts"]] == ["chain", "cold", "clearance 0"]
    assert winner["starts"][0]["covers"] == "speed 0.3"
    best = winner["starts"][winner["best_start"]]
    assert best["origin"] == "cold" and best["improved_by"] == pytest.approx(0.2)
    # the cheaper but unverified cold start of (0.3, 0) is recorded and does not win
    tricky = records[ID[0.3, 0.0]]
    cold = next(s for s in tricky["starts"] if s["origin"] == "cold")
    assert cold["verified"] is False and cold["cot"] == pytest.approx(1.3 * 0.5)
    assert tricky["best_start"] == 0 and tricky["cot"] == pytest.approx(1.3)
    assert run["rounds_run"] == 1 and run["improved_cases"] == [ID[0.4, 0.01]]
    # every start of every case: cold plus each neighbour (one of them the chain's own start)
    for case in CASES:
        rec = records[case.id]
        origins = [s["origin"] for s in rec["starts"][1:]] + [rec["starts"][0]["covers"]]
        assert sorted(origins) == sorted(o for o, _ in candidate_starts(case, CASES))
        for s in rec["starts"]:
            assert {"origin", "status", "cot", "verified", "improved_by"} <= set(s)
            assert s["status"] == "optimal"
    # the winner is in results/<id>/, the chain's result kept beside it
    folder = tmp_path / "results" / ID[0.4, 0.01]
    assert load_fake(folder).meta["basin"] == "B"
    assert load_fake(folder / "starts" / "chain").meta["basin"] == "A"
    assert load_fake(tmp_path / best["result_dir"]).meta["basin"] == "B"
    # the table follows the records
    table = Table.from_csv(tmp_path / "summary.csv")
    row = next(r for r in table.rows if r["case_id"] == ID[0.4, 0.01])
    assert row["cot"] == pytest.approx(1.12)


def test_rounds_propagate_improvements_until_none(tmp_path):
    solver = _swept(tmp_path)
    run = _polish(tmp_path, solver, rounds=10)
    records = _records(tmp_path)
    assert all(r["cot"] == pytest.approx((1 + r["speed"]) * 0.8) for r in records.values())
    assert run["rounds_run"] < 10  # stopped after a round that improved nothing
    assert sorted(run["improved_cases"]) == sorted(c.id for c in CASES)
    summary = multistart_summary(records)
    assert summary["polished_cases"] == 6 and len(summary["improved_cases"]) == 6
    assert summary["max_gain"] == pytest.approx(0.2) and summary["median_gain"] == pytest.approx(
        0.2
    )
    assert summary["rescued_cases"] == []
    # no start was solved twice: each (case, warm source and its cost) is new
    calls = _calls(tmp_path)
    assert len(calls) == len(set(calls))


def test_resume_does_not_redo_tried_starts(tmp_path):
    solver = _swept(tmp_path)
    _polish(tmp_path, solver, rounds=1)
    first = len(_calls(tmp_path))
    again = _polish(tmp_path, solver, rounds=1)
    calls = _calls(tmp_path)
    assert len(calls) == len(set(calls))
    # only starts from a changed best are new: the winner's two neighbours start from it (and
    # improve), then, later in the same pass, the winner starts from their new bests
    assert again["starts_solved"] == len(calls) - first == 4
    # a finished polish solves nothing more
    done = _polish(tmp_path, solver, rounds=10)
    settled = _polish(tmp_path, solver, rounds=10)
    assert done["starts_solved"] > 0 and settled["starts_solved"] == 0


def test_interruption_loses_nothing_and_resumes(tmp_path):
    reference = tmp_path / "reference"
    _polish(reference, _swept(reference), rounds=10)
    out = tmp_path / "interrupted"
    solver = _swept(out)
    swept_calls = len(_calls(out))
    solver.interrupt_at = swept_calls + 7
    with pytest.raises(KeyboardInterrupt):
        _polish(out, solver, rounds=10)
    records = _records(out)
    entries = [s for r in records.values() for s in r.get("starts", [])]
    started = [s for s in entries if s["status"] == "started"]
    finished = [s for s in entries if s["status"] == "optimal" and s["origin"] != "chain"]
    assert len(started) == 1 and len(finished) == 6  # the six starts solved before the stop
    solver.interrupt_at = None
    _polish(out, solver, rounds=10)
    resumed = _records(out)
    assert {k: r["cot"] for k, r in resumed.items()} == pytest.approx(
        {k: r["cot"] for k, r in _records(reference).items()}
    )
    calls = _calls(out)
    assert len(calls) == len(set(calls)) == len(_calls(reference))
    assert not [s for r in resumed.values() for s in r["starts"] if s["status"] == "started"]


def test_a_start_interrupted_repeatedly_is_given_up(tmp_path):
    solver = _swept(tmp_path)
    solver.interrupt_at = len(_calls(tmp_path)) + 1
    for _ in range(MAX_INTERRUPTIONS):
        with pytest.raises(KeyboardInterrupt):
            _polish(tmp_path, solver, rounds=1)
    solver.interrupt_at = None
    _polish(tmp_path, solver, rounds=1)
    first = _records(tmp_path)[CASES[0].id]["starts"][1]
    assert first["origin"] == "speed 0.3"  # its cold start is the chain's own
    assert first["status"].startswith("error: interrupted 2 times")
    assert first["verified"] is False


def test_half_done_replacement_is_completed_on_resume(tmp_path):
    solver = _swept(tmp_path)
    _polish(tmp_path, solver, rounds=1)
    case = next(c for c in CASES if c.id == ID[0.4, 0.01])
    path = case_path(tmp_path, case)
    record = json.loads(path.read_text())
    record["promoted"] = False  # as if the run stopped before copying the winner
    path.write_text(json.dumps(record))
    folder = tmp_path / "results" / case.id
    (folder / "result.json").write_text((folder / "starts" / "chain" / "result.json").read_text())
    _polish(tmp_path, solver, rounds=1)
    assert load_fake(folder).meta["basin"] == "B"
    assert json.loads(path.read_text())["promoted"] is True


def test_worker_processes_give_the_same_optima(tmp_path):
    local = tmp_path / "local"
    _polish(local, _swept(local), rounds=10)
    pooled = tmp_path / "pooled"
    _polish(pooled, _swept(pooled), rounds=10, workers=2)
    assert {k: r["cot"] for k, r in _records(pooled).items()} == pytest.approx(
        {k: r["cot"] for k, r in _records(local).items()}
    )


def test_invalid_arguments_are_refused(tmp_path):
    solver = BasinSolver(str(tmp_path / "calls.log"))
    with pytest.raises(ProblemDefinitionError, match="no record"):
        run_multistart(CASES, solver, tmp_path)
    with pytest.raises(ProblemDefinitionError, match="rounds"):
        run_multistart(CASES, solver, tmp_path, rounds=0)


# ----------------------------------------------------------------------------------------------
# The relaxation property


def _row(speed, clearance, cot, status="optimal", gait="walk", actuation="rigid"):
    case = Case(gait, actuation, speed, clearance)
    return {**case.to_dict(), "case_id": case.id, "status": status, "cot": cot}


HAND = Table.from_records(
    [
        _row(0.4, 0.00, 0.786),
        _row(0.4, 0.01, 0.544),  # 31 % cheaper than f_h = 0: violation
        _row(0.4, 0.02, 0.598),  # cheaper than f_h = 0 only
        _row(0.4, 0.03, 0.780),  # 0.8 % cheaper than f_h = 0: within 1 %
        _row(0.5, 0.00, 0.300),
        _row(0.5, 0.01, 0.100, status="max_iter"),  # not converged: ignored
        _row(0.5, 0.02, 0.310),
        _row(0.4, 0.00, 0.20, actuation="soft"),
        _row(0.4, 0.01, 0.15, actuation="soft"),  # 25 % cheaper: violation
    ]
)


def test_relaxation_violations_are_found_exactly():
    found = {
        (v["actuation"], v["speed"], v["loose_clearance"], v["strict_clearance"])
        for v in relaxation_violations(HAND)
    }
    assert found == {
        ("rigid", 0.4, 0.0, 0.01),
        ("rigid", 0.4, 0.0, 0.02),
        ("soft", 0.4, 0.0, 0.01),
    }
    first = relaxation_violations(HAND)[0]
    assert first["gap"] == pytest.approx((0.786 - 0.544) / 0.786)
    assert (first["loose_cot"], first["strict_cot"]) == (0.786, 0.544)


def test_relaxation_tolerance_is_respected():
    strict = {(v["speed"], v["strict_clearance"]) for v in relaxation_violations(HAND, 0.0)}
    assert (0.4, 0.03) in strict  # 0.8 % counts without tolerance
    assert relaxation_violations(HAND, tolerance=0.35) == []
    with pytest.raises(ProblemDefinitionError, match="tolerance"):
        relaxation_violations(HAND, tolerance=1.5)


def test_repair_takes_the_best_stricter_value_and_leaves_no_violation():
    rows, changes = repair_relaxation(HAND)
    cot = {(r["actuation"], r["speed"], r["clearance"]): r["cot"] for r in rows}
    assert cot["rigid", 0.4, 0.0] == 0.544 and cot["rigid", 0.4, 0.01] == 0.544
    assert cot["rigid", 0.4, 0.02] == 0.598 and cot["rigid", 0.4, 0.03] == 0.780
    assert cot["rigid", 0.5, 0.0] == 0.300 and cot["rigid", 0.5, 0.01] == 0.100  # failed: kept
    assert cot["soft", 0.4, 0.0] == 0.15
    assert {c["case_id"] for c in changes} == {
        Case("walk", "rigid", 0.4, 0.0).id,
        Case("walk", "soft", 0.4, 0.0).id,
    }
    rigid = next(c for c in changes if "rigid" in c["case_id"])
    assert rigid["cot_solved"] == 0.786 and rigid["from_clearance"] == 0.01
    assert relaxation_violations(rows, tolerance=0.0) == []


def test_summarize_reports_violations_and_uses_the_repaired_table():
    study = summarize(HAND)
    assert len(study["relaxation_violations"]) == 3
    assert len(study["relaxation_repaired"]) == 2
    assert study["relaxation_tolerance"] == 0.01
    assert study["walk_saving"] == [[0.4, pytest.approx(1 - 0.15 / 0.544)]]
    assert {"v_wr_rigid", "v_rs", "max_walk_saving", "cases", "converged"} <= set(study)


# ----------------------------------------------------------------------------------------------
# The command line and a real study

POINTFOOT = Path(__file__).parent / "data" / "pointfoot_biped.urdf"


def test_cli_passes_multistart_and_rounds(monkeypatch, tmp_path, capsys):
    import biped_opt.commands.study as command
    from biped_opt.cli import main

    seen = {}

    def fake_run_study(out_dir, cases, settings, **kwargs):
        seen.update(kwargs, cases=list(cases))
        raise KeyboardInterrupt  # stop before anything is solved

    monkeypatch.setattr(command, "run_study", fake_run_study)
    args = ["study", "--out", str(tmp_path), "--quick", "--no-progress", "--multistart"]
    assert main([*args, "--rounds", "3"]) == 130
    assert seen["multistart"] is True and seen["rounds"] == 3 and len(seen["cases"]) == 12
    assert main(args[:-1]) == 130
    assert seen["multistart"] is False and seen["rounds"] == 2
    with pytest.raises(SystemExit):
        main([*args, "--rounds", "0"])
    assert "positive integer" in capsys.readouterr().err


@pytest.fixture(scope="module")
def real_study(tmp_path_factory):
    """Three rigid walks of the point-foot robot, swept then polished (about a minute)."""
    robot = str(POINTFOOT)
    settings = StudySettings(
        robot=robot,
        feet=("left=foot_a", "right=foot_b"),
        pairs=("hip_a:hip_b", "knee_a:knee_b"),
        intervals=(16, 6),
        backend="builtin",
        refine=False,  # one solve per start: the pass is under test, not the mesh refinement
    )
    cases = [
        Case("walk", "rigid", 0.3, 0.0, robot),
        Case("walk", "rigid", 0.3, 0.02, robot),
        Case("walk", "rigid", 0.4, 0.02, robot),
    ]
    out = tmp_path_factory.mktemp("multistart_study")
    study = run_study(out, cases, settings, workers=1, progress=False, multistart=True, rounds=2)
    return out, cases, settings, study


def test_real_study_keeps_the_best_verified_start(real_study):
    from biped_opt.study import load_case_result

    out, cases, _, study = real_study
    for case in cases:
        rec = json.loads(case_path(out, case).read_text())
        starts = rec["starts"]
        origins = [s["origin"] for s in starts[1:]] + [starts[0]["covers"]]
        assert sorted(origins) == sorted(o for o, _ in candidate_starts(case, cases))
        assert all(s["status"] not in ("started", None) for s in starts)
        verified = [s for s in starts if s["verified"]]
        assert verified, f"{case.id}: no verified start"
        assert is_verified(rec)
        assert rec["cot"] <= min(s["cot"] for s in verified) * (1 + 1e-4)
        assert starts[rec["best_start"]]["cot"] == pytest.approx(rec["cot"])
        # the gait in results/<id>/ is the record's best
        assert load_case_result(out, case).meta["cot"] == pytest.approx(rec["cot"])
    ms = study["multistart"]
    assert ms["polished_cases"] == 3 and ms["starts_solved"] == ms["this_run"]["starts_solved"]
    table = Table.from_csv(out / "summary.csv")
    assert study["relaxation_violations"] == relaxation_violations(table)
    report = (out / "REPORT.md").read_text()
    assert "## Multi-start and the relaxation check" in report
    assert f"({ms['starts_solved']} starts over 3 cases)." in report


def test_real_study_json_holds_no_absolute_path(real_study):
    out, _, _, study = real_study

    def strings(value):
        if isinstance(value, str):
            yield value
        elif isinstance(value, dict):
            for k, v in value.items():
                yield k
                yield from strings(v)
        elif isinstance(value, list):
            for v in value:
                yield from strings(v)

    written = json.loads((out / "study.json").read_text())
    absolute = [t for t in strings(written) if os.path.isabs(t) or str(out) in t]
    assert not absolute
    assert study["settings"]["robot"] == os.path.relpath(POINTFOOT, out.resolve())
    assert study["grid"]["robot"] == study["settings"]["robot"]
    assert (out / study["settings"]["robot"]).resolve() == POINTFOOT.resolve()


def test_real_study_resumes_without_solving_again(real_study):
    out, cases, settings, _ = real_study
    before = {c.id: case_path(out, c).read_bytes() for c in cases}
    again = run_study(out, cases, settings, workers=1, progress=False, multistart=True, rounds=2)
    assert again["multistart"]["this_run"]["starts_solved"] == 0
    assert again["solved_this_run"] == 0
    assert {c.id: case_path(out, c).read_bytes() for c in cases} == before


def test_report_section_lists_gains_and_violations_before_and_after(tmp_path):
    from biped_opt.study.report import _multistart_lines

    solver = _swept(tmp_path)
    _polish(tmp_path, solver, rounds=1)
    records = _records(tmp_path)
    study = summarize(Table.from_records(records.values()))
    study["multistart"] = multistart_summary(records)
    text = "\n".join(_multistart_lines(study))
    assert "optimum): 1 cases, by up to 20.0 % (median 20.0 %)." in text
    before, after = text.split("Violations after the multi-start pass:")
    # the polished (0.4, 0.01) case is 20 % cheaper than the chain's (0.4, 0): a violation now
    assert "| walk | rigid | 0.4 | 0 -> 0.01 | 1.4 | 1.12 | 20.0 % |" in after
    assert "None." in before.split("Violations of the continuation sweep's table:")[1]
    assert "1 value changed" in after


# ------------------------------------------------------------------- cold starts of soft cases


@dataclass
class StiffnessBasinSolver(BasinSolver):
    """As BasinSolver; a cold start with a stiffness guess lands in basin B (cheaper)."""

    def __call__(self, case: Case, warm) -> CaseResult:
        if isinstance(warm, ColdStart):
            log = Path(self.log)
            with log.open("a") as fh:
                fh.write(json.dumps([case.id, warm.label]) + "\n")
            assert dict(warm.overrides) == {"stiffness_guess": SOFT_STIFFNESS_GUESSES[0]}
            cot = (1.0 + case.speed) * FACTOR["B"]
            record = {"status": "optimal", "cot": cot, "resim_drift_local": DRIFT["B"]}
            return CaseResult(record, FakeResult(dict(record, case_id=case.id, basin="B")))
        return super().__call__(case, warm)


def test_soft_cases_get_cold_starts_with_other_stiffness_guesses(tmp_path):
    soft = build_grid(gaits=["walk"], actuations=["soft"], speeds=[0.2, 0.3], clearances=[0])
    starts = candidate_starts(soft[0], soft)
    labels = [f"cold k0={k:g}" for k in SOFT_STIFFNESS_GUESSES]
    assert [o for o, _ in starts] == ["cold", *labels, "speed 0.3"]
    assert all(isinstance(n, ColdStart) and n.label == o for o, n in starts[1 : 1 + len(labels)])
    assert not any(isinstance(n, ColdStart) for _, n in candidate_starts(CASES[0], CASES))

    solver = StiffnessBasinSolver(str(tmp_path / "calls.log"))
    run_sweep(soft, solver, tmp_path, workers=1, progress=False, payload_io=FAKE_PAYLOAD)
    run_multistart(soft, solver, tmp_path, rounds=2, workers=1, load_result=load_fake)
    for case in soft:
        rec = json.loads(case_path(tmp_path, case).read_text())
        assert rec["multistart_origin"] == labels[0] and rec["warm_start_from"] is None
        assert rec["cot"] == pytest.approx((1.0 + case.speed) * FACTOR["B"])
    calls = (tmp_path / "calls.log").read_text().splitlines()
    run_multistart(soft, solver, tmp_path, rounds=2, workers=1, load_result=load_fake)
    assert (tmp_path / "calls.log").read_text().splitlines() == calls  # nothing solved again


@dataclass
class RepeatingStiffnessSolver(StiffnessBasinSolver):
    """As StiffnessBasinSolver, but at speeds below ``slow`` a stiffness guess is clipped to
    the default start (``same_start``)."""

    slow: float = 0.25

    def same_start(self, case: Case, start: ColdStart) -> bool:
        return case.speed < self.slow


def test_a_cold_start_that_repeats_the_default_is_recorded_not_solved(tmp_path):
    soft = build_grid(gaits=["walk"], actuations=["soft"], speeds=[0.2, 0.3], clearances=[0])
    solver = RepeatingStiffnessSolver(str(tmp_path / "calls.log"))
    run_sweep(soft, solver, tmp_path, workers=1, progress=False, payload_io=FAKE_PAYLOAD)
    summary = run_multistart(soft, solver, tmp_path, rounds=2, workers=1, load_result=load_fake)
    calls = [json.loads(line) for line in (tmp_path / "calls.log").read_text().splitlines()]
    label = f"cold k0={SOFT_STIFFNESS_GUESSES[0]:g}"
    slow, fast = soft
    assert [slow.id, label] not in calls and [fast.id, label] in calls
    rec = json.loads(case_path(tmp_path, slow).read_text())
    (entry,) = [e for e in rec["starts"] if e["origin"] == label]
    assert entry["status"] == SAME_AS_COLD and entry["cot"] is None and not entry["verified"]
    records = {c.id: json.loads(case_path(tmp_path, c).read_text()) for c in soft}
    solved = multistart_summary(records)["starts_solved"]
    assert solved == sum(len(r["starts"]) - 1 for r in records.values()) - 1
    assert summary["starts_solved"] >= 1
    # a second run records nothing new and solves nothing
    before = (tmp_path / "calls.log").read_text()
    run_multistart(soft, solver, tmp_path, rounds=2, workers=1, load_result=load_fake)
    assert (tmp_path / "calls.log").read_text() == before
    again = json.loads(case_path(tmp_path, slow).read_text())
    assert [e["origin"] for e in again["starts"]].count(label) == 1


def test_same_cold_start_compares_the_clipped_stiffness_guesses():
    """SoftLegs' soft walk on the default mesh: at 0.1 m/s every pair's cap is below 5 N m/rad,
    so k0 = 5 and the default 20 are the same start; at 0.4 m/s the hip and knee caps are
    above 5 and they differ.  Rigid cases and other overrides are never the same start."""
    from biped_opt.study.gait_case import same_cold_start

    settings = StudySettings()
    k5 = ColdStart("cold k0=5", (("stiffness_guess", 5.0),))
    assert same_cold_start(Case("walk", "soft", 0.1, 0.01), k5, settings)
    assert not same_cold_start(Case("walk", "soft", 0.4, 0.01), k5, settings)
    assert not same_cold_start(Case("walk", "rigid", 0.1, 0.01), k5, settings)
    other = ColdStart("other", (("stiffness_guess", 5.0), ("friction", 0.5)))
    assert not same_cold_start(Case("walk", "soft", 0.1, 0.01), other, settings)


def test_solve_case_applies_the_cold_start_overrides(monkeypatch):
    from biped_opt.study import gait_case

    seen = {}

    def fake_solve(robot, request, options, solver, warm_start=None, verify=True):
        seen.update(options=options, warm_start=warm_start)
        raise RuntimeError("stop here")

    monkeypatch.setattr(gait_case, "solve_gait", fake_solve)
    monkeypatch.setattr(gait_case, "load_study_robot", lambda name, settings: None)
    start = ColdStart("cold k0=5", (("stiffness_guess", 5.0),))
    with pytest.raises(RuntimeError, match="stop here"):
        gait_case.solve_case(Case("walk", "soft", 0.3, 0.0), start, StudySettings(refine=False))
    assert seen["options"].stiffness_guess == 5.0 and seen["warm_start"] is None


def test_mesh_check_settings_reach_the_refinement(monkeypatch):
    from biped_opt.gaits.refine import MESH_CHECK_ROUNDS, Refinement
    from biped_opt.study import gait_case

    seen = {}

    def fake_resolved(robot, request, options, solver, warm_start=None, refinement=None, **kw):
        seen["refinement"] = refinement
        raise RuntimeError("stop here")

    monkeypatch.setattr(gait_case, "solve_resolved", fake_resolved)
    monkeypatch.setattr(gait_case, "load_study_robot", lambda name, settings: None)
    case = Case("walk", "soft", 0.3, 0.0)
    for settings, checked in (
        (StudySettings(), False),
        (StudySettings(mesh_check=True), True),
        (StudySettings(refine_order="intervals"), False),
    ):
        with pytest.raises(RuntimeError, match="stop here"):
            gait_case.solve_case(case, None, settings)
        r = seen["refinement"]
        assert r.order is settings.refine_order  # the study's refinement order reaches it
        if checked:
            assert r.mesh_check and r.max_rounds == MESH_CHECK_ROUNDS
        else:  # the default budget
            assert r == Refinement(order=settings.refine_order)
    with pytest.raises(ProblemDefinitionError, match="mesh_check refines further"):
        StudySettings(mesh_check=True, refine=False)
    assert StudySettings.from_dict({}).mesh_check is False


RUNS = build_grid(gaits=["run"], actuations=["rigid"], speeds=[0.2, 0.3], clearances=[0.01])


def test_running_cases_also_start_from_their_speed_neighbours_without_duals(tmp_path):
    middle = RUNS[0]
    starts = candidate_starts(middle, RUNS)
    assert [o for o, _ in starts] == ["cold", "speed 0.3", "speed 0.3 primal"]
    assert isinstance(starts[-1][1], PrimalStart) and starts[-1][1].id == RUNS[1].id
    # Walking cases have none.
    assert not any(isinstance(n, PrimalStart) for _, n in candidate_starts(CASES[1], CASES))

    solver = BasinSolver(str(tmp_path / "calls.log"))
    run_sweep(RUNS, solver, tmp_path, workers=1, progress=False, payload_io=FAKE_PAYLOAD)
    run_multistart(RUNS, solver, tmp_path, rounds=1, workers=1, load_result=load_fake)
    for case, other in ((RUNS[0], RUNS[1]), (RUNS[1], RUNS[0])):
        rec = json.loads(case_path(tmp_path, case).read_text())
        by_origin = {s["origin"]: s for s in rec["starts"]}
        primal = by_origin[f"speed {other.speed:g} primal"]
        assert primal["source"] == other.id and primal["verified"]
        # Both end in the cheaper basin; the first case polished reaches it by its primal
        # start, the second already by the warm start from the first's new best.
        assert rec["cot"] == pytest.approx((1.0 + case.speed) * FACTOR["B"])
        assert rec["warm_start_from"] == other.id
    first = json.loads(case_path(tmp_path, RUNS[0]).read_text())
    assert first["multistart_origin"] == "speed 0.3 primal"
