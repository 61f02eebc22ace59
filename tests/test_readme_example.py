"""README.md's Python API example runs as written, from any directory."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
MARK = "<!-- python-api -->"


def readme_example() -> str:
    """The Python block that follows the API mark in README.md."""
    text = README.read_text(encoding="utf-8")
    match = re.search(re.escape(MARK) + r"\s*```python\n(.*?)```", text, flags=re.S)
    assert match, f"README.md has no ```python block after {MARK}"
    return match.group(1)


def test_example_imports_from_the_facade_only():
    imports = [line for line in readme_example().splitlines() if re.match(r"(from|import) ", line)]
    assert imports == [
        "from biped_opt import GaitOptions, GaitResult, build_gait, load_robot, solve, write_html"
    ]


def test_example_runs_from_a_temporary_directory(tmp_path):
    run = subprocess.run(
        [sys.executable, "-c", readme_example()],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    sizes, costs, checks = run.stdout.splitlines()[:3]
    n_w, n_g = (int(v) for v in sizes.split())
    assert n_w > 0 and n_g > 0
    status, effort, mechanical = costs.split()
    assert status == "optimal" and float(effort) > 0 and float(mechanical) > 0
    assert float(checks.split()[0]) <= 1e-2  # the re-simulation drift of a verified gait
    assert (tmp_path / "my_walk.html").is_file()
    assert (tmp_path / "out" / "my_walk" / "result.json").is_file()
