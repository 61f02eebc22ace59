"""The package entry points: a light ``import biped_opt``, its façade, and ``biped-opt`` itself."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import biped_opt
from biped_opt import cli

HEAVY = ("casadi", "pinocchio", "meshcat", "matplotlib", "dask", "scipy")


def test_import_is_light_and_leaves_the_environment_alone():
    code = (
        "import json, os, sys; before = dict(os.environ); import biped_opt; "
        f"print(json.dumps([[m for m in {HEAVY!r} if m in sys.modules], "
        "dict(os.environ) == before]))"
    )
    env = {k: v for k, v in os.environ.items() if k not in cli.THREAD_VARIABLES}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    loaded, unchanged = json.loads(out.stdout)
    assert loaded == [] and unchanged


def test_facade_names_resolve():
    assert len(biped_opt.__all__) <= 12
    for name in biped_opt.__all__:
        assert getattr(biped_opt, name) is not None, name
    assert biped_opt.Gait.WALK == "walk" and biped_opt.Actuation.SOFT == "soft"
    assert issubclass(biped_opt.BipedOptError, Exception)
    from biped_opt.model import FootSpec, Robot

    assert biped_opt.FootSpec is FootSpec and biped_opt.Robot is Robot
    assert set(biped_opt.__all__) <= set(dir(biped_opt))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        biped_opt.no_such_name  # noqa: B018


def test_main_defaults_one_blas_thread_unless_set(monkeypatch, capsys):
    for var in cli.THREAD_VARIABLES:
        monkeypatch.setenv(var, "x")  # recorded, restored after the test
        monkeypatch.delenv(var)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    assert cli.main([]) == 2  # no command: the help, exit 2
    assert os.environ["OMP_NUM_THREADS"] == "1" and os.environ["OPENBLAS_NUM_THREADS"] == "3"
    assert "OMP_NUM_THREADS" in " ".join(capsys.readouterr().out.split())


def test_a_broken_command_module_is_an_error_naming_it(tmp_path, monkeypatch):
    import biped_opt.commands

    (tmp_path / "broken.py").write_text("raise RuntimeError('boom')\n")
    monkeypatch.setattr(
        biped_opt.commands, "__path__", [*biped_opt.commands.__path__, str(tmp_path)]
    )
    monkeypatch.delitem(sys.modules, "biped_opt.commands.broken", raising=False)
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "broken"))
    with pytest.raises(cli.CommandImportError, match=r"biped_opt\.commands\.broken.*boom"):
        cli.build_parser()
    monkeypatch.setattr(cli, "COMMANDS", ("describe", "missing"))
    with pytest.raises(cli.CommandImportError, match=r"biped_opt\.commands\.missing"):
        cli.build_parser()


def test_module_help_runs():
    out = subprocess.run(
        [sys.executable, "-m", "biped_opt.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for name in cli.COMMANDS:
        assert name in out
