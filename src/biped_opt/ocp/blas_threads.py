"""The thread count of the BLAS inside IPOPT's linear solver.

casadi's wheels bundle an OpenBLAS (``libcasadi-tp-openblas``) that MUMPS calls for its dense
frontal matrices; it starts one thread per core.  On the KKT systems of gait NLPs (a few
thousand to a few tens of thousands of rows, small fronts) the second thread buys nothing on an
idle machine and costs a lot on a busy one, where its threads wait for each other:

- idle 2-core machine: the rigid walk's first stage takes 1.27-1.31 s with the default
  threads and 1.32-1.34 s with one; the soft walk 18.4-18.7 s against 18.7-18.8 s;
- two soft walks at once (as two study workers run): 23.0 and 23.4 s against 17.9 and 18.7 s;
- beside two lower-priority (nice 10) solver processes: the rigid walk's first stage
  takes 13.1 s against 1.5 s.

So :func:`limit_blas_threads` sets that OpenBLAS to ``$OPENBLAS_NUM_THREADS`` threads, one
when the variable is unset, before IPOPT solves: the rule the ``biped-opt`` command and the
study workers apply through the environment (:func:`biped_opt.cli.set_thread_defaults`), also
for a script that imported casadi (and so loaded its OpenBLAS) before it could set the
variable.  A casadi whose OpenBLAS is not the bundled library (another build, another
platform) is left alone.
"""

from __future__ import annotations

import ctypes
import os
import threading
from pathlib import Path

import casadi

from biped_opt.errors import SolverError

__all__ = ["BLAS_THREADS_ENV", "DEFAULT_BLAS_THREADS", "blas_threads", "limit_blas_threads"]

BLAS_THREADS_ENV = "OPENBLAS_NUM_THREADS"
"""Environment variable with the thread count of casadi's OpenBLAS (a positive integer);
OpenBLAS's own."""

DEFAULT_BLAS_THREADS = 1
"""Threads of casadi's OpenBLAS when :data:`BLAS_THREADS_ENV` is unset (module docstring)."""

_LOCK = threading.Lock()
_DONE: dict[str, int | None] = {}


def _library() -> ctypes.CDLL | None:
    """casadi's bundled OpenBLAS, as the handle casadi's MUMPS uses, or None when absent.

    The wheel holds copies of the library under several names; MUMPS loads the one named by
    its soname (``libcasadi-tp-openblas.so.0``), so that file is opened: before MUMPS, the
    dynamic loader then hands MUMPS this copy; after it, the same file is the same copy.
    """
    folder = Path(casadi.__file__).parent
    for name in ("libcasadi-tp-openblas.so.0", "libcasadi-tp-openblas.0.dylib"):
        path = folder / name
        if not path.is_file():
            continue
        try:
            lib = ctypes.CDLL(str(path))
        except OSError:
            continue
        if hasattr(lib, "openblas_set_num_threads") and hasattr(lib, "openblas_get_num_threads"):
            return lib
    return None


def _wanted() -> int:
    text = os.environ.get(BLAS_THREADS_ENV, "").strip()
    if not text:
        return DEFAULT_BLAS_THREADS
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise SolverError(
            f"{BLAS_THREADS_ENV} must be a positive integer (threads of casadi's OpenBLAS), "
            f"got {text!r}"
        )
    return n


def blas_threads() -> int | None:
    """The thread count of casadi's bundled OpenBLAS now (None: no such library)."""
    lib = _library()
    return None if lib is None else int(lib.openblas_get_num_threads())


def limit_blas_threads() -> int | None:
    """Set casadi's OpenBLAS to ``$OPENBLAS_NUM_THREADS`` threads (default
    :data:`DEFAULT_BLAS_THREADS`); again only when the variable changed since the last call.

    Returns:
        The thread count set, or None when casadi has no bundled OpenBLAS.

    Raises:
        SolverError: the variable is not a positive integer.
    """
    wanted = _wanted()
    key = os.environ.get(BLAS_THREADS_ENV, "")
    with _LOCK:
        if key in _DONE:
            return _DONE[key]
        lib = _library()
        if lib is not None:
            lib.openblas_set_num_threads(ctypes.c_int(wanted))
        _DONE.clear()
        _DONE[key] = wanted if lib is not None else None
        return _DONE[key]
