"""Command-line options shared by the commands: the mesh and modelling choices of the commands
that solve gaits (solve, study, bench) and the robot options of every command.

The robot option strings become :func:`biped_opt.load_robot` keywords in
:mod:`biped_opt.model.robot_spec`; this module holds their argparse part.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from biped_opt.errors import RobotDescriptionError
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import DEFAULT_SOLVER
from biped_opt.model.loader import load_robot
from biped_opt.model.robot import Robot
from biped_opt.model.robot_spec import FOOT_SYNTAX, PAIR_SYNTAX, robot_arguments
from biped_opt.results.robot import load_result_robot
from biped_opt.vocabulary import Backend, RefineOrder, RotorInertia

DEGREES = (1, 2, 3, 4, 5)
"""Collocation degrees accepted on the command line: those the transcription is tested with
(casadi has points up to 9, but degrees above 5 are untested and slow to solve)."""


def positive_seconds(text: str) -> float:
    """argparse type of a time limit: a positive finite number of seconds."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text}")
    return value


def add_discretisation_arguments(
    parser: argparse.ArgumentParser, backend: bool = True, max_iter: bool = True
) -> None:
    """Add ``--intervals N1 N2``, ``--degree`` and optionally ``--max-iter`` and ``--backend``."""
    parser.add_argument(
        "--intervals",
        type=int,
        nargs=2,
        default=None,
        metavar=("N1", "N2"),
        help="collocation intervals of the two phases (default: walk 24 8, run 6 30)",
    )
    parser.add_argument(
        "--degree",
        type=int,
        default=3,
        choices=DEGREES,
        help="collocation degree c (1-5: the degrees the transcription is tested with)",
    )
    if max_iter:
        parser.add_argument(
            "--max-iter",
            type=int,
            default=DEFAULT_SOLVER.max_iter,
            help=f"IPOPT iteration cap (default {DEFAULT_SOLVER.max_iter})",
        )
    if backend:
        parser.add_argument(
            "--backend",
            choices=[b.value for b in Backend],
            default=Backend.AUTO.value,
            help="symbolic dynamics: pinocchio.casadi when installed (auto), or the built-in port",
        )


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the modelling choices the paper leaves open: ``--rotor-inertia``,
    ``--velocity-limit``, ``--min-phase-fraction``, ``--foot-length-scale`` and
    ``--spring-resolution`` (see :class:`GaitOptions`)."""
    parser.add_argument(
        "--rotor-inertia",
        choices=[r.value for r in RotorInertia],
        default=RotorInertia.LINK.value,
        help="rigid actuation: the motor inertia turns with the driven link (link, the paper's "
        "model) or is a joint armature (armature, right for a high-ratio gearbox)",
    )
    parser.add_argument(
        "--velocity-limit",
        type=float,
        default=None,
        metavar="RAD_S",
        help="speed bound of every joint and motor [rad/s] (inf: none; default: the URDF's "
        "<limit velocity>, 10 rad/s on SoftLegs; the paper gives no value)",
    )
    parser.add_argument(
        "--min-phase-fraction",
        type=float,
        default=GaitOptions.min_phase_fraction,
        metavar="F",
        help="shortest phase as a fraction of the half period, in (0, 0.5) "
        f"(default {GaitOptions.min_phase_fraction})",
    )
    parser.add_argument(
        "--foot-length-scale",
        type=float,
        default=GaitOptions.foot_length_scale,
        metavar="S",
        help="factor > 0 on the heel and toe offsets of the flat feet: the centre-of-pressure "
        "range and the clearance points scale with it, mass and inertia do not (default 1: "
        "the URDF's feet)",
    )
    parser.add_argument(
        "--spring-resolution",
        type=_resolution,
        default=GaitOptions.resolution,
        metavar="TOL",
        help="soft actuation: the stiffness is capped so that the fastest spring mode is "
        "advanced with a relative error <= TOL per collocation interval, in (0, 1), or none "
        f"(default {GaitOptions.resolution:g}; the paper gives none; a looser TOL raises the "
        "cap, the re-simulation and --refine still judge the result)",
    )


def _resolution(text: str) -> float | None:
    """``--spring-resolution``: a number in (0, 1), or ``none``."""
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (0.0 < value < 1.0):
        raise argparse.ArgumentTypeError(
            f"expected a relative error in (0, 1) or 'none' (no stiffness cap), got {text!r}"
        )
    return value


def model_options_from_args(args: argparse.Namespace) -> dict:
    """The :class:`GaitOptions` fields of :func:`add_model_arguments`."""
    return {
        "rotor_inertia": args.rotor_inertia,
        "velocity_limit": args.velocity_limit,
        "min_phase_fraction": args.min_phase_fraction,
        "foot_length_scale": args.foot_length_scale,
        "resolution": args.spring_resolution,
    }


def intervals_from_args(args: argparse.Namespace) -> tuple[int, int] | None:
    """The ``--intervals`` pair, or None for the gait defaults."""
    return tuple(args.intervals) if args.intervals else None


# ------------------------------------------------------------------------------------ robot

ROBOT_HELP = (
    "built-in robot name (softlegs, pointfoot_biped), URDF path, or example-robot-data robot "
    "name (default: softlegs)"
)
JOINT_VALUE = "VALUE|JOINT=VALUE"
ACTUATOR_OPTIONS = (
    ("--motor-inertia", "motor inertia reflected to the joint [kg m^2]"),
    ("--motor-damping", "viscous motor damping [N m s/rad]"),
    ("--torque-limit", "symmetric torque limit [N m]"),
)
"""The actuator options: flag and what its value is."""


def add_refine_order_argument(parser: argparse.ArgumentParser) -> None:
    """``--refine-order``: what each mesh refinement round raises first
    (:class:`~biped_opt.vocabulary.RefineOrder`)."""
    parser.add_argument(
        "--refine-order",
        choices=[o.value for o in RefineOrder],
        default=RefineOrder.AUTO.value,
        help="what each mesh refinement round raises first: 'degree' (to 5, then twice the "
        "intervals), 'intervals' (twice the intervals at the given degree) or 'auto' (the "
        "default: intervals for a soft run, degree for every other gait)",
    )


def add_robot_arguments(parser: argparse.ArgumentParser, positional: bool = False) -> None:
    """Add the robot options every command spells the same way.

    ``--robot``, ``--foot``, ``--pair``, ``--sagittal-reduction``, ``--srdf``, the actuator
    options ``--motor-inertia``, ``--motor-damping``, ``--torque-limit`` (each one value for
    every actuator, and/or ``JOINT=VALUE`` repeated) and ``--loop-lever-scale``.
    ``positional`` also accepts the robot as an optional positional ROBOT (``biped-opt describe
    softlegs``), the same as ``--robot``.
    """
    group = parser.add_argument_group(
        "robot",
        "the same on every command; actuator values: options > --srdf > URDF "
        "<biped_opt:actuator> (or <transmission> reduction) > URDF <limit effort>, 0",
    )
    if positional:
        group.add_argument(
            "robot_positional", nargs="?", default=None, metavar="ROBOT", help="same as --robot"
        )
    group.add_argument("--robot", default=None, metavar="ROBOT", help=ROBOT_HELP)
    group.add_argument(
        "--foot",
        action="append",
        default=None,
        metavar=FOOT_SYNTAX,
        help="name a foot frame (give both sides); default: frames <side>_sole/_heel/_toe",
    )
    group.add_argument(
        "--pair",
        action="append",
        default=None,
        metavar=PAIR_SYNTAX,
        help="left/right joint pair (repeat for each; J:J for a mid-plane joint); "
        "default: derived from left/right in the joint names",
    )
    group.add_argument(
        "--sagittal-reduction",
        dest="sagittal",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="lock the joints that leave the x-z plane (default: on for example-robot-data)",
    )
    group.add_argument(
        "--srdf",
        default=None,
        metavar="FILE",
        help="SRDF with <rotor_params> (read by pinocchio.loadRotorParameters): motor inertia "
        "= rotor inertia x gear ratio^2 [kg m^2]",
    )
    for flag, what in ACTUATOR_OPTIONS:
        group.add_argument(
            flag,
            action="append",
            default=None,
            metavar=JOINT_VALUE,
            help=f"{what}: one value for every actuator, or JOINT=VALUE (repeat)",
        )
    group.add_argument(
        "--loop-lever-scale",
        type=float,
        default=None,
        metavar="S",
        help="factor > 0 on the output lever of every <constraint> loop (SoftLegs: the ankle "
        "four-bar's foot lever; the foot then turns 1/S times as fast as the crank); default 1, "
        "the URDF's linkage",
    )


def robot_name(args: argparse.Namespace) -> str:
    """The robot of :func:`add_robot_arguments`' options (``--robot`` or the positional)."""
    flag, pos = getattr(args, "robot", None), getattr(args, "robot_positional", None)
    if flag is not None and pos is not None and flag != pos:
        raise RobotDescriptionError(
            f"robot given twice: ROBOT {pos!r} and --robot {flag!r}; give one of them"
        )
    return flag or pos or "softlegs"


def _absolute(text: str | None) -> str | None:
    """An existing file's absolute path; anything else unchanged."""
    return str(Path(text).expanduser().resolve()) if text and Path(text).is_file() else text


def robot_options(args: argparse.Namespace) -> dict[str, Any]:
    """The robot options as JSON-able strings (``result.json``'s ``robot_args``).

    File paths (robot, SRDF) are made absolute so that the robot loads from any directory."""
    return {
        "robot": _absolute(robot_name(args)),
        "foot": getattr(args, "foot", None),
        "pair": getattr(args, "pair", None),
        "sagittal": getattr(args, "sagittal", None),
        "srdf": _absolute(getattr(args, "srdf", None)),
        "motor_inertia": getattr(args, "motor_inertia", None),
        "motor_damping": getattr(args, "motor_damping", None),
        "torque_limit": getattr(args, "torque_limit", None),
        "loop_lever_scale": getattr(args, "loop_lever_scale", None),
    }


def load_robot_from_options(options: dict[str, Any]) -> Robot:
    """Load the robot described by :func:`robot_options` (also reads older ``robot_args``
    without the actuator keys)."""
    kwargs = robot_arguments(
        options.get("foot"),
        options.get("pair"),
        options.get("sagittal"),
        options.get("srdf"),
        options.get("motor_inertia"),
        options.get("motor_damping"),
        options.get("torque_limit"),
        options.get("loop_lever_scale"),
    )
    return load_robot(options.get("robot") or "softlegs", **kwargs)


def load_robot_from_args(args: argparse.Namespace) -> Robot:
    """Load the robot named by the options of :func:`add_robot_arguments`."""
    return load_robot_from_options(robot_options(args))


def robot_for_result(args: argparse.Namespace, meta: dict, folder=None) -> Robot:
    """The robot of a saved result: the command's robot options when ``--robot`` (or the
    positional ROBOT) is given, else the robot the result records
    (:func:`biped_opt.results.robot.load_result_robot`).  For commands that read results
    (``play``): they add :func:`add_robot_arguments` and call this."""
    if getattr(args, "robot", None) or getattr(args, "robot_positional", None):
        return load_robot_from_args(args)
    return load_result_robot(meta, "." if folder is None else folder)
