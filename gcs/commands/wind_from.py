"""`--wind-from URL`: plan in the steady wind a vehicle reports (its WIND estimate), and say so.

The wind is read on its own short connection before planning (gcs.mavlink.link
`Vehicle.read_wind`); a vehicle that sends no WIND message is an error, never a calm.
The plan's `notes` carry the figure and where it came from; the CLI prints them too.
"""
from __future__ import annotations

import math
import sys

from gcs.commands import options
from gcs.errors import UsageError
from gcs.mavlink.airdata import WindReading
from gcs.plan import Plan
from gcs.scenario import GeoScenario, parse_scenario

WINDOW_S = 3.0


def add_options(p) -> None:
    p.add_argument("--wind-from", type=options.connection, metavar="URL",
                   help="plan in the wind this vehicle reports (its WIND message; same connection strings as "
                        "upload --connect); no WIND within --wind-window is an error, not a calm")
    p.add_argument("--wind-window", type=options.positive, default=WINDOW_S, metavar="S",
                   help=f"listen this long for WIND (default {WINDOW_S:g} s)")


def read(url: str, window_s: float, timeout_s: float = 10.0) -> WindReading:
    from gcs.mavlink.link import Vehicle
    with Vehicle.connect(url, timeout_s=timeout_s) as v:
        return v.read_wind(window_s)


def with_wind(scenario, reading: WindReading):
    """The scenario with the reading as its `wind` (validated again, as any scenario)."""
    if scenario.wind is not None:
        raise UsageError("the scenario already gives a wind and --wind-from asks the vehicle for one: "
                         "drop one of them")
    data = scenario.model_dump(mode="json")
    if isinstance(scenario, GeoScenario):
        data["wind"] = {"speed_mps": reading.speed_mps, "from_deg": reading.from_deg}
    else:  # local plane: x east, y north at the origin, lengths in unit_m
        data["wind"] = {"speed": reading.speed_mps / scenario.unit_m,
                        "from_theta": math.radians(90.0 - reading.from_deg)}
    return parse_scenario(data)


def apply(args, scenario):
    """(scenario, notes): with --wind-from, the vehicle's wind put in (stderr says so); else unchanged."""
    if getattr(args, "wind_from", None) is None:
        return scenario, []
    reading = read(args.wind_from, args.wind_window)
    note = reading.note()
    print(f"gcs: {note}", file=sys.stderr)
    return with_wind(scenario, reading), [note]


def noted(plan: Plan, notes: list[str]) -> Plan:
    return plan.model_copy(update={"notes": list(plan.notes or []) + notes}) if notes else plan
