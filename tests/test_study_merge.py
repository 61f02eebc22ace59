"""Merging studies solved in pieces (`biped_opt.study.merge`, `biped-opt merge`).

The sources are study folders written here record by record (as the sweep writes them), so
no gait is solved; the merged folder's table, numbers and report come from the real study
code.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from biped_opt.cli import main
from biped_opt.errors import ProblemDefinitionError, ResultFileError
from biped_opt.study import Case, StudySettings, Table
from biped_opt.study.case_files import case_path, write_record
from biped_opt.study.grid_file import read_grid_file
from biped_opt.study.merge import MERGE_FILE, merge_studies
from biped_opt.study.sweep import CaseResult, run_sweep

SETTINGS = StudySettings(intervals=(6, 2), degree=3)


def _record(case: Case, cot: float, status: str = "optimal", drift: float = 1e-6, **extra):
    soft = case.actuation.value == "soft"
    record = {
        **case.to_dict(),
        "case_id": case.id,
        "status": status,
        "cot": cot,
        "mechanical_cot": 2 * cot,
        "stiffness": {"left_hip": 10.0 * cot, "left_knee": 5.0} if soft else None,
        "kzz": {"mean": 900.0, "min": 800.0, "max": 1000.0} if soft else None,
        "iterations": 30,
        "solve_time_s": 1.5,
        "wall_time_s": 2.0,
        "resim_drift_local": drift,
        "loop_gap": 1e-12,
        "payload_file": None,
    }
    record.update(extra)
    return record


def _folder(path: Path, records: list[dict], settings: StudySettings = SETTINGS) -> Path:
    (path / "cases").mkdir(parents=True)
    (path / "settings.json").write_text(json.dumps(settings.to_dict()), encoding="utf-8")
    for record in records:
        write_record(case_path(path, Case.from_dict(record)), record)
    return path


def _case(gait: str, actuation: str, speed: float) -> Case:
    return Case(gait, actuation, speed, 0.01)


def test_two_folders_merge_into_a_study_that_resumes(tmp_path):
    walk_rigid = [_case("walk", "rigid", v) for v in (0.3, 0.4)]
    walk_soft = [_case("walk", "soft", v) for v in (0.3, 0.4)]
    a = _folder(tmp_path / "a", [_record(c, 0.2 + c.speed) for c in walk_rigid])
    b = _folder(tmp_path / "b", [_record(c, 0.1 + c.speed) for c in walk_soft])
    # b's 0.4 m/s case has its gait: a result folder and the sweep's pointer file
    payload = b / "cases" / f"{walk_soft[1].id}.payload.json"
    payload.write_text(json.dumps({"result_dir": f"results/{walk_soft[1].id}"}), encoding="utf-8")
    (b / "results" / walk_soft[1].id).mkdir(parents=True)
    # a stub gait whose result.json holds the mesh-check verdict the old record lacks
    stub = json.dumps({"mesh_independent": True})
    (b / "results" / walk_soft[1].id / "result.json").write_text(stub, encoding="utf-8")
    record = json.loads(case_path(b, walk_soft[1]).read_text())
    record["payload_file"] = payload.name
    case_path(b, walk_soft[1]).write_text(json.dumps(record))

    out = tmp_path / "merged"
    study = merge_studies(out, [a, b])

    assert study["cases"] == 4 and study["converged"] == 4
    assert study["solved_this_run"] == 0
    assert [s["cases"] for s in study["merge"]["sources"]] == [2, 2]
    assert study["merge"]["sources"][0]["path"] == "../a"  # relative to the merged folder
    saving = dict(study["walk_saving"])
    assert saving[0.3] == pytest.approx(1 - 0.4 / 0.5)
    table = Table.from_csv(out / "summary.csv")
    assert sorted(r["case_id"] for r in table.rows) == sorted(c.id for c in walk_rigid + walk_soft)
    assert (out / "results" / walk_soft[1].id / "result.json").is_file()
    assert (out / "cases" / payload.name).is_file()
    merged = json.loads(case_path(out, walk_soft[1]).read_text())
    assert merged["merged_from"] == "../b" and merged["payload_file"] == payload.name
    assert merged["mesh_independent"] is True  # taken from the gait's result.json
    assert "mesh_independent" not in json.loads(case_path(out, walk_soft[0]).read_text())
    report = (out / "REPORT.md").read_text()
    assert "merged by `biped-opt merge` from" in report and "`../b`: 2 cases" in report
    assert str(tmp_path) not in (out / "study.json").read_text()  # no absolute path
    figures = study["figures"]
    assert "files" in figures["fig5_cot_walk"]
    # b's one gait is a stub: the snapshot figure picks it (the only case with a gait) and
    # fails to read it; the reason names the case relative to the folder
    assert "results/walk-soft-v0.400-f0.010" in figures["fig4_snapshots"]["skipped"]

    calls = []

    def solve(case, warm):
        calls.append(case.id)
        return CaseResult({"status": "optimal", "cot": 1.0})

    extra = _case("walk", "rigid", 0.5)
    run_sweep([*walk_rigid, *walk_soft, extra], solve, out, workers=1, progress=False)
    assert calls == [extra.id]  # the merged cases are finished: only the new one is solved
    # the merged folder's grid is the union of its sources' cases
    assert sorted(c.id for c in read_grid_file(out)) == sorted(c.id for c in walk_rigid + walk_soft)


def test_a_case_in_several_sources_keeps_the_verified_cheapest(tmp_path):
    case = _case("walk", "rigid", 0.4)
    a = _folder(tmp_path / "a", [_record(case, 0.30)])
    b = _folder(tmp_path / "b", [_record(case, 0.20, drift=0.5)])  # fails the re-simulation
    c = _folder(tmp_path / "c", [_record(case, 0.25)])
    d = _folder(tmp_path / "d", [_record(case, 0.10, status="max_time")])

    study = merge_studies(tmp_path / "m", [a, b, c, d])

    (dup,) = study["merge"]["duplicates"]
    assert dup["case_id"] == case.id and dup["kept"] == "../c"
    assert [r["cot"] for r in dup["records"]] == [0.30, 0.20, 0.25, 0.10]
    row = Table.from_csv(tmp_path / "m" / "summary.csv").rows[0]
    assert row["cot"] == 0.25
    assert json.loads((tmp_path / "m" / MERGE_FILE).read_text()) == study["merge"]


def test_unusable_duplicates_keep_the_first(tmp_path):
    case = _case("run", "soft", 0.2)
    a = _folder(tmp_path / "a", [_record(case, 0.5, status="max_time")])
    b = _folder(tmp_path / "b", [_record(case, 0.1, status="infeasible")])
    merge_studies(tmp_path / "m", [a, b])
    assert Table.from_csv(tmp_path / "m" / "summary.csv").rows[0]["status"] == "max_time"


def test_a_results_table_merges_its_rows(tmp_path):
    cases = [_case("walk", "soft", 0.3), _case("walk", "rigid", 0.3)]
    a = _folder(tmp_path / "a", [_record(c, 0.2) for c in cases])
    merge_studies(tmp_path / "m1", [a])
    published = tmp_path / "published"  # a report folder: table and numbers, no records
    published.mkdir()
    for name in ("summary.csv", "study.json"):
        shutil.copy(tmp_path / "m1" / name, published / name)
    extra = _folder(tmp_path / "b", [_record(_case("walk", "rigid", 0.4), 0.7)])

    study = merge_studies(tmp_path / "m2", [published / "summary.csv", extra])

    assert study["cases"] == 3
    assert [s["kind"] for s in study["merge"]["sources"]] == ["table", "folder"]
    assert study["cases_without_wall_time"] == 2
    before = {r["case_id"]: r for r in Table.from_csv(tmp_path / "m1" / "summary.csv").rows}
    after = {r["case_id"]: r for r in Table.from_csv(tmp_path / "m2" / "summary.csv").rows}
    for case_id, row in before.items():
        assert after[case_id] == row  # the row is carried over exactly
    soft = json.loads(case_path(tmp_path / "m2", cases[0]).read_text())
    assert soft["imported_from"] == "../published/summary.csv"
    assert soft["stiffness"] == {"left_hip": pytest.approx(2.0), "left_knee": 5.0}
    assert soft["payload_file"] is None
    assert "a results table (its rows; no gaits" in (tmp_path / "m2" / "REPORT.md").read_text()


def test_sources_with_other_settings_are_refused(tmp_path):
    a = _folder(tmp_path / "a", [_record(_case("walk", "rigid", 0.3), 0.2)])
    other = StudySettings(intervals=(6, 2), degree=5)
    b = _folder(tmp_path / "b", [_record(_case("walk", "rigid", 0.4), 0.2)], other)
    with pytest.raises(ProblemDefinitionError, match=r"other settings.*'degree': \(3, 5\)"):
        merge_studies(tmp_path / "m", [a, b])
    assert not (tmp_path / "m").exists()  # nothing written


def test_another_refinement_order_merges_the_records_it_refined_alike(tmp_path, capsys):
    auto = StudySettings(intervals=(6, 2), degree=3, refine_order="auto")
    degree = StudySettings(intervals=(6, 2), degree=3, refine_order="degree")
    soft_run = _case("run", "soft", 0.4)
    a = _folder(tmp_path / "a", [_record(soft_run, 0.30)], auto)  # refined intervals first
    old = [_record(_case("walk", "soft", 0.4), 0.2), _record(_case("run", "soft", 0.2), 0.25)]
    b = _folder(tmp_path / "b", [*old, _record(soft_run, 0.10)], degree)

    study = merge_studies(tmp_path / "m", [a, b])

    # auto refines the soft walk degree first, as b did; b's soft runs were refined degree
    # first where auto doubles the intervals: left out, even the cheaper 0.4 m/s one
    assert study["cases"] == 2 and study["merge"]["duplicates"] == []
    left = study["merge"]["left_out"]
    assert [(e["case_id"], e["refined"], e["merged_order"]) for e in left] == [
        ("run-soft-v0.200-f0.010", "degree", "intervals"),
        (soft_run.id, "degree", "intervals"),
    ]
    assert json.loads((tmp_path / "m" / "settings.json").read_text())["refine_order"] == "auto"
    rows = Table.from_csv(tmp_path / "m" / "summary.csv").rows
    assert {r["case_id"]: r["cot"] for r in rows} == {soft_run.id: 0.30, old[0]["case_id"]: 0.2}
    report = (tmp_path / "m" / "REPORT.md").read_text()
    assert "2 records left out, refined in another order" in report

    # the other way round every record was refined as `degree` says but a's soft run
    merged = merge_studies(tmp_path / "m2", [b, a])
    assert [e["case_id"] for e in merged["merge"]["left_out"]] == [soft_run.id]
    assert merged["cases"] == 3

    assert main(["merge", "--out", str(tmp_path / "m3"), str(a), str(b)]) == 0
    assert "left out run-soft-v0.200-f0.010 from" in capsys.readouterr().out


def test_bad_sources_and_outputs_get_clear_errors(tmp_path):
    a = _folder(tmp_path / "a", [_record(_case("walk", "rigid", 0.3), 0.2)])
    with pytest.raises(ProblemDefinitionError, match="at least one source"):
        merge_studies(tmp_path / "m", [])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(ProblemDefinitionError, match="not an empty folder"):
        merge_studies(tmp_path / "full", [a])
    with pytest.raises(ResultFileError, match="neither a study folder"):
        merge_studies(tmp_path / "m", [tmp_path / "nothing"])
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "summary.csv").write_text((a / "settings.json").read_text())
    with pytest.raises(ResultFileError, match="no study.json beside it"):
        merge_studies(tmp_path / "m", [lone])
    (a / "settings.json").unlink()
    with pytest.raises(ResultFileError, match="no settings.json"):
        merge_studies(tmp_path / "m", [a])


def test_merge_command(tmp_path, capsys):
    a = _folder(tmp_path / "a", [_record(_case("walk", "rigid", 0.3), 0.2)])
    b = _folder(tmp_path / "b", [_record(_case("run", "rigid", 0.3), 0.4)])
    assert main(["merge", "--out", str(tmp_path / "m"), str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "merged 2 cases from 2 sources" in out and "report:" in out
    assert main(["merge", "--out", str(tmp_path / "m"), str(a)]) == 2  # not empty
    assert "not an empty folder" in capsys.readouterr().err
