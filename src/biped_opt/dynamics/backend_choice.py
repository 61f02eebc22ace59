"""Which symbolic multibody backend to use: :class:`~biped_opt.vocabulary.Backend` resolution.

``Backend.AUTO`` means ``PINOCCHIO`` when ``pinocchio.casadi`` imports and ``BUILTIN``
otherwise.  The environment variable ``BIPED_OPT_BACKEND`` (``pinocchio`` | ``builtin`` |
``auto``) is the default that ``AUTO`` stands for: it is read each time ``AUTO`` is resolved (when
a :class:`~biped_opt.dynamics.Multibody` is created), never at import; an explicit
``PINOCCHIO`` or ``BUILTIN`` is never overridden by it.
"""

from __future__ import annotations

import os

from biped_opt.dynamics.pinocchio_backend import pinocchio_casadi_available
from biped_opt.errors import BackendError
from biped_opt.vocabulary import Backend

__all__ = ["BACKENDS", "ENV_BACKEND", "parse_backend", "resolve_backend"]

BACKENDS: tuple[Backend, ...] = tuple(Backend)
"""Every backend name, ``auto`` first."""

ENV_BACKEND = "BIPED_OPT_BACKEND"
"""Environment variable giving the backend that ``auto`` stands for."""


def parse_backend(backend: Backend | str, what: str = "backend") -> Backend:
    """``backend`` as a :class:`Backend` (BackendError listing the valid names otherwise)."""
    try:
        return Backend(backend)
    except ValueError:
        raise BackendError(f"unknown {what} {backend!r}; valid: {', '.join(BACKENDS)}") from None


def resolve_backend(backend: Backend | str) -> Backend:
    """Map ``AUTO`` (and the ``BIPED_OPT_BACKEND`` default) to a concrete backend."""
    chosen = parse_backend(backend)
    if chosen is not Backend.AUTO:
        return chosen
    env = os.environ.get(ENV_BACKEND, "auto").strip().lower() or "auto"
    if env not in BACKENDS:
        raise BackendError(
            f"environment variable {ENV_BACKEND}={env!r} is not a backend; "
            f"valid: {', '.join(BACKENDS)}"
        )
    if env != Backend.AUTO:
        return Backend(env)
    ok, _ = pinocchio_casadi_available()
    return Backend.PINOCCHIO if ok else Backend.BUILTIN
