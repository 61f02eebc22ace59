"""Worker-process plumbing shared by the sweep and the multi-start pass.

* :func:`set_worker_threads`: one BLAS / OpenMP thread per worker process.  Each worker solves
  one case at a time and the workers already use every core, so extra BLAS threads only spin:
  on the rigid walk (24, 8) on 2 cores, IPOPT's first stage takes 4.2 s of CPU for 3.5 s wall
  with the default threads (2.7 s of it system time of idle threads) and 3.2 s of CPU for
  3.3 s wall with one.  The variables must be in the environment before a worker starts (its
  libraries read them when they load), so they are set in this process, with
  ``os.environ.setdefault`` (a value the user set is kept), before local workers are created.
* :func:`worker_init`: the initializer of local worker processes; a thread ends the worker as
  soon as the process that started it is gone (:func:`watch_parent`).
* :func:`dumps`: cloudpickle, so that closures and lambdas work as solve functions.
"""

from __future__ import annotations

import os
import pickle
import threading
import time
from typing import Any

import cloudpickle

__all__ = ["THREAD_VARIABLES", "dumps", "parent_gone", "set_worker_threads", "watch_parent"]

#: Environment variables that fix the thread count of OpenMP and OpenBLAS (casadi's bundled
#: OpenBLAS and libgomp, numpy's BLAS) in worker processes.
THREAD_VARIABLES: tuple[str, ...] = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def set_worker_threads() -> dict[str, str]:
    """Make worker processes started from now on use one BLAS / OpenMP thread each.

    Sets each of :data:`THREAD_VARIABLES` to ``"1"`` in ``os.environ`` unless it is already
    set (a user's choice is kept); spawned processes inherit the environment.  Returns the
    values in force.  Dask workers are started by ``dask worker`` and do not inherit this
    process's environment: start them with ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1``.
    """
    return {name: os.environ.setdefault(name, "1") for name in THREAD_VARIABLES}


def watch_parent(parent_pid: int) -> None:
    """End this process (exit status 3) once the process ``parent_pid`` is no longer its parent."""
    while True:
        if os.getppid() != parent_pid:
            os._exit(3)
        time.sleep(0.2)


def worker_init(parent_pid: int) -> None:
    """Initializer of a local worker process: watch the parent in a daemon thread."""
    threading.Thread(target=watch_parent, args=(parent_pid,), daemon=True).start()


def parent_gone(parent_pid: int | None) -> bool:
    """Whether a worker's parent ``parent_pid`` has died (False when ``None``: no check)."""
    return parent_pid is not None and os.getppid() != parent_pid


def dumps(obj: Any) -> bytes:
    """``obj`` cloudpickled (closures and lambdas allowed), for a worker to ``pickle.loads``."""
    return cloudpickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
