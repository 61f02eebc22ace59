"""Benchmark the solver engine on the four standard points and write JSON.

Solves walk and run at 0.4 m/s, f_h = 0.01 m, rigid and soft, from the default guess with the
default engine and with the reference engine (whole-NLP derivatives on the expanded graph) in
the same run, and reports per point: IPOPT time (rigid seed included), iterations, seconds per
iteration, the function-evaluation share, IPOPT's own time, the solve warm-started from
0.38 m/s, the wall time of `biped-opt solve` in a fresh process with a warm and an empty cache,
the re-simulation drift, and the ratio reference / default of each time
(biped_opt.commands.benchmark).

--quick: one repeat, the reference without process and warm-start figures, no variants.

examples:
  biped-opt bench --quick --out quick.json
  biped-opt bench --out bench.json
  biped-opt bench --quick --out w.json --points walk/rigid --intervals 10 4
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
from biped_opt.commands.benchmark import (
    STANDARD_POINTS,
    BenchConfig,
    format_table,
    run_benchmark,
)
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions

NAME = "bench"
HELP = "benchmark the solver engine on the standard points (default vs reference) and write JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt bench``."""
    parser.add_argument("--out", type=Path, required=True, help="JSON file to write")
    add_robot_arguments(parser)
    parser.add_argument("--quick", action="store_true", help="the quick benchmark (see above)")
    parser.add_argument("--repeats", type=int, default=None, help="solves per point and variant")
    add_discretisation_arguments(parser, backend=False, max_iter=False)
    parser.add_argument(
        "--points",
        nargs="+",
        default=None,
        metavar="GAIT/ACTUATION",
        help="subset of walk/rigid walk/soft run/rigid run/soft (default: all four)",
    )
    parser.add_argument(
        "--no-reference", action="store_true", help="only the default engine (no ratios)"
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark, print the tables, write the JSON; exit 0."""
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
    kw = {
        "robot": robot_name(args),
        "options": GaitOptions(intervals=intervals_from_args(args), degree=args.degree),
        "points": points,
    }
    if args.repeats is not None:
        kw["repeats"] = args.repeats
    if args.no_reference:
        kw["variants"] = ("default",)
    cfg = BenchConfig.quick(**kw) if args.quick else BenchConfig(**kw)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    report = run_benchmark(cfg, log=lambda m: print(m, flush=True), partial=args.out)
    print(format_table(report))
    args.out.write_text(json.dumps(report, indent=1, default=str))
    print(f"wrote {args.out}")
    return 0


def _refuse_robot_options(args: argparse.Namespace) -> None:
    """The benchmark loads ``--robot`` as its files describe it: other robot options are
    refused rather than ignored."""
    given = [
        "--" + name.replace("_", "-")
        for name in ("foot", "pair", "srdf", "motor_inertia", "motor_damping", "torque_limit")
        if getattr(args, name, None)
    ] + (["--sagittal-reduction"] if args.sagittal is not None else [])
    if args.loop_lever_scale is not None:
        given.append("--loop-lever-scale")
    if given:
        raise ProblemDefinitionError(
            f"bench measures --robot as its files describe it and does not take {given}; "
            "give the feet, pairs and actuator data in the robot's URDF (<biped_opt:actuator>) "
            "or solve with biped-opt solve, which takes them all"
        )
