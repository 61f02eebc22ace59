"""Merge studies solved in pieces into one study folder, with its table, figures and report.

Each SOURCE is a study folder written by `biped-opt study` (its case records and solved gaits
are copied) or a results table, a summary.csv (or a folder holding one but no cases/), whose
study.json beside it gives the settings (each row becomes a case record marked
`imported_from`; such a case has no gait in the merged folder).  All sources must have the same
solve settings (robot, meshes, degree, model options); other settings are refused, naming them.
The refinement order (--refine-order of `biped-opt study`) may differ: the merged folder takes
the first source's, and a record whose case its source refined in another order than that one
gives it is left out (named on the output and in merge.json), e.g. the soft runs of a `degree`
folder merged after an `auto` one (`auto` refines a soft run on twice the intervals, every
other gait degree first, as `degree` does).

A case in several sources keeps the record that counts (converged, re-simulation checks
passed) with the lowest CoT, else the first given; merge.json lists the others.  --out must be
a new or empty folder.  It becomes an ordinary study folder: summary.csv, study.json,
figures/, REPORT.md (its grid section names the sources), settings.json.  To solve the
cases that no source has, run `biped-opt study --out OUT` with the same settings and the
full grid: the merged cases are skipped (resume), and --multistart polishes them all.

examples:
  biped-opt merge --out grid walks_machine_a runs_machine_b
  biped-opt merge --out grid old_report/summary.csv new_cases
"""

from __future__ import annotations

import argparse
from pathlib import Path

from biped_opt.commands.study import print_numbers
from biped_opt.study.merge import merge_studies

NAME = "merge"
HELP = "merge study folders (and results tables) into one study with its report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``biped-opt merge``."""
    parser.add_argument("--out", type=Path, required=True, help="new (or empty) study folder")
    parser.add_argument(
        "sources",
        nargs="+",
        type=Path,
        metavar="SOURCE",
        help="study folder, or summary.csv with its study.json beside it",
    )


def run(args: argparse.Namespace) -> int:
    """Merge the sources, then print the headline numbers and the report path."""
    study = merge_studies(args.out, args.sources)
    merge = study["merge"]
    print(
        f"merged {study['cases']} cases from {len(merge['sources'])} sources into {args.out} "
        f"({len(merge['duplicates'])} in several sources)"
    )
    for entry in merge.get("left_out", []):
        print(f"left out {entry['case_id']} from {entry['source']}: {entry['reason']}")
    print_numbers(study)
    print(f"report: {args.out / study['report']}")
    return 0
