"""Rewriting a parsed URDF for the planar model: floating root, continuous joints, planar base."""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET

import numpy as np

from biped_opt.errors import RobotDescriptionError
from biped_opt.model.planar import BASE_JOINTS
from biped_opt.model.urdf_extensions import UrdfDescription

_WORLD_LINK = "biped_opt_world"
_BASE_LINKS = ("biped_opt_base_x", "biped_opt_base_z")


def strip_floating_root(desc: UrdfDescription) -> None:
    """Remove a massless world link and its floating/planar joint to the robot, in place.

    A 3D floating root (``<joint type="floating">`` from a dummy world link) is replaced by the
    planar base of the loader, so the real body becomes the root.
    """
    root_link = desc.root_link
    children = [
        j
        for j in desc.joints.values()
        if j.find("parent").get("link") == root_link  # type: ignore[union-attr]
    ]
    if len(children) != 1 or children[0].get("type") not in ("floating", "planar"):
        return
    link_el = next(e for e in desc.root if e.tag == "link" and e.get("name") == root_link)
    mass = link_el.find("inertial/mass")
    if mass is not None and float(mass.get("value", "0")) > 0.0:
        return
    joint = children[0]
    new_root = str(joint.find("child").get("link"))  # type: ignore[union-attr]
    desc.root.remove(joint)
    desc.root.remove(link_el)
    del desc.joints[str(joint.get("name"))]
    desc.links.remove(root_link)
    desc.root_link = new_root
    desc.removed_root_joint = str(joint.get("name"))


def replace_continuous(desc: UrdfDescription) -> None:
    """Turn ``continuous`` joints into ``revolute`` ones (1 coordinate each, so ``nq == nv``).

    The loader sets their position limits to ±inf after building the model.
    """
    for name, j in desc.joints.items():
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = ET.SubElement(j, "limit")
                lim.set("effort", "0")
                lim.set("velocity", "0")
            lim.set("lower", "-1e6")
            lim.set("upper", "1e6")
            desc.continuous_joints.append(name)


def tree_xml(desc: UrdfDescription) -> str:
    """The URDF as text, as it is now (extensions kept; parsers ignore them)."""
    return ET.tostring(desc.root, encoding="unicode")


def with_planar_base(desc: UrdfDescription, base_rotation: np.ndarray | None = None) -> str:
    """URDF text with the planar base ``base_x``, ``base_z``, ``base_pitch`` before the root link.

    ``base_rotation`` (3x3) is a constant rotation from the base_pitch frame to the root link,
    used to turn a robot whose joint axes share another common direction into the x–z plane.
    """
    root = copy.deepcopy(desc.root)
    insert_at = 0
    new: list[ET.Element] = []
    for lname in (_WORLD_LINK, *_BASE_LINKS):
        new.append(ET.Element("link", {"name": lname}))
    chain = [
        ("base_x", "prismatic", _WORLD_LINK, _BASE_LINKS[0], "1 0 0", "0 0 0"),
        ("base_z", "prismatic", _BASE_LINKS[0], _BASE_LINKS[1], "0 0 1", "0 0 0"),
    ]
    pitch_axis = np.array([0.0, 1.0, 0.0])
    rpy = "0 0 0"
    if base_rotation is not None:
        r, p, y = _rpy_of(base_rotation)
        rpy = f"{r!r} {p!r} {y!r}"
        axis = base_rotation.T @ pitch_axis
        pitch_axis = axis
    axis_text = " ".join(repr(float(a)) for a in pitch_axis)
    chain.append(("base_pitch", "revolute", _BASE_LINKS[1], desc.root_link, axis_text, rpy))
    for jname, jtype, parent, child, axis, rpy_text in chain:
        if jname in desc.joints:
            raise RobotDescriptionError(
                f"the URDF already has a joint named {jname!r}; the names {BASE_JOINTS} are "
                "reserved for the planar base added by the loader"
            )
        j = ET.Element("joint", {"name": jname, "type": jtype})
        ET.SubElement(j, "parent", {"link": parent})
        ET.SubElement(j, "child", {"link": child})
        ET.SubElement(j, "origin", {"xyz": "0 0 0", "rpy": rpy_text})
        ET.SubElement(j, "axis", {"xyz": axis})
        ET.SubElement(j, "limit", {"lower": "-1e6", "upper": "1e6", "effort": "0", "velocity": "0"})
        new.append(j)
    for k, e in enumerate(new):
        root.insert(insert_at + k, e)
    return ET.tostring(root, encoding="unicode")


def _rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw [rad] (URDF convention R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def rotation_rpy(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix Rz(yaw) Ry(pitch) Rx(roll) of URDF ``rpy`` [rad]."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx
