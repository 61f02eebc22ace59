"""Command-line interface: ``biped-opt <command>``.

The CLI is thin: each command module under :mod:`biped_opt.commands` parses its own options,
calls the Python API and prints.  Usage errors are reported by the command's own parser (with
that command's usage); a :class:`~biped_opt.errors.BipedOptError` becomes one line on stderr
and exit status 2.  A command module exposes ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; a command module that fails to import is
an error naming it (no command is silently left out).

Threads: :func:`main` sets ``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` to 1 unless they are
already set, before the command modules load CasADi (whose bundled OpenBLAS and OpenMP read them
when they load): IPOPT gains nothing from BLAS threads, whose idle spinning takes the core a
second study worker needs.  Set them yourself to choose otherwise.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import MutableMapping, Sequence

from biped_opt import __version__
from biped_opt.errors import BipedOptError

COMMANDS = ("describe", "solve", "play", "study", "merge", "bench")
"""The commands, each a module ``biped_opt.commands.<name>``."""

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
"""Set to 1 by :func:`main` unless already set (one BLAS / OpenMP thread per process)."""

EPILOG = (
    "Each command runs with one BLAS / OpenMP thread per process (OMP_NUM_THREADS and "
    "OPENBLAS_NUM_THREADS default to 1; set them to choose otherwise).  "
    "biped-opt COMMAND --help describes a command."
)


class CommandImportError(ImportError):
    """A command module of :data:`COMMANDS` could not be imported."""


def set_thread_defaults(environ: MutableMapping[str, str] | None = None) -> None:
    """``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` = 1 unless set (call before CasADi
    loads)."""
    environ = os.environ if environ is None else environ
    for var in THREAD_VARIABLES:
        environ.setdefault(var, "1")


def _command_module(name: str):
    """Import ``biped_opt.commands.<name>``; any failure names the module."""
    module_name = f"biped_opt.commands.{name}"
    try:
        return importlib.import_module(module_name)
    except Exception as exc:
        raise CommandImportError(
            f"biped-opt: command {name!r} is unavailable: importing {module_name} failed: "
            f"{type(exc).__name__}: {exc}"
        ) from exc


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``biped-opt`` with every available command."""
    parser = argparse.ArgumentParser(
        prog="biped-opt",
        description=(
            "Optimal walking and running gaits for planar legged robots with rigid or "
            "series-elastic actuation (multi-phase direct collocation + IPOPT)."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"biped-opt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = _command_module(name)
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
    set_thread_defaults()  # before the command modules import casadi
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
