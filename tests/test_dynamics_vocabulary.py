"""Vocabulary types of the model and dynamics layers, and imports without side effects."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from biped_opt.dynamics import (
    BACKENDS,
    Multibody,
    RigidActuation,
    RotorInertia,
    SeriesElasticActuation,
    resolve_backend,
)
from biped_opt.errors import BackendError, FootError
from biped_opt.model import Foot, load_robot
from biped_opt.model.planar import CONTACT_ROWS, PLANAR_ROWS
from biped_opt.vocabulary import Actuation, Backend, FootKind
from biped_opt.vocabulary import RotorInertia as VocabularyRotorInertia


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs", motor_inertia=0.02)


def test_foot_kind_is_a_foot_kind(robot):
    assert all(f.kind is FootKind.FLAT for f in robot.feet)
    assert robot.feet[0].kind == "flat"
    assert Foot("left", "point", "sole").kind is FootKind.POINT
    with pytest.raises(FootError, match="valid"):
        Foot("left", "round", "sole")


def test_actuation_kind_is_the_vocabulary(robot):
    rigid, soft = RigidActuation(robot), SeriesElasticActuation(robot)
    assert rigid.kind is Actuation.RIGID and not rigid.is_elastic
    assert soft.kind is Actuation.SOFT and soft.is_elastic
    assert soft.kind == "soft"
    assert RotorInertia is VocabularyRotorInertia


def test_backend_accepts_the_enum_or_its_name(robot, monkeypatch):
    monkeypatch.delenv("BIPED_OPT_BACKEND", raising=False)
    assert Multibody(robot.model, backend=Backend.BUILTIN).backend is Backend.BUILTIN
    mb = Multibody(robot.model, backend="builtin")
    assert mb.backend is Backend.BUILTIN
    assert repr(mb).endswith("backend='builtin')")
    assert resolve_backend(Backend.AUTO) in (Backend.PINOCCHIO, Backend.BUILTIN)
    assert BACKENDS == ("auto", "pinocchio", "builtin")
    with pytest.raises(BackendError, match="valid"):
        resolve_backend("cppad")


def test_contact_rows_are_defined_once():
    assert CONTACT_ROWS[FootKind.FLAT] == PLANAR_ROWS == (0, 2, 4)
    assert CONTACT_ROWS["point"] == (0, 2)


def test_importing_the_figures_selects_no_matplotlib_backend():
    code = (
        "import matplotlib, biped_opt.viz.figures, biped_opt.viz.playback; "
        "print(matplotlib.rcParams._get_backend_or_none())"
    )
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert out.stdout.strip() == "None"
