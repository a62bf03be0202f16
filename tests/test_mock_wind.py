"""The mock in a steady wind: airspeed through the air mass, L1 over the ground, WIND and VFR_HUD as ArduPlane.

Positions are read over UDP as any ground station reads them; the expected figures are
the wind triangle's (ground velocity = air velocity + wind).
"""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from test_mock_flight import SPEED, TAS, _en, _fly, _home, _unlim, _vehicle, _wp

from sitl_mock.testing import GroundClient
from sitl_mock.wire import mavlink as C

W = 10.0  # m/s


def _first(g: GroundClient, kind: str):
    m = g.recv(kind, timeout=3)
    assert m is not None, f"no {kind}"
    return m


def test_disarmed_it_crabs_on_its_start_course_and_reports_the_wind_as_arduplane():
    # Course north, wind from the west: the heading is turned into the wind so the ground
    # track stays north; WIND says where it comes from (-90: ArduPilot's atan2(-wind.y, -wind.x)).
    crab = math.degrees(math.asin(W / TAS))
    with _vehicle(wind_mps=W, wind_from_deg=270.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        g.drain()
        wind, hud, pos = _first(g, "WIND"), _first(g, "VFR_HUD"), _first(g, "GLOBAL_POSITION_INT")
        assert wind.direction == pytest.approx(-90.0, abs=1e-4) and wind.speed == pytest.approx(W, abs=1e-5)
        assert hud.airspeed == pytest.approx(SPEED, abs=1e-4)  # EAS, whatever the wind
        assert hud.groundspeed == pytest.approx(math.sqrt(TAS ** 2 - W ** 2), abs=1e-4)
        assert (pos.vx, pos.vy) == (round(math.sqrt(TAS ** 2 - W ** 2) * 100), 0)  # north, over the ground
        assert pos.hdg * 0.01 == pytest.approx(360.0 - crab, abs=0.01)  # heading, not course
        assert hud.heading == round(360.0 - crab)

        # SIM_WIND_SPD / SIM_WIND_DIR change it in flight, as on SITL; an unusable value is refused.
        assert g.set_param("SIM_WIND_DIR", 0.0).param_value == 0.0
        assert g.set_param("SIM_WIND_SPD", 5.0).param_value == 5.0
        assert g.set_param("SIM_WIND_SPD", 1e6).param_value == 5.0
        g.drain()
        g.recv("WIND", timeout=3)  # one may have been on its way
        wind, hud = _first(g, "WIND"), _first(g, "VFR_HUD")
        assert abs(wind.direction) < 1e-4 and wind.speed == pytest.approx(5.0, abs=1e-5)
        assert hud.groundspeed == pytest.approx(TAS - 5.0, abs=1e-3)  # a headwind flying north


def test_calm_is_reported_as_arduplane_reports_a_zero_vector():
    with _vehicle() as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        wind = _first(g, "WIND")
    assert (wind.direction, wind.speed, wind.speed_z) == (-180.0, 0.0, 0.0)


def test_a_crosswind_leg_is_tracked_over_the_ground_at_the_wind_triangle_speed():
    # 3 km north with the wind from the east, then 2 km west with it behind.
    mission = [_home(), _wp(1, 3000, 0), _wp(2, 3000, -2000), _unlim(3, 3000, -2600, 150.0)]
    with _vehicle(wind_mps=W, wind_from_deg=90.0, lim_bank_deg=45.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        track, reached, _ = _fly(v, g, until_seq=2, timeout=30.0)
    en = _en(track)
    r = dict(reached)
    north = en[20:r[1] - 5]  # the first leg, past the first two seconds
    assert np.abs(north[:, 1]).max() < 0.5  # no drift across the track
    gs = np.hypot(np.diff(north[:, 1]), np.diff(north[:, 2])) / np.diff(north[:, 0])
    assert np.median(gs) == pytest.approx(math.sqrt(TAS ** 2 - W ** 2), abs=0.05)
    # The leg took its length over that ground speed, not over the airspeed.
    # Timed by the vehicle's own clock between two points of the leg (not by when a report
    # arrived: a busy machine may drop or delay datagrams).
    t_500, t_2500 = np.interp([500.0, 2500.0], north[:, 2], north[:, 0])
    assert t_2500 - t_500 == pytest.approx(2000.0 / math.sqrt(TAS ** 2 - W ** 2), abs=0.3)
    west = en[(r[1] + r[2]) // 2:r[2] - 5]  # the second half of the second leg
    assert np.abs(west[:, 2] - 3000.0).max() < 1.0
    gs = np.hypot(np.diff(west[:, 1]), np.diff(west[:, 2])) / np.diff(west[:, 0])
    assert np.median(gs) == pytest.approx(TAS + W, abs=0.05)


def _circle(turn_radius_m: float):
    """A loiter (150 m, clockwise) round (400 N, 0 E) in a 10 m/s westerly: (distance from the
    centre, bank angle from the heading rate, ground course) over two circles once captured."""
    mission = [_home(), _unlim(1, 400, 0, 150.0)]
    with _vehicle(wind_mps=W, wind_from_deg=270.0, lim_bank_deg=45.0, turn_radius_m=turn_radius_m) as v, \
            GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        track, _, _ = _fly(v, g, until_seq=1, timeout=1.5)  # a loiter never ends: 150 s simulated
        course = np.array([math.atan2(m.vy, m.vx) for m in track])  # compass radians
    en = _en(track)
    keep = en[:, 0] > en[0, 0] + 50.0  # captured by then
    t, e, n, hdg = en[keep].T
    d = np.hypot(e, n - 400.0)
    # The heading turns through the air at g tan(bank) / TAS.
    rate = np.gradient(np.unwrap(np.radians(hdg)), t)
    bank = np.degrees(np.arctan(np.abs(rate) * TAS / 9.80665))
    return d, bank, course[keep]


def test_a_loiter_in_wind_is_a_ground_circle_flown_with_more_bank_downwind():
    d, bank, course = _circle(turn_radius_m=60.0)
    # A circle in the air mass would drift 10 m/s x 45 s = 450 m a turn; this one stays put.
    assert np.abs(d - 150.0).max() < 6.0
    downwind = np.abs(np.remainder(course - math.pi / 2 + math.pi, 2 * math.pi) - math.pi) < math.radians(15)
    upwind = np.abs(np.remainder(course + math.pi / 2 + math.pi, 2 * math.pi) - math.pi) < math.radians(15)
    assert downwind.any() and upwind.any()
    # (TAS + W)^2 / r against (TAS - W)^2 / r: about 35 against 6 degrees.
    assert np.median(bank[downwind]) > 28.0 and np.median(bank[upwind]) < 12.0


def test_a_ground_circle_too_tight_for_the_bank_limit_drifts_out_downwind():
    # Bank limited to TAS^2 / 130 m (about 21 degrees): enough upwind, not downwind,
    # where the circle needs (TAS + W)^2 / 150 m; the aircraft is carried outside it.
    d, bank, course = _circle(turn_radius_m=130.0)
    assert bank.max() < math.degrees(math.atan(TAS ** 2 / 130.0 / 9.80665)) + 0.5
    assert d.max() > 170.0


@pytest.mark.parametrize("args, message", [
    (["--wind", "10"], "--wind '10': expected SPEED,FROM_DEG"),
    (["--wind", "ten,270"], "SPEED,FROM_DEG must be numbers"),
    (["--wind", "22,270"], "wind_mps: must be >= 0 and below the airspeed 22 m/s"),
    (["--wind", "nan,270"], "wind: speed and direction must be finite"),
])
def test_bad_wind_options_exit_2_with_the_reason(args, message):
    proc = subprocess.run([sys.executable, "-m", "sitl_mock", *args], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_wind_option_sets_the_wind_the_vehicle_reports():
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--listen", "udpin:127.0.0.1:0", "--wind", "6,45"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(proc.stdout.readline().rsplit(":", 1)[1])
        with GroundClient(port) as g:
            assert g.hello(timeout=10) is not None
            wind = _first(g, "WIND")
            assert (wind.direction, wind.speed) == (pytest.approx(45.0, abs=1e-4), pytest.approx(6.0, abs=1e-5))
            assert g.set_param("SIM_WIND_SPD", 2.0).param_value == 2.0
    finally:
        proc.kill()
        proc.wait(timeout=10)
