"""Robot specification strings -> :func:`biped_opt.load_robot` keyword arguments.

A robot is written down as text in ``result.json``'s ``robot_args`` and in a study's settings, so
that it can be loaded again.  The strings are those the CLI's robot options take (``--foot``,
``--pair``, ``--sagittal-reduction``, ``--srdf``, ``--motor-inertia``, ``--motor-damping``,
``--torque-limit``, ``--loop-lever-scale``; the argparse part is
:mod:`biped_opt.commands._options`)::

    robot_arguments(["left=foot_a", "right=foot_b"], ["hip_a:hip_b", "knee_a:knee_b"])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from biped_opt.errors import RobotDescriptionError, SymmetryError
from biped_opt.model.actuators import parse_joint_values
from biped_opt.model.robot import FootSpec

__all__ = ["FOOT_SYNTAX", "PAIR_SYNTAX", "parse_foot", "parse_pair", "robot_arguments"]

FOOT_SYNTAX = "SIDE=FRAME[,heel=FRAME,toe=FRAME]"
PAIR_SYNTAX = "JOINT_A:JOINT_B"


def parse_foot(text: str) -> FootSpec:
    """``"left=FRAME"`` (point foot) or ``"left=FRAME,heel=H,toe=T"`` (flat foot) -> FootSpec."""
    side, sep, rest = text.partition("=")
    side = side.strip().lower()
    if not sep or side not in ("left", "right") or not rest.strip():
        raise RobotDescriptionError(
            f"--foot {text!r}: expected {FOOT_SYNTAX} with SIDE left or right, e.g. "
            "--foot left=lfoot or --foot left=l_sole,heel=l_heel,toe=l_toe"
        )
    parts = [p.strip() for p in rest.split(",")]
    frame, extra = parts[0], parts[1:]
    keys: dict[str, str] = {}
    for item in extra:
        key, sep2, value = item.partition("=")
        if not sep2 or key not in ("heel", "toe") or not value or key in keys:
            raise RobotDescriptionError(
                f"--foot {text!r}: {item!r} is not heel=FRAME or toe=FRAME (each at most once); "
                f"syntax {FOOT_SYNTAX}"
            )
        keys[key] = value
    return FootSpec(side, frame, keys.get("heel"), keys.get("toe"))  # type: ignore[arg-type]


def parse_pair(text: str) -> tuple[str, str]:
    """``"JOINT_A:JOINT_B"`` -> ``(JOINT_A, JOINT_B)`` (``J:J`` marks a mid-plane joint)."""
    a, sep, b = text.partition(":")
    if not sep or not a.strip() or not b.strip() or ":" in b:
        raise SymmetryError(
            f"--pair {text!r}: expected {PAIR_SYNTAX}, e.g. --pair hip_a:hip_b "
            "(a joint on the mid-plane: --pair waist:waist)"
        )
    return a.strip(), b.strip()


def robot_arguments(
    feet: Sequence[str] | None = None,
    pairs: Sequence[str] | None = None,
    sagittal: bool | None = None,
    srdf: str | None = None,
    motor_inertia: Sequence[str] | None = None,
    motor_damping: Sequence[str] | None = None,
    torque_limit: Sequence[str] | None = None,
    loop_lever_scale: float | None = None,
) -> dict[str, Any]:
    """Keyword arguments of :func:`biped_opt.load_robot` from the CLI option strings.

    The actuator values are ``["VALUE"]`` (every actuator) and/or ``["JOINT=VALUE", ...]``
    (see :func:`biped_opt.model.actuators.parse_joint_values`); ``loop_lever_scale`` None or 1
    leaves the URDF's loops as they are."""
    kwargs: dict[str, Any] = {}
    if feet:
        kwargs["feet"] = [parse_foot(f) for f in feet]
    if pairs:
        kwargs["joint_pairs"] = [parse_pair(p) for p in pairs]
    if sagittal is not None:
        kwargs["sagittal_reduction"] = sagittal
    if srdf:
        kwargs["srdf"] = srdf
    for name, items in (
        ("motor_inertia", motor_inertia),
        ("motor_damping", motor_damping),
        ("torque_limit", torque_limit),
    ):
        values = parse_joint_values("--" + name.replace("_", "-"), items)
        if values is not None:
            kwargs[name] = values
    if loop_lever_scale is not None and float(loop_lever_scale) != 1.0:
        kwargs["loop_lever_scale"] = float(loop_lever_scale)
    return kwargs
