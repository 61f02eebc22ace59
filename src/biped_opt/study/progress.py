"""The sweep's progress bar: cases done, failed and remaining, counted from the case files."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from biped_opt.study.case_files import CASES_DIR
from biped_opt.study.files import read_record
from biped_opt.study.grid import Case
from biped_opt.vocabulary import is_converged

__all__ = ["Progress"]


class Progress:
    """Counts finished cases from the case files (works for every backend)."""

    def __init__(self, out_dir: Path, cases: Sequence[Case], enabled: bool) -> None:
        self.folder = out_dir / CASES_DIR
        self.remaining = {f"{c.id}.json": c for c in cases}
        self.failed = 0
        self.done = 0
        self.bar = None
        self._scan(update=False)
        if enabled:
            self.bar = tqdm(total=len(cases), initial=self.done, unit="case", desc="sweep")
            self._postfix()

    def _count(self, status: object) -> None:
        self.done += 1
        if not is_converged(status):
            self.failed += 1

    def _postfix(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failed, remaining=len(self.remaining), refresh=False)

    def _scan(self, update: bool = True) -> None:
        try:
            names = {e.name for e in os.scandir(self.folder)}
        except FileNotFoundError:
            return
        new = [n for n in self.remaining if n in names]
        for name in new:
            del self.remaining[name]
            try:
                status = read_record(self.folder / name).get("status")
            except Exception:  # noqa: BLE001 - counted as failed; the table will say why
                status = None
            self._count(status)
        if update and new and self.bar is not None:
            self._postfix()
            self.bar.update(len(new))

    def mark(self, case_id: str, status: str) -> None:
        """Count a case that this process has just finished."""
        name = f"{case_id}.json"
        if name in self.remaining:
            del self.remaining[name]
            self._count(status)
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
