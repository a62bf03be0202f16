"""`gcs demo`: plan, upload to the mock vehicle, fly it fast, and write every output file."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..demo import DEFAULT_SPEEDUP, DemoOptions, run_demo, summary


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="plan, upload and fly the Bangladesh case (or --scenario) on the mock vehicle",
        description="Plan a scenario, start the mock fixed-wing vehicle on loopback, upload mission "
                    "and fence, fly it at high speed, and write plan.json, plan.geojson, mission.plan "
                    "(QGroundControl), mission.waypoints (QGC WPL 110), plot.png, plot.svg and "
                    "session.mcap; then print a summary with the miss distance in flight.")
    p.add_argument("--out", "-o", type=Path, default=Path("gcs-demo"), metavar="DIR",
                   help="output directory (default ./gcs-demo)")
    p.add_argument("--scenario", type=Path, metavar="FILE",
                   help="scenario JSON (default: the embedded Bangladesh case)")
    p.add_argument("--speedup", type=float, default=DEFAULT_SPEEDUP, metavar="K",
                   help=f"simulated seconds per wall second (default {DEFAULT_SPEEDUP:g})")
    p.add_argument("--arc-mode", choices=("loiter", "waypoints"), default="loiter")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    res = run_demo(DemoOptions(out_dir=args.out, scenario=args.scenario, speedup=args.speedup,
                               arc_mode=args.arc_mode))
    print(summary(res))
    return 0 if res.reached else 1
