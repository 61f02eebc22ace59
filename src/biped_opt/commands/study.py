"""Run the paper's study: optimal gaits over gait x actuation x speed x clearance.

Grid (section 3.2 of the paper): walking at 0.1-0.6 m/s and running at 0.1-1.0 m/s in steps of
0.05 m/s, swing-foot clearances f_h in {0, 0.01, 0.02, 0.03} m, rigid and soft (series-elastic)
actuation: 240 cases.  --quick runs a coarse grid (0.2, 0.4, 0.6 m/s for both gaits,
f_h = 0.01 m, rigid and soft: 12 cases).  --gaits, --actuations and --clearances replace the
grid's lists; --speeds gives the speeds of every selected gait.  Cases take seconds
(warm-started walks) to minutes (running, chain starts) each.

Cases of the same gait, actuation and clearance form a chain along the speed: each case is
warm-started from the previous converged one (and retried from the default guess when that
fails).  Chains run in parallel on --workers local processes, or on a Dask cluster with
--scheduler ADDRESS (the cluster must share DIR).  With --no-chain every case starts from the
default guess (or its nearest gait in --warm-start LIBRARY) instead: the cases are
independent of each other's branch, and they spread over all workers.  The progress bar
counts the finished and failed cases and names the cases being solved, with their time so
far; with --no-progress a line per finished case is printed instead (its status, CoT and wall
time), for a log file.

Resume: every case is written to DIR/cases/<case id>.json as soon as it finishes (failed ones
too, with their status).  Running the same command on the same DIR again skips finished cases,
so an interrupted study (Ctrl-C, a killed job) loses nothing that had finished; without any
grid option (--quick, --gaits, --actuations, --speeds, --clearances), `biped-opt study --out
DIR` resumes the cases of DIR/grid.json, every case the folder's runs were given.  Failed cases
are not solved again unless --retry-failed is given (their old records then move to
DIR/cases/retried/).  A case whose mesh refinement was cut short (a killed study, a solve that
spent --case-time-limit) goes on from the last mesh it had solved when it is solved again from
the same start (DIR/checkpoints/<case id>/<start>/), so hard cases finish over several runs; a
case that spent its time limit with its checkpoint kept is not retried from the default guess in
the same run.  DIR keeps the solve settings of its first run
(settings.json); resuming with other --intervals, --max-iter, --degree or robot options is
refused.

Outputs in DIR:
  summary.csv        one row per case: status, CoT, stiffness per joint, K_zz, iterations, time
  study.json         v_wr_rigid, v_wr_soft, v_rs [m/s or null], max_walk_saving [0-1],
                     max_walk_saving_speed [m/s], rigid_run_speeds, soft_run_speeds, cases,
                     converged, verified (cases the numbers use), relaxation_violations,
                     multistart, conclusions (each of the paper's: reproduced, not
                     reproduced or open, with the rule), wall_time_s, figures, ...
  figures/           Figs. 4-8 of the paper as PNG and PDF, each when its data exist
  REPORT.md          our numbers beside the paper's, the paper's conclusions judged,
                     convergence, differences explained
  results/<case id>/ each solved gait (result.json + result.npz; `biped-opt play` reads it)

Library (--warm-start LIBRARY): a case that would start from the default guess starts from the
nearest converged gait of LIBRARY (a study folder solved before, on another mesh or clearance),
and from the default guess only when that solve fails.

Multi-start (--multistart [--rounds N]): after the sweep, every case is solved again from
several starts: cold (a soft case also cold with a stiffness guess of 5 N m/rad, recorded as the
same start when the mesh's stiffness caps clip it to the default one), warm from both
speed neighbours and warm from the next looser and stricter clearance, and for a running case
the speed neighbours again without their duals (a primal start: fatrop first); each keeps its
cheapest
verified optimum (converged, re-simulation drift within the limit), and its record lists every
start (origin, status, CoT, verified, gain over the chain).  Passes repeat, at most N times
(default 2), until one improves no case.  Resumable like the sweep: on a finished folder it
polishes only (tried starts are not solved again).  study.json and REPORT.md list the relaxation
violations (a stricter f_h cheaper than a looser one by more than 1 %) before and after.

Sensitivity (--sensitivity [--variants NAME ...]): solve the grid once per modelling variant,
each changing one choice the paper does not state from the default: default, armature (rigid
rotor inertia as joint armature), velocity-6 and velocity-15 (joint and motor speed limit 6 / 15
rad/s instead of the URDF's 10), phase-0.02 (minimum phase fraction 0.02 instead of 0.08),
foot-0.8 and foot-1.2 (heel and toe offsets of the feet scaled by 0.8 / 1.2), lever-0.8 and
lever-1.25 (the ankle four-bar's foot lever scaled by 0.8 / 1.25: a 1.25:1 / 0.8:1 foot-to-crank
rate instead of the parallelogram's 1:1), springs-1e-2 (the stiffness cap from a spring-mode
error of 1e-2 per collocation interval instead of 1e-3).  Each variant is
an ordinary study in DIR/variants/<name>/ (resumable the same way); DIR/SENSITIVITY.md and
DIR/sensitivity.json hold one row per variant with the headline numbers (v_wr rigid/soft, v_RS,
max walking saving, converged running speeds).  Reduce the grid with --gaits, --actuations,
--speeds, --clearances; --rotor-inertia, --velocity-limit, --min-phase-fraction,
--foot-length-scale, --loop-lever-scale and --spring-resolution must stay at their defaults (the
variants set them).

The exit status is 0 when the study ran (whatever the cases' statuses), 130 on Ctrl-C.

examples:
  biped-opt study --out study --quick --actuations rigid --workers 2
  biped-opt study --out study --gaits walk --speeds 0.3 0.4 --clearances 0.01 --intervals 10 4
  biped-opt study --out study --scheduler tcp://10.0.0.5:8786
  biped-opt study --out sens --sensitivity --actuations rigid --speeds 0.2 0.4 --clearances 0.01
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from biped_opt.commands._options import (
    add_discretisation_arguments,
    add_model_arguments,
    add_refine_order_argument,
    add_robot_arguments,
    intervals_from_args,
    model_options_from_args,
    positive_seconds,
    robot_options,
)
from biped_opt.model.actuators import require_motor_inertia
from biped_opt.results.files import check_output_folder
from biped_opt.study.case_files import failed_cases, finished_cases
from biped_opt.study.grid import ACTUATIONS, GAITS, Case, build_grid, default_grid
from biped_opt.study.grid_file import GRID_FILE, read_grid_file
from biped_opt.study.progress import LINES
from biped_opt.study.runner import run_study
from biped_opt.study.sensitivity import VARIANTS, run_sensitivity, select_variants
from biped_opt.study.settings import StudySettings, load_study_robot
from biped_opt.vocabulary import Actuation

NAME = "study"
HELP = "run the paper's study (resumable): summary.csv, study.json, figures/, REPORT.md"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt study``."""
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="study folder")
    parser.add_argument(
        "--quick", action="store_true", help="coarse grid: 0.2, 0.4, 0.6 m/s, f_h = 0.01 m"
    )
    parser.add_argument("--gaits", nargs="+", choices=GAITS, default=None)
    parser.add_argument("--actuations", nargs="+", choices=ACTUATIONS, default=None)
    parser.add_argument(
        "--speeds", nargs="+", type=float, default=None, help="forward speeds [m/s] of every gait"
    )
    parser.add_argument(
        "--clearances", nargs="+", type=float, default=None, help="swing-foot clearances f_h [m]"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: CPU count)"
    )
    parser.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address"
    )
    add_discretisation_arguments(parser)
    add_model_arguments(parser)
    parser.add_argument(
        "--no-refine",
        action="store_true",
        help="solve every case on the given mesh only (default: refine it until no stiffness "
        "sits on a mesh-derived cap, the re-simulation drift is <= 1e-3 and the loops close "
        "within 1e-8 m)",
    )
    parser.add_argument(
        "--mesh-check",
        action="store_true",
        help="also refine every case (in --refine-order) until twice "
        "the intervals at the same degree change its CoT by < 1 %% and every stiffness by "
        "< 5 %% (up to 4 rounds; a soft case then takes tens of minutes)",
    )
    add_refine_order_argument(parser)
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar: one line per finished case instead (status, CoT, wall time), "
        "for a log file",
    )
    parser.add_argument(
        "--retry-failed",
        action="store_true",
        help="solve the folder's failed cases again (old records kept in DIR/cases/retried/)",
    )
    parser.add_argument(
        "--multistart",
        action="store_true",
        help="after the sweep, re-solve each case from cold and neighbour starts; keep the best",
    )
    parser.add_argument(
        "--rounds",
        type=_positive_int,
        default=2,
        metavar="N",
        help="at most N multi-start passes (default 2; stops when a pass improves nothing)",
    )
    parser.add_argument(
        "--case-time-limit",
        type=positive_seconds,
        default=None,
        metavar="SECONDS",
        help="stop each solve of a case (its warm-started solve, the cold retry that follows "
        "a failed one, each multi-start start) after SECONDS of wall time over all its solver "
        "calls; a case whose last solve spent it (or whose refinement it stopped before a "
        "finer mesh) is recorded max_time and solved on with --retry-failed (default: no "
        "limit; not a setting of DIR, a resume may change it)",
    )
    parser.add_argument(
        "--no-chain",
        dest="chain",
        action="store_false",
        help="solve every case from the default guess (or --warm-start LIBRARY), not from the "
        "previous speed of its chain: independent cases, spread over all workers (not a "
        "setting of DIR)",
    )
    parser.add_argument(
        "--warm-start",
        type=Path,
        default=None,
        metavar="LIBRARY",
        help="a folder of solved gaits (another study folder, biped-opt solve outputs): a case "
        "that would start from the default guess (the first of its chain, or the retry after a "
        "failed warm start) starts from the nearest converged gait there (same gait; same "
        "actuation first; nearest speed and clearance), then from the default guess if that "
        "fails; the record's library_start names it (default: none; not a setting of DIR)",
    )
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="solve the grid once per modelling variant (DIR/variants/<name>/) and write "
        "DIR/SENSITIVITY.md and DIR/sensitivity.json: the headline numbers per variant",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=[v.name for v in VARIANTS],
        default=None,
        metavar="NAME",
        help="with --sensitivity: only these variants (default all: "
        + ", ".join(v.name for v in VARIANTS)
        + ")",
    )
    add_robot_arguments(parser)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


GRID_OPTIONS = ("quick", "gaits", "actuations", "speeds", "clearances")
"""The options that choose the grid; without any of them a folder's own grid is resumed."""


def _cases(args: argparse.Namespace, robot: str) -> list[Case]:
    if not any(getattr(args, name) for name in GRID_OPTIONS):
        own = read_grid_file(args.out)
        if own is not None:
            print(f"resuming the {len(own)} cases of {args.out / GRID_FILE}", flush=True)
            return own
    if args.speeds is None:
        return default_grid(
            robot=robot,
            quick=args.quick,
            gaits=args.gaits,
            actuations=args.actuations,
            clearances=args.clearances,
        )
    grid = default_grid(robot=robot, quick=args.quick)  # for the default lists only
    return build_grid(
        gaits=args.gaits or sorted({c.gait for c in grid}, key=GAITS.index),
        actuations=args.actuations or sorted({c.actuation for c in grid}, key=ACTUATIONS.index),
        speeds=args.speeds,
        clearances=args.clearances
        if args.clearances is not None
        else sorted({c.clearance for c in grid}),
        robot=robot,
    )


def _speed(x) -> str:
    return "null" if x is None else f"{x:.3f} m/s"


def _settings(args: argparse.Namespace, ro: dict) -> StudySettings:
    return StudySettings(
        robot=ro["robot"],
        feet=tuple(args.foot or ()),
        pairs=tuple(args.pair or ()),
        sagittal=args.sagittal,
        srdf=ro["srdf"],
        motor_inertia=tuple(args.motor_inertia or ()),
        motor_damping=tuple(args.motor_damping or ()),
        torque_limit=tuple(args.torque_limit or ()),
        loop_lever_scale=1.0 if args.loop_lever_scale is None else args.loop_lever_scale,
        intervals=intervals_from_args(args),
        degree=args.degree,
        max_iter=args.max_iter,
        backend=args.backend,
        refine=not args.no_refine,
        mesh_check=args.mesh_check,
        refine_order=args.refine_order,
        **model_options_from_args(args),
    )


def run(args: argparse.Namespace) -> int:
    """Run or resume the study, then print the report path and the headline numbers."""
    check_output_folder(args.out, "study folder")
    ro = robot_options(args)
    cases = _cases(args, ro["robot"])
    settings = _settings(args, ro)
    if any(c.actuation is Actuation.SOFT for c in cases):
        require_motor_inertia(load_study_robot(settings.robot, settings))
    if args.sensitivity:
        return _run_sensitivity(args, cases, settings)
    if args.variants is not None:
        print("error: --variants needs --sensitivity", file=sys.stderr)
        return 2
    done = len(finished_cases(args.out, cases))
    failed = failed_cases(args.out, cases) if args.retry_failed else []
    retry = f", {len(failed)} failed ones to solve again" if failed else ""
    print(
        f"study in {args.out}: {len(cases)} cases ({done} already finished{retry}, "
        f"{len(cases) - done + len(failed)} to solve)",
        flush=True,
    )
    try:
        study = run_study(
            args.out,
            cases,
            settings,
            **_run_options(args),
        )
    except KeyboardInterrupt:
        kept = len(finished_cases(args.out, cases))
        print(
            f"interrupted: {kept} of {len(cases)} cases are finished and kept in "
            f"{args.out / 'cases'}; run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    print_numbers(study)
    print(f"report: {Path(args.out) / study['report']}")
    return 0


def _run_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`run_study` that come from the run options."""
    return {
        "workers": args.workers,
        "scheduler": args.scheduler,
        "progress": LINES if args.no_progress else True,
        "retry_failed": args.retry_failed,
        "multistart": args.multistart,
        "rounds": args.rounds,
        "case_time_limit": args.case_time_limit,
        "warm_start_library": args.warm_start,
        "chain": args.chain,
    }


def _run_sensitivity(args: argparse.Namespace, cases: list[Case], settings: StudySettings) -> int:
    """Solve the grid once per variant, then print the sensitivity table."""
    variants = select_variants(args.variants)
    print(
        f"sensitivity study in {args.out}: {len(cases)} cases x {len(variants)} variants "
        f"({', '.join(v.name for v in variants)})",
        flush=True,
    )
    try:
        run_sensitivity(
            args.out,
            cases,
            settings,
            variants,
            **_run_options(args),
        )
    except KeyboardInterrupt:
        print(
            f"interrupted: the finished cases are kept in {args.out / 'variants'}; run the "
            "same command again to resume",
            file=sys.stderr,
        )
        return 130
    print((Path(args.out) / "SENSITIVITY.md").read_text(encoding="utf-8"))
    return 0


def print_numbers(study: dict) -> None:
    """The headline numbers of ``study.json`` beside the paper's."""
    saving = study["max_walk_saving"]
    print(f"converged {study['converged']} of {study['cases']} cases")
    print(f"v_wr rigid: {_speed(study['v_wr_rigid'])}   (paper 0.44 m/s)")
    print(f"v_wr soft:  {_speed(study['v_wr_soft'])}   (paper 0.38 m/s)")
    print(f"v_RS:       {_speed(study['v_rs'])}   (paper 0.15 m/s)")
    if saving is None:
        print("max soft walking saving: null (no common rigid/soft walking speed)")
    else:
        print(
            f"max soft walking saving: {100 * saving:.1f} % at "
            f"{study['max_walk_saving_speed']:.3f} m/s   (paper 38 % at 0.55 m/s)"
        )
    print(f"rigid running converged at: {study['rigid_run_speeds']} m/s")
    print(f"soft running converged at:  {study['soft_run_speeds']} m/s")
    ms = study.get("multistart")
    if ms is not None:
        gain = ms["max_gain"]
        print(
            f"multi-start: {len(ms['improved_cases'])} case(s) improved"
            + (f" (max {100 * gain:.1f} %)" if gain is not None else "")
            + f", {len(ms['rescued_cases'])} rescued"
        )
    print(
        f"relaxation violations (stricter f_h cheaper by > 1 %): "
        f"{len(study['relaxation_violations'])}"
    )
    print(f"wall time {study['wall_time_s']:.1f} s")
