"""The mock stores and returns items as ArduPlane does (measured table in the reference notes)."""
from __future__ import annotations

import numpy as np
import pytest

from sitl_mock import MockVehicle
from sitl_mock.storage import FENCE, Item
from sitl_mock.testing import GroundClient
from sitl_mock.wire import mavlink as C

HOME = (22.7376833, 89.057125, 12.0)
LAT, LON = int(HOME[0] * 1e7), int(HOME[1] * 1e7)

# (turns, radius, xtrack) sent -> read back, from ArduPlane 4.7 SITL (ardupilot-notes.md).
LOITER_TABLE = [
    ((0.25, -150, 1), (0.25, -150, 1)),
    ((0.5, 300, 1), (0.5, 300, 1)),
    ((1.5, 75, 1), (1, 75, 1)),
    ((2.75, -305, 0.5), (2, -300, 1)),
    ((3, 0, -1), (3, 0, 0)),
    ((0.999, 100, 2), (0.99609375, 100, 1)),
]


def _home_item(lat=LAT + 1000, lon=LON - 1000, z=55.5) -> Item:
    return Item(seq=0, command=C.MAV_CMD_NAV_WAYPOINT, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                x=lat, y=lon, z=z)


def _loiter(seq: int, turns: float, radius: float, xtrack: float) -> Item:
    return Item(seq=seq, command=C.MAV_CMD_NAV_LOITER_TURNS, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                param1=turns, param3=radius, param4=xtrack, x=LAT + 5000 * seq, y=LON, z=100.0)


@pytest.fixture(scope="module")
def plane():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME) as v:
        with GroundClient(v.port) as g:
            assert g.hello() is not None
            yield g


def test_loiter_turns_read_back_as_measured_on_arduplane(plane):
    items = [_home_item()] + [_loiter(i + 1, *sent) for i, (sent, _) in enumerate(LOITER_TABLE)]
    assert plane.upload(items) == C.MAV_MISSION_ACCEPTED
    got = plane.download()
    assert got is not None and len(got) == len(items)
    for item, (_, (turns, radius, xtrack)) in zip(got[1:], LOITER_TABLE):
        assert (item.param1, item.param3, item.param4) == pytest.approx((turns, radius, xtrack), abs=1e-6)
        assert item.param2 == 0.0


def test_radius_above_2550_m_is_stored_as_2550(plane):
    items = [_home_item(), _loiter(1, 0.5, -10000.0, 1)]
    assert plane.upload(items) == C.MAV_MISSION_ACCEPTED
    assert plane.download()[1].param3 == -2550.0


def test_item_zero_reads_back_as_the_vehicle_home(plane):
    items = [_home_item(), Item(1, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                x=LAT + 100, y=LON + 100, z=100.0)]
    assert plane.upload(items) == C.MAV_MISSION_ACCEPTED
    home = plane.download()[0]
    assert (home.command, home.frame) == (C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL)
    assert (home.x, home.y) == (LAT, LON)
    assert home.z == pytest.approx(HOME[2])


def test_waypoint_keeps_acceptance_and_passby_as_whole_metres_and_drops_hold_time(plane):
    wp = Item(1, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, param1=7.0, param2=3.7,
              param3=400.0, param4=45.0, x=LAT + 10, y=LON + 10, z=123.456)
    assert plane.upload([_home_item(), wp]) == C.MAV_MISSION_ACCEPTED
    got = plane.download()[1]
    assert (got.param1, got.param2, got.param3, got.param4) == (0.0, 3.0, 255.0, 0.0)
    # Relative frames come back as GLOBAL_RELATIVE_ALT, altitude in whole centimetres.
    assert got.frame == C.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert got.z == pytest.approx(123.45, abs=1e-4)
    assert (got.x, got.y) == (LAT + 10, LON + 10)


def test_change_speed_has_no_location_and_keeps_its_speed(plane):
    speed = Item(1, C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_FRAME_MISSION, param1=0.0, param2=23.25,
                 param3=-1.0, x=LAT, y=LON, z=5.0)
    assert plane.upload([_home_item(), speed]) == C.MAV_MISSION_ACCEPTED
    got = plane.download()[1]
    assert (got.param1, got.param2, got.param3, got.param4) == (0.0, 23.25, -1.0, 0.0)
    assert (got.frame, got.x, got.y, got.z) == (C.MAV_FRAME_GLOBAL, 0, 0, 0.0)


def test_legacy_mission_item_upload_converts_degrees_in_single_precision(plane):
    wp = Item(1, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, x=LAT + 12345, y=LON + 6789, z=80.0)
    assert plane.upload([_home_item(), wp], use_int=False) == C.MAV_MISSION_ACCEPTED
    got = plane.download()[1]
    # MISSION_ITEM carries float32 degrees, converted as float32 * 1e7f: under a metre
    # of resolution here, as on ArduPilot.
    f32 = np.float32
    assert got.x == int(f32(f32(wp.x * 1e-7)) * f32(1e7))
    assert got.y == int(f32(f32(wp.y * 1e-7)) * f32(1e7))
    assert abs(got.x - wp.x) < 100 and abs(got.y - wp.y) < 100


def test_fence_circles_keep_centre_and_radius(plane):
    fence = [Item(0, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, C.MAV_FRAME_GLOBAL_INT, param1=20000.0,
                  param2=3.0, x=LAT + 99, y=LON + 77, z=10.0, mission_type=FENCE)]
    assert plane.upload(fence, mission_type=FENCE) == C.MAV_MISSION_ACCEPTED
    got = plane.download(FENCE)
    assert len(got) == 1
    assert (got[0].command, got[0].param1, got[0].param2, got[0].x, got[0].y, got[0].z) == \
        (C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 20000.0, 0.0, LAT + 99, LON + 77, 0.0)
    assert got[0].mission_type == FENCE


def test_generic_profile_keeps_params_exactly():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, profile="generic") as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        loiter = _loiter(1, 2.75, -305.0, 0.5)
        assert g.upload([_home_item(), loiter]) == C.MAV_MISSION_ACCEPTED
        got = g.download()[1]
        assert (got.param1, got.param3, got.param4) == (2.75, -305.0, 0.5)
        assert got.frame == C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def test_download_with_legacy_request_answers_mission_item_and_warns(plane):
    assert plane.upload([_home_item(), _loiter(1, 0.5, 80, 1)]) == C.MAV_MISSION_ACCEPTED
    plane.drain()
    plane.send(C.MAVLink_mission_request_list_message(1, 1, 0))
    assert plane.recv("MISSION_COUNT").count == 2
    plane.send(C.MAVLink_mission_request_message(1, 1, 1, 0))
    item = plane.recv("MISSION_ITEM")
    assert item is not None and item.command == C.MAV_CMD_NAV_LOITER_TURNS
    assert item.x == pytest.approx((LAT + 5000) * 1e-7, abs=1e-5)
    warn = plane.recv("STATUSTEXT", where=lambda m: "MISSION_REQUEST_INT" in m.text)
    assert warn is not None
