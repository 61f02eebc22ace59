"""Refinement checkpoints of study cases: an interrupted case goes on from its last round.

A real mesh-checked solve of the point-foot rigid walk (0.4 m/s from (6, 2) intervals: degree
3, degree 5, then twice the intervals; three rounds at most) is interrupted in its third round;
solved again (as a new run would), it starts from the checkpoint of the round before and solves
only the round it lost.  Each start of a case keeps its own checkpoint.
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
    saved = json.loads((folder / "default" / "result.json").read_text())
    rounds = [(r["intervals"], r["degree"]) for r in saved["mesh_refinement"]]
    assert rounds == [(list(FIRST), 3), (list(FIRST), 5)]  # the rounds before the interrupted one
    assert saved["checkpoint_start"] == "default"

    # another start neither continues it nor replaces it: it solves every round itself
    other = gait_case.ColdStart("other start")
    assert gait_case._load_checkpoint(folder / "default", gait_case.start_key(other)) is None
    seen = _meshes(monkeypatch, stop_at=2)
    with pytest.raises(_Interrupt):
        gait_case.solve_case(CASE, other, SETTINGS, checkpoint=folder)
    assert seen == [(FIRST, 3), (FIRST, 5)]
    assert json.loads((folder / "default" / "result.json").read_text()) == saved
    mine = gait_case.checkpoint_folder(folder, gait_case.start_key(other))
    assert mine.name.startswith("cold-other-start-")
    assert sorted(p.name for p in folder.iterdir()) == sorted(["default", mine.name])

    # the same start goes on from it (in this process as in a new run)
    seen = _meshes(monkeypatch)
    again = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    # only the interrupted round, the last the budget of rounds allows
    assert seen == [((2 * FIRST[0], 2 * FIRST[1]), 5)]
    rec = again.record
    assert rec["resumed_from_checkpoint"] == {"intervals": list(FIRST), "degree": 5, "rounds": 2}
    assert rec["status"] == "optimal" and isinstance(rec["mesh_independent"], bool)
    assert rec["refinement_rounds"] == 2  # the checkpoint's rounds count
    assert [p.name for p in folder.iterdir()] == [mine.name]  # the other start's is kept


def test_start_keys_name_the_start():
    assert gait_case.start_key(None) == "default"
    assert gait_case.start_key(gait_case.ColdStart("cold k0=5")) == "cold cold k0=5"

    class _Gait:  # what the key reads of a solved gait: its meta and whether it has duals
        def __init__(self, duals):
            self.meta = {"actuation": "soft", "speed": 0.4, "clearance": 0.01, "cot": 0.18212}
            self.solution = type("S", (), {"lam_x": [0.0] if duals else None})()

    assert gait_case.start_key(_Gait(True)) == "gait soft 0.4 0.01 0.18212"
    assert gait_case.start_key(_Gait(False)) == "gait soft 0.4 0.01 0.18212 primal"
    names = {
        gait_case.checkpoint_folder("c", gait_case.start_key(g)).name
        for g in (_Gait(True), _Gait(False))
    }
    assert len(names) == 2 and all("/" not in n and " " not in n for n in names)


def test_a_damaged_checkpoint_is_ignored(tmp_path):
    folder = tmp_path / CASE.id
    folder.mkdir()
    (folder / "result.json").write_text("{not json")
    assert gait_case._load_checkpoint(folder) is None
    assert gait_case._load_checkpoint(tmp_path / "absent") is None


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
    assert rec["resumable"] is True  # a chain does not retry it from the default guess
    assert rec["resolved"] is False and rec["mesh_independent"] is False
    assert cut.payload.meta["refinement_cut"] is True
    saved = json.loads((folder / "default" / "result.json").read_text())
    assert [(r["intervals"], r["degree"]) for r in saved["mesh_refinement"]] == [
        (list(FIRST), 3),
        (list(FIRST), 5),
    ]

    # a new run (--retry-failed) goes on from that round with the mesh check
    monkeypatch.setattr(refine, "time_budget", _SpentAfter(10))
    seen = _meshes(monkeypatch)
    again = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    assert seen == [((2 * FIRST[0], 2 * FIRST[1]), 5)]
    assert again.record["status"] == "optimal" and "last_round_status" not in again.record
    assert "refinement_cut" not in again.payload.meta
    assert not folder.exists()
