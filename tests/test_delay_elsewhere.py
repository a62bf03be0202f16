"""Delays the start turn cannot take: flown as loops on a straight of the shortest path.

Where the start turn is blocked (or its totals jump over V_P T), the delay is flown as m
whole loops of one radius r >= R_min (2 pi r m = the delay) tangent to a straight, clear of
every airspace, so the intercept stays at the earliest time instead of a later one. Random
delayed scenarios (a target starting inside an airspace, among others) never put anything
flown inside an airspace, holds included.
"""
import math

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from gcs.errors import InfeasibleError
from gcs.mavlink.mission import build_mission
from gcs.planning import delay
from gcs.planning.planner import plan_scenario
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_delay_sweep import assert_never_inside

# The pursuer starts 2.1 units from an airspace the target is leaving: the left start turn
# runs into it after 104 degrees, and on the right one (whole turns and an angle) the total
# jumps over V_P T, so no start-turn hold flies exactly on time.
LOOPED = {"frame": "local", "mode": "tour", "safety_margin": 0.2, "time_budget_s": 60,
          "pursuer": {"x": 0, "y": 0, "theta": 4.89433265625946, "speed": 7.509799364841866,
                      "min_turn_radius": 0.38041214019608627},
          "target": {"x": 5.613628676907529, "y": -4.649592863068674, "theta": 2.8555373566763067,
                     "speed": 2.1595943173977594},
          "airspaces": [{"x": 5.189657703847187, "y": -2.792587621669899, "radius": 5.094361980530453}]}


def leaving_time(scn) -> float:
    """When the target leaves the first airspace's clearance circle."""
    t, a = scn["target"], scn["airspaces"][0]
    vx, vy = t["speed"] * math.cos(t["theta"]), t["speed"] * math.sin(t["theta"])
    wx, wy = t["x"] - a["x"], t["y"] - a["y"]
    rc = a["radius"] + scn["safety_margin"]
    b, vv = wx * vx + wy * vy, vx * vx + vy * vy
    return (-b + math.sqrt(b * b - vv * (wx * wx + wy * wy - rc * rc))) / vv


def test_a_delay_the_start_turn_cannot_take_is_flown_as_loops_on_a_straight():
    plan = plan_scenario(LOOPED)
    assert plan.verification.ok, plan.verification.failures
    # met at the earliest time, as the target leaves the airspace, not later
    assert plan.intercept.time_s == pytest.approx(leaving_time(LOOPED), rel=1e-12)
    assert plan.delay.absorbed_by == "7 loop(s) on a straight" and plan.delay.full_turns == 7
    assert plan.pursuer_length == pytest.approx(plan.pursuer.speed * plan.intercept.time_s, rel=1e-12)
    i, loop = next((i, s) for i, s in enumerate(plan.segments) if s.role == "hold")
    before, after = plan.segments[i - 1], plan.segments[i + 1]
    assert before.type == after.type == "line" and before.heading == pytest.approx(after.heading, abs=1e-12)
    # seven whole turns, tangent to the straight, of the radius that makes the delay exact
    assert loop.length == pytest.approx(7 * 2 * math.pi * loop.radius, rel=1e-12)
    assert loop.radius >= LOOPED["pursuer"]["min_turn_radius"]
    assert loop.length == pytest.approx(plan.delay.hold_length, rel=1e-12)
    assert loop.length == pytest.approx(plan.delay.delay_s * plan.pursuer.speed, rel=1e-12)
    assert loop.start_heading == pytest.approx(before.heading, abs=1e-9)
    assert math.dist(loop.start, before.end) < 1e-12 and math.dist(loop.end, after.start) < 1e-9
    # the cross-check solves the structure without the loops, their length in the timing
    assert "flown as loops" in plan.solver.nlp.note
    assert plan.solver.nlp.max_relative_difference < 1e-6
    assert_never_inside(plan)


def test_the_loops_are_one_loiter_turns_item():
    plan = plan_scenario({**LOOPED, "unit_m": 100})
    loop = next(s for s in plan.segments if s.role == "hold")
    items = build_mission(plan, "loiter").items
    turns = [it for it in items if it.command == mavlink.MAV_CMD_NAV_LOITER_TURNS and it.param1 == 7.0]
    assert len(turns) == 1
    lat, lon = turns[0].x / 1e7, turns[0].y / 1e7
    assert (lat, lon) == pytest.approx(tuple(loop.center_latlon), abs=1.5e-7)
    assert turns[0].param3 > 0 and loop.turn == "R"  # ArduPilot: positive radius = clockwise
    assert turns[0].param4 == 1.0  # leaves on the tangent, back onto the straight


# Two small airspaces beside the start block both start turns within about 60 degrees; the
# target comes out of airspace-1 at t = 3 / 0.7 s.
BOXED_IN = {"frame": "local", "mode": "avoid", "time_budget_s": 60,
            "pursuer": {"x": 0, "y": 0, "theta": 0.0, "speed": 8, "min_turn_radius": 1},
            "target": {"x": 15, "y": 0, "theta": math.pi / 2, "speed": 0.7},
            "airspaces": [{"x": 15, "y": 0, "radius": 3}, {"x": 0, "y": 2.4, "radius": 0.5},
                          {"x": 0, "y": -2.4, "radius": 0.5}]}


def test_boxed_in_the_delay_is_flown_as_loops():
    plan = plan_scenario(BOXED_IN)
    assert plan.delay.absorbed_by == "3 loop(s) on a straight"
    assert plan.intercept.time_s == pytest.approx(3 / 0.7, rel=1e-12)


def test_without_room_for_loops_whole_turns_around_the_airspace_take_the_delay(monkeypatch):
    # As where no straight has room for a loop: a whole turn on the clear circle around
    # airspace-1 (2 pi 3 units) and the rest on the start turn.
    monkeypatch.setattr(delay, "_loops", lambda *args: None)
    plan = plan_scenario(BOXED_IN)
    assert plan.verification.ok, plan.verification.failures
    assert plan.intercept.time_s == pytest.approx(3 / 0.7, rel=1e-12)
    assert plan.delay.absorbed_by == "start-turn extension and 1 whole turn(s) around airspace airspace-1"
    assert plan.pursuer_length == pytest.approx(plan.pursuer.speed * plan.intercept.time_s, rel=1e-12)
    holds = [(i, s) for i, s in enumerate(plan.segments) if s.role == "hold"]
    assert [i for i, _ in holds] == [0, 3]
    turn, around = holds[1][1], plan.segments[4]
    assert around.role == "airspace" and around.airspace == "airspace-1"
    assert turn.center == around.center == (15.0, 0.0) and turn.radius == around.radius == 3.0
    assert turn.length == pytest.approx(2 * math.pi * 3.0, rel=1e-12)
    assert math.dist(turn.start, turn.end) < 1e-9 and math.dist(turn.end, around.start) < 1e-9
    assert sum(s.length for _, s in holds) == pytest.approx(plan.delay.hold_length, rel=1e-12)
    assert "flown as loops or whole turns" in plan.solver.nlp.note
    assert plan.solver.nlp.max_relative_difference < 1e-6
    assert_never_inside(plan)


leaving_among_others = st.fixed_dictionaries({
    "r": st.floats(1.0, 6.0), "cx": st.floats(5, 30), "cy": st.floats(-20, 20),
    "at": st.floats(0, 2 * math.pi), "depth": st.floats(0, 0.9), "heading": st.floats(0, 2 * math.pi),
    # a slow target deep inside: the pursuer mostly arrives before it comes out
    "vt": st.floats(0.2, 1.5), "vp": st.floats(4, 10), "rmin": st.floats(0.3, 2), "theta": st.floats(0, 2 * math.pi),
    "mode": st.sampled_from(["avoid", "tour"]), "margin": st.sampled_from([0.0, 0.2]),
    "others": st.lists(st.tuples(st.floats(0, 40), st.floats(-25, 25), st.floats(1, 5)), max_size=2),
})


@settings(max_examples=80, deadline=None)
@given(leaving_among_others)
def test_random_delayed_plans_fly_exactly_on_time_and_never_enter_an_airspace(p):
    airspaces = [{"x": p["cx"], "y": p["cy"], "radius": p["r"]}] + \
        [{"x": x, "y": y, "radius": r} for x, y, r in p["others"]]
    if min(math.hypot(a["x"], a["y"]) - a["radius"] - p["margin"] for a in airspaces) <= 0:
        event("starts inside")
        return  # the pursuer would start inside
    scn = {"frame": "local", "mode": p["mode"], "safety_margin": p["margin"], "time_budget_s": 60,
           "pursuer": {"x": 0, "y": 0, "theta": p["theta"], "speed": p["vp"], "min_turn_radius": p["rmin"]},
           "target": {"x": p["cx"] + p["depth"] * p["r"] * math.cos(p["at"]),
                      "y": p["cy"] + p["depth"] * p["r"] * math.sin(p["at"]), "theta": p["heading"],
                      "speed": p["vt"]},
           "airspaces": airspaces}
    try:
        plan = plan_scenario(scn)
    except InfeasibleError as err:
        event("refused")
        assert err.reason
        return
    event(plan.delay.absorbed_by.split(" ", 1)[-1] if plan.delay else "no delay")
    assert plan.verification.ok
    assert plan.pursuer_length == pytest.approx(plan.pursuer.speed * plan.intercept.time_s, rel=1e-9)
    if plan.delay is not None:
        holds = [s for s in plan.segments if s.role == "hold"]
        assert holds and sum(s.length for s in holds) == pytest.approx(plan.delay.hold_length, rel=1e-9)
    assert_never_inside(plan)
