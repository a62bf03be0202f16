"""`gcs export`: a plan as a QGroundControl .plan, QGC WPL 110 .waypoints, GeoJSON or CSV file."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gcs.commands import options
from gcs.commands.files import default_stem, write_output
from gcs.outputs.export import FORMATS, SUFFIX, export_plan
from gcs.session.inputs import load_input


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export", help="write a plan as .plan, .waypoints, GeoJSON or CSV",
        description="Export a plan (or a scenario, planned first, or a session .mcap's plan). "
                    "qgc and waypoints hold the same mission items `gcs upload` sends.")
    p.add_argument("input", metavar="PLAN", help="plan JSON, scenario JSON or session .mcap")
    p.add_argument("--format", "-f", choices=FORMATS, required=True)
    p.add_argument("--arc-mode", choices=("loiter", "waypoints"), default="loiter",
                   help="how mission arcs are encoded (qgc, waypoints)")
    p.add_argument("--profile", choices=("ardupilot-plane", "generic"), default="ardupilot-plane",
                   help="vehicle profile the mission is built for (qgc, waypoints)")
    options.airframe(p)  # the mission is the one gcs upload would send with the same options
    p.add_argument("--out", "-o", metavar="FILE",
                   help="output file (default: INPUT's name without .plan.json, .json or .mcap, or the "
                        "plan's name when INPUT is -, plus the format's suffix, here; '-' for stdout)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    plan = load_input(args.input).plan
    report: list[str] = []
    text = export_plan(plan, args.format, arc_mode=args.arc_mode, profile=args.profile, report=report,
                       **options.airframe_options(args))
    for line in report:  # zones the vehicle's fence storage cannot hold
        print(f"gcs export: {line}", file=sys.stderr)
    if args.out == "-":
        sys.stdout.write(text)
        return 0
    name = (plan.scenario or {}).get("name")
    out = Path(args.out) if args.out else Path(default_stem(args.input, name) + SUFFIX[args.format])
    write_output(out, text)
    print(f"wrote {out}", file=sys.stderr)
    return 0
