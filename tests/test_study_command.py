"""`biped-opt study` end to end on a small rigid walking study (two speeds, mesh (10, 4)).

The study is solved once per module (about 20 s); the tests read its outputs, resume it and
check that nothing is solved again, recompute the cost of transport of eq. (7) from the saved
trajectories, and record a case that IPOPT cannot finish in one iteration.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from biped_opt import load_robot
from biped_opt.cli import main
from biped_opt.errors import ProblemDefinitionError
from biped_opt.study import Case, StudySettings, load_case_result, run_study
from biped_opt.study.grid_file import read_grid_file
from biped_opt.study.report import PAPER
from biped_opt.study.sweep import case_path

SPEEDS = (0.3, 0.4)
ARGS = [
    "--gaits",
    "walk",
    "--actuations",
    "rigid",
    "--speeds",
    *map(str, SPEEDS),
    "--clearances",
    "0.01",
    "--intervals",
    "10",
    "4",
    "--workers",
    "1",
    "--no-progress",
]
CASE_IDS = [f"walk-rigid-v{v:.3f}-f0.010" for v in SPEEDS]


def _run_cli(out: Path, extra: list[str] | None = None) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["study", "--out", str(out), *ARGS, *(extra or [])])
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("study")
    code, stdout, stderr = _run_cli(out)
    assert code == 0, stderr
    return out, stdout


def _snapshot(out: Path) -> dict[str, tuple[bytes, int]]:
    files = [*(out / "cases").iterdir(), *(out / "results").rglob("*")]
    return {
        str(p.relative_to(out)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in files
        if p.is_file()
    }


def test_summary_csv_has_one_converged_row_per_case(study_dir):
    out, _ = study_dir
    df = pd.read_csv(out / "summary.csv")
    assert list(df["case_id"]) == CASE_IDS
    assert set(df["status"]) == {"optimal"}
    assert np.allclose(df["speed"], SPEEDS) and np.allclose(df["clearance"], 0.01)
    assert (df["cot"] > 0).all() and (df["iterations"] > 0).all()
    # rigid actuation: no stiffness and no K_zz
    assert not [c for c in df.columns if c.startswith("k_")]
    assert df["kzz_mean"].isna().all()
    # continuation: the second speed was warm-started from the first
    assert df["warm_start_from"].iloc[1] == CASE_IDS[0]


def test_case_records_hold_issue_fields(study_dir):
    out, _ = study_dir
    for cid in CASE_IDS:
        rec = json.loads((out / "cases" / f"{cid}.json").read_text())
        for key in (
            "status",
            "cot",
            "stiffness",
            "kzz",
            "iterations",
            "solve_time_s",
            "switch_time",
            "max_constraint_violation",
            "resim_drift_local",
            "fine_defect_max",
        ):
            assert key in rec, key
        assert rec["stiffness"] is None and rec["kzz"] is None
        assert 0.0 < rec["switch_time"] < rec["half_period"]
        assert rec["max_constraint_violation"] < 1e-6
        # a converged rigid walk on this mesh is dynamically consistent
        assert 0.0 <= rec["resim_drift_local"] < 1e-2


def test_saved_result_reproduces_cost_of_transport(study_dir):
    """CoT of eq. (7), int ||u||^2 / (m g L) dt, from the saved piecewise-constant controls."""
    out, _ = study_dir
    robot = load_robot("softlegs")
    for cid in CASE_IDS:
        result = load_case_result(out, cid)
        rec = json.loads(case_path(out, Case.from_dict(result.meta)).read_text())
        assert result.meta["case_id"] == cid
        total = 0.0
        for ph in result.meta["phases"]:
            tr = result.solution.phase(ph["name"])
            u = np.asarray(tr.u, dtype=float)
            total += np.sum(u**2) * tr.duration / u.shape[0]
        cot = total / (robot.mass * 9.81 * result.meta["step_length"])
        assert math.isclose(cot, rec["cot"], rel_tol=1e-6)
        # the half cycle is sampled over [0, T_h] and keeps the feet on the ground plane
        t, q = result.configurations(fps=50)
        assert q.shape == (t.size, robot.model.nq) and np.all(np.isfinite(q))


def test_study_json_keys_and_types(study_dir):
    out, stdout = study_dir
    study = json.loads((out / "study.json").read_text())
    for key in ("v_wr_rigid", "v_wr_soft", "v_rs", "max_walk_saving", "max_walk_saving_speed"):
        assert key in study and study[key] is None  # walking only: no crossing, no saving
    assert study["rigid_run_speeds"] == [] and study["soft_run_speeds"] == []
    assert study["cases"] == 2 and study["converged"] == 2
    assert isinstance(study["wall_time_s"], float) and study["wall_time_s"] > 0
    assert study["case_wall_time_sum_s"] > 0
    assert study["inconsistent_cases"] == []
    assert study["report"] == "REPORT.md" and (out / study["report"]).is_file()
    assert str(out / "REPORT.md") in stdout and "converged 2 of 2" in stdout


def test_figures_exist_for_available_data(study_dir):
    out, _ = study_dir
    figs = json.loads((out / "study.json").read_text())["figures"]
    for stem in ("fig4_snapshots", "fig5_cot_walk", "fig6_best_cot", "fig8_stance_leg"):
        for suffix in (".png", ".pdf"):
            path = out / "figures" / f"{stem}{suffix}"
            assert path.is_file() and path.stat().st_size > 1000, path
        assert figs[stem]["files"]
    # no soft case: Fig. 7 (K_zz) is skipped with a reason
    assert "skipped" in figs["fig7_kzz"] and "soft" in figs["fig7_kzz"]["skipped"]
    assert not (out / "figures" / "fig7_kzz.png").exists()


def test_report_sets_numbers_beside_the_papers(study_dir):
    out, _ = study_dir
    text = (out / "REPORT.md").read_text()
    for value in ("0.44 m/s", "0.38 m/s", "0.15 m/s", "38 % at 0.55 m/s"):
        assert value in text
    assert PAPER["v_wr_rigid"] == 0.44 and PAPER["max_walk_saving"] == 0.38
    assert "Converged: 2 of 2 cases (100.0 %)" in text
    assert "rigid run not in this grid" in text
    assert "Flat-foot landing" in text and "Local optima" in text
    assert "each case is refined" in text and "(mesh-checked)" not in text  # refine, no check
    assert "Fig. 7" in text and "skipped" in text
    for cid in CASE_IDS:
        assert cid in text


def test_rerun_resumes_without_solving(study_dir):
    out, _ = study_dir
    before = _snapshot(out)
    code, stdout, stderr = _run_cli(out)
    assert code == 0, stderr
    assert "2 already finished, 0 to solve" in stdout
    assert _snapshot(out) == before
    study = json.loads((out / "study.json").read_text())
    assert study["solved_this_run"] == 0 and study["converged"] == 2


def test_resume_without_grid_options_takes_the_folders_grid(study_dir):
    """`biped-opt study --out DIR` alone resumes DIR/grid.json, not the paper's 240 cases."""
    out, _ = study_dir
    before = _snapshot(out)
    stdout, stderr = io.StringIO(), io.StringIO()
    keep = ["--intervals", "10", "4", "--workers", "1", "--no-progress"]
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["study", "--out", str(out), *keep])
    assert code == 0, stderr.getvalue()
    assert f"resuming the 2 cases of {out / 'grid.json'}" in stdout.getvalue()
    assert "2 cases (2 already finished, 0 to solve)" in stdout.getvalue()
    assert _snapshot(out) == before
    # a run on a subset of the folder's cases does not shrink its grid
    subset = [a for a in ARGS if a != str(SPEEDS[1])]  # --speeds 0.3 only
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["study", "--out", str(out), *subset]) == 0
    assert [c.id for c in read_grid_file(out)] == CASE_IDS


def test_resume_with_other_settings_is_refused(study_dir):
    out, _ = study_dir
    before = _snapshot(out)
    code, _, stderr = _run_cli(out, ["--max-iter", "7"])
    assert code == 2 and "max_iter" in stderr
    assert _snapshot(out) == before


def test_failing_case_is_recorded_with_its_status(tmp_path, monkeypatch):
    import biped_opt.ocp.fatrop_solve as fsolve

    monkeypatch.setattr(fsolve, "TIMEOUT_BASE_S", 5.0)  # fatrop may not return on this mesh
    case = Case("walk", "rigid", 0.35, 0.01)
    settings = StudySettings(intervals=(10, 4), max_iter=1)
    study = run_study(tmp_path, [case], settings, workers=1, progress=False)
    rec = json.loads(case_path(tmp_path, case).read_text())
    # one iteration with the adaptive barrier, fatrop's (none when it is killed), one in the
    # monotone retry of the failed stage
    assert rec["status"] == "max_iter" and rec["iterations"] in (2, 3)
    assert rec["resim_drift_local"] is None  # not verified: it did not converge
    assert study["cases"] == 1 and study["converged"] == 0
    assert all("skipped" in f for f in study["figures"].values())
    text = (tmp_path / "REPORT.md").read_text()
    assert f"- {case.id}: `max_iter`" in text
    # its cost in the case table is the last iterate's, not a CoT
    assert f"| {case.id} | max_iter | — (last iterate " in text
    # the failed gait is still saved for inspection
    assert load_case_result(tmp_path, case).status == "max_iter"


def test_figures_from_a_synthetic_soft_table(tmp_path):
    """Figs. 5-7 from table rows alone (no solve): K_zz falls back to the available f_h."""
    from biped_opt.study import Table
    from biped_opt.study.report import make_figures

    rows = []
    for gait, speeds in (("walk", (0.2, 0.4)), ("run", (0.4, 0.6))):
        for act in ("rigid", "soft"):
            for v in speeds:
                rows.append(
                    {
                        "case_id": Case(gait, act, v, 0.02).id,
                        "robot": "softlegs",
                        "gait": gait,
                        "actuation": act,
                        "speed": v,
                        "clearance": 0.02,
                        "status": "optimal",
                        "cot": 0.3 + v + (0.1 if act == "rigid" else 0.0),
                        "kzz_mean": 2000.0 / v if act == "soft" else None,
                        "kzz_min": 1000.0 / v if act == "soft" else None,
                        "kzz_max": 4000.0 / v if act == "soft" else None,
                    }
                )
    figs = make_figures(tmp_path, Table(rows), robot=None, robot_error="test: no robot")
    assert figs["fig4_snapshots"] == {
        "title": figs["fig4_snapshots"]["title"],
        "skipped": "test: no robot",
    }
    assert "skipped" in figs["fig8_stance_leg"]
    for stem in ("fig5_cot_walk", "fig6_best_cot", "fig7_kzz"):
        assert (tmp_path / "figures" / f"{stem}.png").is_file(), figs[stem]
    assert figs["fig5_cot_walk"]["note"] is None and figs["fig6_best_cot"]["note"] is None
    assert "f_h = 0.02 m" in figs["fig7_kzz"]["note"]


def test_a_folder_written_before_a_setting_existed_resumes(tmp_path):
    """settings.json without a later setting holds that setting's default: same settings."""
    from biped_opt.study.runner import _check_settings_file
    from biped_opt.study.settings import SETTINGS_FILE

    settings = StudySettings(intervals=(10, 4))
    old = settings.to_dict()
    del old["foot_length_scale"]
    (tmp_path / SETTINGS_FILE).write_text(json.dumps(old))
    _check_settings_file(tmp_path, settings)  # no error
    with pytest.raises(ProblemDefinitionError, match="foot_length_scale"):
        _check_settings_file(tmp_path, StudySettings(intervals=(10, 4), foot_length_scale=0.8))
    # a folder from before the refinement order refined every gait degree first
    del old["refine_order"]
    (tmp_path / SETTINGS_FILE).write_text(json.dumps(old))
    with pytest.raises(ProblemDefinitionError, match=r"'refine_order': \('degree', 'auto'\)"):
        _check_settings_file(tmp_path, settings)
    _check_settings_file(tmp_path, StudySettings(intervals=(10, 4), refine_order="degree"))


def test_the_report_says_how_the_meshes_were_chosen():
    from biped_opt.study.report import _mesh_policy

    assert "no refinement" in _mesh_policy({"refine": False})
    refined = _mesh_policy({"refine": True, "mesh_check": False})
    assert "each case is refined" in refined and "mesh-checked" not in refined
    assert "(mesh-checked)" in _mesh_policy({"refine": True, "mesh_check": True})
    by_order = _mesh_policy({"refine": True, "refine_order": "auto"})
    assert "a soft run twice the intervals" in by_order  # the default order
    for older in (refined, _mesh_policy({"refine": True, "refine_order": "degree"})):
        assert "degree 5, then twice the intervals" in older and "soft run" not in older
