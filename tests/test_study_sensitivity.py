"""The sensitivity study: its variants, its table from synthetic studies, and a tiny real run.

The real run solves two rigid walks of the point-foot robot for two variants (about 15 s).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json

import pytest

from biped_opt.cli import main
from biped_opt.errors import ProblemDefinitionError
from biped_opt.study import Case, StudySettings, summarize
from biped_opt.study.sensitivity import (
    COLUMNS,
    NOT_IN_GRID,
    VARIANTS,
    VARIED_FIELDS,
    Variant,
    run_sensitivity,
    select_variants,
    sensitivity_rows,
    write_sensitivity,
)

# ------------------------------------------------------------------------------- variants


def test_each_variant_changes_one_choice_of_the_default():
    base = StudySettings()
    assert VARIANTS[0].name == "default" and not VARIANTS[0].overrides
    assert VARIANTS[0].settings(base) == base
    names = [v.name for v in VARIANTS]
    assert len(set(names)) == len(names)
    seen = set()
    for variant in VARIANTS[1:]:
        assert len(variant.overrides) == 1, variant
        settings = variant.settings(base)  # validated (GaitOptions raises on bad values)
        changed = {
            f.name
            for f in dataclasses.fields(StudySettings)
            if getattr(settings, f.name) != getattr(base, f.name)
        }
        assert changed == set(variant.overrides) <= set(VARIED_FIELDS)
        key = tuple(variant.overrides.items())
        assert key not in seen
        seen.add(key)
    assert set(VARIED_FIELDS) == {k for v in VARIANTS for k in v.overrides}


def test_select_variants_keeps_the_list_order_and_refuses_unknown_names():
    assert [v.name for v in select_variants(["velocity-6", "default"])] == [
        "default",
        "velocity-6",
    ]
    assert select_variants() == list(VARIANTS)
    with pytest.raises(ProblemDefinitionError, match="unknown sensitivity variant"):
        select_variants(["stiff-feet"])


def test_a_variant_may_only_change_the_modelling_choices_and_must_be_valid():
    with pytest.raises(ProblemDefinitionError, match="may change"):
        Variant("mesh", "another mesh", {"degree": 5}).settings(StudySettings())
    with pytest.raises(ProblemDefinitionError, match="min_phase_fraction"):
        Variant("bad", "bad", {"min_phase_fraction": 0.6}).settings(StudySettings())


def test_the_base_settings_must_leave_the_varied_choices_at_their_defaults(tmp_path):
    cases = [Case("walk", "rigid", 0.3, 0.01)]
    with pytest.raises(ProblemDefinitionError, match="velocity_limit"):
        run_sensitivity(tmp_path, cases, StudySettings(velocity_limit=8.0))
    assert not (tmp_path / "variants").exists()


# ------------------------------------------------------------------------ table (no solves)


def _row(gait, act, v, cot, status="optimal"):
    case = Case(gait, act, v, 0.01)
    return {
        "case_id": case.id,
        "robot": case.robot,
        "gait": case.gait,
        "actuation": case.actuation,
        "speed": case.speed,
        "clearance": case.clearance,
        "status": status,
        "cot": cot,
    }


def _synthetic():
    """Default: rigid walk/run cross at 0.45 m/s, soft walk cheaper; armature: run never
    cheaper than walk, one run failed."""
    default = [
        _row("walk", "rigid", 0.3, 0.2),
        _row("walk", "rigid", 0.6, 0.4),
        _row("run", "rigid", 0.3, 0.3),
        _row("run", "rigid", 0.6, 0.3),
        _row("walk", "soft", 0.3, 0.1),
        _row("walk", "soft", 0.6, 0.3),
    ]
    armature = [
        _row("walk", "rigid", 0.3, 0.2),
        _row("walk", "rigid", 0.6, 0.4),
        _row("run", "rigid", 0.3, 0.5),
        _row("run", "rigid", 0.6, None, "failed"),
        _row("walk", "soft", 0.3, 0.1),
        _row("walk", "soft", 0.6, 0.2),
    ]
    by_name = {v.name: v for v in VARIANTS}
    # armature first: the table puts the default's row first whatever the order given
    return [
        (by_name["armature"], summarize(armature), armature),
        (by_name["default"], summarize(default), default),
    ]


def test_table_rows_from_synthetic_studies():
    rows = sensitivity_rows(_synthetic())
    assert [r["variant"] for r in rows] == ["default", "armature"]
    default, armature = (r["cells"] for r in rows)
    assert set(default) == {k for k, _ in COLUMNS}
    assert default["v_wr_rigid"] == "0.45"
    assert default["v_wr_soft"] == NOT_IN_GRID  # no soft run in the grid
    assert default["soft_run"] == NOT_IN_GRID
    # soft cheaper at the lowest speed both have
    assert default["v_rs"] == "≤ 0.3 (soft cheaper at the lowest common speed)"
    assert default["max_walk_saving"] == "50.0 % (0.3 m/s)"
    assert default["rigid_run"] == "2 of 2"
    assert default["converged"] == "6 of 6"
    assert armature["v_wr_rigid"] == "—"
    assert "v_wr_rigid" in rows[1]["notes"] and "v_wr_rigid" not in rows[0]["notes"]
    assert armature["max_walk_saving"] == "50.0 % (0.3 m/s)"
    assert armature["rigid_run"] == "1 of 2 (0.3)"
    assert armature["converged"] == "5 of 6"
    assert rows[1]["overrides"] == {"rotor_inertia": "armature"}
    assert rows[0]["numbers"]["v_wr_rigid"] == pytest.approx(0.45)


def test_write_sensitivity_files(tmp_path):
    results = _synthetic()
    cases = [Case(r["gait"], r["actuation"], r["speed"], r["clearance"]) for r in results[1][2]]
    data = write_sensitivity(tmp_path, cases, StudySettings(), results, {"default": 1.0})
    md = (tmp_path / "SENSITIVITY.md").read_text(encoding="utf-8")
    assert "walk at 0.3, 0.6 m/s; run at 0.3, 0.6 m/s; rigid and soft actuation" in md
    assert "Each row varies one choice from the default row" in md
    table = [line for line in md.splitlines() if line.startswith("| **")]
    assert [line.split("|")[1].strip() for line in table] == ["**default**", "**armature**"]
    assert "| walk-rigid-v0.300-f0.010 | 0.2 | 0.2 |" in md
    assert "| run-rigid-v0.600-f0.010 | 0.3 | — |" in md
    assert "Each variant's full report: `variants/<variant>/REPORT.md`." in md
    saved = json.loads((tmp_path / "sensitivity.json").read_text(encoding="utf-8"))
    assert saved == json.loads(json.dumps(data))
    assert [r["variant"] for r in saved["rows"]] == ["default", "armature"]
    assert saved["folders"]["armature"] == "variants/armature"
    assert saved["cot"]["run-rigid-v0.600-f0.010"] == {"default": 0.3, "armature": None}
    assert saved["unverified"] == {}


def test_cases_failing_the_checks_are_marked_in_the_cot_table(tmp_path):
    from biped_opt.results.verification import DRIFT_LIMIT

    results = _synthetic()
    armature_rows = results[0][2]
    bad = next(r for r in armature_rows if r["actuation"] == "soft" and r["speed"] == 0.6)
    bad["resim_drift_local"] = 2 * DRIFT_LIMIT
    cases = [Case(r["gait"], r["actuation"], r["speed"], r["clearance"]) for r in results[1][2]]
    data = write_sensitivity(tmp_path, cases, StudySettings(), results, {})
    assert data["unverified"] == {bad["case_id"]: ["armature"]}
    md = (tmp_path / "SENSITIVITY.md").read_text(encoding="utf-8")
    assert f"| {bad['case_id']} | 0.3 | 0.2* |" in md


# ---------------------------------------------------------------------------- command line


def _cli(args):
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["study", *args])
    return code, stdout.getvalue(), stderr.getvalue()


def test_help_explains_the_sensitivity_option(capsys):
    with pytest.raises(SystemExit):
        main(["study", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--sensitivity" in text and "DIR/SENSITIVITY.md" in text
    assert all(v.name in text for v in VARIANTS)


def test_cli_passes_the_grid_and_variants(monkeypatch, tmp_path):
    import biped_opt.commands.study as command

    seen = {}

    def fake(out, cases, settings, variants, **kwargs):
        seen.update(cases=list(cases), settings=settings, variants=variants, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "run_sensitivity", fake)
    args = ["--out", str(tmp_path), "--sensitivity", "--variants", "armature", "default"]
    grid = ["--gaits", "run", "--actuations", "rigid", "--speeds", "0.4", "0.8"]
    grid += ["--clearances", "0.01", "--workers", "1"]
    code, _, err = _cli([*args, *grid, "--no-progress", "--no-refine"])
    assert code == 130 and "resume" in err
    assert [c.id for c in seen["cases"]] == ["run-rigid-v0.400-f0.010", "run-rigid-v0.800-f0.010"]
    assert [v.name for v in seen["variants"]] == ["default", "armature"]
    assert seen["workers"] == 1 and seen["settings"].refine is False
    assert _cli(["--out", str(tmp_path), "--variants", "armature", "--quick"])[0] == 2


def test_cli_refuses_a_varied_choice_before_solving(tmp_path):
    args = ["--out", str(tmp_path), "--sensitivity", "--gaits", "walk", "--actuations", "rigid"]
    code, _, err = _cli([*args, "--speeds", "0.3", "--velocity-limit", "8", "--no-progress"])
    assert code == 2 and "velocity_limit" in err
    assert not (tmp_path / "variants").exists()


# ------------------------------------------------------------------------------- real run


def test_tiny_real_sensitivity_run(tmp_path):
    args = [
        "--out",
        str(tmp_path),
        "--sensitivity",
        "--variants",
        "default",
        "velocity-6",
        "--robot",
        "pointfoot_biped",
        "--foot",
        "left=foot_a",
        "--foot",
        "right=foot_b",
        "--pair",
        "hip_a:hip_b",
        "--pair",
        "knee_a:knee_b",
        *("--gaits", "walk", "--actuations", "rigid", "--speeds", "0.3", "0.4"),
        *("--clearances", "0.01", "--intervals", "10", "4", "--backend", "builtin"),
        *("--no-refine", "--workers", "1", "--no-progress"),
    ]
    code, out, err = _cli(args)
    assert code == 0, err
    for name in ("default", "velocity-6"):
        folder = tmp_path / "variants" / name
        assert (folder / "study.json").is_file() and (folder / "REPORT.md").is_file()
    settings = json.loads((tmp_path / "variants" / "velocity-6" / "settings.json").read_text())
    assert settings["velocity_limit"] == 6.0
    data = json.loads((tmp_path / "sensitivity.json").read_text())
    assert [r["variant"] for r in data["rows"]] == ["default", "velocity-6"]
    assert all(r["cells"]["converged"].startswith("2 of 2") for r in data["rows"])
    assert all(r["cells"]["v_wr_rigid"] == NOT_IN_GRID for r in data["rows"])
    assert "| **velocity-6** |" in out
    # resuming solves nothing again
    records = sorted((tmp_path / "variants").glob("*/cases/walk-rigid-*.json"))
    assert len([p for p in records if not p.name.endswith(".payload.json")]) == 4
    before = {p: p.stat().st_mtime_ns for p in records}
    assert _cli(args)[0] == 0
    assert {p: p.stat().st_mtime_ns for p in records} == before


def test_converged_cell_names_the_cases_that_fail_verification():
    from biped_opt.study.sensitivity_table import _converged_cell

    assert _converged_cell({"converged": 6, "cases": 6, "verified": 6}, []) == "6 of 6"
    text = _converged_cell({"converged": 6, "cases": 6, "verified": 5}, [])
    assert text == "6 of 6 (5 pass the re-simulation checks)"
