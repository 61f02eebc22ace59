"""biped_opt: optimal gait synthesis for legged robots with rigid or series-elastic actuation.

The names a script needs are importable from here::

    from biped_opt import GaitOptions, GaitResult, build_gait, load_robot, solve, write_html

``load_robot`` (:mod:`biped_opt.model`), ``build_gait`` and ``GaitOptions``
(:mod:`biped_opt.gaits.builder`), ``solve`` (:mod:`biped_opt.gaits.solve`: solve a built gait
problem, then verify it), ``GaitResult`` (:mod:`biped_opt.results.gait_result`), ``run_study``
(:mod:`biped_opt.study`), ``write_html`` (:mod:`biped_opt.viz`), the vocabulary ``Gait`` and
``Actuation`` (:mod:`biped_opt.vocabulary`), ``BipedOptError`` (the base of every error the
package raises) and ``__version__``.  The model types ``Robot``, ``FootSpec``, ``Foot``,
``ActuatorSpec``, ``LoopClosure`` and ``Symmetry`` are importable from here too.

Importing ``biped_opt`` loads neither Pinocchio, CasADi, Meshcat, matplotlib nor Dask: every
name but ``Gait``, ``Actuation``, ``BipedOptError`` and ``__version__`` is resolved on first
use by the module-level ``__getattr__`` below (so that ``import biped_opt`` stays fast and a
program can set up its environment, e.g. BLAS threads, before CasADi loads).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from biped_opt.errors import BipedOptError
from biped_opt.vocabulary import Actuation, Gait

__version__ = "0.1.0"

_LAZY: dict[str, str] = {
    "load_robot": "biped_opt.model",
    "build_gait": "biped_opt.gaits.builder",
    "GaitOptions": "biped_opt.gaits.builder",
    "solve": "biped_opt.gaits.solve",
    "GaitResult": "biped_opt.results.gait_result",
    "run_study": "biped_opt.study",
    "write_html": "biped_opt.viz",
    "ActuatorSpec": "biped_opt.model",
    "Foot": "biped_opt.model",
    "FootSpec": "biped_opt.model",
    "LoopClosure": "biped_opt.model",
    "Robot": "biped_opt.model",
    "Symmetry": "biped_opt.model",
}
"""Name -> module it is taken from on first use."""

__all__ = [
    "Actuation",
    "BipedOptError",
    "Gait",
    "GaitOptions",
    "GaitResult",
    "__version__",
    "build_gait",
    "load_robot",
    "run_study",
    "solve",
    "write_html",
]

if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from biped_opt.gaits.builder import GaitOptions, build_gait
    from biped_opt.gaits.solve import solve
    from biped_opt.model import load_robot
    from biped_opt.results import GaitResult
    from biped_opt.study import run_study
    from biped_opt.viz import write_html


def __getattr__(name: str) -> Any:
    """Import the module of a lazy name on first use and cache the name here."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'biped_opt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
