"""Delayed intercepts (arrive exactly on time, clear of airspaces) and the exit leg."""
import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.errors import InfeasibleError
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from gcs.planning.verify import verify

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def local(pursuer, target, airspaces, mode="avoid"):
    # The longest budget: these plans take tens of milliseconds, but a starved machine can stall
    # one past the default 2 s, and what is checked here is the plan, not the planner's speed.
    return parse_scenario({"frame": "local", "mode": mode, "pursuer": pursuer, "target": target,
                           "airspaces": airspaces, "time_budget_s": 60})


def assert_on_time(plan):
    """The pursuer flies exactly V_P T and meets the target there."""
    v = plan.verification
    assert v.ok, v.failures
    assert plan.pursuer_length == pytest.approx(plan.pursuer.speed * plan.intercept.time_s, rel=1e-9)
    assert v.intercept_miss < 1e-6
    assert v.min_turn_radius >= plan.pursuer.min_turn_radius * (1 - 1e-9)
    assert v.min_clearance is None or v.min_clearance >= -1e-6


def test_target_leaving_an_airspace_after_the_pursuer_could_have_arrived():
    scn = local({"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1},
                {"x": 12, "y": 0, "theta": math.pi / 2, "speed": 1},
                [{"x": 12, "y": 0, "radius": 3}])
    plan = plan_scenario(scn)
    assert plan.delay and plan.delay.needed
    assert plan.delay.delay_s > 0.1
    # the earliest meeting point is where the target crosses the airspace boundary
    assert plan.intercept.time_s == pytest.approx(3.0, abs=1e-6)
    assert [s.role for s in plan.segments][0] == "hold"
    assert_on_time(plan)


def test_an_airspace_hiding_the_target_track_for_a_while():
    scn = local({"x": 0, "y": 0, "theta": 0, "speed": 4, "min_turn_radius": 1},
                {"x": 10, "y": -6, "theta": math.pi / 2, "speed": 2},
                [{"x": 10, "y": 0, "radius": 2.5}])
    plan = plan_scenario(scn)
    assert plan.delay and plan.delay.needed
    assert plan.intercept.time_s == pytest.approx((6 + 2.5) / 2, abs=1e-6)
    assert_on_time(plan)


def test_a_delay_longer_than_a_turn_uses_whole_holding_turns():
    scn = local({"x": 0, "y": 0, "theta": 0, "speed": 10, "min_turn_radius": 1},
                {"x": 6, "y": 0, "theta": math.pi / 2, "speed": 1},
                [{"x": 6, "y": 0, "radius": 4}])
    plan = plan_scenario(scn)
    assert plan.delay.full_turns >= 1
    assert plan.intercept.time_s == pytest.approx(4.0, abs=1e-6)
    assert_on_time(plan)


def test_delay_in_a_geographic_scenario_is_consistent_on_the_ellipsoid():
    scn = parse_scenario({
        "pursuer": {"lat": 47.0, "lon": 8.0, "heading_deg": 90, "speed_mps": 30, "min_turn_radius_m": 150},
        "target": {"lat": 47.0, "lon": 8.04, "heading_deg": 0, "speed_mps": 4},
        "airspaces": [{"name": "range", "lat": 47.0, "lon": 8.04, "radius_m": 600}],
    })
    plan = plan_scenario(scn)
    assert plan.delay.needed
    assert plan.verification.geodesic.ok
    assert plan.verification.geodesic.endpoint_miss_m < 5
    assert plan.verification.geodesic.min_clearance_m["range"] >= 0
    assert_on_time(plan)


def test_paper_case_c_target_starting_at_an_airspace_centre():
    case = json.loads((EXAMPLES / "ex1c.json").read_text())
    for mode in ("tour", "avoid"):
        plan = plan_scenario(parse_scenario(case), mode=mode)
        assert_on_time(plan)
        a = case["airspaces"][0]
        assert math.hypot(plan.intercept.x - a["x"], plan.intercept.y - a["y"]) >= a["radius"]


def test_nlp_reproduces_the_lengthened_structure():
    scn = local({"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1},
                {"x": 12, "y": 0, "theta": math.pi / 2, "speed": 1},
                [{"x": 12, "y": 0, "radius": 3}])
    nlp = plan_scenario(scn).solver.nlp
    assert nlp.max_relative_difference < 1e-6


target_in_airspace = st.fixed_dictionaries({
    "r": st.floats(1.0, 6.0), "cx": st.floats(5, 30), "cy": st.floats(-20, 20),
    "heading": st.floats(0, 2 * math.pi), "vt": st.floats(0.3, 3), "vp": st.floats(4, 10),
    "rmin": st.floats(0.3, 2), "theta": st.floats(0, 2 * math.pi), "mode": st.sampled_from(["avoid", "tour"]),
})


@settings(max_examples=150)
@given(target_in_airspace)
def test_every_delayed_plan_verifies(p):
    scn = local({"x": 0, "y": 0, "theta": p["theta"], "speed": p["vp"], "min_turn_radius": p["rmin"]},
                {"x": p["cx"], "y": p["cy"], "theta": p["heading"], "speed": p["vt"]},
                [{"x": p["cx"], "y": p["cy"], "radius": p["r"]}], p["mode"])
    try:
        plan = plan_scenario(scn)
    except InfeasibleError as err:
        assert err.reason
        return
    assert_on_time(plan)
    rep = verify(plan.segments, plan.pursuer, plan.target, plan.airspaces, plan.intercept.time_s,
                 loiter=plan.exit.loiter)
    assert rep.ok, rep.failures


@pytest.mark.parametrize("name", sorted(p.stem for p in EXAMPLES.glob("*.json")))
def test_every_example_continues_on_a_clear_exit_leg(name):
    plan = plan_scenario(parse_scenario(json.loads((EXAMPLES / f"{name}.json").read_text())))
    assert plan.exit.available
    exits = [s for s in plan.segments if s.role == "exit"]
    assert exits and exits[0].t_start == pytest.approx(plan.intercept.time_s)
    assert exits[0].start == pytest.approx((plan.intercept.x, plan.intercept.y))
    assert plan.verification.ok  # clearance covers the exit leg and its loiter
    assert any(f["properties"]["role"] == "exit" for f in plan.geojson["features"])


def test_exit_leg_turns_away_when_straight_on_is_blocked():
    # Head-on intercept flying east, with an airspace just beyond where the target came from.
    scn = local({"x": 0, "y": 0, "theta": 0, "speed": 6, "min_turn_radius": 1},
                {"x": 20, "y": 0, "theta": math.pi, "speed": 1},
                [{"x": 23, "y": 0, "radius": 2}])
    plan = plan_scenario(scn)
    assert plan.exit.available
    assert plan.exit.turned_deg != 0 or plan.exit.length < 4 - 1e-9
    assert plan.verification.ok


def test_exit_leg_length_is_in_the_scenarios_own_units():
    case = json.loads((EXAMPLES / "ex2c.json").read_text())
    case.update(unit_m=100.0, exit_leg=3.0)
    plan = plan_scenario(parse_scenario(case))
    assert plan.exit.turned_deg == 0 and plan.exit.length == pytest.approx(3.0, rel=1e-9)
    assert plan.exit.loiter.radius_m == pytest.approx(plan.pursuer.min_turn_radius_m)


def test_the_hold_turn_is_part_of_the_first_pair_in_the_l_vector():
    from gcs.outputs.export import ell_indices
    scn = local({"x": 0, "y": 0, "theta": 0, "speed": 10, "min_turn_radius": 1},
                {"x": 6, "y": 0, "theta": math.pi / 2, "speed": 1},
                [{"x": 6, "y": 0, "radius": 4}])
    plan = plan_scenario(scn)
    assert plan.segments[0].role == "hold" and plan.segments[0].ell in (1, 2)
    sums = [0.0] * len(plan.lengths)
    for seg, ell in zip(plan.segments, ell_indices(plan)):
        if ell is not None:
            sums[ell - 1] += seg.length
    assert sums[:-1] == pytest.approx(plan.lengths[:-1], abs=1e-9)


@pytest.mark.parametrize("name", sorted(p.stem for p in EXAMPLES.glob("*.json")))
def test_l_indices_written_by_the_planner_match_the_rules_for_plain_documents(name):
    from gcs.outputs.export import ell_indices
    plan = plan_scenario(parse_scenario(json.loads((EXAMPLES / f"{name}.json").read_text())))
    plain = plan.model_copy(update={"segments": [s.model_copy(update={"ell": None}) for s in plan.segments]})
    assert ell_indices(plan) == ell_indices(plain)
