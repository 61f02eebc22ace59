"""Result folders: checked before solving, written as one unit, validated when read, and
reloadable with their robot from anywhere (solve, study case, Python API)."""

from __future__ import annotations

import json
import os
import shutil
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from biped_opt import FootSpec, load_robot
from biped_opt.cli import main
from biped_opt.errors import DamagedResultError, OutputLocationError, ResultFileError
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import GaitRequest, solve_gait
from biped_opt.results import GaitResult
from biped_opt.results.files import check_output_folder, read_result_files
from biped_opt.results.robot import (
    RobotChangedWarning,
    check_warm_start,
    load_result_robot,
    robot_record,
)

DATA = Path(__file__).parent / "data"
POINTFOOT = DATA / "pointfoot_biped.urdf"
FEET = [FootSpec("left", "foot_a"), FootSpec("right", "foot_b")]
PAIRS = [("hip_a", "hip_b"), ("knee_a", "knee_b")]
ROBOT_OPTIONS = ["--foot", "left=foot_a", "--foot", "right=foot_b"] + [
    "--pair",
    "hip_a:hip_b",
    "--pair",
    "knee_a:knee_b",
]


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One small real solve (point-foot biped, rigid walk, mesh (6, 3)), saved once."""
    folder = tmp_path_factory.mktemp("robots")
    urdf = folder / "pointfoot.urdf"
    shutil.copyfile(POINTFOOT, urdf)
    robot = load_robot(urdf, feet=FEET, joint_pairs=PAIRS)
    result = solve_gait(
        robot, GaitRequest("walk", "rigid", 0.4, 0.01), GaitOptions(intervals=(6, 3)), verify=False
    )
    assert result.status in ("optimal", "acceptable")
    saved = result.save(tmp_path_factory.mktemp("result") / "walk")
    return robot, result, saved


def _copy(saved: Path, tmp_path: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(saved, out)
    return out


def test_round_trip_and_the_robot_record(solved, tmp_path):
    robot, result, saved = solved
    assert sorted(p.name for p in saved.iterdir() if not p.name.startswith(".")) == [
        "result.json",
        "result.npz",
        "robot.urdf",
    ]
    again = GaitResult.load(saved / "result.json")
    assert again.cot == pytest.approx(result.cot)
    np.testing.assert_allclose(again.sample(0.1)["q"], result.sample(0.1)["q"])
    rec = again.meta["robot_record"]
    assert rec["source"] == "file" and Path(rec["urdf"]).is_absolute()
    assert rec["pairs"] == [["hip_a", "hip_b"], ["knee_a", "knee_b"]]
    assert rec["feet"][0]["frame"] == "foot_a"
    assert (saved / "robot.urdf").read_bytes() == Path(rec["urdf"]).read_bytes()


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_result_files_follow_the_umask(solved, tmp_path, umask):
    _, result, _ = solved
    old = os.umask(umask)
    try:
        folder = result.save(tmp_path / "r")
    finally:
        os.umask(old)
    for name in ("result.json", "result.npz", "robot.urdf"):
        assert (folder / name).stat().st_mode & 0o777 == 0o666 & ~umask


def test_concurrent_saves_never_mix_the_two_files(solved, tmp_path):
    _, result, _ = solved
    folder = tmp_path / "shared"
    variants = [replace(result, meta=dict(result.meta, speed=s)) for s in (0.3, 0.5)]
    errors: list[BaseException] = []

    def writer(r: GaitResult) -> None:
        try:
            for _ in range(4):
                r.save(folder)
        except BaseException as exc:  # noqa: BLE001 - collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(v,)) for v in variants]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert GaitResult.load(folder).meta["speed"] in (0.3, 0.5)
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_json_and_an_npz_of_two_solves_are_refused(solved, tmp_path):
    _, result, saved = solved
    other = replace(result, meta=dict(result.meta)).save(tmp_path / "other")
    folder = _copy(saved, tmp_path)
    shutil.copyfile(other / "result.npz", folder / "result.npz")
    with pytest.raises(DamagedResultError, match="come from different solves"):
        GaitResult.load(folder)


# ------------------------------------------------------------------ damaged files


def _rewrite_json(folder: Path, edit) -> None:
    meta = json.loads((folder / "result.json").read_text())
    (folder / "result.json").write_text(json.dumps(edit(meta)))


def _rewrite_npz(folder: Path, edit, allow_pickle: bool = False) -> None:
    with np.load(folder / "result.npz", allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays = edit(arrays)
    np.savez(folder / "result.npz", **arrays, allow_pickle=allow_pickle)


def _truncate(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _set(meta: dict, path: tuple, value) -> dict:
    target = meta
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return meta


def _object_array(arrays):
    arrays["solution.w"] = np.array([{"a": 1}], dtype=object)
    return arrays


DAMAGES = {
    "npz truncated": (lambda f: _truncate(f / "result.npz", 0.5), "result.npz"),
    "npz empty": (lambda f: (f / "result.npz").write_bytes(b""), "empty"),
    "npz object array": (
        lambda f: _rewrite_npz(f, _object_array, allow_pickle=True),
        "Python objects",
    ),
    "npz not a zip": (lambda f: (f / "result.npz").write_bytes(b"\x00" * 100), "result.npz"),
    "json truncated": (lambda f: _truncate(f / "result.json", 0.5), "not valid JSON"),
    "json empty": (lambda f: (f / "result.json").write_bytes(b""), "not valid JSON"),
    "json a list": (lambda f: (f / "result.json").write_text("[1, 2]"), "JSON list"),
    "json binary": (lambda f: (f / "result.json").write_bytes(b"\xff\xfe\x00\x81"), "UTF-8"),
    "json without solution": (
        lambda f: _rewrite_json(f, lambda m: {k: v for k, v in m.items() if k != "solution"}),
        "lacks the keys",
    ),
    "unknown status": (
        lambda f: _rewrite_json(f, lambda m: _set(m, ("status",), "great")),
        "status",
    ),
    "other format": (
        lambda f: _rewrite_json(f, lambda m: _set(m, ("format",), "biped_opt.gait/9")),
        "another version",
    ),
    "half_period 5": (
        lambda f: _rewrite_json(f, lambda m: _set(m, ("half_period",), 5.0)),
        "half_period is 5.0",
    ),
    "half_period nan": (
        lambda f: (f / "result.json").write_text(
            (f / "result.json").read_text().replace('"half_period": ', '"half_period": NaN, "x": ')
        ),
        "half_period",
    ),
    "wrong phase degree": (
        lambda f: _rewrite_json(f, lambda m: _set(m, ("solution", "phases", 0, "degree"), 4)),
        "knots tau",
    ),
    "wrong scheme": (
        lambda f: _rewrite_json(
            f, lambda m: _set(m, ("solution", "phases", 1, "scheme"), "legendre")
        ),
        "knots tau",
    ),
    "negative speed": (lambda f: _rewrite_json(f, lambda m: _set(m, ("speed",), -0.4)), "speed"),
    "nq disagrees": (lambda f: _rewrite_json(f, lambda m: _set(m, ("nq",), 9)), "implies"),
    "x shape": (
        lambda f: _rewrite_npz(
            f, lambda a: dict(a, **{"solution.phase0/x": a["solution.phase0/x"][:-1]})
        ),
        "x has shape",
    ),
    "u missing": (
        lambda f: _rewrite_npz(
            f, lambda a: {k: v for k, v in a.items() if k != "solution.phase1/u"}
        ),
        "'solution.phase1/u' is missing",
    ),
    "nan in x": (
        lambda f: _rewrite_npz(
            f,
            lambda a: dict(
                a, **{"solution.phase0/xc": np.full_like(a["solution.phase0/xc"], np.nan)}
            ),
        ),
        "non-finite",
    ),
    "samples shape": (
        lambda f: _rewrite_npz(f, lambda a: dict(a, **{"samples.q": a["samples.q"][:, :2]})),
        "samples.q",
    ),
}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_every_damaged_result_is_a_typed_error(solved, tmp_path, damage):
    _, _, saved = solved
    folder = _copy(saved, tmp_path)
    apply, pattern = DAMAGES[damage]
    apply(folder)
    with pytest.raises(ResultFileError, match=pattern):
        GaitResult.load(folder)


@pytest.mark.parametrize("damage", ["npz truncated", "json a list", "half_period 5", "x shape"])
def test_play_and_warm_start_report_damage_in_one_line(solved, tmp_path, capsys, damage):
    _, _, saved = solved
    folder = _copy(saved, tmp_path)
    DAMAGES[damage][0](folder)
    assert main(["play", str(folder), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(folder) in err
    code = main(
        ["solve", "--robot", str(POINTFOOT), *ROBOT_OPTIONS, "--actuation", "rigid"]
        + ["--intervals", "6", "3", "--warm-start", str(folder), "--out", str(tmp_path / "o")]
    )
    out, err = capsys.readouterr()
    assert code == 2 and "solving" not in out and len(err.strip().splitlines()) == 1


def test_missing_and_non_folder_paths(tmp_path):
    with pytest.raises(ResultFileError, match="not a result folder"):
        GaitResult.load(tmp_path / "nothing")
    (tmp_path / "result.json").write_text("{}")
    with pytest.raises(ResultFileError, match="result.npz is missing"):
        GaitResult.load(tmp_path)


# ------------------------------------------------------------------ output locations


def test_output_locations_are_checked_before_solving(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(OutputLocationError, match="existing file"):
        check_output_folder(afile)
    with pytest.raises(OutputLocationError, match="cannot write"):
        check_output_folder(afile / "below")
    for out in (afile, afile / "below"):
        code = main(
            ["solve", "--robot", str(POINTFOOT), *ROBOT_OPTIONS, "--actuation", "rigid"]
            + ["--out", str(out)]
        )
        stdout, err = capsys.readouterr()
        assert code == 2 and "solving" not in stdout and "afile" in err
    assert main(["study", "--out", str(afile), "--quick", "--no-progress"]) == 2
    assert "study folder" in capsys.readouterr().err


# ------------------------------------------------------------------ robots of results


def test_play_from_another_directory_with_a_relative_robot_path(
    solved, tmp_path, monkeypatch, capsys
):
    _, result, _ = solved
    work = tmp_path / "work"
    work.mkdir()
    shutil.copyfile(POINTFOOT, work / "mine.urdf")
    monkeypatch.chdir(work)
    robot = load_robot("mine.urdf", feet=FEET, joint_pairs=PAIRS)
    mine = replace(result, meta=dict(result.meta, robot_record=robot_record(robot)))
    mine.save("res")
    monkeypatch.chdir(tmp_path)
    assert main(["play", str(work / "res"), "--html", "walk.html"]) == 0
    assert (tmp_path / "walk.html").stat().st_size > 1000
    assert "warning" not in capsys.readouterr().err


def test_edited_or_removed_urdf_warns(solved, tmp_path):
    _, result, _ = solved
    urdf = tmp_path / "robot_src.urdf"
    shutil.copyfile(POINTFOOT, urdf)
    robot = load_robot(urdf, feet=FEET, joint_pairs=PAIRS)
    folder = replace(result, meta=dict(result.meta, robot_record=robot_record(robot))).save(
        tmp_path / "res"
    )
    meta = GaitResult.load(folder).meta
    urdf.write_text(urdf.read_text().replace('<mass value="4"/>', '<mass value="4.5"/>'))
    with pytest.warns(RobotChangedWarning, match="has changed since this result was solved"):
        load_result_robot(meta, folder)
    urdf.unlink()
    with pytest.warns(RobotChangedWarning, match="is gone; using the copy"):
        robot = load_result_robot(meta, folder)
    assert robot.urdf_path == folder / "robot.urdf"


def test_builtin_and_legacy_records(solved, tmp_path):
    softlegs = load_robot("softlegs")
    rec = robot_record(softlegs)
    assert rec["source"] == "builtin" and rec["lookup"] == "softlegs"
    assert load_result_robot({"robot_record": rec}, tmp_path).name == softlegs.name
    # results written before robot records stored the source type, not the robot
    legacy = {"robot": "softlegs", "robot_source": "builtin"}
    assert load_result_robot(legacy, tmp_path).na == softlegs.na
    with pytest.raises(ResultFileError, match="records no loadable robot"):
        load_result_robot({"robot": "x", "robot_source": "file"}, tmp_path)


def test_study_case_result_plays(solved, tmp_path):
    """A study writes results/<case id>/ through its payload format; play opens it."""
    from biped_opt.study.grid import Case
    from biped_opt.study.runner import GAIT_PAYLOAD, solve_case
    from biped_opt.study.sweep import payload_path
    from tests.pointfoot import pointfoot_study_settings

    settings = pointfoot_study_settings(intervals=(6, 3), verify=False)
    case = Case("walk", "rigid", 0.4, 0.01, robot=str(POINTFOOT))
    _, result, _ = solved
    out = tmp_path / "study"
    ppath = payload_path(out, case, GAIT_PAYLOAD)
    ppath.parent.mkdir(parents=True)
    warm = solve_case(case, result, settings).payload
    GAIT_PAYLOAD.save(warm, ppath)
    folder = out / "results" / case.id
    assert main(["play", str(folder), "--html", str(tmp_path / "case.html")]) == 0
    assert read_result_files(folder)[0]["case_id"] == case.id
    with pytest.raises(ResultFileError, match="is a study folder.*give one of its case results"):
        GaitResult.load(out)


def test_warm_start_of_another_robot_is_refused(solved):
    _, result, _ = solved
    with pytest.raises(ResultFileError, match="same robot"):
        check_warm_start(result.meta, load_robot("softlegs"), "w")
    check_warm_start(result.meta, solved[0], "w", "rigid")
    with pytest.raises(ResultFileError, match="a rigid result cannot seed a soft solve"):
        check_warm_start(result.meta, solved[0], "w", "soft")


def test_play_checks_its_options_before_loading(solved, tmp_path, capsys):
    _, _, saved = solved
    afile = tmp_path / "afile"
    afile.write_text("x")
    for html, words in ((tmp_path, "it is a folder"), (afile / "x.html", "not an existing")):
        assert main(["play", str(saved), "--html", str(html)]) == 2
        assert words in capsys.readouterr().err
    for bad in ("0", "100000", "two"):
        with pytest.raises(SystemExit) as exit_info:
            main(["play", str(saved), "--half-cycles", bad])
        assert exit_info.value.code == 2
        assert "--half-cycles" in capsys.readouterr().err


def test_a_failed_save_leaves_the_previous_result_whole(solved, tmp_path, monkeypatch):
    _, result, saved = solved
    folder = _copy(saved, tmp_path)
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OutputLocationError, match="No space left on device"):
        replace(result, meta=dict(result.meta, speed=0.5)).save(folder)
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    assert after == before  # no temporary file left, the old pair untouched
    assert GaitResult.load(folder).meta["speed"] == result.meta["speed"]


def test_a_solve_whose_folder_breaks_during_the_solve_is_rescued(tmp_path, monkeypatch, capsys):
    """The folder passes the early check but cannot be written at the end (here: replaced by
    a file during the solve): the result goes to a temporary folder, named in the error."""
    out = tmp_path / "out"
    real_save = GaitResult.save

    def save_after_breaking(self, folder):
        if Path(folder) == out:
            shutil.rmtree(out)
            out.write_text("now a file")
        return real_save(self, folder)

    monkeypatch.setattr(GaitResult, "save", save_after_breaking)
    code = main(
        ["solve", "--robot", str(POINTFOOT), *ROBOT_OPTIONS, "--actuation", "rigid"]
        + ["--intervals", "6", "3", "--no-verify", "--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2
    rescued = Path(err.split("the result was saved to ")[1].split(" instead")[0])
    try:
        assert GaitResult.load(rescued).success
    finally:
        shutil.rmtree(rescued)
