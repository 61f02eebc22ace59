"""Models shared by the dynamics tests (no tests here).

* :func:`example_model` - example-robot-data URDFs via pinocchio, with or without free-flyer.
* :func:`all_joints_chain` - a chain using every joint type the builtin backend supports.
* :func:`four_bar_biped` - a planar biped built with pinocchio's API whose ankles are driven by
  a parallelogram four-bar (crank on the shank, coupler, passive ankle), with Robot-like
  annotations (design.md) so that the actuation/contact classes can be tested before (and
  independently of) the model loader.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

warnings.filterwarnings("ignore", category=RuntimeWarning, message=".*DeprecatedBool.*")

# cmeel wheels: <site-packages>/cmeel.prefix/lib/pythonX.Y/site-packages/pinocchio/__init__.py
ERD = Path(pin.__file__).resolve().parents[4] / "share" / "example-robot-data" / "robots"

EXAMPLES = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", False),
    "solo12": ("solo_description/robots/solo12.urdf", True),
    "simple_humanoid": ("simple_humanoid_description/urdf/simple_humanoid.urdf", True),
    "double_pendulum_continuous": (
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        False,
    ),
}


def example_model(name: str) -> pin.Model:
    rel, free_flyer = EXAMPLES[name]
    path = str(ERD / rel)
    if free_flyer:
        return pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    return pin.buildModelFromUrdf(path)


def _inertia(rng: np.random.Generator, mass: float) -> pin.Inertia:
    c = rng.uniform(-0.1, 0.1, 3)
    A = rng.normal(size=(3, 3))
    I_c = 0.01 * (A @ A.T + 0.1 * np.eye(3))
    return pin.Inertia(mass, c, I_c)


def _random_se3(rng: np.random.Generator) -> pin.SE3:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R = pin.AngleAxis(rng.uniform(-np.pi, np.pi), axis).matrix()
    return pin.SE3(R, rng.uniform(-0.3, 0.3, 3))


def all_joints_chain(root: str = "planar", seed: int = 3) -> pin.Model:
    """A serial chain over every supported joint type, random placements and inertias."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    roots = {
        "planar": pin.JointModelPlanar(),
        "freeflyer": pin.JointModelFreeFlyer(),
        "fixed": None,
    }
    parent = 0
    joints: list = []
    if roots[root] is not None:
        joints.append(("root", roots[root]))
    ax = rng.normal(size=3)
    ax /= np.linalg.norm(ax)
    ax2 = rng.normal(size=3)
    ax2 /= np.linalg.norm(ax2)
    joints += [
        ("rx", pin.JointModelRX()),
        ("ry", pin.JointModelRY()),
        ("rz", pin.JointModelRZ()),
        ("runaligned", pin.JointModelRevoluteUnaligned(ax)),
        ("px", pin.JointModelPX()),
        ("py", pin.JointModelPY()),
        ("pz", pin.JointModelPZ()),
        ("punaligned", pin.JointModelPrismaticUnaligned(ax2)),
        ("rubx", pin.JointModelRUBX()),
        ("ruby", pin.JointModelRUBY()),
        ("rubz", pin.JointModelRUBZ()),
        # the Python constructor takes no axis: default axis (x)
        ("rubunaligned", pin.JointModelRevoluteUnboundedUnaligned()),
    ]
    for k, (name, jm) in enumerate(joints):
        placement = _random_se3(rng) if k else pin.SE3.Identity()
        jid = model.addJoint(parent, jm, placement, name)
        model.appendBodyToJoint(jid, _inertia(rng, rng.uniform(0.5, 2.0)), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"body_{name}", jid, pin.SE3.Identity(), pin.FrameType.BODY))
        parent = jid
    model.addFrame(pin.Frame("tip", parent, _random_se3(rng), pin.FrameType.OP_FRAME))
    # a side branch from the third joint, to exercise the tree structure
    jid = model.addJoint(3 if root != "fixed" else 2, pin.JointModelRY(), _random_se3(rng), "side")
    model.appendBodyToJoint(jid, _inertia(rng, 1.0), pin.SE3.Identity())
    model.addFrame(pin.Frame("side_tip", jid, _random_se3(rng), pin.FrameType.OP_FRAME))
    return model


def random_state(model: pin.Model, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -1.0)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, 1.0)
    lo = np.maximum(lo, -3.0)
    hi = np.minimum(hi, 3.0)
    q = pin.randomConfiguration(model, lo, hi)
    v = rng.normal(size=model.nv)
    a = rng.normal(size=model.nv)
    return np.asarray(q), v, a


# ------------------------------------------------------------------------------------------------
# planar four-bar biped with Robot-like annotations
# ------------------------------------------------------------------------------------------------

THIGH = 0.40
SHANK = 0.40
CRANK_Z = 0.05  # crank pivot below the knee [m]
CRANK_L = 0.05  # crank length (and foot lever of the parallelogram) [m]
SOLE_Z = 0.05  # sole below the ankle [m]


def four_bar_biped(seed: int = 11, motor_inertia: float = 0.01, motor_damping: float = 0.05):
    """A planar biped (base_x, base_z, base_pitch, 2 x (hip, knee, crank, coupler, ankle)).

    The ankle is passive and driven through a parallelogram four-bar by the crank: closed
    configurations have ``q_coupler = -q_crank`` and ``q_ankle = q_crank``.
    Returns a Robot-like namespace with the attributes of design.md used by the dynamics.
    """
    rng = np.random.default_rng(seed)
    model = pin.Model()
    Y = pin.JointModelRY
    j = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
    j = model.addJoint(j, pin.JointModelPZ(), pin.SE3.Identity(), "base_z")
    pelvis = model.addJoint(j, Y(), pin.SE3.Identity(), "base_pitch")
    model.appendBodyToJoint(pelvis, _inertia(rng, 3.0), pin.SE3.Identity())
    model.addFrame(pin.Frame("pelvis", pelvis, pin.SE3.Identity(), pin.FrameType.BODY))
    loops = []
    feet = []
    for side, y in (("left", 0.1), ("right", -0.1)):
        hip = model.addJoint(
            pelvis, Y(), pin.SE3(np.eye(3), np.array([0.0, y, -0.1])), f"{side}_hip"
        )
        model.appendBodyToJoint(
            hip, pin.Inertia(1.2, np.array([0.01, 0, -0.2]), 0.02 * np.eye(3)), pin.SE3.Identity()
        )
        knee = model.addJoint(
            hip, Y(), pin.SE3(np.eye(3), np.array([0.0, 0.0, -THIGH])), f"{side}_knee"
        )
        model.appendBodyToJoint(
            knee, pin.Inertia(0.8, np.array([0.0, 0, -0.18]), 0.01 * np.eye(3)), pin.SE3.Identity()
        )
        crank = model.addJoint(
            knee, Y(), pin.SE3(np.eye(3), np.array([0.0, 0.0, -CRANK_Z])), f"{side}_crank"
        )
        model.appendBodyToJoint(
            crank,
            pin.Inertia(0.05, np.array([CRANK_L / 2, 0, 0]), 1e-4 * np.eye(3)),
            pin.SE3.Identity(),
        )
        coupler = model.addJoint(
            crank, Y(), pin.SE3(np.eye(3), np.array([CRANK_L, 0.0, 0.0])), f"{side}_coupler"
        )
        model.appendBodyToJoint(
            coupler,
            pin.Inertia(0.1, np.array([0, 0, -(SHANK - CRANK_Z) / 2]), 1e-3 * np.eye(3)),
            pin.SE3.Identity(),
        )
        ankle = model.addJoint(
            knee, Y(), pin.SE3(np.eye(3), np.array([0.0, 0.0, -SHANK])), f"{side}_ankle"
        )
        model.appendBodyToJoint(
            ankle,
            pin.Inertia(0.3, np.array([0.03, 0, -0.03]), 2e-3 * np.eye(3)),
            pin.SE3.Identity(),
        )
        model.addFrame(
            pin.Frame(
                f"{side}_loop_a",
                coupler,
                pin.SE3(np.eye(3), np.array([0, 0, -(SHANK - CRANK_Z)])),
                pin.FrameType.OP_FRAME,
            )
        )
        model.addFrame(
            pin.Frame(
                f"{side}_loop_b",
                ankle,
                pin.SE3(np.eye(3), np.array([CRANK_L, 0, 0])),
                pin.FrameType.OP_FRAME,
            )
        )
        model.addFrame(
            pin.Frame(
                f"{side}_sole",
                ankle,
                pin.SE3(np.eye(3), np.array([0.03, 0, -SOLE_Z])),
                pin.FrameType.OP_FRAME,
            )
        )
        model.addFrame(
            pin.Frame(
                f"{side}_heel",
                ankle,
                pin.SE3(np.eye(3), np.array([-0.05, 0, -SOLE_Z])),
                pin.FrameType.OP_FRAME,
            )
        )
        model.addFrame(
            pin.Frame(
                f"{side}_toe",
                ankle,
                pin.SE3(np.eye(3), np.array([0.11, 0, -SOLE_Z])),
                pin.FrameType.OP_FRAME,
            )
        )
        loops.append(
            SimpleNamespace(
                name=f"{side}_ankle_loop",
                frame_a=f"{side}_loop_a",
                frame_b=f"{side}_loop_b",
                axis=np.array([0.0, 1.0, 0.0]),
            )
        )
        feet.append(
            SimpleNamespace(
                name=side, kind="flat", frame=f"{side}_sole", heel=f"{side}_heel", toe=f"{side}_toe"
            )
        )
    actuated = tuple(f"{s}_{j}" for s in ("left", "right") for j in ("hip", "knee", "crank"))
    v_idx = np.array([model.joints[model.getJointId(n)].idx_v for n in actuated])
    spec = SimpleNamespace(
        torque_limit=20.0, motor_inertia=motor_inertia, motor_damping=motor_damping
    )
    q_ref = np.zeros(model.nq)
    q_ref[1] = 0.1 + THIGH + SHANK + SOLE_Z  # soles on the ground
    return SimpleNamespace(
        name="four_bar_biped",
        q_reference=lambda: q_ref.copy(),
        model=model,
        actuated_joints=actuated,
        actuators=tuple(spec for _ in actuated),
        actuated_v_indices=v_idx,
        feet=tuple(feet),
        loops=tuple(loops),
        symmetry=SimpleNamespace(
            joint_pairs=tuple(
                (f"left_{j}", f"right_{j}") for j in ("hip", "knee", "crank", "coupler", "ankle")
            )
        ),
    )


def closed_state(
    robot, rng: np.random.Generator, spread: float = 0.6
) -> tuple[np.ndarray, np.ndarray]:
    """A random (q, v) closing the four-bar loops of :func:`four_bar_biped` (position, velocity)."""
    model = robot.model
    q = rng.uniform(-spread, spread, model.nq)
    v = rng.normal(size=model.nv)
    for side in ("left", "right"):
        ic = model.joints[model.getJointId(f"{side}_crank")].idx_q
        icp = model.joints[model.getJointId(f"{side}_coupler")].idx_q
        ia = model.joints[model.getJointId(f"{side}_ankle")].idx_q
        q[icp], q[ia] = -q[ic], q[ic]
        v[icp], v[ia] = -v[ic], v[ic]
    return q, v


def softlegs():
    """The SoftLegs robot from the model loader."""
    from biped_opt.model import load_robot

    return load_robot("softlegs")


def softlegs_long_lever():
    """SoftLegs with the ankle four-bar's foot lever 1.25 times as long (not a parallelogram)."""
    from biped_opt.model import load_robot

    return load_robot("softlegs", loop_lever_scale=1.25)


def close_loops(robot, contacts, q: np.ndarray, v: np.ndarray, iters: int = 30):
    """Project (q, v) onto the loop closures by moving the passive joints only.

    ``contacts`` must be a ContactSet whose rows are the loops only (feet=()).  Newton on the
    passive coordinates for c(q) = 0, then the passive velocities from J v = 0.
    """
    model = robot.model
    passive = [
        int(model.joints[model.getJointId(n)].idx_v)
        for n in model.names[1:]
        if n not in robot.actuated_joints and n not in ("base_x", "base_z", "base_pitch")
    ]
    q = np.array(q, dtype=float)
    for _ in range(iters):
        c = np.array(contacts.c(q)).ravel()
        if np.abs(c).max() < 1e-14:
            break
        J = np.array(contacts.J(q))[:, passive]
        q[passive] -= np.linalg.lstsq(J, c, rcond=None)[0]
    J = np.array(contacts.J(q))
    others = [i for i in range(model.nv) if i not in passive]
    v = np.array(v, dtype=float)
    v[passive] = -np.linalg.solve(J[:, passive], J[:, others] @ v[others])
    return q, v
