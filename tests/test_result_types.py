"""The typed view of a result (status, metrics, verification, active bounds, identity) and the
versions of result.json: files without ``format_version`` and the current ones are both read."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from biped_opt.errors import DamagedResultError
from biped_opt.gaits.metrics import gait_verdict
from biped_opt.results import GaitResult
from biped_opt.results.checks import FORMAT_VERSION
from biped_opt.results.metrics import ActiveBounds, GaitMetrics, KzzSummary
from biped_opt.results.verification import DRIFT_LIMIT, Verification
from biped_opt.vocabulary import Actuation, Gait, Status

# A rigid walk of the point-foot biped (mesh (6, 3), verified) as the package wrote it before
# result.json had a format_version (paths to the robot replaced by a relative one).
VERSION_1 = Path(__file__).parent / "data" / "result_v1_walk"


@pytest.fixture
def old_folder(tmp_path) -> Path:
    folder = tmp_path / "v1"
    shutil.copytree(VERSION_1, folder)
    return folder


def _json(folder: Path) -> dict:
    return json.loads((folder / "result.json").read_text())


def test_a_version_1_file_reads_with_typed_fields(old_folder):
    raw = _json(old_folder)
    assert "format_version" not in raw
    r = GaitResult.load(old_folder)
    assert r.status is Status.OPTIMAL and r.converged and r.success
    assert (r.gait, r.actuation) == (Gait.WALK, Actuation.RIGID)
    assert (r.speed, r.clearance, r.robot_name) == (0.4, 0.01, raw["robot"])
    m = r.metrics
    assert m.effort_cot == m.cot == raw["effort_cot"] == r.cot
    assert m.mechanical_cot == raw["mechanical_cot"] and m.iterations == raw["iterations"]
    assert (m.switch_time, m.half_period, m.step_length) == (
        raw["switch_time"],
        raw["half_period"],
        raw["step_length"],
    )
    assert m.stiffness is None and m.kzz is None
    v = r.verification
    assert v.resim_drift_local == raw["verification"]["resim_drift_local"]
    assert v.loop_gap == 0.0 and v.loops_closed is True
    assert set(v.phases) == {ph["name"] for ph in raw["phases"]}
    assert v.to_dict() == raw["verification"]
    # the typed verdict is the one the command line prints
    line, code = gait_verdict(r.meta)
    assert r.verified is (code == 0) and r.verified is (v.resim_drift_local <= DRIFT_LIMIT)
    assert r.active_bounds.to_dict() == raw["active_bounds"]


def test_a_version_1_file_is_rewritten_as_the_current_version(old_folder, tmp_path):
    raw = _json(old_folder)
    r = GaitResult.load(old_folder)
    again = GaitResult.load(r.save(tmp_path / "v2"))
    new = _json(tmp_path / "v2")
    assert new["format_version"] == FORMAT_VERSION
    # every other key keeps its value; the solution block is written again by Solution
    changed = {k for k in set(raw) | set(new) if raw.get(k) != new.get(k)}
    assert changed <= {"format_version", "result_id"}
    assert again.metrics == r.metrics and again.verification == r.verification
    assert again.sample(0.1)["q"].tolist() == r.sample(0.1)["q"].tolist()


def test_versions_newer_than_this_one_or_malformed_are_refused(old_folder):
    raw = _json(old_folder)
    for version, pattern in ((FORMAT_VERSION + 1, "newer"), ("2", "format_version"), (0, ">= 1")):
        (old_folder / "result.json").write_text(json.dumps(dict(raw, format_version=version)))
        with pytest.raises(DamagedResultError, match=pattern):
            GaitResult.load(old_folder)


@pytest.mark.parametrize(
    "key, value",
    [
        (("verification", "resim_drift_local"), "small"),
        (("verification", "phases"), [1, 2]),
        (("mechanical_cot",), "text"),
        (("kzz",), 3.0),
        (("active_bounds", "states"), "text"),
    ],
)
def test_a_malformed_typed_field_is_a_damaged_result(old_folder, key, value):
    raw = _json(old_folder)
    target = raw
    for k in key[:-1]:
        target = target[k]
    target[key[-1]] = value
    (old_folder / "result.json").write_text(json.dumps(raw))
    with pytest.raises(DamagedResultError, match=key[-1]):
        GaitResult.load(old_folder)


def test_typed_fields_follow_meta_changed_after_construction():
    meta = {"status": "acceptable", "gait": "run", "actuation": "soft", "cot": 2.5}
    r = GaitResult(meta=meta, solution=None)
    assert r.status is Status.ACCEPTABLE and r.converged and r.gait is Gait.RUN
    assert r.metrics.effort_cot == 2.5  # a file without effort_cot: its alias cot
    assert r.verification is None and r.verified is None
    meta["verification"] = {"resim_drift_local": 1e-4}  # how a solve adds it afterwards
    assert r.verification.resim_drift_local == 1e-4 and r.verified is True
    r.verification = Verification(resim_drift_local=1.0)
    assert meta["verification"] == {"resim_drift_local": 1.0, "phases": {}}
    assert r.verified is False
    meta["status"] = "max_iter"
    assert not r.converged and r.status is Status.MAX_ITER
    assert math.isnan(GaitResult(meta={"cot": None}, solution=None).cot)


def test_metrics_round_trip_and_defaults():
    kzz = {"mean": 2.0, "min": 1.0, "max": 3.0, "t": [0.0, 0.1], "values": [1.0, 3.0]}
    meta = {"effort_cot": 1.5, "cot": 1.5, "stiffness": {"hip": 10.0}, "kzz": kzz}
    m = GaitMetrics.from_meta(meta)
    assert m.kzz == KzzSummary(2.0, 1.0, 3.0, (0.0, 0.1), (1.0, 3.0))
    out = m.to_dict()
    assert out["cot"] == out["effort_cot"] == 1.5 and out["effort_cot_unit"] == "N m s"
    assert out["kzz"] == kzz and out["stiffness"] == {"hip": 10.0}
    assert GaitMetrics.from_meta(out) == m
    assert out["mechanical_cot"] is None  # every metric has a key, null when not measured
    assert ActiveBounds.from_dict(None) == ActiveBounds()


def test_verification_checks():
    phases = {"a": {"fine_defect_blocks": {"kinematic": 5.0, "link_dynamics": 0.5}}}
    v = Verification.from_dict({"resim_drift_local": 1e-4, "loop_gap": 1e-6, "phases": phases})
    checks = {c.name: c for c in v.checks(weight_torque=10.0)}
    assert set(checks) == {"drift", "loop gap", "defect"}
    assert checks["drift"].ok and not checks["loop gap"].ok and checks["defect"].value == 0.05
    assert not v.passed(10.0)
    assert Verification().checks(1.0)[0].value == math.inf  # an unmeasured drift fails
