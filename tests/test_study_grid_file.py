"""grid.json: a study folder's cases, written by a run and read back when it is resumed."""

from __future__ import annotations

import json

import pytest

from biped_opt.errors import ResultFileError
from biped_opt.study import Case
from biped_opt.study.grid_file import GRID_FILE, read_grid_file, write_grid_file


def test_round_trip_keeps_the_cases_and_their_order(tmp_path):
    cases = [
        Case("run", "soft", 0.45, 0.02),
        Case("walk", "rigid", 0.1, 0.0, robot="pointfoot_biped"),
        Case("run", "soft", 0.45, 0.02),  # a repeated case is written once
    ]
    path = write_grid_file(tmp_path, cases)
    assert path == tmp_path / GRID_FILE
    assert read_grid_file(tmp_path) == cases[:2]


def test_a_folder_without_the_file_has_no_grid(tmp_path):
    assert read_grid_file(tmp_path) is None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", "not readable JSON"),
        (json.dumps({"cases": []}), "no 'cases' list"),
        (json.dumps([1, 2]), "no 'cases' list"),
        (json.dumps({"cases": [{"gait": "walk"}]}), "entry 0 is not a valid case: .*'actuation'"),
        (json.dumps({"cases": [3]}), "entry 0 is 3, not a case mapping"),
        (
            json.dumps(
                {
                    "cases": [
                        {
                            "gait": "hop",
                            "actuation": "soft",
                            "speed": 0.4,
                            "clearance": 0.01,
                            "robot": "softlegs",
                        }
                    ]
                }
            ),
            "entry 0 is not a valid case: unknown gait 'hop'",
        ),
    ],
)
def test_a_damaged_file_names_itself_and_the_entry(tmp_path, text, message):
    (tmp_path / GRID_FILE).write_text(text)
    with pytest.raises(ResultFileError, match=message) as info:
        read_grid_file(tmp_path)
    assert str(tmp_path / GRID_FILE) in str(info.value)
