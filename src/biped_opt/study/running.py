"""Which cases are being solved now: one marker file per case, for the progress bar.

A worker writes ``cases/<case id>.running`` (the case id and the time its solve began) before it
solves a case and removes it once the case file is written, so the sweep's progress bar can name
the cases in hand and how long each has taken so far, whichever backend runs them (local
processes or a Dask cluster sharing the folder).  Markers are advisory: a marker left by a killed
run is removed when the next sweep of the folder starts (under the folder lock), and a case counts
as finished only by its case file.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

from biped_opt.study.case_files import CASES_DIR
from biped_opt.study.grid import Case

__all__ = ["RUNNING_SUFFIX", "clear_running", "mark_running", "remove_running", "running_cases"]

RUNNING_SUFFIX = ".running"


def _marker(out_dir: str | os.PathLike, case: Case) -> Path:
    return Path(out_dir) / CASES_DIR / f"{case.id}{RUNNING_SUFFIX}"


def mark_running(out_dir: str | os.PathLike, case: Case) -> Path:
    """Write the marker of ``case`` (its id and the start time [s since the epoch])."""
    path = _marker(out_dir, case)
    # a temp name that remove_stale_temps (case_files) clears if the writer is killed
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps({"case_id": case.id, "started_at": time.time()}))
    os.replace(tmp, path)
    return path


def clear_running(path: Path) -> None:
    """Remove a marker written by :func:`mark_running` (absent is fine)."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def running_cases(folder: Path) -> dict[str, float]:
    """``{case id: start time [s since the epoch]}`` of the markers in a ``cases/`` folder."""
    out: dict[str, float] = {}
    try:
        entries = list(os.scandir(folder))
    except FileNotFoundError:
        return out
    for entry in entries:
        if entry.name.startswith(".") or not entry.name.endswith(RUNNING_SUFFIX):
            continue
        try:
            record = json.loads(Path(entry.path).read_text())
            out[str(record["case_id"])] = float(record["started_at"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # being replaced or damaged: shown at the next scan, or never
    return out


def remove_running(folder: Path) -> None:
    """Delete every marker in a ``cases/`` folder (those of an interrupted run)."""
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(folder):
            if entry.name.endswith(RUNNING_SUFFIX):
                clear_running(Path(entry.path))
