"""The EAS2TAS ratio a mission's airspeed is commanded with: measured, from home, or assumed."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_mission_plans import notes_plan

from gcs.errors import ScenarioError
from gcs.mavlink import airdata
from gcs.mavlink.airdata import AirSample, air_sample, isa_eas2tas, measure, resolve
from gcs.mavlink.items import f32
from gcs.mavlink.session import VehicleSession
from sitl_mock import MockVehicle


def samples(n=30, *, k=1.05, eas=22.0, course_deg=30.0, turn_dps=0.0, climb=0.0, wind=(3.0, -4.0), t0=0.0,
            alt=800.0, home=600.0):
    """Telemetry of an aircraft flying TAS = k x EAS through a wind (north, east), at 10 Hz."""
    out = []
    for i in range(n):
        c = math.radians(course_deg + turn_dps * 0.1 * i)
        # The air velocity points along the heading; the ground velocity adds the wind.
        vn, ve = k * eas * math.cos(c) + wind[0], k * eas * math.sin(c) + wind[1]
        out.append(AirSample(t0 + 0.1 * i, vn, ve, climb, alt, alt - home, eas, wind[0], wind[1], 0.0))
    return out


def test_the_ratio_is_true_airspeed_through_the_wind_over_eas_in_steady_flight():
    m = measure(samples())
    assert m is not None and m.ratio == pytest.approx(1.05, abs=1e-9)
    assert m.samples == airdata.STEADY_SAMPLES and m.home_amsl_m == pytest.approx(600.0)


@pytest.mark.parametrize("unsteady", [dict(turn_dps=5.0), dict(climb=2.0), dict(eas=3.0), dict(n=19)])
def test_turning_climbing_not_flying_or_too_short_is_not_measured(unsteady):
    assert measure(samples(**unsteady)) is None


def test_the_latest_steady_run_is_used_after_a_turn():
    turn = samples(25, k=1.2, turn_dps=10.0)
    steady = samples(25, k=1.03, t0=2.5)
    assert measure(turn + steady).ratio == pytest.approx(1.03)


def test_a_wandering_airspeed_is_not_steady():
    s = samples()
    wobble = [AirSample(x.time_s, x.vn, x.ve, x.vd, x.alt_amsl_m, x.alt_rel_m, x.eas * (1.03 if i % 2 else 1.0),
                        x.wind_n, x.wind_e) for i, x in enumerate(s)]
    assert measure(wobble) is None


def test_an_implausible_ratio_is_refused():
    assert measure(samples(k=2.0)) is None


def test_resolve_prefers_measured_then_home_position_then_the_option_then_sea_level():
    m = measure(samples(alt=800.0, home=600.0))
    air, home = resolve(100.0, measured=m, home_position_amsl_m=600.0, home_amsl_m=0.0)
    # Carried from 800 m (where it was measured) to 700 m (home + mission altitude) by ISA.
    assert air.source == "measured" and air.ratio == pytest.approx(1.05 * isa_eas2tas(700) / isa_eas2tas(800))
    assert home == 600.0
    air, home = resolve(100.0, home_position_amsl_m=1400.0, home_amsl_m=0.0)
    assert (air.source, home, air.ratio) == ("home position", 1400.0, isa_eas2tas(1500.0))
    air, home = resolve(100.0, home_amsl_m=1400.0)
    assert (air.source, home) == ("--home-amsl", 1400.0) and "from --home-amsl" in air.detail
    air, home = resolve(100.0)
    assert (air.source, home, air.ratio) == ("assumed sea level", None, isa_eas2tas(100.0))


def test_isa_matches_the_standard_atmosphere():
    # rho/rho0 of the 1976 standard atmosphere: 0.8638 at 1,500 m, 0.7422 at 3,000 m.
    assert isa_eas2tas(0.0) == 1.0
    assert 1 / isa_eas2tas(1500.0) ** 2 == pytest.approx(0.8638, abs=1e-4)
    assert 1 / isa_eas2tas(3000.0) ** 2 == pytest.approx(0.7422, abs=1e-4)


def _mock(home_alt: float, **kw) -> MockVehicle:
    p = notes_plan().pursuer
    return MockVehicle("udpin:127.0.0.1:0", home=(p.lat, p.lon, home_alt), heading_deg=p.heading_deg,
                       start_alt_m=p.alt_m, speedup=20.0, **kw)


def test_a_session_builds_once_on_connecting_with_the_ratio_measured_on_the_link():
    with _mock(1500.0) as v:
        session = VehicleSession.for_plan(notes_plan(), home_amsl_m=0.0)  # a wrong option
        assert session._mission is None  # not built before the vehicle is asked
        with session.connect(f"udpout:127.0.0.1:{v.port}", timeout_s=5):
            m = session.mission
            assert m.eas2tas.source == "measured" and m.eas2tas.ratio == pytest.approx(isa_eas2tas(1600.0), abs=2e-4)
            assert m.items[1].param2 == f32(22.0 / m.eas2tas.ratio)
            assert any("HOME_POSITION says 1500 m, --home-amsl 0 m" in line for line in session.report)
            result = session.run(verify=True)
        assert result.to_dict()["mission"]["eas2tas"]["source"] == "measured"
        assert v.mission()[1].param2 == f32(22.0 / m.eas2tas.ratio)  # DO_CHANGE_SPEED as stored


def test_a_vehicle_not_flying_gives_isa_at_its_home_position():
    # Held at 3 m/s (below flying speed): nothing steady to measure, but its home is known.
    with _mock(1500.0, airspeed_mps=3.0) as v:
        with VehicleSession.for_plan(notes_plan()).connect(f"udpout:127.0.0.1:{v.port}", timeout_s=5) as session:
            m = session.mission
    assert (m.eas2tas.source, m.eas2tas.ratio) == ("home position", isa_eas2tas(1600.0))
    assert any("not measured on the link" in line for line in session.report)


def test_without_a_window_the_options_decide_and_refusals_come_before_connecting():
    with _mock(1500.0) as v:
        with VehicleSession.for_plan(notes_plan(), home_amsl_m=1400.0).connect(
                f"udpout:127.0.0.1:{v.port}", timeout_s=5, air_window_s=0) as session:
            assert session.mission.eas2tas.source == "--home-amsl"
    with pytest.raises(ScenarioError, match="unit_m"):
        VehicleSession.for_plan(_unit_plan())  # no vehicle is contacted


def _unit_plan():
    from test_mission_plans import hand_plan
    return hand_plan([("L", 1.0, 90.0), ("S", 10.0)], speed=6.0, r_min=1.0)


def test_air_sample_takes_the_wind_from_where_it_comes_and_the_units_of_the_messages():
    # 20 m/s north over the ground, 1 m/s east, climbing 0.5 m/s, at 600 m AMSL, 100 m above home;
    # a 5 m/s wind from the south (WIND.direction 180) blows north: 15 m/s through the air northwards.
    pos = mavlink.MAVLink_global_position_int_message(12345, 0, 0, 600000, 100000, 2000, 100, -50, 0)
    hud = mavlink.MAVLink_vfr_hud_message(14.2, 20.0, 0, 50, 0.5, 600.0)
    wind = mavlink.MAVLink_wind_message(180.0, 5.0, 0.0)
    s = air_sample(pos, hud, wind)
    assert (s.time_s, s.alt_amsl_m, s.alt_rel_m) == (12.345, 600.0, 100.0)
    assert s.eas == pytest.approx(14.2) and s.vd == pytest.approx(-0.5)
    assert (s.wind_n, s.wind_e) == (pytest.approx(5.0), pytest.approx(0.0, abs=1e-12))
    assert s.tas == pytest.approx(math.sqrt(15.0 ** 2 + 1.0 ** 2 + 0.5 ** 2))
