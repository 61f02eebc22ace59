"""Benchmark gait solves: NLP sizes, build and solve times, variants, derivative cache.

Solves the four standard points (walk and run at 0.4 m/s, f_h = 0.01 m, rigid and soft)
--repeats times from the default guess with the gait solver's staged solve (soft: seeded by the
rigid gait of the same stride, the soft solve timed alone; the first repeat creates the
solvers, later ones reuse them), then a solve warm-started from 0.38 m/s; compares implicit vs
explicit dynamics, SX vs MX graphs, MUMPS vs SPRAL, collocation degree and mesh on the rigid
walk; and measures the start-up of two fresh processes sharing a derivative cache
($BIPED_OPT_CACHE).  Prints tables and writes JSON (see biped_opt.bench).

examples:
  biped-opt bench --out bench.json
  biped-opt bench --out quick.json --repeats 1 --intervals 10 4 --points walk/rigid
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from biped_opt.commands._options import (
    add_discretisation_arguments,
    add_robot_arguments,
    intervals_from_args,
    robot_name,
)

NAME = "bench"
HELP = "benchmark gait solves (sizes, timings, variants, derivative cache) and write JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt bench``."""
    parser.add_argument("--out", type=Path, required=True, help="JSON file to write")
    add_robot_arguments(parser)
    parser.add_argument("--repeats", type=int, default=3, help="solves per point (default 3)")
    add_discretisation_arguments(parser, backend=False, max_iter=False)
    parser.add_argument(
        "--soft-max-iter",
        type=int,
        default=1500,
        help="IPOPT iteration cap of each soft solve stage (default 1500, as the gait solver)",
    )
    parser.add_argument(
        "--points",
        nargs="+",
        default=None,
        metavar="GAIT/ACTUATION",
        help="subset of walk/rigid walk/soft run/rigid run/soft (default: all four)",
    )
    parser.add_argument("--no-comparisons", action="store_true", help="skip the variants")
    parser.add_argument("--no-cache", action="store_true", help="skip the cache measurement")
    parser.add_argument(
        "--codegen",
        action="store_true",
        help="add the C code-generation variant (gcc on the expanded NLP: many minutes)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark, print the tables, write the JSON; exit 0."""
    from biped_opt.bench import STANDARD_POINTS, BenchConfig, format_table, run_benchmark
    from biped_opt.errors import ProblemDefinitionError
    from biped_opt.gaits.builder import GaitOptions

    _refuse_robot_options(args)
    points = STANDARD_POINTS
    if args.points:
        points = tuple(tuple(p.split("/", 1)) for p in args.points)
        bad = [p for p in points if p not in STANDARD_POINTS]
        if bad:
            raise ProblemDefinitionError(
                f"unknown points {['/'.join(p) for p in bad]}; valid:"
                f" {['/'.join(p) for p in STANDARD_POINTS]}"
            )
    intervals = intervals_from_args(args)
    cfg = BenchConfig(
        robot=robot_name(args),
        repeats=args.repeats,
        options=GaitOptions(intervals=intervals, degree=args.degree),
        soft_max_iter=args.soft_max_iter,
        points=points,
        comparisons=not args.no_comparisons,
        codegen=args.codegen,
        cache=not args.no_cache,
    )
    report = run_benchmark(cfg, log=lambda m: print(m, flush=True))
    print(format_table(report))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1, default=str))
    print(f"wrote {args.out}")
    return 0


def _refuse_robot_options(args: argparse.Namespace) -> None:
    """The benchmark loads ``--robot`` as its files describe it: other robot options are
    refused rather than ignored."""
    from biped_opt.errors import ProblemDefinitionError

    given = [
        "--" + name.replace("_", "-")
        for name in ("foot", "pair", "srdf", "motor_inertia", "motor_damping", "torque_limit")
        if getattr(args, name, None)
    ] + (["--sagittal-reduction"] if args.sagittal is not None else [])
    if given:
        raise ProblemDefinitionError(
            f"bench measures --robot as its files describe it and does not take {given}; "
            "give the feet, pairs and actuator data in the robot's URDF (<biped_opt:actuator>) "
            "or solve with biped-opt solve, which takes them all"
        )
