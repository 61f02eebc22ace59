"""Rotor data of actuators: an SRDF's ``<rotor_params>`` and a URDF's ``<transmission>`` ratios.

The motor inertia seen by a joint is the reflected rotor inertia ``I_r n^2`` [kg m^2] (rotor
inertia ``I_r``, gear ratio ``n``); :mod:`biped_opt.model.actuators` decides which source wins.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError, RobotNotFoundError

__all__ = ["RotorParameters", "read_rotor_parameters", "transmission_reductions"]


@dataclass(frozen=True)
class RotorParameters:
    """Rotor data of an SRDF, per joint: rotor inertia I_r [kg m^2] and gear ratio n [-].

    ``reflected`` = I_r n^2 [kg m^2], the motor inertia seen at the joint."""

    path: Path
    rotor_inertia: dict[str, float] = field(default_factory=dict)
    gear_ratio: dict[str, float] = field(default_factory=dict)

    def reflected(self, joint: str) -> float:
        """Reflected rotor inertia I_r n^2 of ``joint`` [kg m^2]."""
        return self.rotor_inertia[joint] * self.gear_ratio[joint] ** 2


def read_rotor_parameters(model: pin.Model, srdf: str | Path) -> RotorParameters:
    """Rotor inertia and gear ratio of the joints of ``model`` listed in an SRDF's
    ``<rotor_params>``, read by ``pinocchio.loadRotorParameters`` (on a copy: ``model`` and
    its armature are not changed).  Joints of the SRDF that ``model`` lacks (locked or absent)
    are ignored."""
    path = Path(srdf).expanduser()
    if not path.is_file():
        raise RobotNotFoundError(f"SRDF file {str(path)!r} does not exist; give an existing .srdf")
    try:
        listed = [
            str(j.get("name"))
            for rp in ET.parse(path).getroot().iter("rotor_params")
            for j in rp.iter("joint")
        ]
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"{path} is not well-formed XML ({exc})") from None
    if not listed:
        raise RobotDescriptionError(
            f'{path} has no <rotor_params> joint; valid: <rotor_params><joint name="JOINT" '
            'mass="ROTOR_INERTIA" gear_ratio="N"/>...</rotor_params> (the SRDF convention '
            "read by pinocchio.loadRotorParameters)"
        )
    copy = pin.Model(model)
    try:
        pin.loadRotorParameters(copy, str(path), False)
    except (RuntimeError, ValueError) as exc:
        raise RobotDescriptionError(
            f"{path}: pinocchio.loadRotorParameters failed ({exc}); every <rotor_params> joint "
            'needs numeric attributes mass="..." (rotor inertia [kg m^2]) and gear_ratio="..."'
        ) from None
    out = RotorParameters(path=path)
    for name in listed:
        if not copy.existJointName(name):
            continue
        iv = copy.joints[copy.getJointId(name)].idx_v
        out.rotor_inertia[name] = float(copy.rotorInertia[iv])
        out.gear_ratio[name] = float(copy.rotorGearRatio[iv])
    return out


def transmission_reductions(root: ET.Element) -> dict[str, float]:
    """Gear ratio of each joint with a URDF ``<transmission>``: the product of the
    ``mechanicalReduction`` values under the transmission (its actuator's, or the transmission's
    own in the old format), for transmissions with one joint."""
    out: dict[str, float] = {}
    for tr in root.iter("transmission"):
        joints = [j.get("name") for j in tr.findall("joint")]
        values = [e.text for e in tr.iter("mechanicalReduction")]
        if len(joints) != 1 or not values:
            continue
        try:
            ratio = float(np.prod([float(str(v).strip()) for v in values]))
        except ValueError:
            raise RobotDescriptionError(
                f"<transmission name={tr.get('name')!r}>: mechanicalReduction {values} is not a "
                "number"
            ) from None
        out[str(joints[0])] = ratio
    return out
