"""Sweep payload formats: the default reads arrays and JSON only, never pickle."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from biped_opt.study.grid import build_grid
from biped_opt.study.sweep import (
    DATA_PAYLOAD,
    PICKLE_PAYLOAD,
    CaseResult,
    payload_path,
    run_sweep,
)


class _Marker:
    """Unpickling this object creates a file: proof that a payload ran code."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (str(self.path), "w"))


@pytest.mark.parametrize(
    "payload",
    [np.arange(6.0).reshape(2, 3), {"x": np.ones(3), "iterations": 4, "name": "w"}, [1, 2.5]],
)
def test_data_payload_round_trip(tmp_path, payload):
    path = tmp_path / "p.npz"
    DATA_PAYLOAD.save(payload, path)
    back = DATA_PAYLOAD.load(path)
    if isinstance(payload, dict):
        np.testing.assert_array_equal(back["x"], payload["x"])
        assert back["iterations"] == 4 and back["name"] == "w"
    else:
        np.testing.assert_array_equal(np.asarray(back), np.asarray(payload))


def test_data_payload_never_unpickles(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.npz"
    np.savez(path, array=np.array([_Marker(marker)], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError):
        DATA_PAYLOAD.load(path)
    assert not marker.exists()
    with pytest.raises(ValueError):  # objects cannot be saved either
        DATA_PAYLOAD.save(np.array([object()], dtype=object), tmp_path / "o.npz")
    assert PICKLE_PAYLOAD.suffix == ".pkl"  # the opt-in remains available


def _solver(case, warm_start):
    x = np.zeros(2) if warm_start is None else np.asarray(warm_start) + 1.0
    return CaseResult({"status": "optimal", "warm": warm_start is not None}, payload=x)


def test_resuming_a_folder_with_a_planted_payload_runs_no_code(tmp_path):
    cases = build_grid(["walk"], ["rigid"], [0.1, 0.2], [0.0])
    run_sweep(cases[:1], _solver, tmp_path, workers=1, progress=False)
    marker = tmp_path / "ran"
    planted = payload_path(tmp_path, cases[0], DATA_PAYLOAD)
    assert planted.exists()
    np.savez(planted, array=np.array([_Marker(marker)], dtype=object), allow_pickle=True)
    (planted.with_suffix(".pkl")).write_bytes(pickle.dumps(_Marker(marker)))
    table = run_sweep(cases, _solver, tmp_path, workers=1, progress=False)
    assert not marker.exists()
    second = next(r for r in table if r["case_id"] == cases[1].id)
    assert second["status"] == "optimal"
