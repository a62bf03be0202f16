"""`gcs replay SESSION.mcap`: re-plan a logged session, report drift, summarise, optionally resend."""
from __future__ import annotations

import argparse
import json

from gcs.errors import LinkError

DRIFT_EXIT = 7  # the current planner's output differs from the logged plan


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "replay", help="re-plan a session log and compare",
        description="Re-plan the /scenario of an MCAP session log, compare the result with its /plan field by "
                    f"field (relative tolerance 1e-9; exit {DRIFT_EXIT} on any drift) and summarise the session.")
    p.add_argument("session", help="session file (.mcap)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--resend", action="store_true", help="upload the logged mission again (needs --connect)")
    p.add_argument("--connect", help="vehicle connection string for --resend, e.g. udpout:127.0.0.1:14550")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.session.replay import replay, resend

    if args.resend and not args.connect:
        raise LinkError("--resend needs --connect URL")
    report = replay(args.session)
    resent = resend(args.session, args.connect) if args.resend else None
    if args.json:
        print(json.dumps({"ok": report.ok, "summary": report.summary,
                          "drift": [{"path": d.path, "logged": d.logged, "replayed": d.replayed}
                                    for d in report.drift], "resend": resent}, indent=1, default=str))
    else:
        _print(report, resent)
    return 0 if report.ok else DRIFT_EXIT


def _print(report, resent) -> None:
    s = report.summary
    print(f"session   {s['file']}  ({s.get('scenario') or 'unnamed'})")
    print(f"plan      {s['status']}  route {s['route']}  f {s['f']}")
    if s.get("intercept"):
        i = s["intercept"]
        print(f"intercept t={i['time_s']:.3f} s at {i['lat']:.6f}, {i['lon']:.6f}")
    for u in s["uploads"]:
        print("upload    " + "  ".join(f"{k}={v}" for k, v in u.items()))
    if "telemetry" in s:
        t = s["telemetry"]
        print(f"telemetry {t['fixes']} fixes over {t['duration_s']:.1f} s, lat {t['lat'][0]:.6f}..{t['lat'][1]:.6f},"
              f" lon {t['lon'][0]:.6f}..{t['lon'][1]:.6f}")
    print("messages  " + ", ".join(f"{k} {v}" for k, v in s["messages"].items()))
    if report.ok:
        print("replay    no drift: the planner reproduces the logged plan")
    else:
        print(f"replay    DRIFT in {len(report.drift)} field(s):")
        for d in report.drift[:50]:
            print(f"  {d}")
        if len(report.drift) > 50:
            print(f"  ... and {len(report.drift) - 50} more")
    if resent:
        print("resend    " + json.dumps(resent, default=str))
