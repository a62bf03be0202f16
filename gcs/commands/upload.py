"""`gcs upload SCENARIO_OR_PLAN.json --connect URL`: build the mission, upload, verify, start.

A file with a "segments" key is a plan document; anything else is a scenario and is
planned first. Progress goes to stderr, the summary to stdout.
"""
from __future__ import annotations

import argparse
import json
import sys

from pydantic import ValidationError

from gcs.commands import options
from gcs.errors import ScenarioError
from gcs.mavlink.link import GCS_COMPONENT, upload_plan
from gcs.mavlink.mission import ARC_MODES
from gcs.plan import Plan
from gcs.mavlink.profiles import PROFILE_NAMES
from gcs.scenario import issues_from, parse_scenario, read_json


def register(sub):
    p = sub.add_parser("upload", help="upload a plan's mission (and fence) to a vehicle")
    p.add_argument("input", metavar="SCENARIO_OR_PLAN.json",
                   help="a plan document (has 'segments') or a scenario to plan first")
    p.add_argument("--connect", default="udpout:127.0.0.1:14550", metavar="URL",
                   help="pymavlink connection string: udpout:H:P, udpin:H:P, tcp:H:P, serial:DEV[:BAUD]")
    p.add_argument("--arc-mode", choices=ARC_MODES, default="loiter",
                   help="arcs as LOITER_TURNS with tangent exit (default) or as waypoints")
    p.add_argument("--profile", choices=PROFILE_NAMES, default="ardupilot-plane")
    p.add_argument("--fence", action="store_true", help="also upload the airspaces as exclusion circles")
    p.add_argument("--start", action="store_true", help="set AUTO, arm and start the mission")
    p.add_argument("--verify", action=argparse.BooleanOptionalAction, default=True,
                   help="download and compare item by item (default: on)")
    p.add_argument("--timeout", type=options.positive, default=10.0, metavar="S", help="wait this long for a HEARTBEAT")
    p.add_argument("--lim-bank", type=options.bounded(0, 89), default=0.0, metavar="DEG",
                   help="the vehicle's NAVL1_LIM_BANK (0 = loiter radii scale with altitude)")
    p.add_argument("--home-amsl", type=options.finite, default=0.0, metavar="M",
                   help="home elevation above sea level, for the loiter radius scaling")
    p.add_argument("--source-component", type=options.integer(1, 255), default=GCS_COMPONENT, metavar="ID",
                   help="our MAVLink component id (distinct ids let two ground stations share a vehicle)")
    p.add_argument("--json", action="store_true", help="print the full result (mission items included) as JSON")
    p.set_defaults(func=run)


def load_plan(path: str) -> Plan:
    data = read_json(path)
    if isinstance(data, dict) and "segments" in data:
        try:
            return Plan.model_validate(data)
        except ValidationError as err:
            raise ScenarioError(issues_from(err)) from None
    from gcs.planning.planner import plan_scenario
    return plan_scenario(parse_scenario(data))


class ProgressLine:
    """One self-overwriting stderr line per stage."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.last: tuple[str, int] | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.last == (stage, done):
            return
        if self.last and self.last[0] != stage:
            self.stream.write("\n")
        self.last = (stage, done)
        self.stream.write(f"\r{stage:<16} {done:>4}/{total}")
        self.stream.flush()

    def close(self) -> None:
        if self.last:
            self.stream.write("\n")
            self.stream.flush()


def run(args) -> int:
    plan = load_plan(args.input)
    progress = ProgressLine()
    try:
        res = upload_plan(plan, args.connect, arc_mode=args.arc_mode, fence=args.fence, start=args.start,
                          verify=args.verify, profile=args.profile, progress=progress,
                          timeout_s=args.timeout, source_component=args.source_component,
                          lim_bank_deg=args.lim_bank, home_amsl_m=args.home_amsl)
    finally:
        progress.close()
    if args.json:
        sys.stdout.write(json.dumps(res.to_dict(), indent=1) + "\n")
        return 0
    m = res.mission
    verified = {True: "yes", False: "NO", None: "not checked"}[res.verified]
    print(f"uploaded {len(m.items)} mission items"
          + (f" + {len(res.fence_items)} fence items" if res.fence_items else "")
          + f" to {args.connect} ({m.arc_mode}, {m.profile})")
    print(f"retries {res.retries}, time {res.duration_s:.2f} s, verified {verified}, "
          f"started {'yes' if res.started else 'no'}")
    print(f"intercept waypoint: item {m.intercept_seq}; arcs as waypoints instead of loiters: {m.fallbacks}")
    for line in res.report:
        print(f"  - {line}")
    return 0
