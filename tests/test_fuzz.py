"""Fuzzing the two readers of user files: ``load_robot`` and ``GaitResult.load``.

A seeded generator damages a valid URDF (truncations, NaN / inf / sign flips / text in numbers,
removed or duplicated elements) and a valid result folder (truncated files, changed or removed
JSON fields, arrays replaced by NaNs, other shapes, other dtypes or nothing).  Every case must
end in a BipedOptError or in a usable object, never in another exception.  The counts of each
outcome are printed (run with ``-s`` to see them).
"""

from __future__ import annotations

import copy
import json
import random
import re
import shutil
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from biped_opt import FootSpec, load_robot
from biped_opt.errors import BipedOptError
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import GaitRequest, solve_gait
from biped_opt.model.resources import builtin_urdf
from biped_opt.results import GaitResult

POINTFOOT = Path(__file__).parent / "data" / "pointfoot_biped.urdf"
POINTFOOT_ARGS = {
    "feet": [FootSpec("left", "foot_a"), FootSpec("right", "foot_b")],
    "joint_pairs": [("hip_a", "hip_b"), ("knee_a", "knee_b")],
}
URDF_CASES = 160  # per robot
RESULT_CASES = 240
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")


# ----------------------------------------------------------------------------------- URDFs


def _damage_number(text: str, rng: random.Random) -> str:
    matches = [m for m in _NUMBER.finditer(text) if text[m.start() - 1] in '" ']
    m = rng.choice(matches)
    value = m.group(0)
    new = rng.choice(
        ["nan", "inf", "-inf", "0", "1e300", "-" + value.lstrip("-"), "abc", "", "1 2", "-1e-9"]
    )
    return text[: m.start()] + new + text[m.end() :]


def _damage_element(text: str, rng: random.Random) -> str:
    root = ET.fromstring(text)
    parents = {c: p for p in root.iter() for c in p}
    victim = rng.choice([e for e in root.iter() if e is not root])
    if rng.random() < 0.7:
        parents[victim].remove(victim)
    else:
        parents[victim].append(copy.deepcopy(victim))
    return ET.tostring(root, encoding="unicode")


def _damage_attribute(text: str, rng: random.Random) -> str:
    root = ET.fromstring(text)
    victim = rng.choice([e for e in root.iter() if e.attrib])
    key = rng.choice(sorted(victim.attrib))
    if rng.random() < 0.5:
        del victim.attrib[key]
    else:
        victim.set(key, rng.choice(["", "x", "0 0 0", "nan nan nan", "left", "fixed", "-3"]))
    return ET.tostring(root, encoding="unicode")


def damaged_urdfs(text: str, seed: int, count: int):
    """``count`` (kind, damaged URDF text) pairs, reproducible from ``seed``."""
    rng = random.Random(seed)
    kinds = ["truncate", "number", "number", "element", "attribute", "twice"]
    for _ in range(count):
        kind = rng.choice(kinds)
        if kind == "truncate":
            out = text[: rng.randrange(len(text))]
        elif kind == "number":
            out = _damage_number(text, rng)
        elif kind == "element":
            out = _damage_element(text, rng)
        elif kind == "attribute":
            out = _damage_attribute(text, rng)
        else:
            out = _damage_number(_damage_number(text, rng), rng)
        yield kind, out


@pytest.mark.parametrize(
    ("name", "path", "kwargs"),
    [("pointfoot", POINTFOOT, POINTFOOT_ARGS), ("softlegs", builtin_urdf("softlegs"), {})],
)
def test_fuzzed_urdfs_end_in_a_typed_error_or_a_robot(tmp_path, name, path, kwargs):
    text = Path(path).read_text()
    counts: Counter = Counter()
    failures = []
    target = tmp_path / "robot.urdf"
    for i, (kind, damaged) in enumerate(damaged_urdfs(text, seed=7, count=URDF_CASES)):
        target.write_text(damaged)
        try:
            robot = load_robot(target, **kwargs)
            assert np.all(np.isfinite(robot.q_reference()))
            counts["robot"] += 1
        except BipedOptError as exc:
            counts[type(exc).__name__] += 1
        except Exception as exc:  # noqa: BLE001 - the point of the test
            failures.append((i, kind, f"{type(exc).__name__}: {exc}"))
    print(f"\n{name}: {URDF_CASES} damaged URDFs -> {dict(sorted(counts.items()))}")
    assert not failures, failures[:5]
    assert counts["robot"] < URDF_CASES  # the damage is real: most cases are refused


# ----------------------------------------------------------------------------------- results


@pytest.fixture(scope="module")
def saved_result(tmp_path_factory):
    robot = load_robot(POINTFOOT, **POINTFOOT_ARGS)
    result = solve_gait(
        robot, GaitRequest("walk", "rigid", 0.4, 0.01), GaitOptions(intervals=(6, 3)), verify=False
    )
    return result.save(tmp_path_factory.mktemp("fuzz") / "walk")


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))


def _mutate_json(meta: dict, rng: random.Random) -> dict:
    path = rng.choice([p for p in _paths(meta) if p])
    parent = meta
    for key in path[:-1]:
        parent = parent[key]
    if rng.random() < 0.25:
        if isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent.pop(path[-1])
        return meta
    old = parent[path[-1]]
    choices = [None, "text", -1, 0, 1e9, [], {}, True, float("nan")]
    if isinstance(old, int | float) and not isinstance(old, bool):
        choices += [-old, old * 10, old + 1]
    parent[path[-1]] = rng.choice(choices)
    return meta


def _mutate_npz(arrays: dict, rng: random.Random) -> dict:
    key = rng.choice(sorted(arrays))
    a = arrays[key]
    action = rng.choice(["nan", "trim", "transpose", "strings", "delete", "scalar", "sign"])
    if action == "delete":
        del arrays[key]
    elif action == "nan" and a.dtype.kind == "f" and a.size:
        b = a.copy()
        b.flat[rng.randrange(b.size)] = np.nan
        arrays[key] = b
    elif action == "trim" and a.ndim and a.shape[0] > 1:
        arrays[key] = a[:-1]
    elif action == "transpose" and a.ndim >= 2:
        arrays[key] = a.T
    elif action == "strings":
        arrays[key] = np.array(["x"] * max(a.size, 1))
    elif action == "scalar":
        arrays[key] = np.array(1.0)
    elif a.dtype.kind == "f":
        arrays[key] = -a
    return arrays


def damaged_results(folder: Path, out: Path, seed: int, count: int):
    """Copies of a result folder, each damaged once; yields (kind, folder)."""
    rng = random.Random(seed)
    meta = json.loads((folder / "result.json").read_text())
    with np.load(folder / "result.npz") as data:
        arrays = {k: data[k] for k in data.files}
    for i in range(count):
        target = out / f"case{i}"
        shutil.copytree(folder, target)
        kind = rng.choice(["truncate json", "truncate npz", "json", "json", "npz", "npz", "both"])
        if kind.startswith("truncate"):
            f = target / ("result.json" if "json" in kind else "result.npz")
            data = f.read_bytes()
            f.write_bytes(data[: rng.randrange(len(data))])
        elif kind == "json":
            text = json.dumps(_mutate_json(copy.deepcopy(meta), rng))
            (target / "result.json").write_text(text)
        elif kind == "npz":
            np.savez(target / "result.npz", **_mutate_npz(dict(arrays), rng))
        else:  # two fields of the json and one array
            twice = _mutate_json(_mutate_json(copy.deepcopy(meta), rng), rng)
            (target / "result.json").write_text(json.dumps(twice))
            np.savez(target / "result.npz", **_mutate_npz(dict(arrays), rng))
        yield kind, target


def _use(result: GaitResult) -> None:
    """What viewers and scripts do with a loaded result."""
    assert result.status and isinstance(result.success, bool)
    t, q = result.configurations(fps=50)
    assert np.all(np.isfinite(q)) and q.shape[1] == result.meta["nq"]
    result.sample(0.5 * result.half_period)
    float(result.cot)


def test_fuzzed_results_end_in_a_typed_error_or_a_valid_result(saved_result, tmp_path):
    counts: Counter = Counter()
    failures = []
    for i, (kind, folder) in enumerate(
        damaged_results(saved_result, tmp_path, seed=11, count=RESULT_CASES)
    ):
        try:
            _use(GaitResult.load(folder))
            counts["valid"] += 1
        except BipedOptError as exc:
            counts[type(exc).__name__] += 1
        except Exception as exc:  # noqa: BLE001 - the point of the test
            failures.append((i, kind, f"{type(exc).__name__}: {exc}"))
    print(f"\n{RESULT_CASES} damaged results -> {dict(sorted(counts.items()))}")
    assert not failures, failures[:5]
    assert counts["valid"] < RESULT_CASES
