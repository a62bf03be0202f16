"""`gcs plan [SCENARIO.json | -]`: plan a scenario and print the plan (JSON) or a paper-style table."""
from __future__ import annotations

import json
import sys

from gcs.commands import options, wind_from
from gcs.commands.files import write_output
from gcs.planning.planner import plan_scenario
from gcs.zones import load_scenario
from gcs.outputs.table import format_table


def register(sub):
    p = sub.add_parser("plan", help="plan an intercept and print the plan document")
    p.add_argument("scenario", nargs="?",
                   help="scenario JSON file, or - for stdin (default: stdin when it is a pipe or file, "
                        "else the embedded Bangladesh case)")
    p.add_argument("--mode", choices=["avoid", "tour"], help="override the scenario's mode")
    p.add_argument("--format", choices=["json", "table"], default="json")
    p.add_argument("--time-budget", type=options.positive, metavar="S", help="planning time budget in seconds")
    p.add_argument("--out", metavar="FILE", help="write the plan JSON here as well")
    p.add_argument("--zones", metavar="FILE", help="a zone file (GeoJSON or ED-269 JSON) whose zones join the "
                                                   "scenario's airspaces (docs/zones.md)")
    options.vehicle_limits(p, default=None)
    wind_from.add_options(p)
    p.set_defaults(func=run)


def _scenario(path: str | None, zones: str | None):
    if path is None and _stdin_is_terminal():
        print("gcs plan: planning the built-in Bangladesh scenario", file=sys.stderr)
    elif path is None:
        path = "-"
    scn, notes = load_scenario(path, zones)
    for note in notes:
        print(f"gcs plan: zones: {note}", file=sys.stderr)
    return scn


def _stdin_is_terminal() -> bool:
    try:
        return sys.stdin is None or sys.stdin.isatty()
    except ValueError:  # closed
        return True


def run(args) -> int:
    scn, notes = wind_from.apply(args, _scenario(args.scenario, args.zones))
    plan = plan_scenario(scn, mode=args.mode, time_budget_s=args.time_budget, limits=options.limits_for(args, scn))
    plan = wind_from.noted(plan, notes)
    text = json.dumps(plan.model_dump(mode="json"), indent=1)
    if args.out:
        write_output(args.out, text + "\n")
    if args.format == "table":
        print(format_table(plan))
        for note in notes:
            print(f"note: {note}")
    else:
        sys.stdout.write(text + "\n")
    return 0
