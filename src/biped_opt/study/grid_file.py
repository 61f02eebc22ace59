"""The grid of a study folder: ``grid.json``, every case its runs have been asked to solve.

A study folder keeps its solve settings (``settings.json``) and, in ``grid.json``, its cases.
``biped-opt study --out DIR`` without any grid option (``--quick``, ``--gaits``,
``--actuations``, ``--speeds``, ``--clearances``) then resumes the folder's own cases instead
of starting the paper's full grid in it.  A run with grid options adds its cases to the file
(a run on a subset, e.g. a multi-start pass on the walks, does not shrink it); a merged folder
(:mod:`biped_opt.study.merge`) holds the union of its sources.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from biped_opt.errors import BipedOptError, ResultFileError
from biped_opt.study.files import atomic_write_bytes
from biped_opt.study.grid import Case

__all__ = ["GRID_FILE", "read_grid_file", "write_grid_file"]

GRID_FILE = "grid.json"


def write_grid_file(out_dir: str | os.PathLike, cases: Iterable[Case]) -> Path:
    """Write ``out_dir/grid.json``: each case once (:meth:`Case.to_dict`: gait, actuation,
    speed [m/s], clearance [m], robot), in the given order.  Returns its path."""
    rows = [c.to_dict() for c in dict.fromkeys(cases)]
    path = Path(out_dir) / GRID_FILE
    atomic_write_bytes(path, (json.dumps({"cases": rows}, indent=1) + "\n").encode())
    return path


def read_grid_file(out_dir: str | os.PathLike) -> list[Case] | None:
    """The cases of ``out_dir/grid.json`` (None when the folder has no such file).

    Raises:
        ResultFileError: the file exists but is not a grid written by :func:`write_grid_file`
            (the message names the file and the entry).
    """
    path = Path(out_dir) / GRID_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ResultFileError(
            f"{path} is not readable JSON ({exc}); remove it or rewrite it "
            "with a grid option (--gaits, --speeds, ...)"
        ) from None
    rows = data.get("cases") if isinstance(data, dict) else None
    if not isinstance(rows, list) or not rows:
        raise ResultFileError(f"{path} has no 'cases' list; expected {{'cases': [{{...}}]}}")
    cases = []
    for k, row in enumerate(rows):
        if not isinstance(row, dict):
            raise ResultFileError(f"{path}: entry {k} is {row!r}, not a case mapping")
        try:
            cases.append(Case.from_dict(row))
        except (TypeError, ValueError, BipedOptError) as exc:
            raise ResultFileError(f"{path}: entry {k} is not a valid case: {exc}") from None
    return cases
