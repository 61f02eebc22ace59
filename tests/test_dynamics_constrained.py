"""Actuation models, contact constraints, constrained dynamics, impacts and leg stiffness."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import null_space
from test_dynamics_support import close_loops, four_bar_biped, softlegs, softlegs_long_lever

from biped_opt.dynamics import (
    ConstrainedDynamics,
    ContactSet,
    ImpactMap,
    Multibody,
    RigidActuation,
    RotorInertia,
    SeriesElasticActuation,
    cartesian_stiffness,
    leg_actuated_joints,
    leg_jacobian,
    vertical_stiffness,
)
from biped_opt.errors import BackendError, UnknownNameError

N_STATES = 50

ROBOTS = {
    "four_bar_biped": four_bar_biped,
    "softlegs": softlegs,
    "softlegs_long_lever": softlegs_long_lever,
}

ARMATURE = RotorInertia.ARMATURE  # the rigid model these checks were written for


@pytest.fixture(scope="module", params=list(ROBOTS))
def setup(request):
    robot = ROBOTS[request.param]()
    mb = Multibody(robot.model, backend="builtin")
    loops_only = ContactSet(robot, mb, feet=())
    return robot, mb, loops_only


def _random_closed(robot, loops_only, rng, spread=0.5):
    q = robot.q_reference() + rng.uniform(-spread, spread, robot.model.nq)
    return close_loops(robot, loops_only, q, rng.normal(size=robot.model.nv))


def _sea_state(act, q, v, rng):
    chi = q[act.actuated_q_indices]
    theta = chi + 0.05 * rng.normal(size=act.na)
    dtheta = v[act.actuated_v_indices] + rng.normal(size=act.na)
    return np.concatenate([q, theta, v, dtheta])


# ---- actuation ----------------------------------------------------------------------------------


def test_actuation_sizes_and_tied_stiffness(setup):
    robot, mb, _ = setup
    rig = RigidActuation(robot, ARMATURE)
    sea = SeriesElasticActuation(robot, tie_symmetric=True)
    free = SeriesElasticActuation(robot, tie_symmetric=False)
    na, nq, nv = len(robot.actuated_joints), robot.model.nq, robot.model.nv
    assert (rig.nx, rig.nu, rig.np) == (nq + nv, na, 0)
    assert (sea.nx, sea.nu, sea.np) == (nq + nv + 2 * na, na, na // 2)
    assert free.np == na
    p = np.arange(1.0, sea.np + 1)
    k = np.array(sea.stiffness(ca.DM(p))).ravel()
    for a, b in robot.symmetry.joint_pairs:
        if a in robot.actuated_joints:
            ia, ib = robot.actuated_joints.index(a), robot.actuated_joints.index(b)
            assert k[ia] == k[ib]
    assert sorted(set(k)) == list(p)
    with pytest.raises(BackendError, match="entries"):
        sea.stiffness(ca.DM(np.ones(sea.np + 1)))


# ---- contacts -----------------------------------------------------------------------------------


def test_contact_jacobian_and_gamma(setup):
    """J = dc/dq (symbolic differentiation of c) and gamma = -d/dt(J) v (finite differences)."""
    robot, mb, loops_only = setup
    rng = np.random.default_rng(3)
    cs = ContactSet(robot, mb, feet=robot.feet)
    assert cs.m == 3 * len(robot.feet) + 2 * len(robot.loops)
    q_s = ca.SX.sym("q", robot.model.nq)
    dcdq = ca.Function("dcdq", [q_s], [ca.jacobian(cs.c(q_s), q_s)])
    eps = 1e-6
    for _ in range(N_STATES):
        q, v = _random_closed(robot, loops_only, rng)
        J = np.array(cs.J(q))
        assert np.abs(J - np.array(dcdq(q))).max() < 1e-10
        fd = (np.array(cs.J(q + eps * v)) @ v - np.array(cs.J(q - eps * v)) @ v) / (2 * eps)
        gamma = np.array(cs.gamma(q, v)).ravel()
        assert np.abs(gamma + fd).max() < 1e-6 * max(1.0, np.abs(fd).max())
        inv = np.array(cs.invariants(q, v)).ravel()
        assert np.allclose(inv[: cs.m], np.array(cs.c(q)).ravel())
        assert np.allclose(inv[cs.m :], J @ v)
        # loops closed by construction; the loop rows of c and of J v vanish
        loop_rows = np.r_[cs.slices[robot.loops[0].name], cs.slices[robot.loops[1].name]]
        assert np.abs(inv[loop_rows]).max() < 1e-10
        assert np.abs(inv[cs.m + loop_rows]).max() < 1e-10
        # pitch row equals the frame's rotation angle about y
        R = np.array(mb.frame_rotation(robot.feet[0].frame)(q))
        assert np.isclose(inv[2], np.arctan2(R[0, 2], R[0, 0]))


def test_point_feet_have_two_rows():
    """Point feet: rows (x, z) of the frame, force multipliers (f_x, f_z)."""
    from types import SimpleNamespace

    robot = four_bar_biped()
    robot.feet = tuple(SimpleNamespace(name=f.name, kind="point", frame=f.toe) for f in robot.feet)
    mb = Multibody(robot.model, backend="builtin")
    cs = ContactSet(robot, mb, feet=robot.feet)
    assert cs.m == 2 * 2 + 2 * 2
    assert cs.row_labels[:2] == ["left.f_x", "left.f_z"]
    rng = np.random.default_rng(41)
    for _ in range(N_STATES):
        q = robot.q_reference() + rng.uniform(-0.5, 0.5, robot.model.nq)
        J = np.array(cs.J(q))
        Jt = np.array(mb.frame_jacobian(robot.feet[1].frame)(q))
        assert np.allclose(J[cs.slices["right"]], Jt[[0, 2]])
        p = np.array(mb.frame_position(robot.feet[1].frame)(q)).ravel()
        assert np.allclose(np.array(cs.c(q)).ravel()[cs.slices["right"]], p[[0, 2]])


def test_contact_set_errors(setup):
    robot, mb, _ = setup
    with pytest.raises(UnknownNameError, match="left"):
        ContactSet(robot, mb, feet=("middle",))
    with pytest.raises(BackendError, match="twice"):
        ContactSet(robot, mb, feet=("left", "left"))
    cs = ContactSet(robot, mb, feet=("right",))
    assert cs.foot_names == ("right",)
    assert cs.slices["right"] == slice(0, 3)


# ---- constrained dynamics -----------------------------------------------------------------------


def _numeric_kkt(robot, act, feet, q, v, u, k=None, x=None):
    """Reference solution from numeric Pinocchio (pin.crba/rnea/frame Jacobians/accelerations)."""
    model = robot.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v)
    rows_J, rows_d = [], []
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)

    def jac_drift(name):
        fid = [i for i, f in enumerate(model.frames) if f.name == name][0]
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        d = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        return J, d

    for f in feet:
        J, d = jac_drift(f.frame)
        rows_J.append(J[[0, 2, 4]])
        rows_d.append(d[[0, 2, 4]])
    for lp in robot.loops:
        Ja, da = jac_drift(lp.frame_a)
        Jb, db = jac_drift(lp.frame_b)
        rows_J.append((Jb - Ja)[[0, 2]])
        rows_d.append((db - da)[[0, 2]])
    J = np.vstack(rows_J)
    drift = np.concatenate(rows_d)
    S = act.S
    if act.is_elastic:
        delta = x[act.nq : act.nq + act.na] - q[act.actuated_q_indices]
        tau = S.T @ (k * delta)
    else:
        M = M + np.diag(act.link_armature())
        tau = S.T @ (u - act.motor_damping * v[act.actuated_v_indices])
    m = J.shape[0]
    K = np.block([[M, -J.T], [J, np.zeros((m, m))]])
    sol = np.linalg.solve(K, np.concatenate([tau - h, -drift]))
    return sol[: model.nv], sol[model.nv :]


@pytest.mark.parametrize("kind", ["rigid", "sea"])
def test_implicit_and_explicit_agree_and_match_numeric_pinocchio(setup, kind):
    robot, mb, loops_only = setup
    rng = np.random.default_rng(5)
    act = RigidActuation(robot, ARMATURE) if kind == "rigid" else SeriesElasticActuation(robot)
    feet = robot.feet[:1]
    dyn = ConstrainedDynamics(mb, act, ContactSet(robot, mb, feet=feet))
    F, f = dyn.implicit, dyn.explicit
    assert F.size1_out(0) == act.nx + dyn.m
    assert F.name() == "F" and f.name() == "f"
    for _ in range(N_STATES):
        q, v = _random_closed(robot, loops_only, rng)
        x = _sea_state(act, q, v, rng) if act.is_elastic else np.concatenate([q, v])
        u = rng.normal(size=act.nu)
        p = rng.uniform(5.0, 200.0, act.np)
        xdot, w = f(x, u, p)
        r = np.array(F(x, xdot, w, u, p)).ravel()
        assert np.abs(r).max() < 1e-9
        k = np.array(act.stiffness(ca.DM(p))).ravel() if act.is_elastic else None
        a_ref, w_ref = _numeric_kkt(robot, act, feet, q, v, u, k, x)
        s = act.split(ca.DM(np.array(xdot).ravel()))
        assert np.allclose(np.array(s.v).ravel(), a_ref, atol=1e-8, rtol=1e-8)
        assert np.allclose(np.array(w).ravel(), w_ref, atol=1e-7, rtol=1e-8)
        if act.is_elastic:
            delta = x[act.nq : act.nq + act.na] - q[act.actuated_q_indices]
            dth = x[act.nq + act.na + act.nv :]
            tdd = (u - act.motor_damping * dth - k * delta) / act.motor_inertia
            assert np.allclose(np.array(s.dtheta).ravel(), tdd)
        # a perturbed xdot violates the residual (the test can fail)
        bad = np.array(xdot).ravel() + 1e-3 * rng.normal(size=act.nx)
        assert np.abs(np.array(F(x, bad, w, u, p))).max() > 1e-6


def _rk4(f, x, u, p, h, n):
    for _ in range(n):
        k1 = np.array(f(x, u, p)[0]).ravel()
        k2 = np.array(f(x + 0.5 * h * k1, u, p)[0]).ravel()
        k3 = np.array(f(x + 0.5 * h * k2, u, p)[0]).ravel()
        k4 = np.array(f(x + h * k3, u, p)[0]).ravel()
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_sea_tends_to_rigid_as_stiffness_grows():
    """State-consistent limit: theta - chi = tau/k, dtheta = chi_dot. At t = 0 both models give
    the same link accelerations for every k; over a short horizon the link trajectories
    converge at O(1/k)."""
    robot = four_bar_biped()
    mb = Multibody(robot.model, backend="builtin")
    loops_only = ContactSet(robot, mb, feet=())
    rng = np.random.default_rng(9)
    rig = RigidActuation(robot, ARMATURE)
    sea = SeriesElasticActuation(robot, tie_symmetric=False)
    f_r = ConstrainedDynamics(mb, rig, loops_only).explicit
    f_s = ConstrainedDynamics(mb, sea, loops_only).explicit
    q, v = _random_closed(robot, loops_only, rng, spread=0.3)
    u = rng.normal(size=rig.nu)
    x_r = np.concatenate([q, v])
    a_r = np.array(f_r(x_r, u, [])[0]).ravel()[rig.nq :]
    va = v[rig.actuated_v_indices]
    tau = u - rig.motor_inertia * a_r[rig.actuated_v_indices] - rig.motor_damping * va
    T = 0.05
    errors = []
    for k in (1e3, 1e4, 1e5):
        kk = np.full(sea.na, k)
        x_s = np.concatenate([q, q[sea.actuated_q_indices] + tau / k, v, va])
        xd = np.array(f_s(x_s, u, kk)[0]).ravel()
        s = sea.split(ca.DM(xd))
        assert np.allclose(np.array(s.v).ravel(), a_r, atol=1e-9)
        assert np.allclose(np.array(s.dtheta).ravel(), a_r[sea.actuated_v_indices], atol=1e-6)
        omega = np.sqrt(k / sea.motor_inertia.min())
        n = int(np.ceil(T * omega / 0.1))
        xs = _rk4(f_s, x_s, u, kk, T / n, n)
        xr = _rk4(f_r, x_r, u, [], T / n, n)
        errors.append(np.abs(xs[: sea.nq] - xr[: rig.nq]).max())
    assert errors[0] > 1e-6  # the models do differ at finite stiffness
    assert errors[1] < 0.2 * errors[0] and errors[2] < 0.2 * errors[1], errors


@pytest.mark.parametrize("kind", ["rigid", "sea"])
def test_loop_closure_holds_under_the_dynamics(setup, kind):
    """Integrate the explicit dynamics (flight: loops only, and stance on one foot) with a fine
    RK4; the four-bar ankle stays on its loop (position and velocity invariants)."""
    robot, mb, loops_only = setup
    rng = np.random.default_rng(13)
    act = RigidActuation(robot, ARMATURE) if kind == "rigid" else SeriesElasticActuation(robot)
    for feet in ((), robot.feet[:1]):
        cs = ContactSet(robot, mb, feet=feet)
        f = ConstrainedDynamics(mb, act, cs).explicit
        q, v = _random_closed(robot, loops_only, rng, spread=0.3)
        if feet:  # stance: the foot must not move initially
            J = np.array(cs.J(q))
            v = null_space(J) @ (null_space(J).T @ v)
        x0 = _sea_state(act, q, v, rng) if act.is_elastic else np.concatenate([q, v])
        u = 0.5 * rng.normal(size=act.nu)
        p = np.full(act.np, 50.0)
        c0 = np.array(cs.c(q)).ravel()
        x = _rk4(f, x0, u, p, 1e-3, 200)
        s = act.split(ca.DM(x))
        inv = np.array(cs.invariants(s.q, s.v)).ravel()
        assert np.abs(inv[: cs.m] - c0).max() < 1e-6, inv
        assert np.abs(inv[cs.m :]).max() < 1e-5, inv
        # the robot did move
        assert np.abs(np.array(s.q).ravel() - q).max() > 1e-3


# ---- impacts ------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["rigid", "sea"])
def test_impact_map(setup, kind):
    """M (v+ - v-) lies in range(J^T): zero in the null space of J; J v+ = 0; motor states and q
    continuous; implicit residual zero at the explicit solution."""
    robot, mb, loops_only = setup
    rng = np.random.default_rng(17)
    act = RigidActuation(robot, ARMATURE) if kind == "rigid" else SeriesElasticActuation(robot)
    after = ContactSet(robot, mb, feet=robot.feet)  # hitting foot + the one already down
    imp = ImpactMap(mb, act, after)
    assert imp.implicit.size1_out(0) == act.nx + after.m
    model = robot.model
    data = model.createData()
    for _ in range(N_STATES):
        q, v = _random_closed(robot, loops_only, rng)
        x = _sea_state(act, q, v, rng) if act.is_elastic else np.concatenate([q, v])
        p = rng.uniform(5.0, 200.0, act.np)
        xp, lam = imp.explicit(x, p)
        xp = np.array(xp).ravel()
        assert np.abs(np.array(imp.implicit(x, xp, lam, p))).max() < 1e-9
        sm, sp = act.split(ca.DM(x)), act.split(ca.DM(xp))
        vm, vp = np.array(sm.v).ravel(), np.array(sp.v).ravel()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T + np.diag(act.link_armature())
        J = np.array(after.J(q))
        N = null_space(J)
        assert np.abs(N.T @ M @ (vp - vm)).max() < 1e-9 * max(1.0, np.abs(M @ vm).max())
        assert np.abs(J @ vp).max() < 1e-10
        assert np.allclose(np.array(sp.q), np.array(sm.q))
        assert np.allclose(M @ (vp - vm), J.T @ np.array(lam).ravel(), atol=1e-9)
        if act.is_elastic:
            assert np.array_equal(np.array(sp.theta), np.array(sm.theta))
            assert np.array_equal(np.array(sp.dtheta), np.array(sm.dtheta))
        # the impact did change the velocity (v- was not already compatible)
        assert np.abs(vp - vm).max() > 1e-3


def test_rigid_impact_includes_motor_inertia():
    """Changing the motor inertia changes the rigid impact (the motors move with the links)."""
    heavy, light = four_bar_biped(motor_inertia=0.05), four_bar_biped(motor_inertia=0.0)
    outs = []
    for robot in (heavy, light):
        mb = Multibody(robot.model, backend="builtin")
        loops_only = ContactSet(robot, mb, feet=())
        q, v = _random_closed(robot, loops_only, np.random.default_rng(1))
        imp = ImpactMap(
            mb,
            RigidActuation(robot, ARMATURE),
            ContactSet(robot, mb, feet=robot.feet[:1]),
        )
        outs.append(np.array(imp.explicit(np.concatenate([q, v]), [])[0]).ravel())
    assert np.abs(outs[0] - outs[1]).max() > 1e-3


# ---- Cartesian stiffness ------------------------------------------------------------------------


def test_cartesian_stiffness_numeric_and_symbolic():
    rng = np.random.default_rng(23)
    Js, ks = ca.SX.sym("J", 2, 3), ca.SX.sym("k", 3)
    fn = ca.Function("KL", [Js, ks], [cartesian_stiffness(Js, ks)])
    for _ in range(N_STATES):
        J = rng.normal(size=(2, 3))
        k = rng.uniform(1.0, 100.0, 3)
        K = cartesian_stiffness(J, k)
        assert np.allclose(K, np.array(fn(J, k)))
        assert np.allclose(K, K.T)
        # square case: J^T K_L J = diag(k) exactly (analytic)
        J2 = rng.normal(size=(2, 2))
        K2 = cartesian_stiffness(J2, k[:2])
        assert np.allclose(J2.T @ K2 @ J2, np.diag(k[:2]))
        assert np.isclose(vertical_stiffness(J, k), K[1, 1])


def test_leg_jacobian_against_finite_differences(setup):
    """J_L dchi = foot (x, z) displacement when the leg's actuated joints move by dchi with the
    base fixed and the loops re-closed through the passive joints."""
    robot, mb, loops_only = setup
    rng = np.random.default_rng(29)
    foot = robot.feet[0]
    names = leg_actuated_joints(robot, foot)
    assert len(names) == 3 and all(n.startswith("left") for n in names)
    JL = leg_jacobian(robot, mb, foot)
    pos = mb.frame_position(foot.frame)
    model = robot.model
    qi = [int(model.joints[model.getJointId(n)].idx_q) for n in names]
    eps = 1e-6
    for _ in range(N_STATES):
        q, _v = _random_closed(robot, loops_only, rng, spread=0.3)
        d = rng.normal(size=len(names))
        qp, qm = q.copy(), q.copy()
        qp[qi] += eps * d
        qm[qi] -= eps * d
        qp, _ = close_loops(robot, loops_only, qp, np.zeros(model.nv))
        qm, _ = close_loops(robot, loops_only, qm, np.zeros(model.nv))
        fd = (np.array(pos(qp)) - np.array(pos(qm))).ravel()[[0, 2]] / (2 * eps)
        assert np.allclose(np.array(JL(q)) @ d, fd, atol=1e-6)
        K = cartesian_stiffness(np.array(JL(q)), np.full(3, 100.0))
        assert K.shape == (2, 2) and K[1, 1] > 0
