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
from sitl.harness import LIM_BANK_DEG, SITL_TURN, plan_for
from sitl.mock import MOCK_START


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
