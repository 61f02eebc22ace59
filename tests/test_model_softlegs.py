"""SoftLegs description and model: Table I, kinematics against yourdfpy, four-bar, symmetry."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from biped_opt import load_robot
from biped_opt.model import close_loops, frame_planar_pose, loop_jacobian, loop_residual

SIDES = ("left", "right")


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _joint_mass(robot, joint: str) -> float:
    return float(robot.model.inertias[robot.model.getJointId(joint)].mass)


def _random_q(robot, rng, n_closed: bool = False) -> np.ndarray:
    """Random configuration: base in a box, joints uniform within their limits."""
    m = robot.model
    q = np.zeros(m.nq)
    q[:3] = rng.uniform([-1.0, 0.0, -1.0], [1.0, 1.0, 1.0])
    lo, hi = m.lowerPositionLimit[3:], m.upperPositionLimit[3:]
    q[3:] = rng.uniform(lo, hi)
    return close_loops(robot, q) if n_closed else q


def test_structure(robot):
    m = robot.model
    assert m.nq == m.nv == 13
    assert [m.names[j] for j in range(1, 4)] == ["base_x", "base_z", "base_pitch"]
    assert robot.actuated_joints == (
        "left_hip",
        "left_knee",
        "left_ankle",
        "right_hip",
        "right_knee",
        "right_ankle",
    )
    assert robot.actuated_v_indices.tolist() == [
        m.joints[m.getJointId(j)].idx_v for j in robot.actuated_joints
    ]
    assert set(robot.passive_joints) == {
        f"{s}_{j}" for s in SIDES for j in ("ankle_coupler", "foot_hinge")
    }
    assert [f.kind for f in robot.feet] == ["flat", "flat"]
    assert [(f.frame, f.heel, f.toe) for f in robot.feet] == [
        (f"{s}_sole", f"{s}_heel", f"{s}_toe") for s in SIDES
    ]
    assert [loop.name for loop in robot.loops] == ["left_ankle_loop", "right_ankle_loop"]
    for loop in robot.loops:
        assert m.existFrame(loop.frame_a) and m.existFrame(loop.frame_b)
        assert m.frames[m.getFrameId(loop.frame_a)].type == pin.FrameType.OP_FRAME


def test_table_one_masses(robot):
    """Table I [kg]: tibia 1.00, femur 0.70, pelvis 1.70, foot 0.55, trunk 1.00; 7.2, 2.25 a leg."""
    lm = robot.link_masses
    assert lm["pelvis"] == pytest.approx(1.70)
    assert lm["trunk"] == pytest.approx(1.00)
    for s in SIDES:
        assert lm[f"{s}_femur"] == pytest.approx(0.70)
        # the crank belongs to the tibia budget, the coupler to the foot budget
        assert lm[f"{s}_tibia"] + lm[f"{s}_ankle_crank"] == pytest.approx(1.00)
        assert lm[f"{s}_foot"] + lm[f"{s}_ankle_coupler"] == pytest.approx(0.55)
        assert lm[f"{s}_ankle_crank"] > 0 and lm[f"{s}_ankle_coupler"] > 0
        # the same split read from the Pinocchio bodies (one body per moving joint)
        assert _joint_mass(robot, f"{s}_hip") == pytest.approx(0.70)
        assert _joint_mass(robot, f"{s}_knee") + _joint_mass(robot, f"{s}_ankle") == (
            pytest.approx(1.00)
        )
        leg = sum(
            _joint_mass(robot, f"{s}_{j}")
            for j in ("hip", "knee", "ankle", "ankle_coupler", "foot_hinge")
        )
        assert leg == pytest.approx(2.25)
    assert robot.mass == pytest.approx(7.2)
    assert pin.computeTotalMass(robot.model) == pytest.approx(7.2)
    # pelvis + trunk are one rigid body on the base: mass 2.70, CoM from the two halves
    base = robot.model.inertias[robot.model.getJointId("base_pitch")]
    assert base.mass == pytest.approx(2.70)
    assert base.lever[2] == pytest.approx((1.70 * 0.055 + 1.00 * (0.11 + 0.075)) / 2.70)


def test_table_one_lengths(robot):
    """Table I: tibia 0.18 m, femur 0.12 m, pelvis 0.11 m, trunk 0.15 m."""
    m = robot.model
    for s in SIDES:
        knee = m.jointPlacements[m.getJointId(f"{s}_knee")].translation
        hinge = m.jointPlacements[m.getJointId(f"{s}_foot_hinge")].translation
        assert np.allclose(knee, [0, 0, -0.12])
        assert np.allclose(hinge, [0, 0, -0.18])
    trunk = m.frames[m.getFrameId("trunk")].placement.translation
    pelvis = m.frames[m.getFrameId("pelvis")].placement.translation
    assert trunk[2] - pelvis[2] == pytest.approx(0.11)
    boxes = {o.name: o.geometry for o in robot.visual_model.geometryObjects}
    assert 2 * boxes["trunk_0"].halfSide[2] == pytest.approx(0.15)
    assert 2 * boxes["pelvis_0"].halfSide[2] == pytest.approx(0.11)
    # straight leg: femur + tibia + ankle height
    assert robot.leg_length == pytest.approx(0.12 + 0.18 + 0.04)


def test_actuator_data_from_urdf(robot):
    m = robot.model
    for a in robot.actuators:
        assert a.torque_limit == pytest.approx(6.0)
        assert a.motor_inertia == pytest.approx(2.33e-2)
        assert a.motor_damping == pytest.approx(0.08)
        j = m.joints[m.getJointId(a.joint)]
        assert m.effortLimit[j.idx_v] == pytest.approx(6.0)
        assert m.velocityLimit[j.idx_v] > 0
        assert m.lowerPositionLimit[j.idx_q] < m.upperPositionLimit[j.idx_q]
    assert [a.joint for a in robot.actuators] == list(robot.actuated_joints)
    assert np.all(np.isinf(m.lowerPositionLimit[:3])) and np.all(m.effortLimit[:3] == 0)


def test_kinematics_agree_with_yourdfpy(robot):
    """Feet frames relative to the root link (yourdfpy knows no planar base) at 25 random q."""
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), load_meshes=False)
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(1)
    frames = [f for s in SIDES for f in (f"{s}_sole", f"{s}_heel", f"{s}_toe", f"{s}_foot")]
    for _ in range(25):
        q = _random_q(robot, rng)
        urdf.update_cfg({name: q[robot.joint_v_index(name)] for name in urdf.actuated_joint_names})
        pin.framesForwardKinematics(m, d, q)
        root = d.oMf[m.getFrameId("pelvis")]
        for f in frames:
            pin_T = (root.inverse() * d.oMf[m.getFrameId(f)]).homogeneous
            ydf_T = urdf.get_transform(f, "pelvis")
            np.testing.assert_allclose(pin_T, ydf_T, atol=1e-10, err_msg=f)


def test_reference_configuration(robot):
    q = robot.q_reference()
    d = robot.model.createData()
    assert np.max(np.abs(loop_residual(robot, q))) < 1e-10
    assert q[0] == 0.0 and q[2] == 0.0
    for foot in robot.feet:
        for f in (foot.frame, foot.heel, foot.toe):
            x, z, pitch = frame_planar_pose(robot.model, d, q, f)
            assert abs(z) < 1e-10 and abs(pitch) < 1e-10
    knee = q[robot.joint_v_index("left_knee")]
    assert 0.1 < knee < 0.6  # slightly bent
    assert np.all(q[3:] >= robot.model.lowerPositionLimit[3:])
    assert np.all(q[3:] <= robot.model.upperPositionLimit[3:])


def test_four_bar_is_a_parallelogram(robot):
    """Closing the loop at random crank angles gives foot angle = crank angle (parallelogram).

    Started from the reference posture's passive angles, the closure stays on that branch.
    """
    rng = np.random.default_rng(2)
    passive = [robot.joint_v_index(j) for j in robot.passive_joints]
    for _ in range(20):
        q = _random_q(robot, rng)
        q[passive] = robot.q_reference()[passive]
        q = close_loops(robot, q)
        for s in SIDES:
            crank = q[robot.joint_v_index(f"{s}_ankle")]
            assert q[robot.joint_v_index(f"{s}_foot_hinge")] == pytest.approx(crank, abs=1e-9)
            assert q[robot.joint_v_index(f"{s}_ankle_coupler")] == pytest.approx(-crank, abs=1e-9)


def test_loop_jacobian_matches_finite_differences(robot):
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(20):
        q = _random_q(robot, rng)
        J = loop_jacobian(robot, q)
        fd = np.zeros_like(J)
        for i in range(robot.model.nv):
            dq = np.zeros(robot.model.nv)
            dq[i] = eps
            fd[:, i] = (loop_residual(robot, q + dq) - loop_residual(robot, q - dq)) / (2 * eps)
        np.testing.assert_allclose(J, fd, atol=1e-8)


def test_linkage_far_from_singular(robot):
    """Over the whole crank range the closure Jacobian in the passive joints is well conditioned."""
    passive = [robot.joint_v_index(j) for j in robot.passive_joints]
    lo = robot.model.lowerPositionLimit[robot.joint_v_index("left_ankle")]
    hi = robot.model.upperPositionLimit[robot.joint_v_index("left_ankle")]
    for crank in np.linspace(lo, hi, 9):
        q = robot.q_reference()
        q[robot.joint_v_index("left_ankle")] = crank
        q[robot.joint_v_index("right_ankle")] = crank
        q = close_loops(robot, q)
        s = np.linalg.svd(loop_jacobian(robot, q)[:, passive], compute_uv=False)
        # singular at collinear crank/coupler; crank length 0.03 m -> sigma_min ~ 0.03 cos(crank)
        assert s.min() > 0.5 * 0.03 * np.cos(crank) and s.min() > 0.01


def test_symmetry_permutations(robot):
    sym = robot.symmetry
    assert ("left_hip", "right_hip") in sym.joint_pairs
    assert len(sym.joint_pairs) == 5 and not sym.central_joints
    for P, n in (
        (sym.permutation_q(), robot.model.nq),
        (sym.permutation_v(), robot.model.nv),
        (sym.permutation_actuated(), robot.na),
    ):
        assert P.shape == (n, n)
        assert set(np.unique(P)) <= {0.0, 1.0}
        assert np.all(P.sum(axis=0) == 1) and np.all(P.sum(axis=1) == 1)
        np.testing.assert_array_equal(P @ P, np.eye(n))
        assert not np.array_equal(P, np.eye(n))
    Pq = sym.permutation_q()
    np.testing.assert_array_equal(Pq[:3, :3], np.eye(3))
    for a, b in sym.joint_pairs:
        assert Pq[robot.joint_v_index(b), robot.joint_v_index(a)] == 1.0
    Pa = sym.permutation_actuated()
    assert Pa[robot.actuated_joints.index("right_knee"), robot.actuated_joints.index("left_knee")]
    np.testing.assert_allclose(Pq @ robot.q_reference(), robot.q_reference())


def test_symmetry_is_a_symmetry_of_the_dynamics(robot):
    """M(Pi q) = Pi M(q) Pi^T and g(Pi q) = Pi g(q): the legs are mirror images."""
    P = robot.symmetry.permutation_q()
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = _random_q(robot, rng)
        M = pin.crba(m, d, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(m, d, q).copy()
        M2 = pin.crba(m, d, P @ q).copy()
        M2 = np.triu(M2) + np.triu(M2, 1).T
        g2 = pin.computeGeneralizedGravity(m, d, P @ q).copy()
        np.testing.assert_allclose(M2, P @ M @ P.T, atol=1e-12)
        np.testing.assert_allclose(g2, P @ g, atol=1e-12)


def test_visual_model(robot):
    vm = robot.visual_model
    assert isinstance(vm, pin.GeometryModel)
    assert vm.ngeoms >= 10
    colours = {tuple(np.round(o.meshColor, 3)) for o in vm.geometryObjects}
    assert len(colours) >= 5
