"""Test-wide settings: no background C compilation of the NLP element functions.

A gait NLP's element library takes about a minute of compiler time; the tests of the compiled
path (``test_codegen.py``) switch compilation on for small problems with their own cache
folder.  Set at import, so that module-scoped fixtures and subprocesses see it too."""

from __future__ import annotations

import os

from biped_opt.ocp.codegen import COMPILE_ENV

os.environ[COMPILE_ENV] = "0"
