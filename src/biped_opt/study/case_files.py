"""The case files of a study folder: ``cases/<case id>.json`` and its payload, written once.

Each finished case is written atomically as ``out_dir/cases/<case id>.json`` (and its payload as
``<case id>.payload<suffix>``).  A case file is created only if absent (hard link of a fsynced
temp file), never rewritten.  Failed cases can be retired to ``cases/retried/`` (kept, never
deleted) so that a sweep solves them again.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from biped_opt.study.files import fsync_dir, jsonable, read_record
from biped_opt.study.grid import Case
from biped_opt.study.payloads import PayloadIO
from biped_opt.vocabulary import is_converged

__all__ = [
    "CASES_DIR",
    "RETRIED_DIR",
    "case_path",
    "failed_cases",
    "finished_cases",
    "payload_path",
    "remove_stale_temps",
    "retire_failed",
    "save_payload",
    "write_record",
]

CASES_DIR = "cases"
RETRIED_DIR = "retried"
"""Sub-folder of ``cases/`` that keeps the records of failed cases solved again."""
_TMP_MARK = ".tmp-"


def case_path(out_dir: str | os.PathLike, case: Case) -> Path:
    """``out_dir/cases/<case id>.json``."""
    return Path(out_dir) / CASES_DIR / f"{case.id}.json"


def payload_path(out_dir: str | os.PathLike, case: Case, payload_io: PayloadIO) -> Path:
    """``out_dir/cases/<case id>.payload<suffix>``."""
    return Path(out_dir) / CASES_DIR / f"{case.id}.payload{payload_io.suffix}"


def finished_cases(out_dir: str | os.PathLike, cases: Iterable[Case]) -> list[Case]:
    """The cases that already have a record in ``out_dir``."""
    return [c for c in cases if case_path(out_dir, c).exists()]


def failed_cases(out_dir: str | os.PathLike, cases: Iterable[Case]) -> list[Case]:
    """The cases whose record in ``out_dir`` has a non-converged status."""
    return [
        c
        for c in cases
        if case_path(out_dir, c).exists()
        and not is_converged(read_record(case_path(out_dir, c)).get("status"))
    ]


def retire_failed(out_dir: str | os.PathLike, cases: Iterable[Case]) -> list[Case]:
    """Make the failed cases of ``out_dir`` unfinished so that a sweep solves them again.

    Each record with a non-converged status is moved (with its payload, if any) to
    ``out_dir/cases/retried/<case id>.<n>.json`` (n counts earlier retries), so no record is
    lost.  Returns the cases retired.
    """
    out = Path(out_dir)
    keep = out / CASES_DIR / RETRIED_DIR
    retired = []
    for case in failed_cases(out, cases):
        path = case_path(out, case)
        keep.mkdir(parents=True, exist_ok=True)
        n = 0
        while (keep / f"{case.id}.{n}.json").exists():
            n += 1
        for old in path.parent.glob(f"{case.id}.payload*"):
            os.replace(old, keep / f"{case.id}.{n}.{old.name[len(case.id) + 1 :]}")
        os.replace(path, keep / f"{case.id}.{n}.json")
        retired.append(case)
    if retired:
        fsync_dir(keep)
        fsync_dir(out / CASES_DIR)
    return retired


def remove_stale_temps(folder: Path) -> None:
    """Delete the temp files that an interrupted writer left in ``folder``."""
    for entry in os.scandir(folder):
        if entry.name.startswith(".") and _TMP_MARK in entry.name:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(entry.path)


# ----------------------------------------------------------------------------------------------
# Writing


def _tmp_name(folder: Path, name: str, suffix: str = "") -> Path:
    return folder / f".{name}{_TMP_MARK}{os.getpid()}-{os.urandom(4).hex()}{suffix}"


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _create_exclusive(tmp: Path, final: Path) -> bool:
    """Move a complete temp file to ``final`` only if ``final`` does not exist.

    Returns False (and discards ``tmp``) when ``final`` already exists.
    """
    try:
        try:
            os.link(tmp, final)
        except FileExistsError:
            return False
        except OSError:  # file system without hard links
            if final.exists():
                return False
            os.replace(tmp, final)
        return True
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        fsync_dir(final.parent)


def write_record(path: Path, record: Mapping[str, Any]) -> bool:
    """Create the case file ``path`` with ``record`` unless it exists; True if written."""
    data = json.dumps(jsonable(record), indent=1, sort_keys=True, allow_nan=False) + "\n"
    tmp = _tmp_name(path.parent, path.name)
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return _create_exclusive(tmp, path)


def save_payload(payload: Any, path: Path, payload_io: PayloadIO) -> None:
    """Save ``payload`` to ``path`` with ``payload_io`` (temp file, fsync, rename)."""
    tmp = _tmp_name(path.parent, path.name, payload_io.suffix)
    try:
        payload_io.save(payload, tmp)
        _fsync_file(tmp)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    fsync_dir(path.parent)
