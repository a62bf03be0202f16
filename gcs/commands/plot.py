"""`gcs plot`: draw a plan, a scenario (planned first) or a session log with its flown track."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gcs.commands.files import default_stem, write_output
from gcs.errors import InputError
from gcs.session.inputs import load_input
from gcs.outputs.plot import AXES, render_plan


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="draw a plan as PNG or SVG",
        description="Draw a plan figure: airspaces, turning circles, the pursuer's arcs and "
                    "straights with their l-labels, the target's track and the intercept. An MCAP "
                    "session log also overlays the track flown by the vehicle.")
    p.add_argument("input", metavar="PLAN_OR_SCENARIO_OR_MCAP",
                   help="plan JSON (gcs plan output), scenario JSON, or session .mcap")
    p.add_argument("--out", "-o", metavar="FILE",
                   help="output .png or .svg (default: INPUT's name with .png, in the current directory)")
    p.add_argument("--axes", choices=AXES, default="auto",
                   help="lonlat (default for wgs84 plans) or local plane km (default for local plans)")
    p.add_argument("--track", metavar="MCAP", help="overlay the flown track from this session log")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src = load_input(args.input)
    flown = src.flown
    if args.track:
        flown = load_input(args.track).flown
        if not flown:
            raise InputError([(args.track, "session log has no /vehicle/fix positions")])
    out = Path(args.out) if args.out else Path(default_stem(args.input, (src.plan.scenario or {}).get("name")) + ".png")
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in ("png", "svg"):
        raise InputError([("--out", f"must end in .png or .svg, not {out.suffix or 'no suffix'!r}")])
    data = render_plan(src.plan, fmt=fmt, flown=flown, axes=args.axes)
    write_output(out, data)
    print(f"wrote {out} ({len(data) // 1024} KiB)", file=sys.stderr)
    return 0
