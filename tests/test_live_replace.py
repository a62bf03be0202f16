"""Replacing a mission in flight whose first arc the vehicle has already passed, on the mock calibrated as
ArduPlane SITL: started at its loiter the vehicle circles once more (ArduPlane leaves a loiter only when
heading for the next waypoint), as ArduPlane SITL did after a late re-plan whose activation overran;
started at the item after it (the loop's choice, InterceptLoop._first_item) it flies straight on."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.live.link import MavlinkLink
from gcs.live.path import ground_distance
from gcs.mavlink.items import MissionItem
from gcs.mavlink.mission import Mission
from live_cases import HOME, SITL_ROLL_LIMIT_DEG, offset
from sitl_mock import SITL_CALIBRATION, MockVehicle

R = 150.0
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _item(command, north, east, p1=0.0, p2=0.0, p3=0.0):
    lat, lon = offset(north, east)
    return MissionItem(0, command, REL, p1, p2, p3, 0.0, round(lat * 1e7), round(lon * 1e7), 100.0)


def _mission(items) -> Mission:
    home = MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, 0, 0, 0, 0,
                       round(HOME[0] * 1e7), round(HOME[1] * 1e7), HOME[2])
    speed = MissionItem(0, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_GLOBAL, 0.0, 22.0, -1.0, 0, 0, 0, 0.0)
    items = [home, speed] + items
    return Mission([MissionItem(n, *[getattr(i, f) for f in ("command", "frame", "param1", "param2", "param3",
                                                              "param4", "x", "y", "z")]) for n, i in enumerate(items)],
                   [], "loiter", "ardupilot-plane")


@pytest.mark.parametrize("first_seq, circles", [(1, True), (3, False)])
def test_a_passed_short_first_loiter_is_circled_again_unless_skipped(first_seq, circles):
    turn = 22.0 ** 2 / (9.80665 * math.tan(math.radians(SITL_ROLL_LIMIT_DEG)))
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, heading_deg=0.0, start_alt_m=100.0, speedup=20.0,
                     airspeed_mps=22.0, turn_radius_m=turn, **SITL_CALIBRATION) as v:
        link = MavlinkLink(f"udpout:127.0.0.1:{v.port}")
        try:
            north = _mission([_item(mavlink.MAV_CMD_NAV_WAYPOINT, 20000.0, 0.0, p2=5.0)])
            link.upload(north, None)
            link.activate(north, True, 1)
            end = link.now() + 10.0
            while link.now() < end:
                link.poll(0.05)
            s = link.state()
            n0 = ground_distance(HOME[0], HOME[1], s.lat, HOME[1])
            # A right turn of 12 deg at R_min starting 80 m behind the vehicle (so it is 55 m past the
            # arc's end), then a leg along the tangent at its end: the shape of a late, small correction.
            a = math.radians(12.0)
            start = n0 - 80.0
            exit_n, exit_e = start + R * math.sin(a), R * (1 - math.cos(a))
            far = (exit_n + 3000.0 * math.cos(a), exit_e + 3000.0 * math.sin(a))
            late = _mission([_item(mavlink.MAV_CMD_NAV_LOITER_TURNS, start, R, p3=R),
                             _item(mavlink.MAV_CMD_NAV_WAYPOINT, *far, p2=5.0)])
            link.upload(late, None)
            link.activate(late, False, first_seq)
            off, end = 0.0, link.now() + 60.0
            while link.now() < end:
                link.poll(0.05)
                s = link.state()
                # distance from the leg's line (through the arc's exit, along its tangent)
                n = ground_distance(HOME[0], HOME[1], s.lat, HOME[1]) * (1 if s.lat >= HOME[0] else -1)
                e = ground_distance(s.lat, HOME[1], s.lat, s.lon) * (1 if s.lon >= HOME[1] else -1)
                off = max(off, abs((n - exit_n) * math.sin(a) - (e - exit_e) * math.cos(a)))
        finally:
            link.close()
    print(f"\nstarted at item {first_seq}: {off:.0f} m off the leg at most")
    if circles:
        assert off > R * 0.8, off  # round the circle again, far off the leg
    else:
        assert off < 30.0, off  # the chord of the skipped arc and on along the leg
