"""A folder of results as a library of warm starts: which result a solve starts from, what is
left out, the errors, and `biped-opt solve --warm-start FOLDER` end to end."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from biped_opt import FootSpec, load_robot
from biped_opt.cli import main
from biped_opt.errors import ProblemDefinitionError, ResultFileError
from biped_opt.gaits.solve import GaitRequest, solve_gait
from biped_opt.results import GaitResult
from biped_opt.results.library import library_entries, nearest_result
from tests.pointfoot import pointfoot_study_settings

DATA = Path(__file__).parent / "data"
POINTFOOT = DATA / "pointfoot_biped.urdf"
FEET = [FootSpec("left", "foot_a"), FootSpec("right", "foot_b")]
PAIRS = [("hip_a", "hip_b"), ("knee_a", "knee_b")]
ROBOT_OPTIONS = ["--foot", "left=foot_a", "--foot", "right=foot_b"]
ROBOT_OPTIONS += ["--pair", "hip_a:hip_b", "--pair", "knee_a:knee_b"]


@pytest.fixture(scope="module")
def robot():
    return load_robot(POINTFOOT, feet=FEET, joint_pairs=PAIRS)


@pytest.fixture(scope="module")
def solved(robot, tmp_path_factory):
    """A real solve (point-foot rigid walk at 0.4 m/s, default mesh), verified, saved."""
    result = solve_gait(robot, GaitRequest("walk", "rigid", 0.4, 0.01))
    assert result.converged and result.verified
    return result.save(tmp_path_factory.mktemp("result") / "walk")


def _entry(library: Path, name: str, solved: Path, **changes) -> Path:
    """A copy of the solved result under ``library/name`` with result.json fields changed."""
    folder = library / name
    shutil.copytree(solved, folder)
    meta = json.loads((folder / "result.json").read_text())
    meta.update(changes)
    (folder / "result.json").write_text(json.dumps(meta))
    return folder


def _pick(library: Path, robot, actuation="rigid", speed=0.4, clearance=0.01, gait="walk"):
    return nearest_result(library, robot, gait, actuation, speed, clearance).folder.name


def test_the_nearest_point_of_the_same_gait_and_actuation_wins(robot, solved, tmp_path):
    _entry(tmp_path, "far", solved, speed=0.2)
    _entry(tmp_path, "near", solved, speed=0.45)
    _entry(tmp_path, "other_clearance", solved, speed=0.4, clearance=0.03)  # 2 steps away
    _entry(tmp_path, "run", solved, gait="run", speed=0.4)
    _entry(tmp_path, "soft", solved, actuation="soft", speed=0.4)
    _entry(tmp_path, "failed", solved, status="max_iter", speed=0.4)
    _entry(tmp_path / "deeper" / "results", "case", solved, speed=0.5)
    assert _pick(tmp_path, robot) == "near"
    assert _pick(tmp_path, robot, speed=0.52) == "case"  # found at any depth
    assert _pick(tmp_path, robot, actuation="soft", speed=0.2) == "soft"  # same actuation first
    assert _pick(tmp_path, robot, gait="run", speed=1.0) == "run"
    assert _pick(tmp_path, robot, clearance=0.03) == "other_clearance"
    names = {e.folder.name for e in library_entries(tmp_path, robot)}
    assert "failed" not in names and len(names) == 6


def test_verified_before_unverified_and_the_cheaper_start_of_one_point(robot, solved, tmp_path):
    _entry(tmp_path, "unverified", solved, verification=None, speed=0.4)
    _entry(tmp_path, "verified", solved, speed=0.3)
    assert _pick(tmp_path, robot) == "verified"
    _entry(tmp_path, "a_dear", solved, speed=0.3, cot=5.0)
    _entry(tmp_path, "b_cheap", solved, speed=0.3, cot=0.01)
    assert _pick(tmp_path, robot) == "b_cheap"


def test_unreadable_and_foreign_results_are_left_out(robot, solved, tmp_path):
    good = _entry(tmp_path, "good", solved)
    (_entry(tmp_path, "damaged", solved) / "result.json").write_text("{not json")
    (_entry(tmp_path, "no_npz", solved, speed=0.4) / "result.npz").unlink()
    _entry(tmp_path, "other_robot", solved, nq=99)
    assert [e.folder for e in library_entries(tmp_path, robot)] == [good]
    assert len(library_entries(tmp_path)) == 2  # without a robot, the layout is not checked


def test_a_folder_of_links_is_a_library(robot, solved, tmp_path):
    """Symbolic links to result folders count (each real folder once, loops ignored)."""
    store = tmp_path / "store"
    _entry(store, "near", solved, speed=0.45)
    _entry(store, "far", solved, speed=0.2)
    library = tmp_path / "library"
    library.mkdir()
    (library / "chosen").symlink_to(store / "far", target_is_directory=True)
    (library / "again").symlink_to(store / "far", target_is_directory=True)
    (library / "loop").symlink_to(library, target_is_directory=True)
    assert [e.folder.name for e in library_entries(library, robot)] == ["again"]
    assert _pick(library, robot) == "again"  # "near" is not linked


def test_no_candidate_and_not_a_folder_are_clear_errors(robot, solved, tmp_path):
    _entry(tmp_path, "walk", solved)
    with pytest.raises(ResultFileError, match=r"no converged run result .*holds 1 .*walk rigid"):
        nearest_result(tmp_path, robot, "run", "rigid", 0.4, 0.01)
    with pytest.raises(ResultFileError, match="not a folder"):
        nearest_result(tmp_path / "missing", robot, "walk", "rigid", 0.4, 0.01)
    with pytest.raises(ProblemDefinitionError, match="unknown gait 'hop'"):
        nearest_result(tmp_path, robot, "hop", "rigid", 0.4, 0.01)


def test_solve_warm_starts_from_the_nearest_result_of_a_folder(robot, solved, tmp_path, capsys):
    library = tmp_path / "library"
    near = _entry(library, "near", solved)
    _entry(library, "failed", solved, status="max_iter")
    out = tmp_path / "out"
    code = main(
        ["solve", "--robot", str(POINTFOOT), *ROBOT_OPTIONS, "--actuation", "rigid"]
        + ["--speed", "0.42", "--warm-start", str(library)]
        + ["--out", str(out), "--no-verify"]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"warm start: {near} (walk rigid at 0.4 m/s" in err
    result = GaitResult.load(out)
    assert result.meta["warm_started"] and result.converged
    # an empty library is refused before any solve (exit 2, one line)
    empty = tmp_path / "empty"
    empty.mkdir()
    command = ["solve", "--robot", str(POINTFOOT), *ROBOT_OPTIONS, "--actuation", "rigid"]
    command += ["--warm-start", str(empty), "--out", str(tmp_path / "o")]
    assert main(command) == 2
    err = capsys.readouterr().err.strip()
    assert "no converged walk result" in err and len(err.splitlines()) == 1


def test_a_study_case_without_a_warm_start_begins_at_the_library(solved, tmp_path, monkeypatch):
    """CaseSolver: the library's nearest gait first, the default guess after a failure or when
    the library holds no candidate; a case with a warm start does not look at the library."""
    import biped_opt.study.gait_case as gait_case
    from biped_opt.study import Case
    from biped_opt.study.chain import CaseResult

    calls, statuses = [], []

    def fake_solve(case, warm_start, settings, checkpoint=None):
        calls.append(warm_start)
        status = statuses.pop(0)
        if status == "cut":  # the time limit stopped its refinement, the checkpoint kept
            return CaseResult({"status": "max_time", "resumable": True})
        return CaseResult({"status": status})

    monkeypatch.setattr(gait_case, "solve_case", fake_solve)
    library = tmp_path / "library"
    _entry(library, "near", solved, speed=0.45)
    solver = gait_case.CaseSolver(pointfoot_study_settings(), library=str(library))
    case = Case("walk", "rigid", 0.42, 0.01, robot=str(POINTFOOT))

    statuses[:] = ["optimal"]
    record = solver(case, None).record
    assert isinstance(calls[-1], GaitResult) and calls[-1].meta["speed"] == 0.45
    assert record["library_start"] == {"library": "library", "result": "near", "status": "optimal"}

    calls.clear()
    statuses[:] = ["max_iter", "optimal"]
    record = solver(case, None).record
    assert isinstance(calls[0], GaitResult) and calls[1] is None
    assert record["status"] == "optimal"
    assert record["library_start"]["status"] == "max_iter"
    assert record["library_start"]["then_default_start"] is True

    calls.clear()
    statuses[:] = ["cut"]  # unfinished with its progress kept: a later run goes on from it
    record = solver(case, None).record
    assert len(calls) == 1 and isinstance(calls[0], GaitResult)
    assert record["status"] == "max_time" and "then_default_start" not in record["library_start"]

    calls.clear()
    statuses[:] = ["optimal"]
    run_case = Case("run", "rigid", 0.42, 0.01, robot=str(POINTFOOT))
    record = solver(run_case, None).record
    assert calls == [None]
    assert record["library_start"]["result"] is None
    assert "no converged run result" in record["library_start"]["reason"]
    assert str(tmp_path) not in record["library_start"]["reason"]  # no machine path

    calls.clear()
    statuses[:] = ["optimal"]
    neighbour = object()
    assert "library_start" not in solver(case, neighbour).record
    assert calls == [neighbour]

    with pytest.raises(ResultFileError, match="is not a folder"):
        gait_case.CaseSolver(pointfoot_study_settings(), library=str(tmp_path / "missing"))


def test_study_command_warm_starts_from_a_library(solved, tmp_path):
    """`biped-opt study --warm-start LIBRARY` end to end: a real solve starts from it."""
    library = tmp_path / "library"
    _entry(library, "near", solved)
    out = tmp_path / "study"
    command = ["study", "--out", str(out), "--robot", str(POINTFOOT), *ROBOT_OPTIONS]
    command += ["--gaits", "walk", "--actuations", "rigid", "--speeds", "0.42"]
    command += ["--clearances", "0.01", "--workers", "1", "--no-progress"]
    assert main([*command, "--warm-start", str(library)]) == 0
    (path,) = [p for p in (out / "cases").glob("walk-rigid-*.json") if ".payload" not in p.name]
    record = json.loads(path.read_text())
    assert record["status"] == "optimal" and record["warm_started"] is True
    assert record["library_start"] == {"library": "library", "result": "near", "status": "optimal"}
