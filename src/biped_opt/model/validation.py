"""Physical and structural checks of a robot description, run by the loader.

Two stages:

- :func:`check_description` (this module) reads the URDF as written, before Pinocchio sees it:
  every number is finite, every link's mass and inertia is physically possible (mass >= 0, an
  inertia tensor with principal moments >= 0 that satisfy the triangle inequality), joint axes
  are non-zero and joint limits ordered.
- :func:`check_robot` (:mod:`biped_opt.model.mirror_checks`, re-exported here) checks the loaded
  planar robot: it has mass and an actuator, its two feet
  are distinct frames, and the left/right map really mirrors the robot: paired joints have the
  same type, axis and limits, and numerically, at a few seeded configurations q, the joints and
  feet of one side at q are where those of the other side are at ``Pi q``, and the mass matrix
  and gravity torques satisfy ``M(Pi q) = Pi M(q) Pi`` and ``g(Pi q) = Pi g(q)``.

Every failure is a :class:`~biped_opt.errors.RobotDescriptionError` subclass naming the link or
joint, the value and what would be valid.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING

import numpy as np

from biped_opt.errors import InertialError, InvalidNumberError, RobotDescriptionError
from biped_opt.model.mirror_checks import (
    MIRROR_CONFIGURATIONS,
    MIRROR_DYNAMICS_TOL,
    MIRROR_POSITION_TOL,
    check_robot,
)

if TYPE_CHECKING:
    from biped_opt.model.urdf_extensions import UrdfDescription

__all__ = [
    "INERTIA_REL_TOL",
    "MIRROR_CONFIGURATIONS",
    "MIRROR_DYNAMICS_TOL",
    "MIRROR_POSITION_TOL",
    "NUMERIC_ATTRIBUTES",
    "check_description",
    "check_link_inertial",
    "check_numbers",
    "check_robot",
]

NUMERIC_ATTRIBUTES = frozenset(
    {
        "xyz", "rpy", "value", "ixx", "ixy", "ixz", "iyy", "iyz", "izz", "lower", "upper",
        "effort", "velocity", "damping", "friction", "position", "torque_limit",
        "motor_inertia", "motor_damping", "multiplier", "offset", "size", "radius", "length",
        "scale", "soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity",
    }
)  # fmt: skip
"""Attributes whose values must be (lists of) finite numbers wherever they appear."""

INERTIA_REL_TOL = 1e-6
"""Relative tolerance [-] of the triangle inequality and positive definiteness of an inertia."""

_SKIPPED = ("gazebo", "transmission", "material")


def _where(desc: UrdfDescription) -> str:
    return str(desc.path) if desc.path is not None else "URDF text"


def _numbers(text: str) -> list[float] | None:
    try:
        return [float(t) for t in text.split()]
    except ValueError:
        return None


def _scalar(where: str, label: str, text: str) -> float:
    values = _numbers(text)
    if values is None or len(values) != 1 or not math.isfinite(values[0]):
        raise InvalidNumberError(f"{where}: {label} is {text!r}; valid: one finite number")
    return values[0]


def _tag(elem: ET.Element) -> str:
    return elem.tag.rsplit("}", 1)[-1]


def _element_label(owner: ET.Element, elem: ET.Element) -> str:
    label = f"{_tag(owner)} {owner.get('name', owner.get('joint', ''))!r}"
    return label if elem is owner else f"{label} <{_tag(elem)}>"


def check_numbers(desc: UrdfDescription) -> None:
    """Every numeric attribute of links, joints and extension elements is a finite number."""
    for owner in desc.root:
        if not isinstance(owner.tag, str) or owner.tag in _SKIPPED:
            continue
        for elem in owner.iter():
            if not isinstance(elem.tag, str) or _tag(elem) in _SKIPPED:
                continue
            for attr, text in elem.attrib.items():
                if attr not in NUMERIC_ATTRIBUTES or (elem.tag == "mesh" and attr != "scale"):
                    continue
                values = _numbers(text)
                if values is None or not all(math.isfinite(v) for v in values):
                    raise InvalidNumberError(
                        f"{_where(desc)}: {_element_label(owner, elem)} has {attr}={text!r}; "
                        "valid: finite decimal numbers (no nan, inf or text)"
                    )


def _inertia_matrix(where: str, link: str, inertia: ET.Element) -> np.ndarray:
    get = {
        k: _scalar(where, f"link {link!r} <inertia {k}>", inertia.get(k, "0"))
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    }
    return np.array(
        [
            [get["ixx"], get["ixy"], get["ixz"]],
            [get["ixy"], get["iyy"], get["iyz"]],
            [get["ixz"], get["iyz"], get["izz"]],
        ]
    )


def check_link_inertial(where: str, link: str, inertial: ET.Element) -> None:
    """One link's ``<inertial>``: mass [kg] >= 0 and an inertia tensor [kg m^2] whose principal
    moments are >= 0 and satisfy the triangle inequality.

    Semi-definite tensors are accepted (a point mass, a thin rod: sensor links of real URDFs
    are written so), and so is a small inertia on a massless link (foot links of solo/bolt).
    """
    mass_el = inertial.find("mass")
    if mass_el is None or mass_el.get("value") is None:
        raise InertialError(
            f"{where}: link {link!r} has <inertial> without <mass value=...>; valid: a mass [kg] "
            "> 0 (or remove <inertial> for a massless link)"
        )
    mass = _scalar(where, f"link {link!r} <mass value>", mass_el.get("value", ""))
    inertia_el = inertial.find("inertia")
    I = _inertia_matrix(where, link, inertia_el) if inertia_el is not None else np.zeros((3, 3))
    if mass < 0:
        raise InertialError(f"{where}: link {link!r} has mass {mass} kg; valid: a mass >= 0 kg")
    eig = np.linalg.eigvalsh(I)
    scale = float(np.max(np.abs(eig)))
    if eig[0] < -INERTIA_REL_TOL * scale:
        raise InertialError(
            f"{where}: link {link!r} (mass {mass} kg) has an inertia tensor with principal moments "
            f"{np.round(eig, 12).tolist()} kg m^2; valid: a positive (semi-)definite tensor, every "
            "principal moment >= 0 (a negative moment such as iyy = -0.5 is impossible)"
        )
    a, b, c = eig
    if a + b < c * (1 - INERTIA_REL_TOL):
        raise InertialError(
            f"{where}: link {link!r} has principal moments {np.round(eig, 12).tolist()} kg m^2 "
            f"that break the triangle inequality ({a:.6g} + {b:.6g} < {c:.6g}); valid: each "
            "principal moment at most the sum of the other two, as for any real body"
        )


def check_description(desc: UrdfDescription) -> None:
    """Checks of the URDF as written: numbers, link inertials, joint axes and limits."""
    where = _where(desc)
    check_numbers(desc)
    for e in desc.root:
        if e.tag == "link" and e.find("inertial") is not None:
            check_link_inertial(where, str(e.get("name")), e.find("inertial"))
    for name, joint in desc.joints.items():
        jtype = joint.get("type", "")
        axis = joint.find("axis")
        if axis is not None and jtype not in ("fixed", "floating"):
            xyz = _numbers(axis.get("xyz", "1 0 0")) or []
            if len(xyz) != 3 or np.linalg.norm(xyz) < 1e-12:
                raise RobotDescriptionError(
                    f"{where}: joint {name!r} has axis xyz={axis.get('xyz')!r}; valid: three "
                    "numbers giving a non-zero direction, e.g. '0 1 0'"
                )
        _check_limit(where, name, jtype, joint.find("limit"))


def _check_limit(where: str, joint: str, jtype: str, limit: ET.Element | None) -> None:
    if limit is None or jtype in ("fixed", "floating", "planar"):
        return
    values = {
        k: _scalar(where, f"joint {joint!r} <limit {k}>", str(limit.get(k)))
        for k in ("lower", "upper", "effort", "velocity")
        if limit.get(k) is not None
    }
    for key in ("effort", "velocity"):
        if values.get(key, 0.0) < 0:
            raise RobotDescriptionError(
                f"{where}: joint {joint!r} has <limit {key}={values[key]}>; valid: {key} >= 0"
            )
    if jtype != "continuous" and values.get("lower", 0.0) > values.get("upper", 0.0):
        raise RobotDescriptionError(
            f"{where}: joint {joint!r} has <limit lower={values.get('lower', 0.0)} "
            f"upper={values.get('upper', 0.0)}>; valid: lower <= upper"
        )
