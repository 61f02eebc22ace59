"""The sweep's progress: a bar of the cases done, failed and remaining, counted from the case
files, and the cases being solved with their time so far (:mod:`biped_opt.study.running`); or,
for a log file, one line per finished case."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from tqdm import tqdm

from biped_opt.study.case_files import CASES_DIR
from biped_opt.study.files import read_record
from biped_opt.study.grid import Case
from biped_opt.study.running import running_cases
from biped_opt.vocabulary import is_converged

__all__ = ["LINES", "REFRESH_INTERVAL", "Progress", "case_line"]

LINES = "lines"
"""The ``progress`` value of a sweep that prints one line per finished case instead of a bar."""

REFRESH_INTERVAL = 10.0
"""Seconds between redraws of the bar while no case finishes (the running cases' times) [s]."""


def case_line(record: Mapping[str, Any], done: int, total: int, failed: int) -> str:
    """One log line of a finished case: ``HH:MM:SS <case id>: <status>, CoT <cot>, <wall
    time> (<done> of <total> finished, <failed> failed)``."""
    cot = record.get("cot")
    cot_text = (
        f", CoT {cot:.5g}"
        if is_converged(record.get("status")) and isinstance(cot, float) and math.isfinite(cot)
        else ""
    )
    wall = record.get("wall_time_s")
    wall_text = f", {_elapsed(wall)}" if isinstance(wall, (int, float)) else ""
    return (
        f"{time.strftime('%H:%M:%S')} {record.get('case_id', '?')}: {record.get('status')}"
        f"{cot_text}{wall_text} ({done} of {total} finished, {failed} failed)"
    )


class Progress:
    """Counts finished cases from the case files (works for every backend).

    ``enabled``: True for the tqdm bar, :data:`LINES` for one line per finished case on
    ``stream`` (default stdout), False for nothing.
    """

    def __init__(
        self,
        out_dir: Path,
        cases: Sequence[Case],
        enabled: bool | str,
        stream: TextIO | None = None,
    ) -> None:
        self.folder = out_dir / CASES_DIR
        self.remaining = {f"{c.id}.json": c for c in cases}
        self.total = len(cases)
        self.failed = 0
        self.done = 0
        self.bar = None
        self.stream = None
        self._refreshed = time.monotonic()
        self._scan(update=False)
        if enabled == LINES:
            self.stream = stream or sys.stdout
        elif enabled:
            self.bar = tqdm(total=len(cases), initial=self.done, unit="case", desc="sweep")
            self._postfix()

    def _count(self, status: object, record: Mapping[str, Any] | None = None) -> None:
        self.done += 1
        if not is_converged(status):
            self.failed += 1
        if self.stream is not None and record is not None:
            print(case_line(record, self.done, self.total, self.failed), file=self.stream)
            self.stream.flush()

    def running(self, now: float | None = None) -> str:
        """The cases being solved, longest first, each with its time so far: ``"walk-soft-
        v0.400-f0.010 12m, run-rigid-v0.300-f0.010 40s"`` (empty when none)."""
        now = time.time() if now is None else now
        started = running_cases(self.folder)
        parts = []
        for case_id, t0 in sorted(started.items(), key=lambda kv: kv[1]):
            if f"{case_id}.json" in self.remaining:
                parts.append(f"{case_id} {_elapsed(now - t0)}")
        return ", ".join(parts)

    def _postfix(self) -> None:
        if self.bar is not None:
            fields = {"failed": self.failed, "remaining": len(self.remaining)}
            running = self.running()
            if running:
                fields["running"] = running
            self.bar.set_postfix(fields, refresh=False)

    def _scan(self, update: bool = True) -> None:
        try:
            names = {e.name for e in os.scandir(self.folder)}
        except FileNotFoundError:
            return
        new = [n for n in self.remaining if n in names]
        for name in new:
            del self.remaining[name]
            try:
                record = read_record(self.folder / name)
            except Exception:  # noqa: BLE001 - counted as failed; the table will say why
                record = {"case_id": name[: -len(".json")], "status": "unreadable record"}
            self._count(record.get("status"), record if update else None)
        if update and self.bar is not None:
            if new:
                self._postfix()
                self.bar.update(len(new))
            elif time.monotonic() - self._refreshed >= REFRESH_INTERVAL:
                self._postfix()  # the running cases and their times
                self.bar.refresh()
                self._refreshed = time.monotonic()

    def mark(self, case_id: str, status: str) -> None:
        """Count a case that this process has just finished."""
        name = f"{case_id}.json"
        if name in self.remaining:
            del self.remaining[name]
            try:
                record = read_record(self.folder / name)
            except Exception:  # noqa: BLE001 - the line shows the status given
                record = {"case_id": case_id, "status": status}
            self._count(status, record)
            if self.bar is not None:
                self._postfix()
                self.bar.update(1)

    def scan(self) -> None:
        """Count the case files that workers have written since the last scan."""
        self._scan(update=True)

    def close(self) -> None:
        """Show the final counts and close the bar."""
        if self.bar is not None:
            self._postfix()
            self.bar.refresh()
            self.bar.close()


def _elapsed(seconds: float) -> str:
    """``40s``, ``12m``, ``2h05`` from seconds [s]."""
    s = max(0, int(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m"
    return f"{s // 3600}h{(s % 3600) // 60:02d}"
