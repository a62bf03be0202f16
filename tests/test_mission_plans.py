"""Hand-built plans for the mission and link tests, and checks that they are well formed.

`hand_plan` walks a pose through arcs ("L"/"R", radius m, degrees) and straights
("S", length m) on the stereographic plane of a wgs84 plan, so tests control every
radius, sweep and role exactly. `scaled_example` gives the paper's unit-scale examples
an aircraft's size (their 1 m turns cannot be commanded: a loiter radius of 1 m or less
means WP_LOITER_RAD to ArduPlane).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from gcs.frame import Frame
from gcs.plan import ArcSegment, Intercept, LineSegment, Plan

HOME = (-35.363262, 149.165237)
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
# Paper cases are in abstract units (speed 6-7, turn radius 0.5-1): lengths x 100 (metres) and
# speeds x 5 (m/s) keep the geometry and multiply every time by 20 (30 m/s at a 100 m turn radius).
LENGTH_SCALE, SPEED_SCALE, PAPER_MARGIN_M = 100.0, 5.0, 15.0


def scaled_example(name: str, margin_m: float = PAPER_MARGIN_M) -> dict:
    """A local example at an aircraft's size; geographic ones (bangladesh) as they are."""
    d = json.loads((EXAMPLES / f"{name}.json").read_text())
    if d.get("frame", "local") != "local":
        return d
    for body in (d["pursuer"], d["target"]):
        body["x"] *= LENGTH_SCALE
        body["y"] *= LENGTH_SCALE
        body["speed"] *= SPEED_SCALE
    d["pursuer"]["min_turn_radius"] *= LENGTH_SCALE
    for a in d["airspaces"]:
        for k in ("x", "y", "radius"):
            a[k] *= LENGTH_SCALE
    d.update(unit_m=1.0, safety_margin=margin_m, origin={"lat": 47.0, "lon": 8.0, "alt_m": 100.0})
    return d


def example_names() -> list[str]:
    return sorted(p.stem for p in EXAMPLES.glob("*.json"))


def hand_plan(pieces, *, exit_pieces=(), lat0=HOME[0], lon0=HOME[1], alt_m=100.0, speed=22.0,
              r_min=150.0, theta=0.0, airspaces=()) -> Plan:
    frame = Frame.stereographic(lat0, lon0, alt_m)
    x, y, th, t = 0.0, 0.0, theta, 0.0
    segments = []
    intercept = None
    for role_default, group in (("path", pieces), ("exit", exit_pieces)):
        for piece in group:
            kind, *args = piece
            role = args[2] if kind != "S" and len(args) > 2 else (args[1] if kind == "S" and len(args) > 1
                                                                  else role_default)
            start = (x, y)
            if kind == "S":
                length = args[0]
                x, y = x + length * math.cos(th), y + length * math.sin(th)
                seg = LineSegment(start=start, end=(x, y), length=length, heading=th, t_start=t,
                                  t_end=t + length / speed, role=role,
                                  start_latlon=frame.latlon(start), end_latlon=frame.latlon((x, y)))
            else:
                radius, deg = args[0], args[1]
                sign = 1.0 if kind == "L" else -1.0
                cx, cy = x - sign * radius * math.sin(th), y + sign * radius * math.cos(th)
                sweep = math.radians(deg)
                a0 = math.atan2(y - cy, x - cx)
                a1 = a0 + sign * sweep
                x, y = cx + radius * math.cos(a1), cy + radius * math.sin(a1)
                th0, th = th, (th + sign * sweep) % (2 * math.pi)
                length = radius * sweep
                seg = ArcSegment(start=start, end=(x, y), center=(cx, cy), radius=radius, turn=kind,
                                 length=length, start_heading=th0, end_heading=th, t_start=t,
                                 t_end=t + length / speed, role=role, radius_m=radius,
                                 start_latlon=frame.latlon(start), end_latlon=frame.latlon((x, y)),
                                 center_latlon=frame.latlon((cx, cy)))
            t = seg.t_end
            segments.append(seg)
        if role_default == "path":
            lat, lon = frame.latlon((x, y))
            intercept = Intercept(time_s=t, x=x, y=y, lat=lat, lon=lon)
    spaces = []
    for i, (ax, ay, r) in enumerate(airspaces):
        lat, lon = frame.latlon((ax, ay))
        spaces.append({"name": f"airspace-{i + 1}", "x": ax, "y": ay, "radius": r,
                       "clearance_radius": r + 10.0, "tour_radius": r + 10.0, "lat": lat, "lon": lon,
                       "radius_m": r, "margin_m": 10.0})
    return Plan(status="ok", mode="avoid", route="hand", intercept=intercept, segments=segments,
                frame=frame.doc(), airspaces=spaces,
                pursuer={"x": 0.0, "y": 0.0, "theta": theta, "speed": speed, "min_turn_radius": r_min,
                         "lat": lat0, "lon": lon0, "alt_m": alt_m, "heading_deg": 90.0,
                         "speed_mps": speed, "min_turn_radius_m": r_min})


def notes_plan(**kw) -> Plan:
    """The path flown in ardupilot-notes.md: L 150 m x 119 deg, 924 m, R 250 m x 45.5 deg, 281 m."""
    return hand_plan([("L", 150.0, 119.0, "start-turn"), ("S", 924.0), ("R", 250.0, 45.5, "airspace"),
                      ("S", 281.0)], airspaces=[(600.0, -100.0, 240.0)], **kw)


def test_hand_plan_is_continuous_and_timed():
    plan = notes_plan()
    for a, b in zip(plan.segments, plan.segments[1:]):
        assert math.dist(a.end, b.start) < 1e-9
        assert abs(a.t_end - b.t_start) < 1e-9
    assert abs(plan.intercept.time_s - plan.segments[-1].t_end) < 1e-9
    assert Plan.model_validate(plan.model_dump(mode="json")).segments[2].turn == "R"


def test_hand_plan_arc_centre_is_at_radius_from_both_ends():
    plan = notes_plan()
    arc = plan.segments[2]
    assert abs(math.dist(arc.center, arc.start) - 250.0) < 1e-9
    assert abs(math.dist(arc.center, arc.end) - 250.0) < 1e-9
