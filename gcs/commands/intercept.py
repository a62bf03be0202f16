"""`gcs intercept --connect URL (--adsb ICAO | --track FILE) --airspaces FILE`: the live interception loop.

Connects to the vehicle, takes the target from ADS-B on the vehicle link (by ICAO
address) or from a file of timestamped fixes (played as a live feed from its first fix),
plans, uploads (with the airspaces as a fence, whose zones simplified or left out are said on
stderr as gcs upload says them), starts, re-plans in flight (gcs/live/loop.py) and stops at the intercept
(exit 0), on timeout (exit 1) or Ctrl-C, which aborts: the vehicle is left loitering clear
of every airspace or in RTL (`--abort`, gcs/live/abort.py; exit 130; a second Ctrl-C
stops at once). A one-line status goes to stderr; the session
(every observation, estimate, vehicle state, decision, plan, upload and MAVLink message)
to `--log FILE`.
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
from contextlib import nullcontext

from pydantic import TypeAdapter, ValidationError

from gcs.commands import options
from gcs.errors import ScenarioError
from gcs.live.abort import ACTIONS
from gcs.live.link import MavlinkLink, TrackSource
from gcs.live.loop import InterceptLoop, LoopOptions
from gcs.live.observations import read_track
from gcs.mavlink.link import parse_url
from gcs.mavlink.profiles import PROFILE_NAMES
from gcs.scenario import GeoZone, issues_from, read_json
from gcs.session.log import SessionWriter
from gcs.session.recorder import SessionRecorder


def register(sub):
    p = sub.add_parser("intercept", help="fly a live interception: track, plan, upload, re-plan in flight")
    p.add_argument("--connect", required=True, metavar="URL", help="the vehicle (as for gcs upload)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--adsb", type=_icao, metavar="ICAO", help="the target's ICAO address (hex) in ADSB_VEHICLE")
    src.add_argument("--track", metavar="FILE", help="JSON-lines or CSV fixes: time, lat, lon[, alt_m, heading_deg, "
                                                     "speed_mps, sigma_m]")
    p.add_argument("--airspaces", required=True, metavar="FILE",
                   help="JSON list of airspaces in the scenario's format: circles {lat, lon, radius_m[, name]} "
                        "and polygons {polygon: [{lat, lon}, ...][, name]}")
    p.add_argument("--log", metavar="FILE", help="session log (MCAP) to write")
    p.add_argument("--timeout", type=options.positive, default=900.0, metavar="S",
                   help="give up after S seconds of vehicle time (default 900)")
    p.add_argument("--turn-radius", type=options.bounded(1.0, 100000.0), default=100.0, metavar="M",
                   help="the pursuer's minimum turn radius to plan with (default 100 m)")
    p.add_argument("--speed", type=options.bounded(0.1, 1000.0), default=None, metavar="M/S",
                   help="planned true airspeed (default: the vehicle's airspeed x EAS2TAS, else ground speed, "
                        "at the start)")
    p.add_argument("--threshold", type=options.positive, default=None, metavar="M",
                   help="re-plan when the predicted intercept drifts further (default turn radius / 4)")
    p.add_argument("--final-threshold", type=options.positive, default=None, metavar="M",
                   help="the threshold at the last chance to re-plan, which it shrinks to over the last 60 s "
                        "(default turn radius / 10)")
    p.add_argument("--min-interval", type=options.positive, default=8.0, metavar="S",
                   help="at least this long between mission replacements (default 8 s)")
    p.add_argument("--upload-deadline", type=options.positive, default=None, metavar="S",
                   help="each mission upload (with its read-back) must end within S seconds")
    p.add_argument("--no-fence", action="store_true", help="do not upload the airspaces as a fence")
    p.add_argument("--no-wind", action="store_true", help="plan in still air even when the vehicle reports a wind")
    p.add_argument("--profile", choices=PROFILE_NAMES, default="ardupilot-plane",
                   help="the vehicle's kind: every plan is made for its limits (arcs on radii it stores as loiters)")
    p.add_argument("--lim-bank", type=options.bounded(0, 89), default=0.0, metavar="DEG",
                   help="the vehicle's NAVL1_LIM_BANK (0 = loiter radii scale with altitude)")
    options.airframe(p)
    p.add_argument("--abort", choices=ACTIONS, default="loiter",
                   help="on Ctrl-C: loiter clear of every airspace (default), or RTL when the way home is clear")
    p.add_argument("--loiter-radius", type=options.bounded(1.0, 10000.0), default=None, metavar="M",
                   help="radius of the abort loiter (default the turn radius)")
    p.set_defaults(func=run)


def _icao(text: str) -> int:
    try:
        value = int(text, 16)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a hex ICAO address") from None
    if not 0 <= value <= 0xFFFFFF:
        raise argparse.ArgumentTypeError(f"{text!r} is not a 24-bit ICAO address")
    return value


def load_airspaces(path: str) -> list[dict]:
    data = read_json(path)
    if not isinstance(data, list):
        raise ScenarioError([("airspaces", f"{path} must hold a JSON list of airspaces")])
    try:
        models = TypeAdapter(list[GeoZone]).validate_python(data)
    except ValidationError as err:
        raise ScenarioError([(f"airspaces{'' if loc.startswith('[') else '.'}{loc}", msg)
                             for loc, msg in issues_from(err)]) from None
    return [m.model_dump(exclude_none=True) for m in models]


class StatusLine:
    """The loop's status on stderr: rewritten in place on a terminal; elsewhere (a pipe, a log)
    one line whenever the phase or the number of re-plans changes."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.last = None
        self.fence_said = False

    def __call__(self, status, loop) -> None:
        if loop.fence_report and not self.fence_said:  # once, when the fence has gone up
            self.fence_said = True
            self.stream.write(("\r" + " " * 110 + "\r" if self.tty else "")
                              + "".join(f"  - {line}\n" for line in loop.fence_report))
        text = _text(status, loop)
        if self.tty:
            self.stream.write("\r" + text[:110].ljust(110))
        elif (status.phase, status.replans) != self.last:
            self.last = (status.phase, status.replans)
            self.stream.write(text + "\n")
        self.stream.flush()

    def end(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _text(status, loop) -> str:
    est = loop.estimate
    parts = [status.phase, f"re-plans {status.replans}"]
    if status.drift_m is not None:
        parts.append(f"drift {status.drift_m:.0f} m")
    if status.time_to_intercept_s is not None:
        parts.append(f"intercept in {status.time_to_intercept_s:.0f} s")
    if est is not None:
        parts.append(f"target fixes {loop.gate.accepted}" + (" manoeuvring" if est.manoeuvring(est.t) else ""))
    dropped = sum(loop.gate.dropped.values())
    if dropped:
        parts.append(f"dropped {dropped}")
    return ", ".join(parts)


def run(args) -> int:
    parse_url(args.connect)  # a bad URL is a clear error before anything else
    airspaces = load_airspaces(args.airspaces)
    source = TrackSource(read_track(args.track)) if args.track else None
    opts = LoopOptions(min_turn_radius_m=args.turn_radius, speed_mps=args.speed, threshold_m=args.threshold,
                       final_threshold_m=args.final_threshold, min_interval_s=args.min_interval, timeout_s=args.timeout, fence=not args.no_fence,
                       wind=not args.no_wind, abort=args.abort, loiter_radius_m=args.loiter_radius,
                       profile=args.profile, lim_bank_deg=args.lim_bank, **options.airframe_options(args))
    with (SessionWriter(args.log) if args.log else nullcontext()) as log:
        rec = SessionRecorder(log)
        link = MavlinkLink(args.connect, adsb_icao=args.adsb, on_message=rec, upload_deadline_s=args.upload_deadline)
        line = StatusLine()
        stop = _AbortOnInterrupt()
        try:
            loop = InterceptLoop(link, source, airspaces, opts, recorder=rec, on_status=line, abort=stop.asked.is_set)
            outcome = loop.run()
        finally:
            stop.restore()
            link.close()
            line.end()
    lat = sum(loop.status.latencies) / len(loop.status.latencies) if loop.status.latencies else None
    print(f"{outcome}: {loop.status.reason}; re-plans {loop.status.replans}; observations "
          + ", ".join(f"{k} {v}" for k, v in loop.gate.counts().items())
          + (f"; mean observation-to-active latency {lat:.2f} s" if lat is not None else ""))
    return {"intercept": 0, "aborted": 130}.get(outcome, 1)


class _AbortOnInterrupt:
    """The first Ctrl-C asks the loop to abort (it leaves the vehicle clear, then returns);
    a second one interrupts at once. Only on the main thread (signals cannot be set elsewhere)."""

    def __init__(self):
        self.asked = threading.Event()
        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame):
        if self.asked.is_set():
            raise KeyboardInterrupt
        self.asked.set()
        sys.stderr.write("\naborting (Ctrl-C again to stop at once)\n")

    def restore(self):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
