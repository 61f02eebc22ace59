"""Command-line interface: ``biped-opt <command>``.

The CLI is thin: each command module under :mod:`biped_opt.commands` parses its own options,
calls the Python API and prints.  Usage errors are reported by the command's own parser (with
that command's usage); a :class:`~biped_opt.errors.BipedOptError` becomes one line on stderr
and exit status 2.  A command module exposes ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from biped_opt import __version__
from biped_opt.errors import BipedOptError

COMMANDS = ("describe", "solve", "play", "study", "bench")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``biped-opt`` with every available command."""
    parser = argparse.ArgumentParser(
        prog="biped-opt",
        description=(
            "Optimal walking and running gaits for planar legged robots with rigid or "
            "series-elastic actuation (multi-phase direct collocation + IPOPT)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"biped-opt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"biped_opt.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"biped_opt.commands.{name}":
                continue
            raise
        p = sub.add_parser(
            module.NAME,
            help=module.HELP,
            description=module.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run, _parser=p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``biped-opt`` console script."""
    parser = build_parser()
    args, extras = parser.parse_known_args(argv)
    if extras:  # reported by the command's own parser, with the command's usage
        (getattr(args, "_parser", None) or parser).error(
            f"unrecognized arguments: {' '.join(extras)}"
        )
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except BipedOptError as exc:
        print(f"biped-opt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"biped-opt {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
