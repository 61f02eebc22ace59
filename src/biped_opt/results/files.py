"""Result folders on disk: checked before solving, written as one unit, validated when read.

A result folder holds ``result.json`` (metadata, metrics, the robot record) and ``result.npz``
(the arrays of the NLP solution and a uniform sampling of q), and for a user URDF a copy of it,
``robot.urdf``.  Writers take an exclusive lock on ``.result.lock`` in the folder, write every
file to a temporary name first and rename it into place, the json last; both files carry the
same ``result_id``, so a reader never takes a json and an npz of two different solves for one
result.  Files get the permissions of the user's umask.

:func:`read_result_files` is the one loader of result folders (``biped-opt play``,
``--warm-start``, :meth:`biped_opt.results.GaitResult.load`): every damaged or inconsistent
file is a :class:`~biped_opt.errors.DamagedResultError` naming the file, the key and the value.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import tempfile
import threading
import uuid
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.errors import DamagedResultError, OutputLocationError, ResultFileError
from biped_opt.results.checks import check_result

RESULT_JSON = "result.json"
RESULT_NPZ = "result.npz"
ROBOT_COPY = "robot.urdf"
LOCK_FILE = ".result.lock"
ID_KEY = "meta.result_id"
"""Key of the npz array holding the result id that result.json also records (``result_id``)."""

_UMASK_LOCK = threading.Lock()


# ----------------------------------------------------------------------------------- writing


def current_umask() -> int:
    """The process umask: from /proc/self/status on Linux, else read by setting it back."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def check_output_folder(folder: str | Path, what: str = "output folder") -> Path:
    """Make sure ``folder`` can receive result files before any work is done; returns it.

    Creates the folder (and its parents) if needed and writes and removes a probe file.
    Raises OutputLocationError when the path is an existing file, lies under a file, or is not
    writable.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputLocationError(
            f"{what} {str(folder)!r} is an existing file; give a folder path (new or existing)"
        )
    for name in (RESULT_JSON, RESULT_NPZ):
        if (folder / name).is_dir():
            raise OutputLocationError(
                f"{what} {str(folder)!r} holds a folder named {name!r}; remove it or choose "
                "another folder"
            )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputLocationError(
            f"cannot write into the {what} {str(folder)!r} ({exc.strerror or exc}); give a "
            "folder you can write to"
        ) from None
    return folder


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    with open(folder / LOCK_FILE, "a+b") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _staged(folder: Path, name: str, write: Callable[[Any], None], mode: int) -> Path:
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return Path(tmp)


def write_result_files(
    folder: str | Path,
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray],
    urdf_copy: Path | None = None,
) -> Path:
    """Write result.json (from ``meta``) and result.npz (from ``arrays``) into ``folder``.

    Both get a fresh ``result_id``; ``urdf_copy`` (a user URDF) is copied to ``robot.urdf``.
    Nothing is renamed into place before every file is fully written.
    """
    folder = check_output_folder(folder)
    result_id = uuid.uuid4().hex
    meta = dict(meta, result_id=result_id)
    arrays = dict(arrays, **{ID_KEY: np.array(result_id)})
    text = json.dumps(jsonable(meta), indent=2, allow_nan=False).encode()
    mode = 0o666 & ~current_umask()
    writers: list[tuple[str, Callable[[Any], None]]] = []
    if urdf_copy is not None and urdf_copy.is_file():
        data = urdf_copy.read_bytes()
        writers.append((ROBOT_COPY, lambda f: f.write(data)))
    writers.append((RESULT_NPZ, lambda f: np.savez_compressed(f, **arrays)))
    writers.append((RESULT_JSON, lambda f: f.write(text)))  # last: it commits the result
    staged: list[tuple[Path, Path]] = []
    try:
        with _folder_lock(folder):
            for name, write in writers:
                staged.append((_staged(folder, name, write, mode), folder / name))
            for tmp, final in staged:
                os.replace(tmp, final)
            staged.clear()
    except OSError as exc:
        raise OutputLocationError(
            f"cannot write the result into {str(folder)!r}: {exc.strerror or exc}"
        ) from None
    finally:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return folder


def save_or_rescue(save: Callable[[Path], Path], folder: str | Path) -> Path:
    """``save(folder)``; if that fails, ``save`` into a fresh temporary folder and raise an
    OutputLocationError naming both, so that a finished solve is never lost."""
    try:
        return save(Path(folder))
    except OutputLocationError as exc:
        rescue = save(Path(tempfile.mkdtemp(prefix="biped-opt-result-")))
        raise OutputLocationError(f"{exc}; the result was saved to {rescue} instead") from None


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy values converted and non-finite floats as None (JSON null)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ----------------------------------------------------------------------------------- reading


def result_folder(path: str | Path) -> Path:
    """The result folder named by ``path``: the folder itself or its result.json / result.npz."""
    path = Path(path).expanduser()
    if path.is_file() and path.name in (RESULT_JSON, RESULT_NPZ):
        return path.parent
    if not path.is_dir():
        raise ResultFileError(
            f"{str(path)!r} is not a result folder (it does not exist or is a file); give a "
            "folder written by `biped-opt solve`, a study's results/<case id>/ folder or "
            "GaitResult.save"
        )
    return path


def read_json(path: Path) -> dict[str, Any]:
    """result.json as a dict (DamagedResultError when it is not a JSON object)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ResultFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        meta = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise DamagedResultError(f"{path} is not UTF-8 text (a binary or damaged file)") from None
    except json.JSONDecodeError as exc:
        raise DamagedResultError(f"{path} is not valid JSON ({exc}); it may be truncated") from None
    if not isinstance(meta, dict):
        raise DamagedResultError(
            f"{path} holds a JSON {type(meta).__name__}, not an object of result fields"
        )
    return meta


_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError)


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of result.npz, read without pickle (DamagedResultError if unreadable)."""
    if path.stat().st_size == 0:
        raise DamagedResultError(f"{path} is empty (0 bytes); solve the gait again")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]) for k in data.files}
    except _ZIP_ERRORS as exc:
        raise DamagedResultError(
            f"{path} cannot be read as a numpy .npz archive of plain arrays "
            f"({type(exc).__name__}: {exc}); it is truncated, damaged or holds Python objects"
        ) from None


def read_result_files(folder: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(meta, arrays) of a result folder, both validated (see :mod:`biped_opt.results.checks`)."""
    folder = result_folder(folder)
    jpath, npath = folder / RESULT_JSON, folder / RESULT_NPZ
    cases = sorted(p.name for p in (folder / "results").glob("*") if (p / RESULT_JSON).is_file())
    if not jpath.exists() and cases:
        raise ResultFileError(
            f"{folder} is a study folder, not a result folder; give one of its case results, "
            f"e.g. {folder / 'results' / cases[0]} ({len(cases)} cases in {folder / 'results'})"
        )
    for p in (jpath, npath):
        if not p.is_file():
            raise ResultFileError(
                f"{p} is missing; a result folder holds {RESULT_JSON} and {RESULT_NPZ} "
                "(written by `biped-opt solve`)"
            )
    meta, arrays = read_json(jpath), read_npz(npath)
    check_result(meta, arrays, jpath, npath)
    return meta, arrays
