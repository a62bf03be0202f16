"""Scenarios flown on SITL, placed relative to the start state the aircraft reaches in flight."""
from __future__ import annotations

import math
from typing import Callable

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
