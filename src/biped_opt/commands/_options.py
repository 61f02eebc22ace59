"""Command-line options shared by the commands that solve gaits (solve, study, bench)."""

from __future__ import annotations

import argparse

from biped_opt.dynamics import RotorInertia
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import DEFAULT_SOLVER

DEGREES = (1, 2, 3, 4, 5)
"""Collocation degrees accepted on the command line: those the transcription is tested with
(casadi has points up to 9, but degrees above 5 are untested and slow to solve)."""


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
            choices=("auto", "pinocchio", "builtin"),
            default="auto",
            help="symbolic dynamics: pinocchio.casadi when installed (auto), or the built-in port",
        )


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the modelling choices the paper leaves open: ``--rotor-inertia``,
    ``--velocity-limit`` and ``--min-phase-fraction`` (see :class:`GaitOptions`)."""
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


def model_options_from_args(args: argparse.Namespace) -> dict:
    """The :class:`GaitOptions` fields of :func:`add_model_arguments`."""
    return {
        "rotor_inertia": args.rotor_inertia,
        "velocity_limit": args.velocity_limit,
        "min_phase_fraction": args.min_phase_fraction,
    }


def intervals_from_args(args: argparse.Namespace) -> tuple[int, int] | None:
    """The ``--intervals`` pair, or None for the gait defaults."""
    return tuple(args.intervals) if args.intervals else None
