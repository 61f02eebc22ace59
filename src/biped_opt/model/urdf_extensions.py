"""Reading a URDF file with the biped_opt extensions (rewriting it: :mod:`.urdf_rewrite`).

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

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biped_opt.errors import RobotDescriptionError, RobotNotFoundError, UnknownNameError

NAMESPACE = "urn:biped_opt:urdf-extensions:1"
"""XML namespace URI of the biped_opt URDF extension elements."""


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
    links = _links(root, where)
    joints, root_link = _joints(root, links, where)
    constraints = [_parse_constraint(e, links, where) for e in root if _is_ext(e, "constraint")]
    actuators, reference = _actuators_and_reference(root, joints, where)
    return UrdfDescription(
        path=path,
        root=root,
        name=root.get("name") or (path.stem if path is not None else "robot"),
        links=links,
        joints=joints,
        root_link=root_link,
        constraints=constraints,
        actuators=actuators,
        reference=reference,
    )


def _links(root: ET.Element, where: str) -> list[str]:
    links = [e.get("name", "") for e in root if e.tag == "link"]
    if not links:
        raise RobotDescriptionError(f"{where}: no <link> elements; a URDF needs at least one link")
    if len(set(links)) != len(links):
        dup = sorted({n for n in links if links.count(n) > 1})
        raise RobotDescriptionError(f"{where}: duplicated link names {dup}")
    return links


def _joints(root: ET.Element, links: list[str], where: str) -> tuple[dict[str, ET.Element], str]:
    """The ``<joint>`` elements by name, and the root link of the tree they form."""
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
                raise UnknownNameError("link", str(el.get("link")), links).in_context(
                    f"{where}: joint {jname!r}"
                )
        joints[jname] = e
        children.add(str(child.get("link")))
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise RobotDescriptionError(
            f"{where}: the links must form one tree; root links found: {roots}"
        )
    return joints, roots[0]


def _actuators_and_reference(
    root: ET.Element, joints: dict[str, ET.Element], where: str
) -> tuple[list[ActuatorElement], dict[str, float]]:
    """The ``<biped_opt:actuator>`` elements and the ``<biped_opt:reference>`` positions."""
    actuators: list[ActuatorElement] = []
    reference: dict[str, float] = {}
    for e in root:
        if _is_ext(e, "actuator"):
            joint = _known_joint(e, joints, f"{where}: <biped_opt:actuator>")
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
            joint = _known_joint(e, joints, f"{where}: <biped_opt:reference>")
            value = _float_attr(e, "position", f"{where}: reference of joint {joint!r}")
            if value is None:
                raise RobotDescriptionError(
                    f"{where}: <biped_opt:reference joint={joint!r}> needs a position attribute"
                )
            reference[str(joint)] = value
    return actuators, reference


def _known_joint(e: ET.Element, joints: dict[str, ET.Element], context: str) -> str:
    joint = e.get("joint")
    if joint not in joints:
        raise UnknownNameError("joint", str(joint), joints).in_context(context)
    return str(joint)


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
            raise UnknownNameError("link", link, links).in_context(f"{what}: {role}")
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
