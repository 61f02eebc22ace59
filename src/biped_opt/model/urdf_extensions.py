"""Reading a URDF file with the biped_opt extensions, and rewriting it for a planar floating base.

Extensions (all ignored by standard URDF parsers such as urdfdom and yourdfpy):

``<constraint name=".." type="revolute">``
    A loop closure in the form proposed for urdfdom (ros/urdfdom#264): children
    ``<parent link=..>``, ``<parent_origin xyz=.. rpy=..>``, ``<parent_axis xyz=..>``,
    ``<child link=..>``, ``<child_origin ..>``, ``<child_axis ..>``.  A plain ``<axis>`` child is
    accepted for both axes, and ``<origin>`` nested inside ``<parent>``/``<child>`` too.
``<biped_opt:actuator joint=".." torque_limit=".." motor_inertia=".." motor_damping=".."/>``
    Actuator data of an actuated joint: [N m], [kg m^2] (reflected to the joint), [N m s/rad].
    Instead of ``motor_inertia``, ``rotor_inertia=".."`` [kg m^2] with ``gear_ratio=".."`` (or
    the joint's ``<transmission>`` reduction) gives the reflected inertia rotor x ratio^2 (see
    :mod:`biped_opt.model.actuators`).  The namespace URI is :data:`NAMESPACE`; the element is
    also recognised without a namespace prefix.
``<biped_opt:reference joint=".." position=".."/>``
    Nominal position [rad] or [m] of a joint in the standing reference posture.
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biped_opt.errors import RobotDescriptionError, RobotNotFoundError, UnknownNameError
from biped_opt.model.planar import BASE_JOINTS

NAMESPACE = "urn:biped_opt:urdf-extensions:1"
"""XML namespace URI of the biped_opt URDF extension elements."""

_WORLD_LINK = "biped_opt_world"
_BASE_LINKS = ("biped_opt_base_x", "biped_opt_base_z")


@dataclass(frozen=True)
class ConstraintElement:
    """A ``<constraint>`` element: the cut joint of a kinematic loop.

    ``parent_xyz``/``child_xyz`` [m] and ``*_rpy`` [rad] place the two cut frames in their links.
    """

    name: str
    type: str
    parent_link: str
    parent_xyz: np.ndarray
    parent_rpy: np.ndarray
    child_link: str
    child_xyz: np.ndarray
    child_rpy: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class ActuatorElement:
    """A ``<biped_opt:actuator>`` element."""

    joint: str
    torque_limit: float | None
    motor_inertia: float | None
    motor_damping: float | None
    rotor_inertia: float | None = None
    gear_ratio: float | None = None


@dataclass
class UrdfDescription:
    """A parsed URDF file: the XML tree (extensions kept) and the extension elements."""

    path: Path | None
    root: ET.Element
    name: str
    links: list[str]
    joints: dict[str, ET.Element]
    root_link: str
    constraints: list[ConstraintElement]
    actuators: list[ActuatorElement]
    reference: dict[str, float]
    continuous_joints: list[str] = field(default_factory=list)
    removed_root_joint: str | None = None


def _local(tag: str) -> str:
    """Tag name without a ``{namespace}`` prefix."""
    return tag.rsplit("}", 1)[-1]


def _is_ext(elem: ET.Element, name: str) -> bool:
    tag = elem.tag
    if tag == name:
        return True
    return tag == f"{{{NAMESPACE}}}{name}" or (tag.startswith("{") and _local(tag) == name)


def _vec(text: str | None, default: tuple[float, float, float], what: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = [float(t) for t in text.split()]
    except ValueError:
        values = []
    if len(values) != 3:
        raise RobotDescriptionError(f"{what}: expected three numbers, got {text!r}")
    return np.array(values, dtype=float)


def _float_attr(elem: ET.Element, attr: str, what: str) -> float | None:
    text = elem.get(attr)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise RobotDescriptionError(f"{what}: attribute {attr}={text!r} is not a number") from None


def parse_urdf_text(text: str, path: Path | None = None) -> UrdfDescription:
    """Parse URDF text (with extensions) into a :class:`UrdfDescription`.

    Raises RobotDescriptionError for malformed XML, a missing ``<robot>`` root, duplicated or
    missing links, and extension elements naming links or joints that do not exist.
    """
    where = str(path) if path is not None else "URDF text"
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(
            f"{where} is not well-formed XML ({exc}); a URDF file must be valid XML with a "
            "<robot> root element"
        ) from None
    if _local(root.tag) != "robot":
        raise RobotDescriptionError(
            f"{where}: root element is <{_local(root.tag)}>, expected <robot>"
        )
    name = root.get("name") or (path.stem if path is not None else "robot")
    links = [e.get("name", "") for e in root if e.tag == "link"]
    if not links:
        raise RobotDescriptionError(f"{where}: no <link> elements; a URDF needs at least one link")
    if len(set(links)) != len(links):
        dup = sorted({n for n in links if links.count(n) > 1})
        raise RobotDescriptionError(f"{where}: duplicated link names {dup}")
    joints: dict[str, ET.Element] = {}
    children: set[str] = set()
    for e in root:
        if e.tag != "joint":
            continue
        jname = e.get("name", "")
        if jname in joints:
            raise RobotDescriptionError(f"{where}: duplicated joint name {jname!r}")
        parent = e.find("parent")
        child = e.find("child")
        if parent is None or child is None:
            raise RobotDescriptionError(f"{where}: joint {jname!r} needs <parent> and <child>")
        for el in (parent, child):
            if el.get("link") not in links:
                err = UnknownNameError("link", str(el.get("link")), links)
                err.args = (f"{where}: joint {jname!r}: {err.args[0]}",)
                raise err
        joints[jname] = e
        children.add(str(child.get("link")))
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise RobotDescriptionError(
            f"{where}: the links must form one tree; root links found: {roots}"
        )

    constraints = [_parse_constraint(e, links, where) for e in root if _is_ext(e, "constraint")]
    actuators: list[ActuatorElement] = []
    reference: dict[str, float] = {}
    for e in root:
        if _is_ext(e, "actuator"):
            joint = e.get("joint")
            if joint not in joints:
                err = UnknownNameError("joint", str(joint), joints)
                err.args = (f"{where}: <biped_opt:actuator>: {err.args[0]}",)
                raise err
            what = f"{where}: actuator of joint {joint!r}"
            actuators.append(
                ActuatorElement(
                    joint=joint,
                    torque_limit=_float_attr(e, "torque_limit", what),
                    motor_inertia=_float_attr(e, "motor_inertia", what),
                    motor_damping=_float_attr(e, "motor_damping", what),
                    rotor_inertia=_float_attr(e, "rotor_inertia", what),
                    gear_ratio=_float_attr(e, "gear_ratio", what),
                )
            )
        elif _is_ext(e, "reference"):
            joint = e.get("joint")
            if joint not in joints:
                err = UnknownNameError("joint", str(joint), joints)
                err.args = (f"{where}: <biped_opt:reference>: {err.args[0]}",)
                raise err
            value = _float_attr(e, "position", f"{where}: reference of joint {joint!r}")
            if value is None:
                raise RobotDescriptionError(
                    f"{where}: <biped_opt:reference joint={joint!r}> needs a position attribute"
                )
            reference[str(joint)] = value
    return UrdfDescription(
        path=path,
        root=root,
        name=name,
        links=links,
        joints=joints,
        root_link=roots[0],
        constraints=constraints,
        actuators=actuators,
        reference=reference,
    )


def _parse_constraint(e: ET.Element, links: list[str], where: str) -> ConstraintElement:
    name = e.get("name")
    if not name:
        raise RobotDescriptionError(f"{where}: a <constraint> element has no name attribute")
    what = f"{where}: constraint {name!r}"
    parts = {}
    for role in ("parent", "child"):
        el = e.find(role)
        if el is None or el.get("link") is None:
            raise RobotDescriptionError(f"{what}: needs a <{role} link=...> child")
        link = str(el.get("link"))
        if link not in links:
            err = UnknownNameError("link", link, links)
            err.args = (f"{what}: {role} {err.args[0]}",)
            raise err
        origin = e.find(f"{role}_origin")
        if origin is None:
            origin = el.find("origin")
        xyz = _vec(origin.get("xyz") if origin is not None else None, (0, 0, 0), what)
        rpy = _vec(origin.get("rpy") if origin is not None else None, (0, 0, 0), what)
        parts[role] = (link, xyz, rpy)
    axis_el = e.find("parent_axis")
    if axis_el is None:
        axis_el = e.find("axis")
    axis = _vec(axis_el.get("xyz") if axis_el is not None else None, (0, 1, 0), what)
    if np.linalg.norm(axis) < 1e-12:
        raise RobotDescriptionError(f"{what}: the axis is zero; give a direction such as 0 1 0")
    return ConstraintElement(
        name=name,
        type=e.get("type", "revolute"),
        parent_link=parts["parent"][0],
        parent_xyz=parts["parent"][1],
        parent_rpy=parts["parent"][2],
        child_link=parts["child"][0],
        child_xyz=parts["child"][1],
        child_rpy=parts["child"][2],
        axis=axis / np.linalg.norm(axis),
    )


def link_masses(desc: UrdfDescription) -> dict[str, float]:
    """Mass [kg] of every link of the URDF as written (0 for links without ``<inertial>``)."""
    out = {}
    for e in desc.root:
        if e.tag == "link":
            mass = e.find("inertial/mass")
            out[str(e.get("name"))] = float(mass.get("value", "0")) if mass is not None else 0.0
    return out


def read_urdf(path: Path) -> UrdfDescription:
    """Read and parse a URDF file (see :func:`parse_urdf_text`)."""
    if not path.is_file():
        raise RobotNotFoundError(f"URDF file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotNotFoundError(f"cannot read URDF file {str(path)!r}: {exc}") from None
    return parse_urdf_text(text, path)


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
