"""Both backends (builtin SX port and pinocchio.casadi) agree on every function.

In CI, BIPED_OPT_REQUIRE_PINOCCHIO_CASADI=1 is set and the add-on installed: there these tests must
run, and they fail (not skip) if pinocchio.casadi is missing.  Elsewhere they are skipped only
when pinocchio.casadi is not importable, with the import error as the reason.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from test_dynamics_support import (
    all_joints_chain,
    close_loops,
    example_model,
    four_bar_biped,
    random_state,
    softlegs,
)

from biped_opt.dynamics import (
    ConstrainedDynamics,
    ContactSet,
    ImpactMap,
    Multibody,
    RigidActuation,
    RotorInertia,
    SeriesElasticActuation,
    leg_jacobian,
    pinocchio_casadi_available,
)

N_STATES = 50
REQUIRED = os.environ.get("BIPED_OPT_REQUIRE_PINOCCHIO_CASADI", "") == "1"

ARMATURE = RotorInertia.ARMATURE  # the rigid model these checks were written for


@pytest.fixture(autouse=True)
def _need_pinocchio_casadi():
    ok, reason = pinocchio_casadi_available()
    if ok:
        return
    if REQUIRED:
        pytest.fail(
            f"BIPED_OPT_REQUIRE_PINOCCHIO_CASADI=1 but pinocchio.casadi is missing: {reason}"
        )
    pytest.skip(f"pinocchio.casadi is not importable, backend comparison skipped: {reason}")


MODELS = {
    "ur5": lambda: example_model("ur5"),
    "solo12_freeflyer": lambda: example_model("solo12"),
    "simple_humanoid_freeflyer": lambda: example_model("simple_humanoid"),
    "chain_planar_root": lambda: all_joints_chain("planar"),
    "chain_freeflyer_root": lambda: all_joints_chain("freeflyer"),
    "softlegs": lambda: softlegs().model,
}


def _close(a, b, tol=1e-10):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max()) <= tol * max(1.0, float(np.abs(b).max()))


def _frames(model, limit=6):
    names = [f.name for f in model.frames]
    unique = [n for f, n in zip(model.frames, names, strict=True) if names.count(n) == 1]
    unique = [n for n in unique if model.frames[model.getFrameId(n)].parentJoint > 0]
    idx = np.linspace(0, len(unique) - 1, min(limit, len(unique))).round().astype(int)
    return sorted({unique[i] for i in idx})


@pytest.mark.parametrize("name", list(MODELS))
def test_multibody_functions_agree(name):
    model = MODELS[name]()
    rng = np.random.default_rng(31)
    model.armature = rng.uniform(0.0, 0.05, model.nv)
    a_mb = Multibody(model, backend="builtin")
    b_mb = Multibody(model, backend="pinocchio")
    assert b_mb.backend == "pinocchio"
    pairs = [(getattr(a_mb, n), getattr(b_mb, n)) for n in ("rnea", "nle", "crba", "aba", "com")]
    for f in _frames(model):
        for meth in ("frame_position", "frame_rotation", "frame_jacobian", "frame_drift"):
            pairs.append((getattr(a_mb, meth)(f), getattr(b_mb, meth)(f)))
    for fa, fb in pairs:
        assert fa.name() == fb.name()
        assert fa.name_in() == fb.name_in()
    for _ in range(N_STATES):
        q, v, a = random_state(model, rng)
        args = {"q": q, "v": v, "a": a, "tau": rng.normal(size=model.nv)}
        for fa, fb in pairs:
            ins = [args[n] for n in fa.name_in()]
            assert _close(fa(*ins), fb(*ins)), fa.name()


@pytest.mark.parametrize("robot_name", ["four_bar_biped", "softlegs"])
@pytest.mark.parametrize("kind", ["rigid", "sea"])
def test_dynamics_contacts_and_impacts_agree(robot_name, kind):
    robot = four_bar_biped() if robot_name == "four_bar_biped" else softlegs()
    rng = np.random.default_rng(37)
    built = {}
    for backend in ("builtin", "pinocchio"):
        mb = Multibody(robot.model, backend=backend)
        act = RigidActuation(robot, ARMATURE) if kind == "rigid" else SeriesElasticActuation(robot)
        stance = ContactSet(robot, mb, feet=robot.feet[:1])
        double = ContactSet(robot, mb, feet=robot.feet)
        dyn = ConstrainedDynamics(mb, act, stance)
        imp = ImpactMap(mb, act, double)
        built[backend] = dict(
            act=act,
            loops=ContactSet(robot, mb, feet=()),
            fns=[
                stance.c,
                stance.J,
                stance.gamma,
                double.invariants,
                dyn.implicit,
                dyn.explicit,
                imp.implicit,
                imp.explicit,
                leg_jacobian(robot, mb, robot.feet[1]),
            ],
        )
    act = built["builtin"]["act"]
    for _ in range(N_STATES):
        q = robot.q_reference() + rng.uniform(-0.4, 0.4, robot.model.nq)
        q, v = close_loops(robot, built["builtin"]["loops"], q, rng.normal(size=robot.model.nv))
        if act.is_elastic:
            x = np.concatenate([q, q[act.actuated_q_indices] + 0.05, v, v[act.actuated_v_indices]])
        else:
            x = np.concatenate([q, v])
        args = {
            "q": q,
            "v": v,
            "x": x,
            "x_minus": x,
            "x_plus": x + 0.1 * rng.normal(size=act.nx),
            "xdot": rng.normal(size=act.nx),
            "w": rng.normal(size=7),
            "Lambda": rng.normal(size=10),
            "u": rng.normal(size=act.nu),
            "p": rng.uniform(5.0, 100.0, act.np),
        }
        for fa, fb in zip(built["builtin"]["fns"], built["pinocchio"]["fns"], strict=True):
            assert fa.name() == fb.name()
            ins = [args[n] for n in fa.name_in()]
            outs_a, outs_b = fa(*ins), fb(*ins)
            if not isinstance(outs_a, (list, tuple)):
                outs_a, outs_b = [outs_a], [outs_b]
            for oa, ob in zip(outs_a, outs_b, strict=True):
                assert _close(oa, ob, 1e-9), fa.name()
