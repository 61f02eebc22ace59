"""Test-wide settings: no background C compilation of the NLP element functions.

A gait NLP's element library takes about a minute of compiler time; the tests of the compiled
path (``test_codegen.py``) switch compilation on for small problems with their own cache
folder."""

from __future__ import annotations

import pytest

from biped_opt.ocp.codegen import COMPILE_ENV


@pytest.fixture(autouse=True)
def _no_background_compilation(monkeypatch):
    monkeypatch.setenv(COMPILE_ENV, "0")
