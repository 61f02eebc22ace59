"""Optimise one walking or running half cycle and write result.json + result.npz.

With no option this solves the default case: SoftLegs, soft (series-elastic) walking at
0.4 m/s with a swing-foot clearance of 0.01 m, into ./out/walk-soft-0.40-0.010.

The objective is eq. (7) of "Analysis of series elasticity in locomotion of a planar bipedal
robot", int ||u||^2 dt / (m g L) [N m s], which that paper calls Cost of Transport; result.json
keeps it as effort_cot (and cot, the same number) and adds mechanical_cot, the dimensionless
mechanical Cost of Transport (positive actuator work / (m g L)), to compare with published
values.  Speed and step length follow the stride law eq. (14); the switching time is free.
Soft actuation optimises one stiffness per joint pair and needs a positive motor inertia on
every actuator (--motor-inertia, --srdf or the URDF).  Without --warm-start a soft gait is
seeded by the rigid gait of the same stride; --warm-start takes a result of either actuation,
or a folder of results (a study folder, a folder of solve outputs: a gait library), of which it
takes the nearest converged result of the same gait (same actuation first, verified first, then
the nearest speed and clearance, then the lowest CoT; biped_opt.results.library).
With --refine the mesh is refined until no stiffness sits on a mesh-derived cap, the
re-simulation drift is <= 1e-3 and the loops close within 1e-8 m (biped_opt.gaits.refine;
minutes for a soft gait), with
--refine --mesh-check also until twice the intervals at the same degree change the result by
< 1 % (CoT) and < 5 % (stiffness).  Each round raises the degree to 5 first, then doubles the
intervals; a soft run doubles the intervals at its degree instead (--refine-order).  Without
--refine the verdict names a stiffness that sits on such a cap (then the stiffness and the cost
depend on the mesh).  `biped-opt study` refines by default.

Progress lines (stage, iteration, objective, constraint violation) go to stderr, at most one a
second (--quiet: none).  The last line is the verdict: optimal/acceptable/failed, verified or
not (local re-simulation drift <= 1e-2, loop gap when reported, fine-grid dynamics defect
<= 0.1 m g l), and the active bounds (switch time, stiffness, velocity and position limits).

exit status: 0 optimal and verified (or --no-verify), 1 failed (not converged), 2 invalid
input, 3 acceptable (IPOPT's acceptable level, verified), 4 converged but not verified; the
result is written in every case but 2.

examples:
  biped-opt solve
  biped-opt solve --gait run --actuation rigid --speed 0.5 --clearance 0.02
  biped-opt solve --robot my_biped.urdf --foot left=l_foot --foot right=r_foot \\
      --pair hip_l:hip_r --pair knee_l:knee_r --motor-inertia 0.02 --actuation rigid
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from biped_opt.commands._options import (
    add_discretisation_arguments,
    add_model_arguments,
    add_refine_order_argument,
    add_robot_arguments,
    intervals_from_args,
    load_robot_from_args,
    model_options_from_args,
    positive_seconds,
    robot_options,
)
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.metrics import gait_verdict
from biped_opt.gaits.refine import MESH_CHECK_ROUNDS, Refinement, solve_resolved
from biped_opt.gaits.solve import DEFAULT_SOLVER, GaitRequest, solve
from biped_opt.gaits.verify import CONSISTENT_DRIFT
from biped_opt.model.actuators import require_motor_inertia, zero_inertia_warning
from biped_opt.model.robot import Robot
from biped_opt.ocp.progress import ProgressPrinter, reporting
from biped_opt.ocp.time_budget import time_budget
from biped_opt.results import GaitResult
from biped_opt.results.files import RESULT_JSON, check_output_folder, save_or_rescue
from biped_opt.results.library import nearest_result
from biped_opt.results.robot import check_warm_start
from biped_opt.vocabulary import Actuation, Gait

NAME = "solve"
HELP = "optimise a walking or running gait (writes result.json and result.npz)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt solve``."""
    add_robot_arguments(parser)
    parser.add_argument("--gait", choices=[g.value for g in Gait], default=Gait.WALK.value)
    parser.add_argument(
        "--actuation", choices=[a.value for a in Actuation], default=Actuation.SOFT.value
    )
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
    parser.add_argument(
        "--warm-start",
        type=Path,
        default=None,
        metavar="FOLDER",
        help="result folder to start from, or a folder of results (e.g. a study folder): its "
        "nearest converged gait of the same kind",
    )
    parser.add_argument(
        "--no-verify", action="store_true", help="skip the numeric re-simulation check"
    )
    parser.add_argument(
        "--refine",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="refine the mesh until no stiffness sits on a mesh-derived cap, the "
        "re-simulation drift is <= 1e-3 and the loops close within 1e-8 m (default: solve on "
        "the given mesh only)",
    )
    parser.add_argument(
        "--mesh-check",
        action="store_true",
        help="with --refine: go on refining (in --refine-order) until "
        "twice the intervals at the same degree change the CoT by < 1 %% and every stiffness "
        "by < 5 %% (up to 4 rounds; tens of minutes for a soft gait)",
    )
    add_refine_order_argument(parser)
    parser.add_argument(
        "--time-limit",
        type=positive_seconds,
        default=None,
        metavar="SECONDS",
        help="stop the solver after SECONDS of wall time over all its calls (stages, retries, "
        "refinement rounds); the result is then written with status max_time",
    )
    parser.add_argument(
        "--quiet", action="store_true", help="no progress lines (the summary stays)"
    )


def default_out(args: argparse.Namespace) -> Path:
    """./out/<gait>-<actuation>-<speed>-<clearance>."""
    return Path("out") / f"{args.gait}-{args.actuation}-{args.speed:.2f}-{args.clearance:.3f}"


def _warm_start(args: argparse.Namespace, robot: Robot) -> GaitResult | None:
    """The --warm-start result: the folder itself when it is a result folder, else the nearest
    result of the library it holds (named on stderr)."""
    if args.warm_start is None:
        return None
    folder = args.warm_start.expanduser()
    if not (folder / RESULT_JSON).is_file() and folder.is_dir():
        entry = nearest_result(folder, robot, args.gait, args.actuation, args.speed, args.clearance)
        if not args.quiet:
            print(f"warm start: {entry.describe()}", file=sys.stderr, flush=True)
        folder = entry.folder
    warm = GaitResult.load(folder)
    # the robot must match; the actuation may differ (lift_across_actuations)
    check_warm_start(warm.meta, robot, str(folder))
    return warm


def run(args: argparse.Namespace) -> int:
    """Solve, save, print a summary and the verdict; the exit status is the verdict's."""
    if args.mesh_check and not (args.refine and not args.no_verify):
        raise ProblemDefinitionError(
            "--mesh-check refines the mesh further: give it with --refine (and without "
            "--no-verify, since the refinement judges the verified result)"
        )
    robot = load_robot_from_args(args)
    if args.actuation == Actuation.SOFT:
        require_motor_inertia(robot)
    out = check_output_folder(args.out or default_out(args))
    options = _gait_options(args)
    warm = _warm_start(args, robot)
    if zero_inertia_warning(robot):  # once the inputs are known to be valid
        print(zero_inertia_warning(robot), file=sys.stderr)
    if not args.quiet:
        print(
            f"solving {args.gait} ({args.actuation}) of {robot.name} at {args.speed} m/s, "
            f"f_h = {args.clearance} m ...",
            file=sys.stderr,
            flush=True,
        )
    result = _solve(robot, options, warm, args)
    result.meta["robot_args"] = robot_options(args)
    save_or_rescue(result.save, out)
    _print_summary(result.meta)
    print(f"written {out / 'result.json'} and {out / 'result.npz'}")
    line, code = gait_verdict(result.meta)
    print(line)
    return code


def _gait_options(args: argparse.Namespace) -> GaitOptions:
    return GaitOptions(
        intervals=intervals_from_args(args),
        degree=args.degree,
        backend=args.backend,
        **model_options_from_args(args),
    )


def _solve(
    robot: Robot, options: GaitOptions, warm: GaitResult | None, args: argparse.Namespace
) -> GaitResult:
    """One solve on the given mesh (verified unless --no-verify), or with --refine the solve on
    the refined mesh; progress lines unless --quiet."""
    solver = replace(DEFAULT_SOLVER, max_iter=args.max_iter)
    with reporting(None if args.quiet else ProgressPrinter()), time_budget(args.time_limit):
        if not args.refine or args.no_verify:
            problem = build_gait(
                robot, args.gait, args.actuation, args.speed, args.clearance, options
            )
            return solve(problem, solver, warm_start=warm, verify=not args.no_verify)
        request = GaitRequest(args.gait, args.actuation, args.speed, args.clearance)
        refinement = (
            Refinement(max_rounds=MESH_CHECK_ROUNDS, mesh_check=True, order=args.refine_order)
            if args.mesh_check
            else Refinement(order=args.refine_order)
        )
        return solve_resolved(robot, request, options, solver, warm, refinement)


def _print_summary(m: dict) -> None:
    keys = (
        "status",
        "ipopt_status",
        "effort_cot",
        "mechanical_cot",
        "positive_work",
        "stiffness",
        "switch_time",
        "iterations",
        "solve_time_s",
    )
    print(json.dumps({k: m.get(k) for k in keys}, indent=2))
    print(
        f"effort_cot = {m['effort_cot']:.4g} N m s (eq. (7), the objective); mechanical_cot = "
        f"{m['mechanical_cot']:.4g} (dimensionless, positive work {m['positive_work']:.4g} J "
        f"/ (m g L))"
    )
    v = m.get("verification")
    if v:
        drift = v.get("resim_drift_local")
        print(
            f"verification: local re-simulation drift {drift:.2e} (state units), fine-grid "
            f"defect {v.get('fine_defect_max'):.2e} (largest DAE residual row, its own unit)"
        )
        if drift is not None and drift > CONSISTENT_DRIFT:
            print(
                f"warning: re-simulating the solved controls drifts by {drift:.2g} (worst state "
                f"{v.get('resim_local_worst_state')}) within one interval: this gait is not "
                "dynamically consistent on this mesh; use more --intervals",
                file=sys.stderr,
            )
