"""`gcs` command line: one module per subcommand under gcs/commands/.

Each command module exposes `register(subparsers)`, which adds its parser and sets
`func` to a callable taking the parsed args and returning an exit code. Errors from
the library are mapped to exit codes by `gcs.errors.EXIT_CODES`; anything else is a
bug and is reported in one line (the traceback with `--debug` or GCS_DEBUG=1).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from gcs.errors import GcsError, exit_code

DESCRIPTION = """\
Plan the minimum-time interception of a moving target by a fixed-wing aircraft around
restricted airspaces, upload the plan to the aircraft as a MAVLink mission (ArduPlane,
or the bundled mock vehicle `python -m sitl_mock`), record every session in an MCAP log,
and export plans for QGroundControl, Mission Planner and map tools. Start with `gcs demo`;
`gcs COMMAND --help` describes each command."""
EPILOG = """\
exit codes: 0 ok, 1 other error, 2 invalid scenario or usage, 3 infeasible, 4 planning
timeout, 5 solver or verification failed, 6 vehicle link or transfer failed, 7 replay drift"""

# Add a command by adding its module name here.
COMMANDS = ("plan", "plot", "export", "serve", "token", "replay", "upload", "intercept", "demo")


def build_parser() -> argparse.ArgumentParser:
    from gcs import __version__
    parser = argparse.ArgumentParser(prog="gcs", description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"gcs {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of an error (also with GCS_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"gcs.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    debug = args.debug or os.environ.get("GCS_DEBUG", "") not in ("", "0")
    try:
        return int(args.func(args) or 0)
    except GcsError as err:
        if debug:
            traceback.print_exc()
        print(f"gcs {args.command}: {err.code}: {err.reason}", file=sys.stderr)
        return exit_code(err)
    except KeyboardInterrupt:
        print(f"gcs {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug: one line, not a traceback, unless asked for
        if debug:
            traceback.print_exc()
        message = " ".join(str(err).split())
        print(f"gcs {args.command}: internal error ({type(err).__name__})" + (f": {message}" if message else ""),
              file=sys.stderr)
        return exit_code(err)


if __name__ == "__main__":
    sys.exit(main())
