"""Test-wide settings: no background C compilation of the NLP element functions.

A gait NLP's element library takes about a minute of compiler time; the tests of the compiled
path (``test_codegen.py``) switch compilation on for small problems with their own cache
folder.  Set at import, so that module-scoped fixtures and subprocesses see it too."""

from __future__ import annotations

import os

from biped_opt.ocp.codegen import COMPILE_ENV

os.environ[COMPILE_ENV] = "0"


def pytest_collection_modifyitems(session, config, items) -> None:
    """The modules marked ``slow`` (module-level ``pytestmark``) first, in collection order.

    The suite runs each module on one of two workers (``--dist loadfile
    --no-loadscope-reorder``, README); a module of several full gait solves started last would
    keep one worker busy after the other has finished everything else."""

    def slow(item) -> bool:
        marks = getattr(item.module, "pytestmark", [])
        marks = marks if isinstance(marks, list) else [marks]
        return any(m.name == "slow" for m in marks)

    items.sort(key=lambda item: not slow(item))
