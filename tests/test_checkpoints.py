"""Refinement checkpoints of study cases: an interrupted case goes on from its last round.

A real mesh-checked solve of the point-foot rigid walk (0.4 m/s from (12, 4) intervals: degree
3, degree 5, then twice the intervals until two agree) is interrupted while its last round is
being solved; solved again (as a new run would), it starts from the checkpoint of the round
before, solves only the last round and ends at the optimum of the uninterrupted solve.
"""

from __future__ import annotations

import json

import pytest

import biped_opt.gaits.refine as refine
import biped_opt.study.gait_case as gait_case
from biped_opt.study import Case
from tests.pointfoot import POINTFOOT, pointfoot_study_settings

SETTINGS = pointfoot_study_settings(intervals=(12, 4), mesh_check=True)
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
    full_meshes = _meshes(monkeypatch)
    full = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=tmp_path / "full")
    assert full.record["status"] == "optimal" and full.record["mesh_independent"]
    n = len(full_meshes)  # the rounds of the uninterrupted solve (4 on this mesh)
    assert n >= 3 and not (tmp_path / "full").exists()  # removed: the case converged

    folder = tmp_path / "checkpoints" / CASE.id
    seen = _meshes(monkeypatch, stop_at=n)
    with pytest.raises(_Interrupt):
        gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    saved = json.loads((folder / "result.json").read_text())
    assert len(saved["mesh_refinement"]) == n - 1  # the rounds before the interrupted one

    # in the same process the checkpoint is not taken (a cold retry starts afresh) ...
    assert gait_case._load_checkpoint(folder) is None
    # ... in a new run it is
    monkeypatch.setattr(gait_case, "_WRITTEN_HERE", set())
    seen = _meshes(monkeypatch)
    again = gait_case.solve_case(CASE, None, SETTINGS, checkpoint=folder)
    assert seen == full_meshes[-1:]  # only the last round is solved
    rec = again.record
    assert rec["resumed_from_checkpoint"] == {
        "intervals": list(full_meshes[-2][0]),
        "degree": full_meshes[-2][1],
        "rounds": n - 1,
    }
    assert rec["status"] == "optimal" and rec["mesh_independent"] is True
    assert rec["cot"] == pytest.approx(full.record["cot"], rel=1e-6)
    assert rec["refinement_rounds"] == full.record["refinement_rounds"]
    assert not folder.exists()


def test_a_damaged_checkpoint_is_ignored(tmp_path):
    folder = tmp_path / CASE.id
    folder.mkdir()
    (folder / "result.json").write_text("{not json")
    assert gait_case._load_checkpoint(folder) is None
