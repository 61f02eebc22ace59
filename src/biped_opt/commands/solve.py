"""Optimise one walking or running half cycle and write result.json + result.npz.

With no option this solves the default case: SoftLegs, soft (series-elastic) walking at
0.4 m/s with a swing-foot clearance of 0.01 m, into ./out/walk-soft-0.40-0.010.

The cost is the Cost of Transport of the paper's eq. (7); speed and step length follow the
stride law eq. (14); the switching time is free.  Soft actuation optimises one stiffness per
joint pair (the same on both legs).  Without --warm-start a soft gait is seeded by the rigid
gait of the same stride.  The exit status is 0 when IPOPT converged, 1 otherwise (the result is
written either way, with its status).

examples:
  biped-opt solve
  biped-opt solve --gait run --actuation rigid --speed 0.5 --clearance 0.02
  biped-opt solve --robot my_biped.urdf --foot left=l_foot --foot right=r_foot \\
      --pair hip_l:hip_r --pair knee_l:knee_r --actuation rigid
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from biped_opt.commands._options import (
    add_discretisation_arguments,
    add_model_arguments,
    intervals_from_args,
    model_options_from_args,
)
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.refine import solve_resolved
from biped_opt.gaits.solve import DEFAULT_SOLVER, GaitRequest, solve_gait
from biped_opt.gaits.verify import CONSISTENT_DRIFT
from biped_opt.model.cli_options import add_robot_arguments, load_robot_from_args

NAME = "solve"
HELP = "optimise a walking or running gait (writes result.json and result.npz)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt solve``."""
    add_robot_arguments(parser, positional=False)
    parser.add_argument("--gait", choices=("walk", "run"), default="walk")
    parser.add_argument("--actuation", choices=("rigid", "soft"), default="soft")
    parser.add_argument("--speed", type=float, default=0.4, help="forward speed [m/s]")
    parser.add_argument(
        "--clearance", type=float, default=0.01, help="swing-foot clearance f_h [m]"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default ./out/<gait>-<actuation>-<speed>-<clearance>)",
    )
    add_discretisation_arguments(parser)
    add_model_arguments(parser)
    parser.add_argument("--warm-start", type=Path, default=None, help="result folder to start from")
    parser.add_argument(
        "--no-verify", action="store_true", help="skip the numeric re-simulation check"
    )
    parser.add_argument(
        "--no-refine",
        action="store_true",
        help="solve on the given mesh only (default: refine the mesh until no stiffness sits on "
        "a mesh-derived cap and the re-simulation drift is <= 1e-3)",
    )


def default_out(args: argparse.Namespace) -> Path:
    """./out/<gait>-<actuation>-<speed>-<clearance>."""
    return Path("out") / f"{args.gait}-{args.actuation}-{args.speed:.2f}-{args.clearance:.3f}"


def run(args: argparse.Namespace) -> int:
    """Solve, save, print a summary; exit 0 when converged."""
    from dataclasses import replace

    from biped_opt.result_io import check_output_folder, save_or_rescue
    from biped_opt.result_robot import check_warm_start
    from biped_opt.results import GaitResult

    robot = load_robot_from_args(args)
    out = check_output_folder(args.out or default_out(args))
    options = GaitOptions(
        intervals=intervals_from_args(args),
        degree=args.degree,
        backend=args.backend,
        **model_options_from_args(args),
    )
    warm = GaitResult.load(args.warm_start) if args.warm_start else None
    if warm is not None:
        check_warm_start(warm.meta, robot, str(args.warm_start), args.actuation)
    request = GaitRequest(args.gait, args.actuation, args.speed, args.clearance)
    print(
        f"solving {args.gait} ({args.actuation}) of {robot.name} at {args.speed} m/s, "
        f"f_h = {args.clearance} m ...",
        flush=True,
    )
    solver = replace(DEFAULT_SOLVER, max_iter=args.max_iter)
    if args.no_refine or args.no_verify:
        result = solve_gait(
            robot, request, options, solver, warm_start=warm, verify=not args.no_verify
        )
    else:
        result = solve_resolved(robot, request, options, solver, warm_start=warm)
    save_or_rescue(result.save, out)
    m = result.meta
    keys = ("status", "ipopt_status", "cot", "stiffness", "switch_time", "iterations")
    keys += ("solve_time_s",)
    print(json.dumps({k: m[k] for k in keys}, indent=2))
    if "verification" in m:
        v = m["verification"]
        drift = v.get("resim_drift_local")
        print(
            f"verification: local re-simulation drift {drift:.2e}, "
            f"fine-grid defect {v.get('fine_defect_max'):.2e}"
        )
        if drift is not None and drift > CONSISTENT_DRIFT:
            print(
                f"warning: re-simulating the solved controls drifts by {drift:.2g} (worst state "
                f"{v.get('resim_local_worst_state')}) within one interval: this gait is not "
                "dynamically consistent on this mesh; use more --intervals",
                file=sys.stderr,
            )
    print(f"written {out / 'result.json'} and {out / 'result.npz'}")
    return 0 if result.success else 1
