"""The ``gcs`` command: one entry point, a subcommand per stage.

Each stage's package provides ``register(subparsers)``, adding its subcommand with a
``func(args) -> int`` default. Exit codes: 0 ok, 1 a result the user must look at (e.g. conflicts
remain), 2 bad input or a failure, printed as one line ``gcs: error: ...``; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from gcs import __version__
from gcs.errors import GcsError

#: Modules that add subcommands, in the order of the pipeline.
COMMAND_MODULES = (
    "gcs.revise.cli",
    "gcs.deconflict.cli",
    "gcs.sim.cli",
    "gcs.fly.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gcs",
        description="Record, revise, deconflict, export and fly missions for several drones.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"gcs {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import logging

    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except GcsError as e:
        print(f"gcs: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gcs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
