"""Builtin SX backend against numeric Pinocchio (rnea, crba, aba, frames, Jacobians, drift, com)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_dynamics_support import (
    all_joints_chain,
    example_model,
    four_bar_biped,
    random_state,
    softlegs,
)

from biped_opt.dynamics import Multibody, resolve_backend
from biped_opt.errors import BackendError, UnknownNameError

N_STATES = 50
TOL = 1e-10


def _models():
    return {
        "ur5": lambda: example_model("ur5"),
        "solo12_freeflyer": lambda: example_model("solo12"),
        "simple_humanoid_freeflyer": lambda: example_model("simple_humanoid"),
        "double_pendulum_continuous": lambda: example_model("double_pendulum_continuous"),
        "chain_planar_root": lambda: all_joints_chain("planar"),
        "chain_freeflyer_root": lambda: all_joints_chain("freeflyer"),
        "chain_fixed_root": lambda: all_joints_chain("fixed"),
        "four_bar_biped": lambda: four_bar_biped().model,
        "softlegs": lambda: softlegs().model,
    }


MODELS = _models()


def _close(a, b, tol=TOL):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    scale = max(1.0, float(np.abs(b).max()))
    return float(np.abs(a - b).max()) <= tol * scale


def _frames(model, limit=8):
    all_names = [f.name for f in model.frames]
    names = [
        n
        for f, n in zip(model.frames, all_names, strict=True)
        if f.parentJoint > 0 and all_names.count(n) == 1
    ]
    idx = np.linspace(0, len(names) - 1, min(limit, len(names))).round().astype(int)
    return sorted({names[i] for i in idx})


@pytest.mark.parametrize("name", list(MODELS))
def test_builtin_matches_numeric_pinocchio(name):
    model = MODELS[name]()
    rng = np.random.default_rng(1234)
    # a non-zero armature, since both pinocchio and the builtin backend include it
    model.armature = rng.uniform(0.0, 0.05, model.nv)
    data = model.createData()
    mb = Multibody(model, backend="builtin")
    frames = _frames(model)
    fns = {
        f: (mb.frame_position(f), mb.frame_rotation(f), mb.frame_jacobian(f), mb.frame_drift(f))
        for f in frames
    }
    for _ in range(N_STATES):
        q, v, a = random_state(model, rng)
        tau = rng.normal(size=model.nv)
        assert _close(mb.rnea(q, v, a), pin.rnea(model, data, q, v, a).reshape(-1, 1))
        assert _close(mb.nle(q, v), pin.nonLinearEffects(model, data, q, v).reshape(-1, 1))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert _close(mb.crba(q), M)
        assert _close(mb.aba(q, v, tau), pin.aba(model, data, q, v, tau).reshape(-1, 1))
        assert _close(mb.com(q), pin.centerOfMass(model, data, q).reshape(-1, 1))
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        for f, (fp, fr, fj, fd) in fns.items():
            fid = model.getFrameId(f)
            assert _close(fp(q), data.oMf[fid].translation.reshape(-1, 1))
            assert _close(fr(q), data.oMf[fid].rotation)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            assert _close(fj(q), J)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            assert _close(fd(q, v), acc.vector.reshape(-1, 1))


@pytest.mark.parametrize("name", ["solo12_freeflyer", "chain_planar_root", "softlegs"])
def test_drift_is_time_derivative_of_jacobian(name):
    """Jdot v == d/dt [J(q(t)) v] along q(t) = q (+) t v (a = 0), central differences."""
    model = MODELS[name]()
    rng = np.random.default_rng(7)
    mb = Multibody(model, backend="builtin")
    eps = 1e-6
    for f in _frames(model, limit=4):
        J, drift = mb.frame_jacobian(f), mb.frame_drift(f)
        for _ in range(N_STATES):
            q, v, _a = random_state(model, rng)
            qp = pin.integrate(model, q, eps * v)
            qm = pin.integrate(model, q, -eps * v)
            fd = (np.array(J(qp)) @ v - np.array(J(qm)) @ v) / (2 * eps)
            ref = np.array(drift(q, v)).ravel()
            assert np.abs(fd - ref).max() <= 1e-6 * max(1.0, np.abs(ref).max())


def test_functions_are_named_and_cached():
    mb = Multibody(four_bar_biped().model, backend="builtin")
    assert mb.rnea is mb.rnea
    assert mb.frame_jacobian("left_sole") is mb.frame_jacobian("left_sole")
    assert mb.rnea.name() == "rnea"
    assert mb.crba.name() == "mass_matrix"
    assert mb.aba.name() == "forward_dynamics"
    assert mb.frame_drift("left_sole").name() == "left_sole_drift"
    assert mb.aba.name_in() == ["q", "v", "tau"]


def test_unsupported_joint_raises_backend_error_naming_it():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(BackendError, match="JointModelSpherical"):
        Multibody(model, backend="builtin")


def test_unknown_frame_and_backend():
    mb = Multibody(four_bar_biped().model, backend="builtin")
    with pytest.raises(UnknownNameError, match="left_sole"):
        mb.frame_jacobian("no_such_frame")
    with pytest.raises(BackendError, match="valid"):
        Multibody(mb.model, backend="cppad")


def test_environment_variable_forces_backend(monkeypatch):
    monkeypatch.setenv("BIPED_OPT_BACKEND", "builtin")
    assert resolve_backend("auto") == "builtin"
    assert Multibody(four_bar_biped().model).backend == "builtin"
    monkeypatch.setenv("BIPED_OPT_BACKEND", "nonsense")
    with pytest.raises(BackendError, match="BIPED_OPT_BACKEND"):
        resolve_backend("auto")
    # an explicit choice is not overridden
    monkeypatch.setenv("BIPED_OPT_BACKEND", "pinocchio")
    assert resolve_backend("builtin") == "builtin"
