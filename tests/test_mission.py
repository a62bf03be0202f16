"""Mission builder: item layout, loiter encoding, ArduPlane storage rules, densification."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_mission_plans import example_names, hand_plan, notes_plan, scaled_example

from gcs.errors import ScenarioError
from gcs.frame import GEOD, Frame
from gcs.mavlink.items import FENCE, MissionItem, f32, same_frame
from gcs.mavlink.mission import build_fence, build_mission
from gcs.plan import Plan
from gcs.mavlink.airdata import AirspeedRatio, isa_eas2tas
from gcs.mavlink.profiles import eas2tas_sq, get_profile

DO_CHANGE_SPEED, NAV_LOITER_UNLIM = mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_NAV_LOITER_UNLIM
LOITER, WAYPOINT = mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_WAYPOINT
# Anchored on the repository, not the working directory (pytest may run from tests/).
EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.json"))


def path_items(m):
    return [i for i in m.items[2:] if i.command in (LOITER, WAYPOINT)]


def latlon(item):
    return item.x * 1e-7, item.y * 1e-7


def ground(a, b):
    return GEOD.inv(a[1], a[0], b[1], b[0])[2]


def test_layout_home_speed_path_and_final_loiter():
    plan = notes_plan()
    m = build_mission(plan)
    home, speed = m.items[0], m.items[1]
    assert (home.seq, home.command) == (0, WAYPOINT)
    assert abs(home.x * 1e-7 - plan.pursuer.lat) < 1e-7 and abs(home.y * 1e-7 - plan.pursuer.lon) < 1e-7
    # 22 m/s true airspeed at 100 m over a home assumed at sea level, commanded as EAS.
    assert speed.command == DO_CHANGE_SPEED and speed.param1 == 0.0
    assert speed.param2 == f32(22.0 / isa_eas2tas(100.0)) and 21.88 < speed.param2 < 21.9
    assert [i.seq for i in m.items] == list(range(len(m.items)))
    assert all(i.frame == 6 and i.z == 100.0 for i in m.items[2:])
    assert m.items[-1].command == NAV_LOITER_UNLIM
    assert m.eas2tas.source == "assumed sea level" and m.to_dict()["eas2tas"]["ratio"] == round(isa_eas2tas(100.0), 6)
    assert any("equivalent airspeed 21.89" in line and "assumed sea level" in line for line in m.report)


def test_loiters_are_centred_signed_and_exit_tangentially():
    plan = notes_plan()
    m = build_mission(plan, lim_bank_deg=45.0)  # no radius scaling: radii as planned
    loiters = [i for i in m.items if i.command == LOITER]
    assert [i.param3 for i in loiters] == [-150.0, 250.0]  # L = counter-clockwise = negative
    assert all(i.param4 == 1.0 for i in loiters)
    for item, seg in zip(loiters, (plan.segments[0], plan.segments[2])):
        assert ground(latlon(item), seg.center_latlon) < 0.02
    # each loiter is followed by the waypoint that ends the straight leaving it
    for i, item in enumerate(m.items):
        if item.command == LOITER:
            assert m.items[i + 1].command == WAYPOINT


def test_turn_fraction_is_rounded_down_to_1_256():
    m = build_mission(notes_plan(), lim_bank_deg=45.0)
    first = next(i for i in m.items if i.command == LOITER)
    planned = 119.0 / 360.0
    assert first.param1 == math.floor(planned * 256) / 256
    assert planned - 1 / 256 < first.param1 <= planned


def test_arc_of_more_than_a_turn_splits_into_whole_turns_and_fraction():
    plan = hand_plan([("S", 100.0), ("R", 200.0, 540.0 + 90.0, "hold"), ("S", 300.0)])
    m = build_mission(plan, lim_bank_deg=45.0)
    loiters = [i for i in m.items if i.command == LOITER]
    assert [i.param1 for i in loiters] == [1.0, 0.75]
    assert [i.param4 for i in loiters] == [0.0, 1.0]
    assert loiters[0].eta_s < loiters[1].eta_s


def test_ardupilot_storage_alters_nothing_the_builder_emits():
    prof = get_profile("ardupilot-plane")
    from gcs.planning.planner import plan_scenario
    assert len(EXAMPLES) >= 9, EXAMPLES
    from gcs.scenario import parse_scenario
    plans = [notes_plan(), notes_plan(alt_m=350.0)] + [plan_scenario(parse_scenario(scaled_example(n)))
                                                       for n in example_names()]
    for plan in plans:
        for mode in ("loiter", "waypoints"):
            for item in build_mission(plan, arc_mode=mode).items:
                stored = prof.stored(item)
                assert same_frame(stored.frame, item.frame)
                assert (stored.param1, stored.param2, stored.param3, stored.param4, stored.x, stored.y,
                        stored.z) == (item.param1, item.param2, item.param3, item.param4, item.x, item.y,
                                      item.z), item


@pytest.mark.parametrize("radius", [254.5, 305.0, 10000.0])
def test_unstorable_radius_falls_back_to_waypoints_with_a_report(radius):
    plan = hand_plan([("R", radius, 40.0), ("S", 500.0)], r_min=min(radius, 150.0))
    m = build_mission(plan, lim_bank_deg=45.0)
    assert not any(i.command == LOITER for i in m.items)
    assert m.fallbacks == 1
    assert any(f"{radius:.1f} m" in line and "waypoints" in line for line in m.report)


def test_storable_radii_are_kept_exactly_without_scaling():
    for radius in (75.0, 255.0, 300.0, 2550.0):
        plan = hand_plan([("L", radius, 30.0), ("S", 500.0)])
        m = build_mission(plan, lim_bank_deg=45.0)
        assert [i.param3 for i in m.items if i.command == LOITER] == [-radius]


def test_generic_profile_keeps_any_radius_and_exact_turns():
    plan = hand_plan([("L", 254.5, 30.0), ("S", 500.0)])
    m = build_mission(plan, profile="generic")
    (loiter,) = [i for i in m.items if i.command == LOITER]
    assert loiter.param3 == -254.5 and abs(loiter.param1 - 30.0 / 360.0) < 1e-7


def test_radius_is_compensated_for_altitude_scaling():
    # ardupilot-notes.md: x1.068 at 680 m above sea level; 150 m flew as 160 m.
    assert abs(eas2tas_sq(680.0) - 1.068) < 0.001
    m = build_mission(notes_plan(), home_amsl_m=580.0)
    first = next(i for i in m.items if i.command == LOITER)
    assert first.param3 == -140.0
    prof = get_profile("ardupilot-plane", home_amsl_m=580.0)
    assert abs(prof.flown_radius(140.0, 100.0, 22.0) - 150.0) < 0.6
    assert any("commanded as 140 m" in line and "x1.0680" in line for line in m.report)


def test_lim_bank_disables_scaling_only_when_the_sea_level_radius_is_smaller():
    prof = get_profile("ardupilot-plane", lim_bank_deg=45.0, home_amsl_m=580.0)
    assert prof.flown_radius(150.0, 100.0, 22.0) == 150.0  # 22^2/g = 49 m < 150 m
    assert prof.flown_radius(30.0, 100.0, 22.0) > 30.0


def test_waypoint_encoding_densifies_every_12_degrees_on_the_circle():
    plan = notes_plan()
    m = build_mission(plan, arc_mode="waypoints")
    assert not any(i.command == LOITER for i in m.items)
    arc = plan.segments[0]
    n_arc = math.ceil(119.0 / 12.0)
    arc_items = m.items[2:2 + n_arc]
    for item in arc_items:
        assert abs(ground(latlon(item), arc.center_latlon) - 150.0) < 0.05
    assert ground(latlon(arc_items[-1]), arc.end_latlon) < 0.02
    assert m.items[2 + n_arc].command == WAYPOINT  # end of the 924 m straight


def test_large_radius_densification_bounds_the_chord_sag():
    plan = hand_plan([("R", 10000.0, 20.0), ("S", 5000.0)], r_min=10000.0, speed=200.0)
    m = build_mission(plan, arc_mode="waypoints")
    step = 2 * math.acos(1 - 2.0 / 10000.0)
    assert len(m.items) == 2 + math.ceil(math.radians(20.0) / step) + 1 + 1


def test_acceptance_radius_is_small_whole_and_never_zero():
    for plan in (notes_plan(), hand_plan([("S", 3.0), ("L", 2.0, 90.0), ("S", 3.0)], r_min=2.0)):
        for mode in ("loiter", "waypoints"):
            wps = [i for i in build_mission(plan, arc_mode=mode).items[2:] if i.command == WAYPOINT]
            assert all(1.0 <= i.param2 <= 5.0 and i.param2 == int(i.param2) for i in wps)


def test_last_path_waypoint_is_the_intercept_and_mission_ends_loitering_there():
    plan = notes_plan()
    m = build_mission(plan)
    wp = m.items[m.intercept_seq]
    assert wp.command == WAYPOINT
    assert ground(latlon(wp), (plan.intercept.lat, plan.intercept.lon)) < 0.02
    assert abs(wp.eta_s - plan.intercept.time_s) < 1e-9
    assert m.items[-1].command == NAV_LOITER_UNLIM and (m.items[-1].x, m.items[-1].y) == (wp.x, wp.y)
    assert any("no exit leg" in line for line in m.report)


def test_exit_leg_is_encoded_after_the_intercept():
    plan = hand_plan([("L", 150.0, 60.0), ("S", 400.0)], exit_pieces=[("R", 150.0, 90.0), ("S", 800.0)])
    m = build_mission(plan)
    assert m.items[m.intercept_seq].eta_s == pytest.approx(plan.intercept.time_s)
    after = m.items[m.intercept_seq + 1:]
    assert [i.command for i in after] == [LOITER, WAYPOINT, NAV_LOITER_UNLIM]
    exit_end = plan.segments[-1].end_latlon
    assert ground(latlon(after[-1]), exit_end) < 0.02
    assert not any("no exit leg" in line for line in m.report)


def test_etas_never_decrease():
    for mode in ("loiter", "waypoints"):
        etas = [i.eta_s for i in build_mission(notes_plan(), arc_mode=mode).items]
        assert all(b >= a for a, b in zip(etas, etas[1:]))


def test_arc_followed_by_arc_is_a_loiter_exiting_toward_an_aim_point_reached_at_once():
    plan = hand_plan([("L", 150.0, 60.0), ("R", 150.0, 60.0), ("S", 300.0)])
    m = build_mission(plan, lim_bank_deg=45.0)
    path = m.items[2:m.intercept_seq + 1]
    assert [i.command for i in path] == [LOITER, WAYPOINT, LOITER, WAYPOINT]
    # Both exit on the tangent: ArduPlane leaves a loiter only once heading for the next waypoint.
    # The first stops 2.5 deg short (57.5 deg = 40.9/256 turn, rounded down) so the bank reversal
    # starts before the arcs meet; the second, taken up that early, counts 2.5 deg more (44.4/256).
    assert [(i.param1 * 256, i.param3, i.param4) for i in (path[0], path[2])] == [(40.0, -150.0, 1.0),
                                                                                (44.0, 150.0, 1.0)]
    # The aim point: on the first arc's end tangent, 120 m past its end, so a few metres of
    # cross-track turn its bearing by a few degrees only; its 255 m acceptance radius (the most
    # ArduPlane stores) covers every exit point, so it is reached at once.
    end = plan.segments[0].end_latlon
    assert ground(latlon(path[1]), end) == pytest.approx(120.0, abs=0.05) and path[1].param2 == 255.0
    az = GEOD.inv(end[1], end[0], path[1].y * 1e-7, path[1].x * 1e-7)[0]
    assert abs((az - (90.0 - math.degrees(plan.segments[0].end_heading)) + 180) % 360 - 180) < 0.5
    assert any("arc 0: another arc follows" in line for line in m.report) and m.fallbacks == 0


def test_a_hold_of_whole_turns_and_an_angle_flies_as_loiters():
    # A delayed plan's hold: 2 turns and 100 deg on the start circle, then the same circle on to the
    # path's first turn (merged with it), then a turn the other way and a straight.
    plan = hand_plan([("L", 150.0, 2 * 360.0 + 100.0, "hold"), ("L", 150.0, 20.0, "start-turn"),
                      ("R", 150.0, 45.0), ("S", 400.0)])
    m = build_mission(plan, lim_bank_deg=45.0)
    path = m.items[2:m.intercept_seq + 1]
    assert [(i.command, i.param1, i.param3, i.param4) for i in path] == [
        (LOITER, 2.0, -150.0, 0.0), (LOITER, 83 / 256, -150.0, 1.0), (WAYPOINT, 0.0, 0.0, 0.0),
        (LOITER, 33 / 256, 150.0, 1.0), (WAYPOINT, 0.0, 0.0, 0.0)]  # 120 - 2.5 and 45 + 2.5 deg counted
    assert m.fallbacks == 0


def test_loiter_radius_of_a_metre_or_less_is_refused_suggesting_unit_m():
    from gcs.planning.planner import plan_scenario
    from gcs.scenario import load_scenario
    plan = plan_scenario(load_scenario(EXAMPLES[[p.stem for p in EXAMPLES].index("ex1a")]))
    for mode in ("loiter", "waypoints"):  # waypoints too: the final loiter would be 1 m
        with pytest.raises(ScenarioError, match="1 m or less means 'use WP_LOITER_RAD'.*unit_m"):
            build_mission(plan, arc_mode=mode)


def test_airspeed_outside_the_profile_limits_is_warned_about():
    slow = build_mission(notes_plan(speed=8.0))
    assert any(line.startswith("WARNING") and "below the vehicle's AIRSPEED_MIN of 9" in line for line in slow.report)
    assert not any(line.startswith("WARNING") for line in build_mission(notes_plan()).report)
    fast = build_mission(notes_plan(speed=26.0))
    assert any("above the vehicle's AIRSPEED_MAX of 22" in line for line in fast.report)


@pytest.mark.parametrize("home, source", [(None, "assumed sea level"), (1400.0, "--home-amsl")])
def test_speed_is_commanded_as_eas_with_isa_at_home_plus_altitude(home, source):
    m = build_mission(notes_plan(), home_amsl_m=home)
    k = isa_eas2tas((home or 0.0) + 100.0)
    assert m.items[1].param2 == f32(22.0 / k) and m.eas2tas.source == source
    if home:
        assert k == pytest.approx(1.0760, abs=1e-4)  # ISA at 1,500 m: rho/rho0 = 0.8638 (standard table)


def test_a_given_ratio_sets_both_the_speed_and_the_loiter_scaling():
    given = AirspeedRatio(1.05, "measured", "test")
    m = build_mission(notes_plan(), eas2tas=given)
    assert m.items[1].param2 == f32(22.0 / 1.05) and m.eas2tas == given
    loiter = next(i for i in m.items if i.command == LOITER)
    assert abs(loiter.param3) == round(150.0 / 1.05 ** 2)  # ArduPlane scales loiters by its own EAS2TAS^2
    with pytest.raises(ScenarioError, match="eas2tas"):
        build_mission(notes_plan(), eas2tas=AirspeedRatio(3.0, "measured", "broken"))


def test_fence_uses_true_airspace_radius():
    plan = notes_plan()
    (item,) = build_fence(plan)
    assert (item.command, item.mission_type, item.frame, item.param1) == (5004, FENCE, 0, 240.0)
    assert abs(item.x * 1e-7 - plan.airspaces[0].lat) < 1e-7


def test_items_round_trip_through_dicts_and_eta_is_not_part_of_equality():
    m = build_mission(notes_plan())
    for item in m.items:
        assert MissionItem.from_dict(item.to_dict()) == item
        assert MissionItem.from_dict(item.to_dict()).eta_s == item.eta_s
    a = m.items[2]
    assert MissionItem.from_dict({**a.to_dict(), "eta_s": 999.0}) == a
    assert m.to_dict()["items"][2]["eta_s"] == a.eta_s


@pytest.mark.parametrize("kwargs, field", [
    ({"arc_mode": "spiral"}, "arc_mode"),
    ({"profile": "px5"}, "profile"),
    ({"max_sag_m": -1.0}, "max_sag_m"),
    ({"wind": 3}, "wind"),
])
def test_bad_options_are_specific_errors(kwargs, field):
    with pytest.raises(ScenarioError) as err:
        build_mission(notes_plan(), **kwargs)
    assert err.value.issues[0][0] == field


def test_failed_plan_is_refused():
    plan = notes_plan().model_copy(update={"status": "infeasible", "reason": "no path"})
    with pytest.raises(ScenarioError, match="not ok"):
        build_mission(plan)
    with pytest.raises(ScenarioError, match="unknown mission item field"):
        MissionItem.from_dict({"seq": 0, "bogus": 1})


def test_mission_ends_on_the_planners_clear_exit_loiter():
    base = hand_plan([("L", 150.0, 60.0), ("S", 400.0)], exit_pieces=[("S", 800.0)])
    centre = (base.segments[-1].end_latlon[0] + 0.0013, base.segments[-1].end_latlon[1])
    cx, cy = (float(v) for v in Frame.from_doc(base.frame).forward(*centre))
    plan = Plan.model_validate({**base.model_dump(mode="json"), "exit": {
        "available": True, "loiter": {"center": [cx, cy], "radius": 150.0, "center_latlon": list(centre),
                                      "radius_m": 150.0, "turn": "L"}}})
    m = build_mission(plan, lim_bank_deg=45.0)
    last = m.items[-1]
    assert last.command == NAV_LOITER_UNLIM and last.param3 == -150.0
    assert ground(latlon(last), centre) < 0.02
    assert any("clear exit loiter" in line for line in m.report)


def test_every_planned_example_ends_with_its_exit_loiter():
    from gcs.planning.planner import plan_scenario
    assert len(EXAMPLES) >= 9, EXAMPLES
    from gcs.scenario import parse_scenario
    for name in example_names():
        plan = plan_scenario(parse_scenario(scaled_example(name)))
        m = build_mission(plan)
        assert m.items[m.intercept_seq].eta_s == pytest.approx(plan.intercept.time_s)
        loiter = plan.exit.loiter if plan.exit and plan.exit.available else None
        if loiter:
            assert ground(latlon(m.items[-1]), loiter.center_latlon) < 0.05


@given(radius=st.floats(2.0, 3000.0), sweep=st.floats(2.0, 700.0), alt=st.floats(50.0, 3000.0),
       lim_bank=st.sampled_from([0.0, 45.0]))
@settings(max_examples=60)
def test_property_loiters_are_stored_unchanged_and_fly_the_planned_circle(radius, sweep, alt, lim_bank):
    plan = hand_plan([("R", radius, sweep), ("S", 300.0)], alt_m=round(alt, 2), r_min=min(radius, 150.0))
    m = build_mission(plan, lim_bank_deg=lim_bank)
    prof = get_profile("ardupilot-plane", lim_bank_deg=lim_bank)
    loiters = [i for i in m.items if i.command == LOITER]
    if not loiters:
        assert m.fallbacks == 1 and any("encoded as waypoints" in line for line in m.report)
        return
    turns = sum(i.param1 for i in loiters)
    assert sweep / 360.0 - 1 / 256 <= turns <= sweep / 360.0 + 1e-9
    for item in loiters:
        assert prof.stored(item) == item
        assert item.param3 > 0  # clockwise
        flown = prof.flown_radius(item.param3, plan.pursuer.alt_m, 22.0)
        assert abs(flown - radius) <= min(0.6, 0.01 * radius) + 1e-9
