"""`gcs replay SESSION.mcap`: re-plan a logged session, report drift, summarise, optionally resend."""
from __future__ import annotations

import argparse
import json

from gcs.commands import options
from gcs.errors import UsageError

DRIFT_EXIT = 7  # the current planner's output differs from the logged plan


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "replay", help="re-plan a session log and compare",
        description="Re-plan the /scenario of an MCAP session log, compare the result with its /plan field by "
                    f"field (relative tolerance 1e-9; exit {DRIFT_EXIT} on any drift) and summarise the session.")
    p.add_argument("session", help="session file (.mcap)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--resend", action="store_true", help="upload the logged mission again (needs --connect)")
    p.add_argument("--connect", type=options.connection, metavar="URL",
                   help="the vehicle to --resend to, e.g. udpout:127.0.0.1:5760")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.session.replay import replay, resend

    if args.resend and not args.connect:
        raise UsageError("--resend needs --connect URL (the vehicle to upload to)")
    if args.connect and not args.resend:
        raise UsageError("--connect is only used with --resend")
    from gcs.live.replay import is_live, replay_live

    if is_live(args.session):
        if args.resend:
            raise UsageError("--resend uploads one logged mission; a live session holds many")
        live = replay_live(args.session)
        print(f"live session: {live.observations} observations, {live.decisions} decisions and {live.plans} "
              f"plans re-run; " + ("the same decisions and plans" if live.ok
                                   else f"{len(live.differences)} DIFFERENCES:"))
        for d in live.differences[:50]:
            print(f"  {d}")
        return 0 if live.ok else DRIFT_EXIT
    report = replay(args.session)
    resent = resend(args.session, args.connect) if args.resend else None
    if args.json:
        print(json.dumps({"ok": report.ok, "summary": report.summary,
                          "drift": [{"path": d.path, "logged": d.logged, "replayed": d.replayed}
                                    for d in report.drift], "resend": resent}, indent=1, default=str))
    else:
        _print(report, resent)
    return 0 if report.ok else DRIFT_EXIT


def length_text(value: float | None, frame: str | None) -> str:
    """A plan length for people: km for wgs84 plans (metres inside), plane units for local ones."""
    if value is None:
        return "-"
    return f"{value / 1000:.2f} km" if frame == "projected" else f"{value:.3f} units"


def upload_text(u: dict) -> str:
    if u.get("state") == "failed":
        how = f" ({u['failure']}" + (f", {u['mission_result']}" if u.get("mission_result") else "") + ")" \
            if u.get("failure") else ""
        return f"failed to {u.get('connect')}: {u.get('code')}{how}: {u.get('error')}"
    verified = {True: "verified", False: "read-back DIFFERED", None: "not verified"}[u.get("verified")]
    return (f"done to {u.get('connect')}: {u.get('items_acked')} items acked, {u.get('retries')} retries, "
            f"{verified}, {'started' if u.get('started') else 'not started'}")


def resend_text(resent: dict) -> str:
    return "; ".join(f"{kind} {r['result']}, {r['items_acked']} items acked, {r['retries']} retries "
                     f"in {r['duration_s']:.2f} s" + (" (final ACK lost; read-back confirms)"
                                                      if r.get("confirmed_by_download") else "")
                     for kind, r in resent.items())


def _print(report, resent) -> None:
    s = report.summary
    frame = s.get("frame")
    print(f"session   {s['file']}  ({s.get('scenario') or 'unnamed'})")
    line = f"plan      {s['status']}  route {s['route']}  f {length_text(s['f'], frame)}"
    if s.get("pursuer_length") is not None:
        line += (f" (pursuer {length_text(s['pursuer_length'], frame)}"
                 f" + target {length_text(s['target_length'], frame)})")
    print(line)
    if s.get("intercept"):
        i = s["intercept"]
        print(f"intercept at {i['time_s']:.1f} s, {i['lat']:.6f}, {i['lon']:.6f}")
    for u in s["uploads"]:
        print("upload    " + upload_text(u))
    if "telemetry" in s:
        t = s["telemetry"]
        flight = f"{t['flight_s']:.1f} s of flight" if t.get("flight_s") is not None else "an unknown flight time"
        print(f"telemetry {t['fixes']} fixes over {flight} ({t['log_s']:.1f} s of log time), "
              f"lat {t['lat'][0]:.6f}..{t['lat'][1]:.6f}, lon {t['lon'][0]:.6f}..{t['lon'][1]:.6f}")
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
        print("resend    " + resend_text(resent))
