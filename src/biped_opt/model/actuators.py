"""Actuator parameters of a robot: where torque limit, motor inertia and damping come from.

Each value of each actuated joint is taken from the first of these sources that gives it:

1. **overrides** given when loading (``load_robot(motor_inertia=..., motor_damping=...,
   torque_limit=...)``, CLI ``--motor-inertia``, ``--motor-damping``, ``--torque-limit``): one
   value for every actuator, or a value per joint (a per-joint value beats the common one);
2. **an SRDF's** ``<rotor_params>`` (``load_robot(srdf=...)``, CLI ``--srdf``), read by
   Pinocchio's own ``pinocchio.loadRotorParameters``: rotor inertia ``I_r`` [kg m^2] (the
   ``mass`` attribute) and gear ratio ``n``; the motor inertia seen by the joint is the
   reflected inertia ``I_r n^2``;
3. **the URDF's** ``<biped_opt:actuator>`` element: ``torque_limit``, ``motor_inertia``
   (already reflected to the joint), ``motor_damping``, or ``rotor_inertia`` with the gear ratio
   of the element's ``gear_ratio`` or, failing that, of the joint's ``<transmission>``
   (``mechanicalReduction``);
4. **the URDF's** ``<limit effort>`` for the torque limit; 0 for motor inertia and damping.

Every :class:`~biped_opt.model.robot.ActuatorSpec` records in ``sources`` where each of its
values came from (``biped-opt describe`` prints it).  A zero motor inertia is allowed for rigid
actuation (:func:`zero_inertia_warning` says so) and refused for series-elastic actuation
(:func:`require_motor_inertia`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from biped_opt.errors import RobotDescriptionError, UnknownNameError
from biped_opt.model.planar import BASE_JOINTS
from biped_opt.model.robot import ActuatorSpec
from biped_opt.model.rotors import RotorParameters, read_rotor_parameters, transmission_reductions
from biped_opt.model.urdf_extensions import ActuatorElement, UrdfDescription

__all__ = [
    "COMMON",
    "FIX_OPTIONS",
    "ActuatorOverrides",
    "RotorParameters",
    "parse_joint_values",
    "read_rotor_parameters",
    "require_motor_inertia",
    "resolve_actuators",
    "transmission_reductions",
    "zero_inertia_joints",
    "zero_inertia_warning",
]

QUANTITIES = ("torque_limit", "motor_inertia", "motor_damping")
"""The three values of an actuator, in the order of :class:`ActuatorSpec`."""

OPTION_FLAGS = {q: "--" + q.replace("_", "-") for q in QUANTITIES}
"""CLI option of each value (``load_robot`` keyword: the value's name)."""

FIX_OPTIONS = (
    "--motor-inertia VALUE (every actuator) or --motor-inertia JOINT=VALUE (repeat), "
    "--srdf FILE with <rotor_params> (reflected inertia = rotor inertia x gear ratio^2), or a "
    '<biped_opt:actuator joint="..." motor_inertia="..."/> element in the URDF; in Python '
    "load_robot(..., motor_inertia=VALUE or {JOINT: VALUE}, srdf=FILE)"
)
"""How a user gives motor inertia (named in warnings and errors)."""

JointValues = float | Mapping[str, float] | None
"""One value for every actuator, a value per joint name (the key :data:`COMMON` for every joint
not named), or None (not given)."""

COMMON = "*"
"""Key of a per-joint mapping that gives the value of every joint it does not name."""


@dataclass(frozen=True)
class ActuatorOverrides:
    """Values given when loading; each a float (all actuators), a mapping joint -> value, or
    None.  torque_limit [N m], motor_inertia [kg m^2] (reflected), motor_damping [N m s/rad]."""

    torque_limit: JointValues = None
    motor_inertia: JointValues = None
    motor_damping: JointValues = None

    def value(self, quantity: str, joint: str) -> float | None:
        """The override of ``quantity`` for ``joint``, or None."""
        given = getattr(self, quantity)
        if given is None:
            return None
        if isinstance(given, Mapping):
            value = given.get(joint, given.get(COMMON))
            return None if value is None else float(value)
        return float(given)

    def joints(self) -> set[str]:
        """Every joint named by a per-joint value."""
        out: set[str] = set()
        for q in QUANTITIES:
            given = getattr(self, q)
            if isinstance(given, Mapping):
                out.update(j for j in given if j != COMMON)
        return out


def _check(joint: str, values: dict[str, float], where: str) -> None:
    bad = {q: v for q, v in values.items() if not math.isfinite(v) or v < 0}
    if bad or values["torque_limit"] <= 0:
        raise RobotDescriptionError(
            f"{where}: actuator of {joint!r} has {values}; valid: torque_limit > 0, "
            "motor_inertia and motor_damping >= 0, all finite"
        )


def _element_values(
    element: ActuatorElement | None, ratio_tr: float | None
) -> dict[str, tuple[float, str]]:
    """Values an ``<biped_opt:actuator>`` element gives, with their source labels."""
    out: dict[str, tuple[float, str]] = {}
    if element is None:
        return out
    tag = "URDF <biped_opt:actuator>"
    if element.torque_limit is not None:
        out["torque_limit"] = (element.torque_limit, tag)
    if element.motor_damping is not None:
        out["motor_damping"] = (element.motor_damping, tag)
    rotor = getattr(element, "rotor_inertia", None)
    if element.motor_inertia is not None and rotor is not None:
        raise RobotDescriptionError(
            f"<biped_opt:actuator joint={element.joint!r}> gives both motor_inertia (reflected) "
            "and rotor_inertia; give one of them"
        )
    if element.motor_inertia is not None:
        out["motor_inertia"] = (element.motor_inertia, tag)
    elif rotor is not None:
        gear = getattr(element, "gear_ratio", None)
        n, origin = (gear, "gear_ratio") if gear is not None else (ratio_tr, "<transmission>")
        if n is None:
            n, origin = 1.0, "no gear ratio given"
        out["motor_inertia"] = (rotor * n**2, f"{tag} rotor {rotor:.4g} x ({origin}) {n:.4g}^2")
    return out


def resolve_actuators(
    model: pin.Model,
    desc: UrdfDescription,
    locked: Sequence[str],
    overrides: ActuatorOverrides,
    srdf: str | Path | None,
    path: Path,
) -> tuple[list[str], list[ActuatorSpec]]:
    """Actuated joints in v order and their :class:`ActuatorSpec` (see the module docstring).

    Actuated joints: those of the ``<biped_opt:actuator>`` elements when the URDF has any
    (locked ones dropped), else every movable joint with a positive ``<limit effort>``.
    """
    moving = [model.names[j] for j in range(1, model.njoints) if model.names[j] not in BASE_JOINTS]
    effort = {n: float(model.effortLimit[model.joints[model.getJointId(n)].idx_v]) for n in moving}
    elements = {a.joint: a for a in desc.actuators if a.joint not in locked}
    for name in elements:
        if name not in moving:
            raise RobotDescriptionError(
                f"{path}: <biped_opt:actuator joint={name!r}> names a joint that does not move "
                f"(fixed or base); movable joints: {', '.join(moving)}"
            )
    actuated = [n for n in moving if (n in elements if desc.actuators else effort[n] > 0.0)]
    unknown = overrides.joints() - set(actuated)
    if unknown:
        raise UnknownNameError("actuated joint", sorted(unknown)[0], actuated)
    rotors = read_rotor_parameters(model, srdf) if srdf is not None else None
    reductions = transmission_reductions(desc.root)
    specs = []
    for joint in actuated:
        given = _element_values(elements.get(joint), reductions.get(joint))
        if rotors is not None and joint in rotors.rotor_inertia:
            n, i_r = rotors.gear_ratio[joint], rotors.rotor_inertia[joint]
            given["motor_inertia"] = (
                rotors.reflected(joint),
                f"SRDF {rotors.path.name}: rotor {i_r:.4g} x gear {n:.4g}^2",
            )
        specs.append(_spec(joint, given, effort[joint], overrides, path))
    return actuated, specs


def _spec(
    joint: str,
    given: dict[str, tuple[float, str]],
    effort: float,
    overrides: ActuatorOverrides,
    path: Path,
) -> ActuatorSpec:
    """The spec of one joint: each value from the overrides, else ``given``, else the default."""
    defaults = {
        "torque_limit": (effort, "URDF <limit effort>"),
        "motor_inertia": (0.0, "default (none given)"),
        "motor_damping": (0.0, "default (none given)"),
    }
    values, sources = {}, {}
    for q in QUANTITIES:
        forced = overrides.value(q, joint)
        if forced is not None:
            value, source = forced, f"option {OPTION_FLAGS[q]}"
        else:
            value, source = given.get(q, defaults[q])
        values[q], sources[q] = float(value), source
    _check(joint, values, str(path))
    return ActuatorSpec(joint, **values, sources=sources)


def parse_joint_values(option: str, items: Sequence[str] | None) -> JointValues:
    """CLI values ``["VALUE"]`` or ``["JOINT=VALUE", ...]`` (mixed: VALUE for every other
    joint) -> float, ``{joint: value}`` (with :data:`COMMON` for the common value) or None."""
    if not items:
        return None
    common: float | None = None
    per_joint: dict[str, float] = {}
    for item in items:
        joint, sep, text = item.rpartition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or (sep and not joint.strip()):
            raise RobotDescriptionError(
                f"{option} {item!r}: expected a number or JOINT=NUMBER, e.g. {option} 0.02 or "
                f"{option} hip_a=0.02"
            )
        if not sep:
            if common is not None:
                raise RobotDescriptionError(
                    f"{option} given twice without a joint ({common} and {value}); give one "
                    f"common value and JOINT=VALUE for the others"
                )
            common = value
        else:
            per_joint[joint.strip()] = value
    if not per_joint:
        return common
    if common is not None:
        per_joint = {COMMON: common, **per_joint}
    return per_joint


def zero_inertia_joints(robot) -> list[str]:
    """Actuated joints of ``robot`` whose motor inertia is zero."""
    return [a.joint for a in robot.actuators if a.motor_inertia <= 0.0]


def zero_inertia_warning(robot) -> str | None:
    """A warning when some actuated joint has zero motor inertia (None otherwise)."""
    zero = zero_inertia_joints(robot)
    if not zero:
        return None
    return (
        f"warning: {len(zero)} actuated joint(s) of {robot.name!r} have zero motor inertia "
        f"({', '.join(zero)}); rigid costs depend strongly on it and soft actuation needs it. "
        f"Give it with {FIX_OPTIONS}"
    )


def require_motor_inertia(robot) -> None:
    """Raise a RobotDescriptionError naming the fixes when series-elastic actuation is
    impossible because an actuated joint has zero motor inertia (eq. (3) needs I > 0)."""
    zero = zero_inertia_joints(robot)
    if zero:
        raise RobotDescriptionError(
            f"soft (series-elastic) actuation needs a positive motor inertia on every actuator "
            f"(eq. (3)); {robot.name!r} has 0 on {', '.join(zero)}. Give it with {FIX_OPTIONS}"
        )
