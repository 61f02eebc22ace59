"""Files of a study folder written so that a crash never leaves half a file: atomic writes,
directory fsyncs, plain-JSON conversion, and the reading of one case record."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from biped_opt.errors import ResultFileError

__all__ = ["atomic_write_bytes", "fsync_dir", "jsonable", "read_record"]


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: temp file in the same folder, fsync, os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}-{os.urandom(4).hex()}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    fsync_dir(path.parent)


def fsync_dir(folder: Path) -> None:
    """Flush a directory entry to disk (no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    """Read one case record.

    Raises:
        ResultFileError: missing file or invalid JSON / not an object.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ResultFileError(
            f"case record {path} does not exist; run the sweep to produce it"
        ) from None
    except (OSError, ValueError) as exc:
        raise ResultFileError(
            f"case record {path} is not valid JSON ({exc}); delete it to solve the case again"
        ) from None
    if not isinstance(data, dict):
        raise ResultFileError(f"case record {path} is not a JSON object; delete it to re-solve")
    return data


def jsonable(obj: Any) -> Any:
    """Convert to plain JSON types: numpy -> Python, non-finite floats -> None, else str()."""
    if obj is None or isinstance(obj, (bool, str, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if callable(tolist):
        try:
            return jsonable(tolist())
        except Exception:  # noqa: BLE001 - fall back to text below
            pass
    if isinstance(obj, (set, frozenset)):
        return [jsonable(v) for v in sorted(obj, key=repr)]
    return str(obj)
