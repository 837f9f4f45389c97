"""The ``gcs`` command: one entry point, a subcommand per stage.

Each command module (``gcs.app.commands.*``, and ``gcs.sim.cli`` for the simulator) provides
``register(subparsers)``, adding its subcommands with a ``func(args) -> int`` default.
Exit codes: 0 ok, 1 a result the user must look at (e.g. conflicts remain), 2 bad input or a
failure, printed as one line ``gcs: error: ...``; 3 a fault inside gcs, printed as one line
``gcs: internal error in <stage> (<vehicle>): <problem> -- please report this`` (the traceback
follows with ``-v``); 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import traceback
from collections.abc import Sequence

from gcs import __version__
from gcs.app.commands import COMMANDS
from gcs.errors import GcsError, InternalError


def command_in(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word that is one), or None."""
    return next((a for a in argv if a in COMMANDS), None)


def build_parser(command: str | None = None, *, load: bool = True) -> argparse.ArgumentParser:
    """The ``gcs`` parser: every command fully built, or only ``command``'s.

    With ``command`` (or ``load=False``), only that command's module is imported (none); the
    others are listed with their help from :data:`~gcs.app.commands.COMMANDS`. So
    ``gcs --help`` imports no workflow, and ``gcs plan`` not the flight modules.
    """
    parser = argparse.ArgumentParser(
        prog="gcs",
        description="Record, revise, deconflict, export and fly missions for several drones.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"gcs {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    registered: set[str] = set()
    for name, cmd in COMMANDS.items():
        wanted = cmd.module == COMMANDS[command].module if command else load
        if wanted:
            if cmd.module not in registered:
                importlib.import_module(cmd.module).register(sub)
                registered.add(cmd.module)
        else:
            sub.add_parser(name, help=cmd.help)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else list(argv)
    command = command_in(args_in)
    parser = build_parser(command, load=False)
    args = parser.parse_args(args_in)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except GcsError as e:
        print(f"gcs: error: {e}", file=sys.stderr)
        return 2
    except OSError:
        raise
    except Exception as e:  # a fault inside gcs: in one of its stages, or in the command itself
        fault = e if isinstance(e, InternalError) else InternalError(
            args.command, f"{type(e).__name__}: {e}")
        print(f"gcs: {fault}", file=sys.stderr)
        if args.verbose:
            traceback.print_exception(e.__cause__ or e, file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("gcs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
