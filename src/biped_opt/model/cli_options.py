"""Robot options shared by the CLI commands: ``ROBOT``, ``--foot``, ``--pair``, ``--sagittal``.

A command module calls :func:`add_robot_arguments` in its ``add_arguments`` and
:func:`load_robot_from_args` in its ``run``::

    biped-opt describe tests/data/pointfoot_biped.urdf \\
        --foot left=foot_a --foot right=foot_b --pair hip_a:hip_b --pair knee_a:knee_b
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from biped_opt.errors import RobotDescriptionError, SymmetryError
from biped_opt.model.robot import FootSpec, Robot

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
) -> dict[str, Any]:
    """Keyword arguments of :func:`biped_opt.load_robot` from the CLI option strings."""
    kwargs: dict[str, Any] = {}
    if feet:
        kwargs["feet"] = [parse_foot(f) for f in feet]
    if pairs:
        kwargs["joint_pairs"] = [parse_pair(p) for p in pairs]
    if sagittal is not None:
        kwargs["sagittal_reduction"] = sagittal
    return kwargs


def add_robot_arguments(parser: argparse.ArgumentParser, positional: bool = True) -> None:
    """Add ``ROBOT`` (or ``--robot``), ``--foot``, ``--pair`` and ``--sagittal-reduction``."""
    help_robot = (
        "built-in robot name (softlegs), URDF path, or example-robot-data robot name "
        "(default: softlegs)"
    )
    if positional:
        parser.add_argument(
            "robot", nargs="?", default="softlegs", metavar="ROBOT", help=help_robot
        )
    else:
        parser.add_argument("--robot", default="softlegs", metavar="ROBOT", help=help_robot)
    parser.add_argument(
        "--foot",
        action="append",
        default=None,
        metavar=FOOT_SYNTAX,
        help="name a foot frame (give both sides); default: frames <side>_sole/_heel/_toe",
    )
    parser.add_argument(
        "--pair",
        action="append",
        default=None,
        metavar=PAIR_SYNTAX,
        help="left/right joint pair (repeat for each; J:J for a mid-plane joint); "
        "default: derived from left/right in the joint names",
    )
    parser.add_argument(
        "--sagittal-reduction",
        dest="sagittal",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="lock the joints that leave the x-z plane (default: on for example-robot-data)",
    )


def load_robot_from_args(args: argparse.Namespace) -> Robot:
    """Load the robot named by the options of :func:`add_robot_arguments`."""
    from biped_opt.model.loader import load_robot

    kwargs = robot_arguments(
        getattr(args, "foot", None), getattr(args, "pair", None), getattr(args, "sagittal", None)
    )
    return load_robot(args.robot, **kwargs)
