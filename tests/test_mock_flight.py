"""The mock flies stored missions the way ArduPlane does, within its turn-rate limit."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pyproj import Geod

from sitl_mock import MockVehicle
from sitl_mock.guidance import eas2tas
from sitl_mock.storage import FENCE, Item
from sitl_mock.testing import GroundClient
from sitl_mock.wire import mavlink as C

GEOD = Geod(ellps="WGS84")
HOME = (47.397742, 8.545594, 488.0)
ALT = 100.0
SPEED = 22.0  # AIRSPEED_CRUISE: equivalent airspeed
TAS = SPEED * eas2tas(HOME[2] + ALT)  # what the aircraft flies at 588 m above sea level
R_MIN = 60.0
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _offset(north: float, east: float) -> tuple[int, int]:
    lon, lat, _ = GEOD.fwd(HOME[1], HOME[0], math.degrees(math.atan2(east, north)), math.hypot(north, east))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def _wp(seq, north, east, accept=10.0) -> Item:
    x, y = _offset(north, east)
    return Item(seq, C.MAV_CMD_NAV_WAYPOINT, REL, param2=accept, x=x, y=y, z=ALT)


def _loiter(seq, north, east, turns, radius, xtrack=1.0) -> Item:
    x, y = _offset(north, east)
    return Item(seq, C.MAV_CMD_NAV_LOITER_TURNS, REL, param1=turns, param3=radius, param4=xtrack, x=x, y=y, z=ALT)


def _unlim(seq, north, east, radius=80.0) -> Item:
    x, y = _offset(north, east)
    return Item(seq, C.MAV_CMD_NAV_LOITER_UNLIM, REL, param3=radius, x=x, y=y, z=ALT)


def _home() -> Item:
    return Item(0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL, x=int(HOME[0] * 1e7), y=int(HOME[1] * 1e7), z=0)


def _vehicle(**kw) -> MockVehicle:
    opts = dict(home=HOME, heading_deg=0.0, start_alt_m=ALT, speedup=100.0, airspeed_mps=SPEED,
                turn_radius_m=R_MIN, position_rate_hz=10.0, max_wall_rate_hz=1000.0)
    opts.update(kw)
    return MockVehicle("udpin:127.0.0.1:0", **opts)


def _fly(v: MockVehicle, g: GroundClient, until_seq: int, timeout: float = 20.0, linger: float = 0.2):
    """Start the mission; record positions, MISSION_ITEM_REACHED and STATUSTEXT until `until_seq`
    is reached (and `linger` seconds more)."""
    assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 10) == C.MAV_RESULT_ACCEPTED
    assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_ACCEPTED
    assert g.command(C.MAV_CMD_MISSION_START) == C.MAV_RESULT_ACCEPTED
    track, reached, texts = [], [], []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        g.poll()
        msgs, g.inbox = g.inbox, []
        for m in msgs:
            kind = m.get_type()
            if kind == "GLOBAL_POSITION_INT":
                track.append(m)
            elif kind == "MISSION_ITEM_REACHED":
                reached.append((m.seq, len(track)))
            elif kind == "STATUSTEXT":
                texts.append(m.text)
        if reached and reached[-1][0] >= until_seq:
            deadline = min(deadline, time.monotonic() + linger)
    return track, reached, texts


def _en(track) -> np.ndarray:
    """(t, east, north, hdg_deg) of each sample, metres from home."""
    rows = []
    for m in track:
        az, _, d = GEOD.inv(HOME[1], HOME[0], m.lon * 1e-7, m.lat * 1e-7)
        a = math.radians(az)
        rows.append((m.time_boot_ms * 1e-3, d * math.sin(a), d * math.cos(a), m.hdg * 0.01))
    return np.array(rows)


SQUARE = [_home(), _wp(1, 800, 0), _wp(2, 800, 800), _wp(3, 0, 800), _wp(4, 0, 0),
          _loiter(5, -300, 0, 1.0, 150.0), _wp(6, 600, -600), _unlim(7, 900, -900)]


@pytest.fixture(scope="module")
def square_flight():
    with _vehicle() as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(SQUARE) == C.MAV_MISSION_ACCEPTED
        track, reached, texts = _fly(v, g, until_seq=6, linger=1.2)  # and ~2 min circling item 7
    return _en(track), reached, texts


def test_items_are_reached_in_order(square_flight):
    _, reached, texts = square_flight
    assert [seq for seq, _ in reached] == [1, 2, 3, 4, 5, 6]
    assert any(t.startswith("Reached waypoint #1") for t in texts)


def test_turn_rate_never_exceeds_speed_over_min_radius(square_flight):
    t, _, _, hdg = square_flight[0].T
    keep = np.concatenate(([True], np.diff(t) > 0))  # a report repeats with each item reached
    t, hdg = t[keep], hdg[keep]
    rates = np.abs((np.diff(hdg) + 180.0) % 360.0 - 180.0) / np.diff(t)
    limit = math.degrees(TAS / R_MIN)
    assert rates.max() <= limit * 1.01
    assert rates.max() >= limit * 0.9  # the square's corners do need the full rate


def test_waypoints_are_flown_within_their_acceptance_radius(square_flight):
    en, reached, _ = square_flight
    for seq, (north, east) in zip((1, 2, 3, 4), ((800, 0), (800, 800), (0, 800), (0, 0))):
        d = np.hypot(en[:, 1] - east, en[:, 2] - north).min()
        assert d < 25.0, f"waypoint {seq}: closest approach {d:.1f} m"


def test_loiter_flies_the_altitude_scaled_radius_then_leaves_toward_the_next_waypoint(square_flight):
    en, reached, _ = square_flight
    i4, i5 = dict(reached)[4], dict(reached)[5]
    seg = en[i4:i5]
    d = np.hypot(seg[:, 1] - 0.0, seg[:, 2] + 300.0)
    settled = d[len(d) // 3:]
    expected = 150.0 * eas2tas(HOME[2] + ALT) ** 2  # NAVL1_LIM_BANK = 0
    assert np.median(settled) == pytest.approx(expected, abs=3.0)
    # Tangent exit: the course at the end of the loiter points at waypoint 6 (within 10 deg + a step).
    t, e, n, hdg = en[i5]
    bearing = math.degrees(math.atan2(-600 - e, 600 - n)) % 360
    assert abs((hdg - bearing + 180) % 360 - 180) < 13.0


def test_mission_ends_circling_the_last_loiter_unlimited(square_flight):
    en, reached, _ = square_flight
    tail = en[en[:, 0] > en[-1, 0] - 30.0]
    d = np.hypot(tail[:, 1] + 900.0, tail[:, 2] - 900.0)
    assert np.abs(d - 80.0 * eas2tas(HOME[2] + ALT) ** 2).max() < 2.0
    assert 7 not in dict(reached)


def test_positive_lim_bank_keeps_the_commanded_radius_counter_clockwise():
    mission = [_home(), _loiter(1, 400, 0, 2.0, -150.0), _wp(2, 1500, 0)]
    with _vehicle(lim_bank_deg=45.0, speedup=100.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        track, reached, _ = _fly(v, g, until_seq=1)
    en = _en(track)
    half = en[len(en) // 2:]
    d = np.hypot(half[:, 1], half[:, 2] - 400.0)
    assert np.median(d) == pytest.approx(150.0, abs=3.0)
    bearing = np.unwrap(np.arctan2(half[:, 2] - 400.0, half[:, 1]))  # maths angle about the centre
    assert bearing[-1] - bearing[0] > math.pi  # counter-clockwise


@pytest.mark.parametrize("speed_type, value, expected", [(0, 28.0, 28.0 * TAS / SPEED), (1, 15.0, TAS),
                                                          (1, 27.0, 27.0)])
def test_change_speed_airspeed_holds_and_ground_speed_is_only_a_minimum(speed_type, value, expected):
    mission = [_home(), Item(1, C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_FRAME_MISSION, param1=speed_type, param2=value),
               _wp(2, 1500, 0), _unlim(3, 2000, 0)]
    with _vehicle(speedup=100.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        track, reached, _ = _fly(v, g, until_seq=2)
    assert [s for s, _ in reached] == [1, 2]
    speeds = [math.hypot(m.vx, m.vy) * 0.01 for m in track[5:]]
    assert np.median(speeds) == pytest.approx(expected, abs=0.05)


def test_default_acceptance_is_wp_radius_for_a_full_turn():
    # Waypoint 1 is followed by a 90 degree turn: with param2 = 0 it is reached at WP_RADIUS (50 m,
    # scaled by EAS2TAS^2 as turn_distance() does), well before the waypoint itself.
    mission = [_home(), _wp(1, 1000, 0, accept=0.0), _wp(2, 1000, 1000, accept=0.0), _unlim(3, 1000, 2000)]
    with _vehicle(speedup=100.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        track, reached, texts = _fly(v, g, until_seq=1)
    en = _en(track)
    at = dict(reached)[1]
    to_go = np.hypot(en[:, 1], 1000.0 - en[:, 2])
    accept = 50.0 * eas2tas(HOME[2] + ALT) ** 2
    # The vehicle reports its position with each MISSION_ITEM_REACHED (the sample just
    # before the message), one simulation step after the check that found it in range.
    step_m = TAS * 0.02
    assert to_go[at - 1] <= accept < to_go[at - 2] + step_m


def test_mission_end_switches_to_rtl():
    mission = [_home(), _wp(1, 600, 0)]
    with _vehicle(speedup=100.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        _, reached, texts = _fly(v, g, until_seq=1)
        assert any("Mission complete" in t for t in texts + [m.text for m in g.drain(("STATUSTEXT",))])
        assert g.recv("HEARTBEAT", timeout=3, where=lambda m: m.custom_mode == 11) is not None


def test_fence_breach_is_reported_with_the_circle():
    mission = [_home(), _wp(1, 2000, 0), _unlim(2, 2500, 0)]
    cx, cy = _offset(1000, 50)
    fence = [Item(0, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, C.MAV_FRAME_GLOBAL_INT, param1=300.0, x=cx,
                  y=cy + 90000, mission_type=FENCE),  # about 700 m east of the track
             Item(1, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, C.MAV_FRAME_GLOBAL_INT, param1=200.0, x=cx, y=cy,
                  mission_type=FENCE)]
    with _vehicle(speedup=100.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        assert g.upload(fence, mission_type=FENCE) == C.MAV_MISSION_ACCEPTED
        _, reached, texts = _fly(v, g, until_seq=1)
    breaches = [t for t in texts if t.startswith("fence breach:")]
    assert breaches == ["fence breach: circle 1"]
    assert "fence breach cleared: circle 1" in texts


def test_fence_breach_is_reported_with_the_polygon():
    # A concave (L-shaped) exclusion polygon across the track at 800-1200 m north, and a square
    # beside the track that is not entered: only the first polygon (items 0-5) is breached.
    mission = [_home(), _wp(1, 2000, 0), _unlim(2, 2500, 0)]
    ell = [(800, -100), (800, 300), (1000, 300), (1000, 100), (1200, 100), (1200, -100)]
    beside = [(800, 400), (800, 600), (1000, 600), (1000, 400)]
    fence = [Item(k, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, C.MAV_FRAME_GLOBAL_INT, param1=float(len(ring)),
                  x=_offset(n, e)[0], y=_offset(n, e)[1], mission_type=FENCE)
             for k, (ring, (n, e)) in enumerate([(ell, v) for v in ell] + [(beside, v) for v in beside])]
    with _vehicle(speedup=100.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        assert g.upload(fence, mission_type=FENCE) == C.MAV_MISSION_ACCEPTED
        _, reached, texts = _fly(v, g, until_seq=1)
    breaches = [t for t in texts if t.startswith("fence breach")]
    assert breaches == ["fence breach: polygon 0", "fence breach cleared: polygon 0"]


def test_set_mode_message_selects_auto_and_heartbeat_reports_it():
    with _vehicle() as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        # Without a mission ArduPlane accepts AUTO and falls back to RTL.
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 10) == C.MAV_RESULT_ACCEPTED
        assert g.recv("HEARTBEAT", timeout=3, where=lambda m: m.custom_mode == 11) is not None
        assert g.upload(SQUARE) == C.MAV_MISSION_ACCEPTED
        g.send(C.MAVLink_set_mode_message(1, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10))
        hb = g.recv("HEARTBEAT", timeout=3, where=lambda m: m.custom_mode == 10)
        assert hb is not None and not hb.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 99) == C.MAV_RESULT_FAILED


def test_vehicle_is_held_at_its_start_state_until_armed():
    with _vehicle(heading_deg=135.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        first = g.recv("GLOBAL_POSITION_INT", timeout=2)
        time.sleep(0.3)
        g.drain()
        later = g.recv("GLOBAL_POSITION_INT", timeout=2)
    assert (later.lat, later.lon) == (first.lat, first.lon) == (int(round(HOME[0] * 1e7)), int(round(HOME[1] * 1e7)))
    assert later.time_boot_ms > first.time_boot_ms
    assert later.hdg == 13500 and later.relative_alt == int(ALT * 1000)


def _collect(g: GroundClient, seconds: float) -> list:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        g.poll()
    return g.drain()


@pytest.mark.parametrize("home_alt", [0.0, 1500.0])
def test_airspeed_is_flown_as_eas_and_reported_with_wind_and_home(home_alt):
    home = (HOME[0], HOME[1], home_alt)
    mission = [_home(), Item(1, C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_FRAME_MISSION, param1=0, param2=20.0),
               _wp(2, 3000, 0), _unlim(3, 3500, 0)]
    with _vehicle(home=home, speedup=50.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.command(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION) == C.MAV_RESULT_ACCEPTED
        got = g.recv("HOME_POSITION", timeout=3)
        assert got is not None and got.altitude == round(home_alt * 1000) and got.latitude == round(HOME[0] * 1e7)
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_VFR_HUD, 50_000) == C.MAV_RESULT_ACCEPTED
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 50_000) == C.MAV_RESULT_UNSUPPORTED
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        for cmd, *params in ((C.MAV_CMD_DO_SET_MODE, 1, 10), (C.MAV_CMD_COMPONENT_ARM_DISARM, 1),
                             (C.MAV_CMD_MISSION_START,)):
            assert g.command(cmd, *params) == C.MAV_RESULT_ACCEPTED
        _collect(g, 0.1)  # the start: DO_CHANGE_SPEED runs at once
        msgs = _collect(g, 0.4)  # 20 s on the straight leg
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_WIND, -1) == C.MAV_RESULT_ACCEPTED
        _collect(g, 0.05)
        after = [m for m in _collect(g, 0.2) if m.get_type() == "WIND"]
    huds = [m for m in msgs if m.get_type() == "VFR_HUD"]
    pos = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
    winds = [m for m in msgs if m.get_type() == "WIND"]
    assert len(pos) > 50 and winds and after == []
    # 20 Hz of VFR_HUD as asked, against 10 Hz of positions, both in simulated time.
    assert 1.7 < len(huds) / len(pos) < 2.3
    k = eas2tas(home_alt + ALT)  # the physical ratio, not SITL's squared one
    assert all(m.airspeed == pytest.approx(20.0, abs=1e-4) for m in huds)
    assert all(math.hypot(m.vx, m.vy) * 0.01 == pytest.approx(20.0 * k, abs=0.01) for m in pos)
    assert all(m.groundspeed == pytest.approx(20.0 * k, abs=1e-4) and m.alt == pytest.approx(home_alt + ALT)
               for m in huds)
    assert all(m.speed == 0.0 and m.speed_z == 0.0 for m in winds)


def test_a_loiter_without_the_tangent_flag_still_waits_for_the_heading():
    # As ArduPlane's verify_loiter_heading: param4 only says where the next leg starts. A quarter
    # turn clockwise round (400 N, 0 E), then a waypoint far to the south-west: the loiter goes on
    # until the course points there, well past the quarter turn.
    mission = [_home(), _loiter(1, 400, 0, 0.25, 150.0, xtrack=0.0), _wp(2, -2000, -2000), _unlim(3, -2500, -2500)]
    with _vehicle(lim_bank_deg=45.0) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(mission) == C.MAV_MISSION_ACCEPTED
        track, reached, _ = _fly(v, g, until_seq=1)
    en = _en(track)
    t, e, n, hdg = en[dict(reached)[1]]
    bearing = math.degrees(math.atan2(-2000 - e, -2000 - n)) % 360
    assert abs((hdg - bearing + 180) % 360 - 180) < 13.0
