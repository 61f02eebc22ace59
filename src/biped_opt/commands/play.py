"""Play a solved gait in the browser (Meshcat), or write it as one standalone HTML file.

DIR is a folder written by `biped-opt solve`.  A few gait cycles are built from the half cycle
by the left/right symmetry.  Without --html a Meshcat server is started on 127.0.0.1 only and
the page is opened in the default browser; stop it with Ctrl-C.  With --html FILE nothing is
served: FILE plays the gait in a loop when opened in any browser, offline.

examples:
  biped-opt play out/walk-soft-0.40-0.010
  biped-opt play out/walk-soft-0.40-0.010 --html walk.html
"""

from __future__ import annotations

import argparse
from pathlib import Path

from biped_opt.model.cli_options import robot_arguments

NAME = "play"
HELP = "play a solved gait in the browser (Meshcat) or write a standalone HTML file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt play``."""
    parser.add_argument("result", type=Path, metavar="DIR", help="result folder")
    parser.add_argument("--html", type=Path, default=None, metavar="FILE")
    parser.add_argument("--half-cycles", type=int, default=6, help="half cycles to show")
    parser.add_argument("--no-browser", action="store_true", help="serve without opening")


def run(args: argparse.Namespace) -> int:
    """Load the result and its robot, then serve or write the playback."""
    from biped_opt.model.loader import load_robot
    from biped_opt.results import GaitResult
    from biped_opt.viz import serve, write_html

    result = GaitResult.load(args.result)
    ra = result.meta.get("robot_args") or {"robot": result.meta.get("robot_source")}
    robot = load_robot(
        ra["robot"], **robot_arguments(ra.get("foot"), ra.get("pair"), ra.get("sagittal"))
    )
    times, qs = result.configurations()
    step = float(result.meta["step_length"])
    if args.html:
        path = write_html(
            robot, times, qs, args.html, step_length=step, half_cycles=args.half_cycles
        )
        print(f"written {path}")
        return 0
    url = serve(
        robot,
        times,
        qs,
        open_browser=not args.no_browser,
        step_length=step,
        half_cycles=args.half_cycles,
        block=True,
    )
    print(f"served at {url}")
    return 0
