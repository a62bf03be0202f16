"""Missions for an airframe that turns less than its bank implies (docs/mavlink.md "Turn deficit").

ArduPlane SITL's plane reaches 0.73 of g tan(roll); L1 then flies every loiter wide. Given that
turn gain, the builder commands loiters tighter so they fly on the planned circle, and refuses turns
past the roll limit or past what L1's capture law holds.
"""
from __future__ import annotations

import pytest

from gcs.errors import ScenarioError
from gcs.mavlink.mission import build_mission
from gcs.mavlink.profiles import get_profile
from sitl.cases import paper_at
from sitl.harness import LIM_BANK_DEG, SITL_TURN, plan_for, relative_scenario
from sitl.mock import MOCK_START, fly_mock


def _plan(case: str, speed_mps: float):
    build, _ = paper_at(case, speed_mps)
    return plan_for(build(MOCK_START), 0.0, LIM_BANK_DEG)


def test_the_widening_model_gives_the_loiter_sitl_flew():
    # Measured on ArduPlane SITL: a 150 m loiter at 22 m/s settles at 156.5 m (NAVL1_PERIOD 15).
    prof = get_profile(turn_gain=0.73, l1_period_s=15.0)
    assert prof.widened(150.0, 22.0) == pytest.approx(156.5, abs=0.1)
    assert get_profile().widened(150.0, 22.0) == 150.0  # turn gain 1: flown as commanded


def test_loiters_are_commanded_tighter_so_they_fly_the_planned_circle():
    plan = _plan("ex2b", 28.0)
    m = build_mission(plan, lim_bank_deg=LIM_BANK_DEG, **SITL_TURN)
    prof = get_profile(lim_bank_deg=LIM_BANK_DEG, eas2tas=m.eas2tas.ratio, **SITL_TURN)
    start = plan.segments[0]
    loiter = m.items[2]
    assert loiter.command == 18 and abs(loiter.param3) == 83.0  # the 100 m start turn at 28 m/s
    assert prof.flown_radius(loiter.param3, plan.pursuer.alt_m, m.airspeed_mps) == pytest.approx(
        start.radius_m, abs=0.6)
    assert any("turn gain 0.73" in line and "commanded as 83 m" in line for line in m.report), m.report
    # The airspace arcs, planned on storable radii (520, 420 m), stay loiters in 10 m steps: the nearest
    # storable radius not flown inside the plan.
    assert m.fallbacks == 0, m.report
    assert any("not inside it" in line for line in m.report), m.report


def test_without_a_turn_gain_the_mission_is_as_before():
    plan = _plan("ex2b", 28.0)
    assert build_mission(plan, turn_gain=1.0, l1_period_s=15.0).items == build_mission(plan).items


def test_a_turn_past_the_roll_limit_is_refused_with_the_radius_that_would_fly():
    with pytest.raises(ScenarioError) as err:
        build_mission(_plan("ex1b", 28.0), lim_bank_deg=LIM_BANK_DEG, **SITL_TURN)
    text = str(err.value)
    assert "pursuer.min_turn_radius" in text and "65.5 deg of bank" in text and "ROLL_LIMIT_DEG of 65" in text
    assert "at least 52 m" in text


def test_a_turn_tighter_than_l1_holds_outside_its_circle_is_refused():
    # 24 m/s: 58.6 deg of bank is within the limit, but L1's capture demand holds no circle under 52.3 m.
    with pytest.raises(ScenarioError, match=r"tightest circle it holds is 52\.3 m"):
        build_mission(_plan("ex1b", 24.0), lim_bank_deg=LIM_BANK_DEG, **SITL_TURN)
    ok = build_mission(_plan("ex1b", 20.0), lim_bank_deg=LIM_BANK_DEG, **SITL_TURN)
    assert any(line.startswith("turns:") and "within ROLL_LIMIT_DEG 65" in line for line in ok.report)


def test_without_the_vehicles_roll_limit_a_steep_turn_is_a_warning():
    m = build_mission(_plan("ex1b", 28.0))
    assert any(line.startswith("WARNING:") and "ROLL_LIMIT_DEG of 45" in line for line in m.report), m.report


@pytest.mark.parametrize("field, value", [("turn_gain", 0.1), ("turn_gain", 1.5), ("l1_period_s", 0.0),
                                          ("roll_limit_deg", 95.0)])
def test_bad_airframe_options_are_refused_by_name(field, value):
    with pytest.raises(ScenarioError, match=field):
        build_mission(_plan("ex2b", 28.0), **{field: value})


def _delayed_in_wind(from_deg: float):
    # The delayed case with 100 m turns: in 10 m/s its circles are 211.8 m, storable in whole metres.
    s = relative_scenario(MOCK_START, speed_mps=22.0, turn_radius_m=100.0, target=(2500.0, 0.0, -90.0, 4.0),
                          airspaces=[(2500.0, 0.0, 500.0)], name="delayed-100")
    s["wind"] = {"speed_mps": 10.0, "from_deg": from_deg}
    return plan_for(s, 0.0, LIM_BANK_DEG, airframe=True)


def _first_loiter(plan):
    m = build_mission(plan, lim_bank_deg=LIM_BANK_DEG, **SITL_TURN)
    prof = get_profile(lim_bank_deg=LIM_BANK_DEG, eas2tas=m.eas2tas.ratio, **SITL_TURN)
    arc = plan.segments[0]
    assert arc.type == "arc" and arc.radius_m < 255.0
    loiter = next(i for i in m.items if i.command == 18)
    # the calm-air rule: the storable radius that flies the plan at the true airspeed
    calm = min(range(150, 256), key=lambda c: abs(prof.flown_radius(c, plan.pursuer.alt_m, m.airspeed_mps)
                                                  - arc.radius_m))
    return abs(loiter.param3), calm, m


def test_a_loiter_is_commanded_for_the_widening_over_the_courses_it_flies():
    # Entered downwind (wind from 270, the hold turns right from east), the arc is flown fast and crosswind:
    # widened more than at the true airspeed, so it is commanded tighter. Entered upwind, the start turn
    # (19 deg at 12 m/s) is widened less, so it is commanded wider.
    down, calm_down, m = _first_loiter(_delayed_in_wind(270.0))
    assert down < calm_down, m.report
    assert any("over its courses at" in line and f"commanded as {down:.0f} m" in line for line in m.report)
    up, calm_up, _ = _first_loiter(_delayed_in_wind(90.0))
    assert up > calm_up


def test_in_wind_with_turn_gain_1_the_mission_is_as_before():
    plan = _delayed_in_wind(270.0)
    assert build_mission(plan, turn_gain=1.0, l1_period_s=15.0).items == build_mission(plan).items


def test_the_calibrated_mock_flies_a_downwind_hold_on_time():
    # Measured: 26.0 m off at the planned time (+0.95 s) with the true-airspeed rule, 7.2 m (+0.25 s) so.
    plan = _delayed_in_wind(315.0)
    flight = fly_mock(plan, "loiter", 0.0, (10.0, 315.0), calibrated=True, lim_bank_deg=LIM_BANK_DEG)
    assert flight.at_planned_m < 15.0, flight
