"""docs/custom_robot.md: its commands run as written, from an empty directory (the README's
Python example: tests/test_readme_example.py)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "custom_robot.md"
MARK = "<!-- guide:run -->"


def guide_blocks() -> list[str]:
    """The bash blocks that follow a run mark, in order."""
    text = GUIDE.read_text(encoding="utf-8")
    return re.findall(re.escape(MARK) + r"\s*```bash\n(.*?)```", text, flags=re.S)


def test_guide_has_the_steps():
    blocks = guide_blocks()
    assert len(blocks) == 6
    assert [b.split()[0] for b in blocks] == ["biped-opt", "cat", *["biped-opt"] * 4]


@pytest.mark.slow
def test_guide_commands_run_from_any_directory(tmp_path):
    script = []
    for i, block in enumerate(guide_blocks()):
        script += [f"echo '::block {i}' >&2", block, f'echo "::block {i} exit $?"']
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    run = subprocess.run(
        ["bash", "-c", "\n".join(script)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    out = run.stdout
    codes = [int(c) for c in re.findall(r"::block \d+ exit (\d+)", out)]
    assert codes[:2] == [0, 0] and codes[2] == 0, (codes, run.stderr[-3000:])
    assert codes[3] in (0, 4) and codes[4] in (0, 4) and codes[5] == 0, codes
    # step 2: the first describe warns of zero motor inertia, the second gives 0.01 from the SRDF
    first_err = run.stderr.split("::block 1")[0]
    assert "have zero motor inertia (hip_a, knee_a, hip_b, knee_b)" in first_err
    assert out.count("inertia SRDF rotors.srdf: rotor 4e-06 x gear 50^2") == 4
    assert out.count("damping option --motor-damping") == 4
    # step 3: the rigid gait is optimal and verified, with both costs in result.json
    rigid = json.loads((tmp_path / "out" / "rigid" / "result.json").read_text())
    assert rigid["status"] == "optimal" and rigid["effort_cot"] == rigid["cot"]
    assert 0.0 < rigid["mechanical_cot"] and rigid["positive_work"] <= rigid["absolute_work"]
    assert "optimal; verified (drift" in out
    assert "stage 1 (cold, adaptive) iteration" in run.stderr
    # step 4: the soft gait has its stiffness; the rigid solve was seeded by it
    soft = json.loads((tmp_path / "out" / "soft" / "result.json").read_text())
    assert soft["status"] in ("optimal", "acceptable") and soft["stiffness"]
    assert soft["robot_args"]["srdf"] == str(tmp_path / "rotors.srdf")
    again = json.loads((tmp_path / "out" / "rigid-from-soft" / "result.json").read_text())
    assert again["warm_started"] and again["status"] in ("optimal", "acceptable")
    # step 5: a standalone page
    page = (tmp_path / "soft.html").read_text()
    assert page.lstrip().lower().startswith("<!doctype html") or "<html" in page[:500].lower()
