"""The studies published under docs/figures: their headline numbers follow from their tables.

Each folder's ``study.json`` was written from its ``summary.csv`` (or its case records); the
numbers are recomputed here with the analysis of this version, so a change to the analysis that
would move a published number, or a hand-edited file, fails.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from biped_opt.study import Table, summarize
from biped_opt.study.conclusions import conclusions

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
FOLDERS = sorted(p.parent for p in FIGURES.rglob("study.json"))
KEYS = (
    "cases",
    "converged",
    "v_wr_rigid",
    "v_wr_soft",
    "v_rs",
    "max_walk_saving",
    "max_walk_saving_speed",
    "rigid_run_speeds",
    "soft_run_speeds",
)


def test_there_are_published_studies():
    assert len(FOLDERS) >= 3, FOLDERS


@pytest.mark.parametrize("folder", FOLDERS, ids=[str(p.relative_to(FIGURES)) for p in FOLDERS])
def test_the_headline_numbers_follow_from_the_table(folder):
    study = json.loads((folder / "study.json").read_text(encoding="utf-8"))
    table = Table.from_csv(folder / "summary.csv")
    again = summarize(table)
    for key in KEYS:
        if isinstance(study[key], float):
            assert again[key] == pytest.approx(study[key], rel=1e-12), key
        else:
            assert again[key] == study[key], key
    if "conclusions" in study:
        verdicts = {v.claim: v.verdict for v in conclusions(table)}
        assert verdicts == {c["claim"]: c["verdict"] for c in study["conclusions"]}
