"""Print a robot model: bodies and masses, joints, actuators, contacts, loops, symmetry pairs.

--robot (or a positional ROBOT) is a built-in name (softlegs, pointfoot_biped), a URDF path or
an example-robot-data robot name.  A robot whose names carry no left/right words, or whose feet
are single frames, is described with --foot left=FRAME --foot right=FRAME and --pair A:B (once
for each pair).  The actuator table says where each value came from (an option, an SRDF's
<rotor_params>, the URDF, or the default 0); a warning on stderr names the actuated joints
without motor inertia.

examples:
  biped-opt describe
  biped-opt describe --robot pointfoot_biped --foot left=foot_a --foot right=foot_b \\
      --pair hip_a:hip_b --pair knee_a:knee_b --motor-inertia 0.01
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pinocchio as pin

from biped_opt.commands._options import add_robot_arguments, load_robot_from_args
from biped_opt.model.actuators import QUANTITIES, zero_inertia_warning
from biped_opt.model.robot import Robot
from biped_opt.vocabulary import FootKind

NAME = "describe"
HELP = "print the bodies, joints, actuators, contacts, loops and symmetry of a robot"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt describe``."""
    add_robot_arguments(parser, positional=True)


def run(args: argparse.Namespace) -> int:
    """Load the robot and print :func:`describe_robot` (and the zero-inertia warning)."""
    robot = load_robot_from_args(args)
    print(describe_robot(robot))
    warning = zero_inertia_warning(robot)
    if warning:
        print(warning, file=sys.stderr)
    return 0


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def describe_robot(robot: Robot) -> str:
    """A human-readable multi-line description of ``robot``."""
    sections = (
        _bodies(robot),
        _joints(robot),
        _actuators(robot),
        _contacts(robot),
        _loops(robot),
        _symmetry(robot),
        ["reference configuration q:", "  " + np.array2string(robot.q_reference(), precision=4)],
    )
    return "\n\n".join("\n".join(lines) for lines in sections)


def _bodies(robot: Robot) -> list[str]:
    m = robot.model
    lines = [
        f"robot {robot.name!r} ({robot.source}: {robot.urdf_path})",
        f"  nq = nv = {m.nq} (planar base x, z, pitch + {m.nv - 3} joints), "
        f"actuated {robot.na}, leg length {robot.leg_length:.4g} m",
        "",
        "bodies (mass [kg], centre of mass in the joint frame [m]):",
    ]
    for jid in range(1, m.njoints):
        inertia = m.inertias[jid]
        if inertia.mass <= 0.0:
            continue
        links = [f.name for f in m.frames if f.type == pin.FrameType.BODY and f.parentJoint == jid]
        com = np.round(inertia.lever, 4).tolist()
        lines.append(
            f"  {m.names[jid]:<22} {inertia.mass:7.4f}  com {com}  links {', '.join(links)}"
        )
    lines.append(f"  total mass {robot.mass:.4f} kg")
    return lines


def _joints(robot: Robot) -> list[str]:
    m = robot.model
    lines = ["joints (q index, type, limits [rad or m], velocity limit):"]
    act = set(robot.actuated_joints)
    for jid in range(1, m.njoints):
        j = m.joints[jid]
        name = m.names[jid]
        role = "actuated" if name in act else ("base" if name.startswith("base_") else "passive")
        lo, hi = m.lowerPositionLimit[j.idx_q], m.upperPositionLimit[j.idx_q]
        lines.append(
            f"  {j.idx_q:2d} {name:<22} {j.shortname().replace('JointModel', ''):<4} {role:<8} "
            f"[{_fmt(lo)}, {_fmt(hi)}]  |v| <= {_fmt(m.velocityLimit[j.idx_v])}"
        )
    if robot.locked_joints:
        lines.append(
            f"  locked by the sagittal reduction ({len(robot.locked_joints)}): "
            + ", ".join(robot.locked_joints)
        )
    return lines


def _actuators(robot: Robot) -> list[str]:
    lines = [
        "actuators (torque limit [N m], motor inertia reflected to the joint [kg m^2], "
        "damping [N m s/rad]; source of each):"
    ]
    for a in robot.actuators:
        lines.append(
            f"  {a.joint:<22} {a.torque_limit:8.4g} {a.motor_inertia:10.4g} {a.motor_damping:8.4g}"
        )
        if a.sources:
            lines.append(
                "      from: "
                + "; ".join(
                    f"{short} {a.sources[q]}"
                    for q, short in zip(QUANTITIES, ("limit", "inertia", "damping"), strict=True)
                    if q in a.sources
                )
            )
    if not robot.actuators:
        lines.append("  none")
    return lines


def _contacts(robot: Robot) -> list[str]:
    lines = ["contacts:"]
    for f in robot.feet:
        extra = f", heel {f.heel}, toe {f.toe}" if f.kind == FootKind.FLAT else ""
        lines.append(f"  {f.name:<6} {f.kind:<5} frame {f.frame}{extra}")
    if not robot.feet:
        lines.append("  none found (name them with --foot left=FRAME --foot right=FRAME)")
    return lines


def _loops(robot: Robot) -> list[str]:
    lines = ["loop closures (planar position of frame_b = frame_a):"]
    for loop in robot.loops:
        lines.append(
            f"  {loop.name}: {loop.frame_a} on {loop.parent_link} = {loop.frame_b} on "
            f"{loop.child_link}, axis {loop.axis.tolist()}"
        )
    if not robot.loops:
        lines.append("  none")
    return lines


def _symmetry(robot: Robot) -> list[str]:
    lines = ["symmetry (left <-> right):"]
    sym = robot.symmetry
    for (a, b), s in zip(sym.joint_pairs, sym.signs, strict=True):
        lines.append(f"  {a} <-> {b}" + ("  (sign -1)" if s < 0 else ""))
    if sym.central_joints:
        lines.append(f"  mid-plane (map to themselves): {', '.join(sym.central_joints)}")
    if not sym.joint_pairs:
        lines.append("  no pairs (give them with --pair A:B)")
    return lines
