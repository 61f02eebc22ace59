"""Promotion: a case's best multi-start result copied into ``results/<case id>/``."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from biped_opt.study.case_files import case_path
from biped_opt.study.files import atomic_write_bytes, fsync_dir, read_record
from biped_opt.study.gait_case import RESULTS_DIR
from biped_opt.study.grid import Case
from biped_opt.study.starts import CHAIN, STARTS_DIR, best_dir, write_case_record

__all__ = ["promote"]


def _copy_folder_atomically(src: Path, dst: Path) -> None:
    """Copy the files of ``src`` to a new folder ``dst`` (named only once complete)."""
    tmp = dst.parent / f".{dst.name}.tmp-{os.getpid()}-{os.urandom(4).hex()}"
    try:
        tmp.mkdir(parents=True)
        for f in src.iterdir():
            if f.is_file():
                atomic_write_bytes(tmp / f.name, f.read_bytes())
        os.rename(tmp, dst)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    fsync_dir(dst.parent)


def promote(out_dir: str | os.PathLike, case: Case) -> bool:
    """Copy a case's best result into ``results/<case id>/`` if not done yet; True if copied.

    Before the first copy, the chain's result is kept as ``results/<case id>/starts/chain/``.
    Each file is replaced atomically, the JSON files last; then the record says ``promoted``.
    """
    out = Path(out_dir)
    path = case_path(out, case)
    record = read_record(path)
    if record.get("promoted", True) or not int(record.get("best_start") or 0):
        return False
    main = out / RESULTS_DIR / case.id
    chain_copy = main / STARTS_DIR / CHAIN
    if not chain_copy.is_dir() and main.is_dir():
        _copy_folder_atomically(main, chain_copy)
        record["starts"][0]["result_dir"] = str(chain_copy.relative_to(out))
    src = best_dir(out, case, record)
    files = sorted(
        (f for f in src.iterdir() if f.is_file()), key=lambda f: (f.suffix == ".json", f.name)
    )
    for f in files:
        atomic_write_bytes(main / f.name, f.read_bytes())
    record["promoted"] = True
    write_case_record(out, case, record)
    return True
