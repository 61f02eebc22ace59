"""Performance benchmark of biped_opt: ``python scripts/benchmark.py --out bench.json``.

The same as ``biped-opt bench`` (see ``biped-opt bench --help``); logic in biped_opt.bench.
"""

from __future__ import annotations

import argparse
import sys

from biped_opt.commands import bench


def main(argv: list[str] | None = None) -> int:
    """Parse the bench options and run it."""
    parser = argparse.ArgumentParser(
        prog="benchmark.py",
        description=bench.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.add_arguments(parser)
    return bench.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
