"""`gcs plan SCENARIO.json`: plan a scenario and print the plan (JSON) or a paper-style table."""
from __future__ import annotations

import json
import sys

from gcs.planning.planner import plan_scenario
from gcs.scenario import default_scenario, load_scenario
from gcs.outputs.table import format_table


def register(sub):
    p = sub.add_parser("plan", help="plan an intercept and print the plan document")
    p.add_argument("scenario", nargs="?", help="scenario JSON file (default: the embedded Bangladesh case)")
    p.add_argument("--mode", choices=["avoid", "tour"], help="override the scenario's mode")
    p.add_argument("--format", choices=["json", "table"], default="json")
    p.add_argument("--time-budget", type=float, metavar="S", help="planning time budget in seconds")
    p.add_argument("--out", metavar="FILE", help="write the plan JSON here as well")
    p.set_defaults(func=run)


def run(args) -> int:
    scn = load_scenario(args.scenario) if args.scenario else default_scenario()
    plan = plan_scenario(scn, mode=args.mode, time_budget_s=args.time_budget)
    text = json.dumps(plan.model_dump(mode="json"), indent=1)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    if args.format == "table":
        print(format_table(plan))
    else:
        sys.stdout.write(text + "\n")
    return 0
