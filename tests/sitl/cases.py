"""Scenarios flown on SITL, placed relative to the start state the aircraft reaches in flight."""
from __future__ import annotations

import math
from typing import Callable

from gcs.frame import GEOD

from .harness import Start, relative_scenario

CRUISE_MPS, TURN_RADIUS_M = 22.0, 150.0  # plane.parm's AIRSPEED_CRUISE; 150 m is ~ 18 deg of bank


def crossing(start: Start) -> dict:
    """A target crossing from the left 1.8 km ahead; one airspace by the way (RS+LS+S_T, 84 s)."""
    return relative_scenario(start, speed_mps=CRUISE_MPS, turn_radius_m=TURN_RADIUS_M,
                             target=(1800.0, -1200.0, 90.0, 12.0), airspaces=[(900.0, -150.0, 250.0)],
                             name="crossing")


def tail_chase(start: Start) -> dict:
    """A slower target 1.5 km dead ahead; two airspaces to wrap (LS+RS+LS+S_T, 127 s)."""
    return relative_scenario(start, speed_mps=CRUISE_MPS, turn_radius_m=TURN_RADIUS_M,
                             target=(1500.0, 0.0, 0.0, 10.0),
                             airspaces=[(600.0, 60.0, 200.0), (1200.0, -300.0, 200.0)], name="tail-chase")


def delayed(start: Start) -> dict:
    """A slow target leaving an airspace 2.5 km ahead: the earliest intercept is where it comes out,
    later than the aircraft could get there, so the plan holds first (LRS+RS+S_T, 128 s, 11.6 s delay)."""
    return relative_scenario(start, speed_mps=CRUISE_MPS, turn_radius_m=TURN_RADIUS_M,
                             target=(2500.0, 0.0, -90.0, 4.0), airspaces=[(2500.0, 0.0, 500.0)], name="delayed")


CASES: dict[str, Callable[[Start], dict]] = {"crossing": crossing, "tail-chase": tail_chase, "delayed": delayed}


def local_at(local: dict) -> Callable[[Start], dict]:
    """A local-frame scenario in metres (e.g. a scaled paper case) re-placed at the start state.

    Every position is taken relative to the pursuer's start and course, so the geometry
    (and the plan, up to the projection) is the paper's whatever leg the aircraft is on.
    """
    p = local["pursuer"]
    x0, y0, th0 = p["x"], p["y"], p["theta"]

    def rel(x: float, y: float) -> tuple[float, float]:
        dx, dy = x - x0, y - y0
        ahead = dx * math.cos(th0) + dy * math.sin(th0)
        left = -dx * math.sin(th0) + dy * math.cos(th0)
        return ahead, -left

    t = local["target"]

    def build(start: Start) -> dict:
        return relative_scenario(
            start, speed_mps=p["speed"], turn_radius_m=p["min_turn_radius"],
            target=(*rel(t["x"], t["y"]), -math.degrees(t["theta"] - th0), t["speed"]),
            airspaces=[(*rel(a["x"], a["y"]), a["radius"]) for a in local["airspaces"]],
            mode=local.get("mode", "avoid"), safety_margin_m=local.get("safety_margin", 0.0),
            name=local.get("name"))
    return build


def geographic_at(scenario: dict, length_scale: float, speed_scale: float,
                  margin_m: float | None = None) -> Callable[[Start], dict]:
    """A wgs84 scenario scaled (lengths, speeds) and re-placed at the start state, as `local_at`:
    every position is taken as distance and bearing from the pursuer relative to its course."""
    p, t = scenario["pursuer"], scenario["target"]

    def rel(q: dict) -> tuple[float, float]:
        az, _, d = GEOD.inv(p["lon"], p["lat"], q["lon"], q["lat"])
        a = math.radians(az - p["heading_deg"])
        return d * math.cos(a) * length_scale, d * math.sin(a) * length_scale

    extra = {"mode": scenario.get("mode", "avoid"), "name": scenario.get("name")}
    if margin_m is not None:
        extra["safety_margin_m"] = margin_m

    def build(start: Start) -> dict:
        return relative_scenario(
            start, speed_mps=p["speed_mps"] * speed_scale, turn_radius_m=p["min_turn_radius_m"] * length_scale,
            target=(*rel(t), t["heading_deg"] - p["heading_deg"], t["speed_mps"] * speed_scale),
            airspaces=[(*rel(a), a["radius_m"] * length_scale) for a in scenario["airspaces"]], **extra)
    return build


# Two geographic cases for a small UAV (22 m/s, 150 m turns), re-placed at the start state.
# Bangladesh (222 m/s, 10 km turns, 20 km airspaces; examples/bangladesh.json) at lengths x 0.015 and
# speeds x 0.1: 300 m airspaces, a 2.7 min flight. Lake Zurich: a survey UAV launched at Rapperswil
# intercepts a 14 m/s drone coming down the lake past the Pfaeffikon and Freienbach helipads.
LAKE_ZURICH = {
    "name": "lake-zurich", "frame": "wgs84", "mode": "avoid",
    "pursuer": {"lat": 47.2262, "lon": 8.8169, "alt_m": 100, "heading_deg": 270.0, "speed_mps": 22.0,
                "min_turn_radius_m": 150.0},
    "target": {"lat": 47.2420, "lon": 8.7670, "heading_deg": 150.0, "speed_mps": 14.0},
    "airspaces": [{"name": "Pfaeffikon", "lat": 47.2280, "lon": 8.7890, "radius_m": 300.0},
                  {"name": "Freienbach", "lat": 47.2370, "lon": 8.7700, "radius_m": 200.0}]}


def _bangladesh() -> dict:
    import json
    from pathlib import Path
    return json.loads((Path(__file__).resolve().parents[2] / "examples" / "bangladesh.json").read_text())


# The paper's examples scaled to an aircraft (tests/test_mission_plans.py scaled_example: lengths x 100,
# speeds x 5, 15 m margin: 30-35 m/s on 50-100 m turns), flown slower on SITL, every speed scaled
# alike (same paths): its airframe reaches 0.73 of the turn its bank implies (harness.SITL_TURN), so
# ex1b's 50 m turns at 28 m/s would need 65.5 deg of bank against its 65 deg ROLL_LIMIT_DEG, and L1
# holds no circle under 61 m there (gcs refuses that mission, docs/mavlink.md "Turn deficit"); at
# 20 m/s they need 50.4 deg, the 100 m turns 31 deg, and L1 holds 43.6 m.
PAPER_SITL_MPS = 20.0


def paper_at(name: str, speed_mps: float = PAPER_SITL_MPS) -> tuple[Callable[[Start], dict], float]:
    """A scaled paper case flown at `speed_mps` (if slower than scaled), re-placed at the start state."""
    from test_mission_plans import scaled_example

    local = scaled_example(name)
    if local["pursuer"]["speed"] > speed_mps:
        k = speed_mps / local["pursuer"]["speed"]
        for body in (local["pursuer"], local["target"]):
            body["speed"] *= k
    return local_at(local), local["pursuer"]["speed"]


GEO_CASES: dict[str, Callable[[Start], dict]] = {
    "bangladesh-uav": geographic_at(_bangladesh(), 0.015, 0.1, margin_m=15.0),
    "lake-zurich": geographic_at(LAKE_ZURICH, 1.0, 1.0),
}
