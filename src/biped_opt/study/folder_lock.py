"""The lock that keeps one sweep or multi-start pass per study folder."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from biped_opt.errors import SolverError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_FILE", "folder_lock"]

LOCK_FILE = ".sweep.lock"


@contextlib.contextmanager
def folder_lock(out_dir: Path) -> Iterator[None]:
    """Exclusive lock of ``out_dir`` for one process (released by the kernel on its death).

    Raises:
        SolverError: another process holds the lock (its pid is named).
    """
    if fcntl is None:  # pragma: no cover
        yield
        return
    fh = open(Path(out_dir) / LOCK_FILE, "a+")  # noqa: SIM115 - held for the whole sweep
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise SolverError(
                f"another sweep (pid {holder}) is running on {out_dir}; wait for it to finish or "
                "use another output folder"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        fh.close()
