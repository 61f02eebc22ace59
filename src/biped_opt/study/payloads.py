"""How warm-start payloads are saved and loaded: :class:`PayloadIO` and the two formats."""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.study.files import jsonable

__all__ = ["DATA_PAYLOAD", "PICKLE_PAYLOAD", "PayloadIO"]


def _data_save(payload: Any, path: Path) -> None:
    """Write a numpy array, a JSON-able value or a mapping of both to an ``.npz`` file."""
    arrays: dict[str, Any] = {}
    if isinstance(payload, np.ndarray):
        arrays["array"] = payload
    elif isinstance(payload, Mapping):
        rest = {}
        for key, value in payload.items():
            if isinstance(value, np.ndarray):
                arrays[f"array:{key}"] = value
            else:
                rest[str(key)] = value
        arrays["mapping"] = np.array(json.dumps(jsonable(rest), allow_nan=False))
    else:
        arrays["json"] = np.array(json.dumps(jsonable(payload), allow_nan=False))
    with open(path, "wb") as fh:
        np.savez(fh, allow_pickle=False, **arrays)


def _data_load(path: Path) -> Any:
    """Inverse of :func:`_data_save`; never unpickles (``allow_pickle=False``)."""
    with np.load(path, allow_pickle=False) as data:
        files = {k: data[k] for k in data.files}
    if "array" in files:
        return files["array"]
    if "mapping" in files:
        out: dict[str, Any] = json.loads(str(files["mapping"]))
        out.update({k[len("array:") :]: v for k, v in files.items() if k.startswith("array:")})
        return out
    return json.loads(str(files["json"]))


def _pickle_save(payload: Any, path: Path) -> None:
    with open(path, "wb") as fh:
        pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)


def _pickle_load(path: Path) -> Any:
    with open(path, "rb") as fh:
        return pickle.load(fh)


@dataclass(frozen=True)
class PayloadIO:
    """How warm-start payloads are saved and loaded.

    ``save(payload, path)`` must write a file at exactly ``path`` (which ends with ``suffix``);
    ``load(path)`` returns the payload.  Both must be picklable (module-level functions).
    A payload file is read back when a folder is resumed, so ``load`` must be safe on files
    written by someone else: :data:`DATA_PAYLOAD` (the default) is.
    """

    save: Callable[[Any, Path], None]
    load: Callable[[Path], Any]
    suffix: str = ".npz"


#: Default: payloads (numpy arrays, JSON-able values, or mappings of both) as
#: ``<case id>.payload.npz``, read with ``allow_pickle=False``: loading runs no code.
DATA_PAYLOAD = PayloadIO(_data_save, _data_load, ".npz")

#: Opt-in: any picklable payload as ``<case id>.payload.pkl``.  UNSAFE for folders you did not
#: write yourself: unpickling a file runs whatever code it holds.
PICKLE_PAYLOAD = PayloadIO(_pickle_save, _pickle_load, ".pkl")
