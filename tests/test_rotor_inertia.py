"""Where a rigid actuator's motor inertia goes: on the driven link (the paper's model) or as a
joint armature -- both checked against numeric Pinocchio on models built independently."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from biped_opt.dynamics import (
    ConstrainedDynamics,
    ContactSet,
    Multibody,
    RigidActuation,
    RotorInertia,
)
from biped_opt.errors import BackendError, ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions
from biped_opt.model import load_robot
from biped_opt.model.resources import builtin_urdf


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _urdf_with_rotors_on_links(robot) -> str:
    """The SoftLegs URDF with each motor's inertia written into its driven link's ``iyy`` (a
    thin disc about y: ixx and izz get half of it) and the actuators' motor inertia set to 0."""
    text = builtin_urdf("softlegs").read_text()
    root = ET.fromstring(text)
    child_of = {j.get("name"): j.find("child").get("link") for j in root.iter("joint")}
    I_m = {a.joint: a.motor_inertia for a in robot.actuators}
    for link in root.iter("link"):
        for joint, inertia in I_m.items():
            if child_of[joint] != link.get("name"):
                continue
            el = link.find("inertial/inertia")
            for key, share in (("iyy", 1.0), ("ixx", 0.5), ("izz", 0.5)):
                el.set(key, repr(float(el.get(key)) + share * inertia))
    out = ET.tostring(root, encoding="unicode")
    return re.sub(r'motor_inertia="[^"]*"', 'motor_inertia="0"', out)


@pytest.fixture(scope="module")
def moved(robot, tmp_path_factory):
    """SoftLegs whose rotor inertias are part of the URDF's links."""
    folder = tmp_path_factory.mktemp("moved")
    path = folder / "softlegs_rotors.urdf"
    path.write_text(_urdf_with_rotors_on_links(robot))
    return load_robot(path)  # feet and pairs found from the names, as for SoftLegs


def _random_states(model, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        yield q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def test_link_model_equals_the_urdf_with_the_rotors_moved_into_the_links(robot, moved):
    act = RigidActuation(robot, RotorInertia.LINK)
    assert np.all(act.link_armature() == 0)
    a_model, b_model = act.link_model, moved.model
    assert a_model is not robot.model  # a copy: robot.model keeps the bare links
    da, db = a_model.createData(), b_model.createData()
    for q, v, a in _random_states(a_model, 5, seed=3):
        np.testing.assert_allclose(
            pin.rnea(a_model, da, q, v, a), pin.rnea(b_model, db, q, v, a), atol=1e-12
        )
        Ma = pin.crba(a_model, da, q)
        Mb = pin.crba(b_model, db, q)
        np.testing.assert_allclose(np.triu(Ma), np.triu(Mb), atol=1e-12)
    # the bare model is untouched
    M0 = pin.crba(robot.model, robot.model.createData(), robot.q_reference())
    M1 = pin.crba(a_model, da, robot.q_reference())
    assert not np.allclose(np.triu(M0), np.triu(M1))


@pytest.mark.parametrize("rotor", list(RotorInertia))
def test_symbolic_rigid_dynamics_match_numeric_pinocchio(robot, moved, rotor):
    """F(x, xdot, w, u) of eq. (1) against an independent numeric model: the moved-inertia URDF
    (LINK) or the bare model with ``armature = I_m`` on the actuated dofs (ARMATURE)."""
    act = RigidActuation(robot, rotor)
    mb = Multibody(act.link_model, backend="builtin")
    dyn = ConstrainedDynamics(mb, act, ContactSet(robot, mb, feet=(robot.feet[0].name,)))
    if rotor is RotorInertia.LINK:
        ref = moved.model.copy()
    else:
        ref = robot.model.copy()
        ref.armature[np.asarray(robot.actuated_v_indices)] = act.motor_inertia
    data = ref.createData()
    rng = np.random.default_rng(7)
    nq, nv, na = ref.nq, ref.nv, act.na
    B = act.motor_damping
    idx = np.asarray(robot.actuated_v_indices)
    for q, v, a in _random_states(ref, 4, seed=11):
        u = rng.normal(size=na)
        w = rng.normal(size=dyn.m)
        x = np.concatenate([q, v])
        xdot = np.concatenate([v, a])
        r = np.asarray(dyn.implicit(x, xdot, w, u, ca.DM.zeros(0))).ravel()
        J = np.asarray(dyn.contacts.J(q))
        tau = np.array(pin.rnea(ref, data, q, v, a))
        tau[idx] += B * v[idx] - u
        np.testing.assert_allclose(r[nq : nq + nv], tau - J.T @ w, atol=1e-9)


def test_rotor_force_is_the_motor_inertia_term(robot):
    q, v, a = next(_random_states(robot.model, 1, seed=5))
    arm = RigidActuation(robot, RotorInertia.ARMATURE)
    idx = np.asarray(robot.actuated_v_indices)
    expected = np.zeros(robot.model.nv)
    expected[idx] = arm.motor_inertia * a[idx]
    np.testing.assert_allclose(arm.rotor_force(q, v, a), expected, atol=1e-12)
    link = RigidActuation(robot, RotorInertia.LINK)
    # a rotor turning with its link feels the link's absolute angular acceleration: with only
    # the base pitching, every driven link turns and the pitch row carries all rotors
    a_pitch = np.zeros(robot.model.nv)
    a_pitch[2] = 1.0
    f = link.rotor_force(robot.q_reference(), np.zeros(robot.model.nv), a_pitch)
    assert f[2] == pytest.approx(float(np.sum(link.motor_inertia)), rel=1e-9)
    assert np.allclose(arm.rotor_force(robot.q_reference(), 0 * a_pitch, a_pitch), 0.0)


def test_bad_rotor_model_is_named(robot):
    with pytest.raises(BackendError, match="armature"):
        RigidActuation(robot, "gearbox")
    with pytest.raises(ProblemDefinitionError, match="link"):
        GaitOptions(rotor_inertia="gearbox")


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("velocity_limit", 0.0, "> 0"),
        ("velocity_limit", -3.0, "> 0"),
        ("min_phase_fraction", 0.0, "(0, 0.5)"),
        ("min_phase_fraction", 0.5, "(0, 0.5)"),
        ("resolution", 0.0, "resolution must lie in (0, 1)"),
        ("resolution", 1.5, "resolution must lie in (0, 1)"),
    ],
)
def test_bad_limits_are_named(field, value, words):
    with pytest.raises(ProblemDefinitionError, match=re.escape(words)):
        GaitOptions(**{field: value})


def test_the_spring_resolution_option_reaches_the_stiffness_cap(robot, capsys):
    """--spring-resolution: parsed (a number or none), refused out of (0, 1), and a looser
    error raises the stiffness cap of the problem."""
    import argparse

    from biped_opt.commands._options import add_model_arguments, model_options_from_args
    from biped_opt.gaits.builder import build_gait

    parser = argparse.ArgumentParser()
    add_model_arguments(parser)
    assert model_options_from_args(parser.parse_args([]))["resolution"] == 1e-3
    assert (
        model_options_from_args(parser.parse_args(["--spring-resolution", "none"]))["resolution"]
        is None
    )
    for bad in ("0", "1", "x"):
        with pytest.raises(SystemExit):
            parser.parse_args(["--spring-resolution", bad])
    assert "relative error in (0, 1) or 'none'" in capsys.readouterr().err

    def cap(resolution):
        gp = build_gait(robot, "run", "soft", 0.4, 0.01, GaitOptions(resolution=resolution))
        (k,) = [p for p in gp.problem.parameters if p.name == "stiffness"]
        return np.asarray(k.arrays()[1], dtype=float)

    tight, loose, none = cap(1e-3), cap(1e-2), cap(None)
    assert np.all(loose > 2.0 * tight) and np.all(none >= loose)
    assert np.allclose(none, GaitOptions().stiffness_bounds[1])
