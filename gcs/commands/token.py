"""`gcs token add|list|revoke`: the bearer tokens `gcs serve --auth-file` accepts.

The file keeps names, roles and SHA-256 hashes only; a new token is printed once, alone on
the last line, so `gcs token add ... | tail -n 1` captures it.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

ROLE_HELP = "viewer: GET routes; planner: + POST plans; operator: + uploads and starting vehicles"


def register(subparsers) -> None:
    p = subparsers.add_parser("token", help="add, list or revoke service tokens",
                              description="Manage the bearer tokens of `gcs serve --auth-file FILE`.")
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--auth-file", type=Path, required=True, help="the auth file (created by add, mode 0600)")
    add = sub.add_parser("add", parents=[common], help="add a token and print it once")
    add.add_argument("--role", required=True, choices=("viewer", "planner", "operator"), help=ROLE_HELP)
    add.add_argument("--name", default=None, help="a label for list and revoke (default ROLE-N)")
    add.set_defaults(func=run_add)
    ls = sub.add_parser("list", parents=[common], help="list tokens (names and roles, never the tokens)")
    ls.set_defaults(func=run_list)
    rm = sub.add_parser("revoke", parents=[common], help="remove a token; a running service stops accepting it")
    rm.add_argument("name")
    rm.set_defaults(func=run_revoke)


def run_add(args: argparse.Namespace) -> int:
    from api.auth import add_token
    record, token = add_token(args.auth_file, args.role, args.name)
    print(f"added token {record.name} ({record.role}) to {args.auth_file}; it is shown only this once:")
    print(token)
    return 0


def run_list(args: argparse.Namespace) -> int:
    from api.auth import read_auth_file
    for t in read_auth_file(args.auth_file).tokens:
        created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t.created))
        print(f"{t.name}\t{t.role}\t{created}")
    return 0


def run_revoke(args: argparse.Namespace) -> int:
    from api.auth import revoke_token
    record = revoke_token(args.auth_file, args.name)
    print(f"revoked token {record.name} ({record.role})")
    return 0
