"""Command-line options shared by the commands that solve gaits (solve, study, bench)."""

from __future__ import annotations

import argparse

from biped_opt.gaits.solve import DEFAULT_SOLVER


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
    parser.add_argument("--degree", type=int, default=3, help="collocation degree c")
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


def intervals_from_args(args: argparse.Namespace) -> tuple[int, int] | None:
    """The ``--intervals`` pair, or None for the gait defaults."""
    return tuple(args.intervals) if args.intervals else None
