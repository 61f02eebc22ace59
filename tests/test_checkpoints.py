"""Refinement checkpoints of study cases: an interrupted case goes on from its last round.

A real mesh-checked solve of the point-foot rigid walk (0.4 m/s from (6, 2) intervals: degree
3, degree 5, then twice the intervals; three rounds at most) is interrupted in its third round;
solved again (as a new run would), it starts from the checkpoint of the round before and solves
only the round it lost.
"""

from __future__ import annotations

import json

import pytest

import biped_opt.gaits.refine as refine
import biped_opt.study.gait_case as gait_case
from biped_opt.study import Case
from tests.pointfoot import POINTFOOT, pointfoot_study_settings

FIRST = (6, 2)
SETTINGS = pointfoot_study_settings(intervals=FIRST, mesh_check=True)
CASE = Case("walk", "rigid", 0.4, 0.01, robot=str(POINTFOOT))
REAL_SOLVE = refine.solve_gait


class _Interrupt(Exception):
    """Stands for a killed worker (raised inside the solve)."""


def _meshes(monkeypatch, stop_at: int | None = None) -> list:
    """Record the mesh of every gait solve of the refinement; raise at solve ``stop_at``."""
    real, seen = REAL_SOLVE, []

    def counting(robot, request, options, *args, **kwargs):
        seen.append((tuple(options.phase_intervals("walk")), options.degree))
        if stop_at is not None and len(seen) == stop_at:
            raise _Interrupt
        return real(robot, request, options, *args, **kwargs)

    monkeypatch.setattr(refine, "solve_gait", counting)
    return seen


def test_an_interrupted_case_goes_on_from_its_last_round(tmp_path, monkeypatch):
    monkeypatch.setattr(gait_case, "MESH_CHECK_ROUNDS", 2)  # three rounds at most: small meshes
    folder = tmp_path / "checkpoints" / CASE.id
    _meshes(monkeypatch, stop_at=3)  # killed while solving the third round
    with pytest.raises(_Interrupt):
        gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    saved = json.loads((folder / "result.json").read_text())
    rounds = [(r["intervals"], r["degree"]) for r in saved["mesh_refinement"]]
    assert rounds == [(list(FIRST), 3), (list(FIRST), 5)]  # the rounds before the interrupted one

    # in the same process the checkpoint is not taken (a cold retry starts afresh) ...
    assert gait_case._load_checkpoint(folder) is None
    # ... in a new run it is
    monkeypatch.setattr(gait_case, "_WRITTEN_HERE", set())
    seen = _meshes(monkeypatch)
    again = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    # only the interrupted round, the last the budget of rounds allows
    assert seen == [((2 * FIRST[0], 2 * FIRST[1]), 5)]
    rec = again.record
    assert rec["resumed_from_checkpoint"] == {"intervals": list(FIRST), "degree": 5, "rounds": 2}
    assert rec["status"] == "optimal" and isinstance(rec["mesh_independent"], bool)
    assert rec["refinement_rounds"] == 2  # the checkpoint's rounds count
    assert not folder.exists()  # removed: the case converged


def test_a_damaged_checkpoint_is_ignored(tmp_path):
    folder = tmp_path / CASE.id
    folder.mkdir()
    (folder / "result.json").write_text("{not json")
    assert gait_case._load_checkpoint(folder) is None


class _SpentAfter:
    """Stands for ``time_budget`` in the refinement: spent once ``rounds`` rounds were asked."""

    def __init__(self, rounds: int) -> None:
        self.left = rounds

    def remaining(self) -> float | None:
        self.left -= 1
        return 0.0 if self.left < 0 else None


def test_a_refinement_cut_by_the_time_limit_is_unfinished_and_goes_on(tmp_path, monkeypatch):
    monkeypatch.setattr(gait_case, "MESH_CHECK_ROUNDS", 2)
    folder = tmp_path / "checkpoints" / CASE.id
    seen = _meshes(monkeypatch)
    monkeypatch.setattr(refine, "time_budget", _SpentAfter(1))  # spent after the second round
    cut = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    assert seen == [(FIRST, 3), (FIRST, 5)]
    rec = cut.record
    # the second round converged, but the mesh check it asked for never ran: max_time, kept
    assert rec["status"] == "max_time" and rec["last_round_status"] == "optimal"
    assert rec["resolved"] is False and rec["mesh_independent"] is False
    assert cut.payload.meta["refinement_cut"] is True
    saved = json.loads((folder / "result.json").read_text())
    assert [(r["intervals"], r["degree"]) for r in saved["mesh_refinement"]] == [
        (list(FIRST), 3),
        (list(FIRST), 5),
    ]

    # a new run (--retry-failed) goes on from that round with the mesh check
    monkeypatch.setattr(gait_case, "_WRITTEN_HERE", set())
    monkeypatch.setattr(refine, "time_budget", _SpentAfter(10))
    seen = _meshes(monkeypatch)
    again = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    assert seen == [((2 * FIRST[0], 2 * FIRST[1]), 5)]
    assert again.record["status"] == "optimal" and "last_round_status" not in again.record
    assert "refinement_cut" not in again.payload.meta
    assert not folder.exists()
