"""`gcs serve`: run the HTTP service (api.main) under uvicorn."""
from __future__ import annotations

import argparse
from pathlib import Path

from gcs.commands import options
from gcs.errors import GcsError


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="run the HTTP service",
                              description="Serve the gcs HTTP API (OpenAPI at /openapi.json, docs at /docs).")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=options.integer(0, 65535), default=8000, help="TCP port, 0 for any free one (default 8000)")
    p.add_argument("--data-dir", type=Path, default=None,
                   help="SQLite index and MCAP session logs (default $GCS_DATA_DIR or ./gcs-data)")
    p.add_argument("--workers", type=options.integer(1, 64), default=1,
                   help="uvicorn worker processes sharing the data dir (default 1)")
    p.add_argument("--plan-executor", choices=("thread", "process"), default=None,
                   help="where planning runs inside a worker (default $GCS_PLAN_EXECUTOR or process)")
    p.add_argument("--log-level", default="warning", help="uvicorn log level (default warning)")
    p.add_argument("--auth-file", type=Path, default=None,
                   help="require bearer tokens from this file (gcs token add); without it the service "
                        "is open and may bind a loopback address only")
    p.add_argument("--allowed-host", action="append", default=None, metavar="NAME",
                   help="a Host header name to serve, repeatable; others get 400 "
                        "(default: the bind address, localhost, 127.0.0.1, [::1])")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import os
    import socket
    import sys

    import uvicorn

    refusal = _configure_security(args)
    if refusal:
        print(f"gcs serve: {refusal}", file=sys.stderr)
        return 2
    # Settings are read from the environment in every worker process, so flags go there.
    if args.data_dir is not None:
        os.environ["GCS_DATA_DIR"] = str(args.data_dir)
    if args.plan_executor is not None:
        os.environ["GCS_PLAN_EXECUTOR"] = args.plan_executor
    _check_settings()
    # Bind here, so that with --port 0 the first line printed names the port actually used
    # (scripts and tests read it instead of guessing a free port).
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    # IPPROTO_TCP explicitly: asyncio sets TCP_NODELAY only on sockets whose proto says TCP,
    # and without it every response waits ~40 ms for a delayed ACK (Nagle).
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((args.host, args.port))
    except OSError as err:
        sock.close()
        raise GcsError(f"cannot listen on {args.host}:{args.port}: {err.strerror}") from None
    sock.set_inheritable(True)
    host, port = sock.getsockname()[:2]
    print(f"listening on http://{host}:{port}", flush=True)
    if not os.environ.get("GCS_AUTH_FILE"):
        print(f"gcs serve: open mode, no --auth-file: anyone on this machine can use http://{host}:{port}",
              file=sys.stderr, flush=True)
    config = uvicorn.Config("api.main:create_app", factory=True, workers=args.workers, log_level=args.log_level)
    if args.workers > 1:
        from uvicorn.supervisors import Multiprocess
        Multiprocess(config, sockets=[sock]).run()
    else:
        uvicorn.Server(config).run(sockets=[sock])
    return 0


def _configure_security(args: argparse.Namespace) -> str | None:
    """Put the auth file and allowed hosts into the environment; the reason to refuse, if any."""
    import json
    import os
    import sys

    from api.auth import TokenSet
    from api.hosts import is_loopback

    auth_file = args.auth_file or (Path(os.environ["GCS_AUTH_FILE"]) if os.environ.get("GCS_AUTH_FILE") else None)
    # Refused before anything is bound: an open service reachable from the network lets
    # anyone upload to and start the vehicles (README "Security").
    if auth_file is None and not is_loopback(args.host):
        return (f"refusing to serve {args.host or 'every interface'} without --auth-file: bind a loopback "
                "address, or add tokens (gcs token add) and pass --auth-file")
    if auth_file is not None:
        auth_file = auth_file.resolve()  # worker processes may run elsewhere
        tokens = TokenSet(auth_file)  # AuthFileError: one line, exit 2
        if not tokens.records():
            print(f"gcs serve: {auth_file} holds no token yet: every request but /healthz gets 401 "
                  "until one is added (gcs token add)", file=sys.stderr)
        os.environ["GCS_AUTH_FILE"] = str(auth_file)
    os.environ["GCS_ALLOWED_HOSTS"] = json.dumps(args.allowed_host or [args.host, "localhost", "127.0.0.1", "::1"])
    return None


def _check_settings() -> None:
    """Validate the GCS_* environment here, so a bad value is one line, not a worker traceback."""
    from pydantic import ValidationError

    from api.config import Settings
    try:
        Settings()
    except ValidationError as err:
        raise GcsError("; ".join(f"GCS_{'_'.join(map(str, e['loc'])).upper()}: {e['msg']}"
                                 for e in err.errors())) from None
