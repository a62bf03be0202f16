"""Bad and awkward scenarios: each has a specific outcome, a plan or a reason, never a traceback."""
import pytest

from gcs.errors import InfeasibleError, ScenarioError
from gcs.planning.planner import plan_scenario
from gcs.scenario import MAX_AIRSPACES, parse_scenario


def geo(**over):
    base = {
        "pursuer": {"lat": 47.0, "lon": 8.0, "alt_m": 300, "heading_deg": 90, "speed_mps": 30,
                    "min_turn_radius_m": 150},
        "target": {"lat": 47.01, "lon": 8.06, "heading_deg": 200, "speed_mps": 10},
        "airspaces": [{"name": "zone", "lat": 47.004, "lon": 8.03, "radius_m": 400}],
    }
    for key, value in over.items():
        who, _, field = key.partition("__")
        if field:
            base[who][field] = value
        else:
            base[who] = value
    return base


def field_error(data):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    return dict(err.value.issues)


@pytest.mark.parametrize("key,value,loc", [
    ("pursuer__speed_mps", float("nan"), "pursuer.speed_mps"),
    ("target__lat", float("inf"), "target.lat"),
    ("pursuer__lat", 90.5, "pursuer.lat"),
    ("target__lon", -180.5, "target.lon"),
    ("pursuer__speed_mps", 0.0, "pursuer.speed_mps"),
    ("pursuer__min_turn_radius_m", -5.0, "pursuer.min_turn_radius_m"),
])
def test_bad_fields_are_named_with_a_reason(key, value, loc):
    issues = field_error(geo(**{key: value}))
    assert loc in issues and issues[loc]


def test_bad_airspace_radius_is_named_by_index():
    issues = field_error(geo(airspaces=[{"lat": 47, "lon": 8.03, "radius_m": 0}]))
    assert "airspaces[0].radius_m" in issues


def test_too_many_airspaces_is_refused():
    air = [{"lat": 47 + i * 0.01, "lon": 9.0, "radius_m": 100} for i in range(MAX_AIRSPACES + 1)]
    issues = field_error(geo(airspaces=air))
    assert "airspaces" in issues and str(MAX_AIRSPACES) in issues["airspaces"]


@pytest.mark.parametrize("given,normal", [(370.0, 10.0), (-90.0, 270.0), (360.0, 0.0)])
def test_headings_outside_the_compass_are_normalised(given, normal):
    assert parse_scenario(geo(pursuer__heading_deg=given)).pursuer.heading_deg == pytest.approx(normal)


def ok(plan):
    assert plan.verification.ok, plan.verification.failures
    if "geodesic" in plan.verification:
        assert plan.verification.geodesic.ok, plan.verification.geodesic.failures
    return plan


def test_overlapping_airspaces_are_avoided_as_one_region():
    data = geo(airspaces=[{"name": "a", "lat": 47.004, "lon": 8.03, "radius_m": 400},
                          {"name": "b", "lat": 47.006, "lon": 8.035, "radius_m": 400}])
    plan = ok(plan_scenario(parse_scenario(data)))
    assert min(plan.verification.geodesic.min_clearance_m.values()) >= 0


def test_pursuer_inside_an_airspace_names_it():
    data = geo(airspaces=[{"name": "base", "lat": 47.0, "lon": 8.001, "radius_m": 300}])
    with pytest.raises(InfeasibleError, match="inside airspace base"):
        plan_scenario(parse_scenario(data))


def test_target_only_inside_an_airspace_is_infeasible_with_the_reason():
    data = geo(target__speed_mps=0.5, airspaces=[{"name": "box", "lat": 47.01, "lon": 8.06, "radius_m": 3000}])
    data["horizon_s"] = 600
    with pytest.raises(InfeasibleError, match="stays inside airspace box"):
        plan_scenario(parse_scenario(data))


def test_target_heading_straight_at_the_pursuer():
    data = geo(airspaces=[], target={"lat": 47.0, "lon": 8.05, "heading_deg": 270, "speed_mps": 10})
    plan = ok(plan_scenario(parse_scenario(data)))
    assert plan.route == "LS+S_T" or plan.route == "RS+S_T"
    # straight at it: the only turn is the few arc-seconds between the initial bearing and 90 degrees
    assert plan.lengths[0] + plan.lengths[1] < 0.1


def test_target_and_pursuer_at_the_same_point():
    data = geo(airspaces=[], target={"lat": 47.0, "lon": 8.0, "heading_deg": 10, "speed_mps": 10})
    plan = ok(plan_scenario(parse_scenario(data)))
    assert plan.intercept.time_s == 0.0 and plan.pursuer_length == 0.0


def test_start_turning_circle_overlapping_an_airspace():
    # an airspace just left of the pursuer cuts its left turning circle
    data = geo(airspaces=[{"name": "left", "lat": 47.0025, "lon": 8.0, "radius_m": 200}],
               target={"lat": 47.02, "lon": 7.99, "heading_deg": 90, "speed_mps": 5})
    plan = ok(plan_scenario(parse_scenario(data)))
    assert plan.verification.geodesic.min_clearance_m["left"] >= 0


def test_scenario_across_the_antimeridian():
    data = geo(pursuer__lon=179.98, pursuer__heading_deg=90,
               target={"lat": 47.01, "lon": -179.95, "heading_deg": 180, "speed_mps": 10},
               airspaces=[{"name": "dateline", "lat": 47.003, "lon": -179.995, "radius_m": 300}])
    plan = ok(plan_scenario(parse_scenario(data)))
    assert -180 <= plan.intercept.lon < 180
    assert plan.intercept.lon < -179.9  # met east of the line


def test_scenario_above_80_degrees_latitude():
    data = geo(pursuer__lat=85.0, target={"lat": 85.01, "lon": 8.3, "heading_deg": 180, "speed_mps": 10},
               airspaces=[{"name": "polar", "lat": 85.004, "lon": 8.1, "radius_m": 400}])
    plan = ok(plan_scenario(parse_scenario(data)))
    assert plan.verification.geodesic.endpoint_miss_m < 5


def test_a_slower_pursuer_is_explained():
    data = geo(airspaces=[], target={"lat": 47.0, "lon": 8.2, "heading_deg": 90, "speed_mps": 40})
    with pytest.raises(InfeasibleError, match="at least as fast"):
        plan_scenario(parse_scenario(data))


@pytest.mark.parametrize("r_min", [1.0, 0.548098103392354])
def test_a_target_as_fast_as_the_pursuer_on_a_parallel_course_is_not_met_at_an_absurd_time(r_min):
    # Its speed, rebuilt from components, came out 1e-15 below the pursuer's: the horizon was then
    # 1.6e16 s and rounding "met" the parallel chase at 3e14 s (found by the property test).
    scn = {"frame": "local", "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 7.0, "min_turn_radius": r_min},
           "target": {"x": 0, "y": 1, "theta": 0.3046875, "speed": 7.0}, "airspaces": []}
    with pytest.raises(InfeasibleError, match="at least as fast as the pursuer"):
        plan_scenario(scn)


def test_a_scenario_too_large_for_the_projection_is_refused():
    data = geo(pursuer__speed_mps=250, pursuer__min_turn_radius_m=2000, safety_margin_m=20,
               target={"lat": 60.0, "lon": 40.0, "heading_deg": 0, "speed_mps": 10},
               airspaces=[])
    with pytest.raises(InfeasibleError, match="too large an area"):
        plan_scenario(parse_scenario(data))


def test_planning_past_its_time_budget_is_a_clear_timeout():
    from gcs.errors import PlanningTimeout
    data = geo()
    data["time_budget_s"] = 1e-6
    with pytest.raises(PlanningTimeout, match="budget"):
        plan_scenario(parse_scenario(data))


def test_a_budget_can_also_be_given_per_call():
    from gcs.errors import PlanningTimeout
    with pytest.raises(PlanningTimeout):
        plan_scenario(parse_scenario(geo()), time_budget_s=1e-6)
