"""Delays that do not depend on rounding, and endings that never enter an airspace.

The delayed case of tests/data/delayed-sweep.json meets the target where it leaves an
airspace, on the margin circle; moving the start by centimetres must not decide whether
the plan exists. After the intercept everything flown (exit leg and the whole final
loiter circle) must stay out of every airspace, or the plan is refused.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs import densify
from gcs.errors import InfeasibleError
from gcs.planning.planner import plan_scenario

CASE = json.loads((Path(__file__).resolve().parent / "data" / "delayed-sweep.json").read_text())


def shifted(case: dict, metres: float) -> dict:
    p = case["pursuer"]
    moved = {**p, "x": p["x"] + metres * math.cos(p["theta"]), "y": p["y"] + metres * math.sin(p["theta"])}
    return {**case, "pursuer": moved, "time_budget_s": 60}


def flown_points(plan) -> np.ndarray:
    """Every segment (path and exit) sampled every degree / 200 pieces, and the final loiter circle."""
    parts = [densify.segment(s, max(1, math.ceil(math.degrees(s.length / s.radius))) if s.type == "arc" else 200)
             for s in plan.segments]
    loiter = plan.exit.loiter
    parts.append(densify.circle(loiter.center, loiter.radius, 720))
    return np.concatenate(parts)


def assert_never_inside(plan):
    """Sampled points at or outside every clearance circle (within the verifier's tolerance)."""
    assert plan.exit.available, plan.exit.reason
    pts = flown_points(plan)
    tol = plan.verification.tolerance
    for a in plan.airspaces:
        depth = a.clearance_radius - np.hypot(pts[:, 0] - a.x, pts[:, 1] - a.y).min()
        assert depth <= tol, f"{depth:.3g} inside {a.name}"


def test_every_start_shift_over_100_m_plans_the_same_delayed_structure():
    routes, times = set(), []
    for metres in np.linspace(0.0, 100.0, 200):
        plan = plan_scenario(shifted(CASE, float(metres)))
        v = plan.verification
        assert v.ok, (metres, v.failures)
        assert plan.delay is not None and plan.delay.needed, metres
        assert plan.pursuer_length == pytest.approx(plan.pursuer.speed * plan.intercept.time_s, rel=1e-9)
        routes.add(plan.route)
        times.append(plan.intercept.time_s)
    # the target leaves the airspace at 127.5 s whatever the start: (500 + 10) / 4
    assert times == pytest.approx([127.5] * len(times), abs=1e-9)
    assert len(routes) == 1, routes


def test_a_5_cm_shift_moves_the_hold_by_centimetres():
    a = plan_scenario(shifted(CASE, 40.0))
    b = plan_scenario(shifted(CASE, 40.05))
    assert a.route == b.route and a.intercept.time_s == b.intercept.time_s
    assert abs(a.delay.hold_length - b.delay.hold_length) < 0.1


def test_the_meeting_point_is_exactly_on_the_margin_circle():
    plan = plan_scenario(shifted(CASE, 0.0))
    a = plan.airspaces[0]
    assert math.hypot(plan.intercept.x - a.x, plan.intercept.y - a.y) == pytest.approx(a.clearance_radius,
                                                                                        rel=1e-12)


target_leaving = st.fixed_dictionaries({
    "r": st.floats(1.0, 6.0), "cx": st.floats(5, 30), "cy": st.floats(-20, 20),
    "heading": st.floats(0, 2 * math.pi), "vt": st.floats(0.3, 3), "vp": st.floats(4, 10),
    "rmin": st.floats(0.3, 2), "theta": st.floats(0, 2 * math.pi), "mode": st.sampled_from(["avoid", "tour"]),
    "margin": st.sampled_from([0.0, 0.2]), "second": st.booleans(),
})


@settings(max_examples=120, deadline=None)
@given(target_leaving)
def test_no_planned_track_enters_an_airspace_after_the_intercept_either(p):
    airspaces = [{"x": p["cx"], "y": p["cy"], "radius": p["r"]}]
    if p["second"]:  # a neighbour beyond the first, where an exit might go
        ang = p["heading"]
        airspaces.append({"x": p["cx"] + 2.2 * p["r"] * math.cos(ang), "y": p["cy"] + 2.2 * p["r"] * math.sin(ang),
                          "radius": p["r"]})
    scn = {"frame": "local", "mode": p["mode"], "safety_margin": p["margin"], "time_budget_s": 60,
           "pursuer": {"x": 0, "y": 0, "theta": p["theta"], "speed": p["vp"], "min_turn_radius": p["rmin"]},
           "target": {"x": p["cx"], "y": p["cy"], "theta": p["heading"], "speed": p["vt"]},
           "airspaces": airspaces}
    if min(math.hypot(a["x"], a["y"]) - a["radius"] - p["margin"] for a in airspaces) <= 0:
        return  # the pursuer would start inside
    try:
        plan = plan_scenario(scn)
    except InfeasibleError as err:
        assert err.reason
        return
    assert plan.verification.ok
    assert_never_inside(plan)


def test_an_intercept_heading_into_the_airspace_is_replaced_by_one_that_can_turn_away():
    # The earliest meeting point (t = 2.96 s) is on the margin circle, met heading into it:
    # nothing after it is clear. The planner meets the target later, where it can turn away.
    scn = {"frame": "local", "mode": "avoid", "time_budget_s": 60,
           "pursuer": {"x": 0, "y": 0, "theta": 5.96, "speed": 8.34, "min_turn_radius": 1.99},
           "target": {"x": 19.53, "y": -13.66, "theta": 2.7, "speed": 1.36},
           "airspaces": [{"x": 19.53, "y": -13.66, "radius": 4.03}]}
    plan = plan_scenario(scn)
    assert plan.verification.ok
    assert any("nothing after the earlier meeting point" in n for n in plan.solver.search.notes)
    assert plan.intercept.time_s == pytest.approx(3.86757, abs=1e-5)
    assert_never_inside(plan)


def test_a_second_path_at_the_same_time_is_noted_as_such_not_as_a_later_meeting():
    # The first path found to the earliest meeting point (t = 13.1438 s, its delay absorbed on the start
    # turn) ends with nothing clear after it; another path meets the target at the very same time.
    scn = {"frame": "local", "mode": "avoid", "time_budget_s": 20,
           "pursuer": {"x": 0, "y": 0, "theta": 3.3653389870460084, "speed": 6.1941335014755134,
                       "min_turn_radius": 0.644997311936767},
           "target": {"x": 16.917381247218497, "y": -12.09576572273221, "theta": 3.186696404429559,
                      "speed": 0.5937391461049621},
           "airspaces": [{"x": 13.09581912082906, "y": -13.966033043019923, "radius": 4.254672365199269}]}
    plan = plan_scenario(scn)
    assert plan.verification.ok and plan.exit is not None and plan.exit.available
    notes = [n for n in plan.solver.search.notes if n.startswith("met at")]
    assert notes == ["met at t = 13.1438 s, the earliest, on a second path: the first one found arrived with "
                     "nothing clear of the airspaces after it"]


def test_times_in_a_note_are_printed_with_the_digits_that_tell_them_apart():
    from gcs.planning.planner import _apart

    assert _apart(2.96, 3.86757) == ("2.96", "3.86757")
    assert _apart(5.3706412, 5.3706448) == ("5.370641", "5.370645")
    assert _apart(13.143829539193428, 13.143829539193428) is None


def pocket(allow_no_exit=None) -> dict:
    """A target creeping into a dead-end pocket narrower than two turn radii."""
    walls = [{"x": 20 + 1.5 * k, "y": side * 1.8, "radius": 1.0} for k in range(8) for side in (1, -1)]
    walls += [{"x": 31.5, "y": y, "radius": 1.0} for y in (-1.2, 0.0, 1.2)]
    scn = {"frame": "local", "mode": "avoid", "time_budget_s": 60, "horizon_s": 60,
           "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 3},
           "target": {"x": 24, "y": 0, "theta": 0.0, "speed": 0.05}, "airspaces": walls}
    if allow_no_exit is not None:
        scn["allow_no_exit"] = allow_no_exit
    return scn


def test_without_a_clear_continuation_the_plan_is_refused():
    with pytest.raises(InfeasibleError) as err:
        plan_scenario(pocket())
    assert "no continuation after the intercept is clear of the airspaces" in err.value.reason


def test_allow_no_exit_plans_it_and_says_there_is_no_exit():
    plan = plan_scenario(pocket(True))
    assert plan.verification.ok
    assert not plan.exit.available and plan.exit.reason
    assert not [s for s in plan.segments if s.role == "exit"]
    assert plan.scenario["allow_no_exit"] is True


def test_allow_no_exit_is_omitted_from_the_plan_when_unset():
    assert "allow_no_exit" not in plan_scenario(shifted(CASE, 0.0)).scenario


def test_a_geographic_plan_matches_the_planar_solve_of_the_same_geometry():
    # The delayed case 2.5 km east of 47 N 8 E: its intercept time is set by the airspace's
    # radius (the target comes out at (500 + 10) / 4 s), so an enlarged circle shows at once.
    from gcs.frame import GEOD
    lon, lat, _ = GEOD.fwd(8.0, 47.0, 90.0, 2500.0)
    geo = plan_scenario({
        "pursuer": {"lat": 47.0, "lon": 8.0, "heading_deg": 90, "speed_mps": 22, "min_turn_radius_m": 150},
        "target": {"lat": lat, "lon": lon, "heading_deg": 0, "speed_mps": 4},
        "airspaces": [{"lat": lat, "lon": lon, "radius_m": 500}], "safety_margin_m": 10, "time_budget_s": 60})
    planar = plan_scenario(shifted(CASE, 0.0))
    assert geo.verification.geodesic.ok
    assert geo.route == planar.route
    assert geo.intercept.time_s / planar.intercept.time_s == pytest.approx(1.0, abs=1e-5)
    assert geo.pursuer_length / planar.pursuer_length == pytest.approx(1.0, abs=1e-5)
