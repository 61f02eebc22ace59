"""Play a solved gait in the browser (Meshcat), or write it as one standalone HTML file.

DIR is a result folder: one written by `biped-opt solve`, a study's DIR/results/<case id>/, or
one saved from Python with GaitResult.save (its result.json is accepted too).  The robot is
rebuilt from the record in result.json (built-in or example-robot-data name, or the absolute
URDF path with its feet and joint pairs; the folder's robot.urdf copy when that file is gone),
from any working directory; a warning says when the URDF has changed since the solve.  A few
gait cycles are built from the half cycle by the left/right symmetry.  Without --html a Meshcat
server is started on 127.0.0.1 only, its URL printed as soon as it serves, and the page opened
in the default browser; stop it with Ctrl-C (or SIGTERM / SIGHUP).  With --html FILE nothing
is served: FILE plays the gait in a loop when opened in any browser, offline.

examples:
  biped-opt play out/walk-soft-0.40-0.010
  biped-opt play out/walk-soft-0.40-0.010 --html walk.html
  biped-opt play study/results/walk-rigid-0.400-0.010 --no-browser
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from biped_opt.results import GaitResult
from biped_opt.results.robot import RobotChangedWarning, load_result_robot

NAME = "play"
HELP = "play a solved gait in the browser (Meshcat) or write a standalone HTML file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt play``."""
    parser.add_argument("result", type=Path, metavar="DIR", help="result folder")
    parser.add_argument("--html", type=Path, default=None, metavar="FILE")
    parser.add_argument(
        "--half-cycles",
        type=_half_cycles,
        default=6,
        help=f"half cycles to show (1-{MAX_HALF_CYCLES})",
    )
    parser.add_argument("--no-browser", action="store_true", help="serve without opening")


MAX_HALF_CYCLES = 200
"""Longest playback accepted on the command line (each half cycle adds frames to the page)."""


def _half_cycles(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_HALF_CYCLES:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer from 1 to {MAX_HALF_CYCLES}")
    return value


def _announce(url: str) -> None:
    print(f"serving at {url} (Ctrl-C to stop)", flush=True)


def run(args: argparse.Namespace) -> int:
    """Load the result and its robot, then serve or write the playback."""
    # meshcat is imported only when a gait is played, not when the CLI builds its parser
    from biped_opt.viz import serve, write_html
    from biped_opt.viz.playback import check_html_path

    if args.html:
        check_html_path(args.html)  # before any loading
    result = GaitResult.load(args.result)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RobotChangedWarning)
        robot = load_result_robot(result.meta, result.extra["folder"])
    for w in caught:
        print(f"biped-opt play: warning: {w.message}", file=sys.stderr)
    times, qs = result.configurations()
    step = float(result.meta["step_length"])
    if args.html:
        path = write_html(
            robot, times, qs, args.html, step_length=step, half_cycles=args.half_cycles
        )
        print(f"written {path}")
        return 0
    serve(
        robot,
        times,
        qs,
        open_browser=not args.no_browser,
        step_length=step,
        half_cycles=args.half_cycles,
        block=True,
        on_ready=_announce,
    )
    print("server stopped")
    return 0
