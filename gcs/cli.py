"""`gcs` command line: one module per subcommand under gcs/commands/.

Each command module exposes `register(subparsers)`, which adds its parser and sets
`func` to a callable taking the parsed args and returning an exit code. Errors from
the library are mapped to exit codes here, in one place.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from gcs.errors import (GcsError, InfeasibleError, LinkError, PlanningTimeout, ScenarioError,
                     SolverError, VerificationError)

# Add a command by adding its module name here.
COMMANDS = ("plan", "plot", "export", "serve", "replay", "upload", "demo")

EXIT_CODES = (  # most specific first
    (ScenarioError, 2),
    (InfeasibleError, 3),
    (PlanningTimeout, 4),
    (SolverError, 5),
    (VerificationError, 5),
    (LinkError, 6),
    (GcsError, 1),
)


def exit_code(err: GcsError) -> int:
    for cls, code in EXIT_CODES:
        if isinstance(err, cls):
            return code
    return 1


def build_parser() -> argparse.ArgumentParser:
    from gcs import __version__
    parser = argparse.ArgumentParser(prog="gcs", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gcs {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"gcs.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GcsError as err:
        print(f"gcs {args.command}: {err.code}: {err.reason}", file=sys.stderr)
        return exit_code(err)
    except KeyboardInterrupt:
        print(f"gcs {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
