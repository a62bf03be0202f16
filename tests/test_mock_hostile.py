"""Hostile input to the mock over real UDP: non-finite numbers and cut frames.

Each case is sent to a running vehicle holding a known mission; afterwards the
vehicle must still answer a heartbeat and give back that mission unchanged. Waits
are test timeouts, never the property tested.
"""
from __future__ import annotations

import math

import pytest

from sitl_mock import MockVehicle
from sitl_mock.storage import Item
from sitl_mock.testing import GroundClient
from sitl_mock.wire import Codec, mavlink as C

HOME = (-35.363262, 149.165237, 584.0)
LAT, LON = int(HOME[0] * 1e7), int(HOME[1] * 1e7)
NAN, INF = math.nan, math.inf


def _mission() -> list[Item]:
    home = Item(0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL, x=LAT, y=LON, z=HOME[2])
    return [home] + [Item(i, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, x=LAT + 5000 * i, y=LON,
                          z=100.0) for i in (1, 2)]


@pytest.fixture
def link():
    """A vehicle with a three-item mission stored, and a client that has uploaded it."""
    with MockVehicle("udpin:127.0.0.1:0", home=HOME) as vehicle, GroundClient(vehicle.port) as ground:
        assert ground.hello() is not None
        assert ground.upload(_mission()) == C.MAV_MISSION_ACCEPTED
        stored = ground.download()
        assert stored is not None and len(stored) == 3
        yield vehicle, ground, stored


def _still_answers(ground: GroundClient, stored: list[Item]) -> None:
    ground.drain()
    assert ground.hello() is not None, "no HEARTBEAT after the hostile input"
    assert ground.download() == stored, "the stored mission changed or could not be read back"


COMMANDS_LONG = [
    pytest.param(C.MAV_CMD_DO_SET_MODE, (1, NAN), id="set-mode-nan"),
    pytest.param(C.MAV_CMD_DO_SET_MODE, (1, INF), id="set-mode-inf"),
    pytest.param(C.MAV_CMD_DO_SET_MISSION_CURRENT, (NAN,), id="set-current-nan"),
    pytest.param(C.MAV_CMD_DO_SET_MISSION_CURRENT, (-INF,), id="set-current-minus-inf"),
    pytest.param(C.MAV_CMD_MISSION_START, (NAN,), id="mission-start-nan"),
    pytest.param(C.MAV_CMD_MISSION_START, (INF,), id="mission-start-inf"),
    pytest.param(C.MAV_CMD_DO_CHANGE_SPEED, (NAN, 20.0), id="change-speed-type-nan"),
    pytest.param(C.MAV_CMD_DO_CHANGE_SPEED, (0, INF), id="change-speed-inf"),
    pytest.param(C.MAV_CMD_DO_CHANGE_SPEED, (0, 3e38), id="change-speed-too-fast"),
    pytest.param(C.MAV_CMD_COMPONENT_ARM_DISARM, (NAN,), id="arm-nan"),
    pytest.param(C.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, NAN), id="arm-param7-nan"),
]


@pytest.mark.parametrize("command, params", COMMANDS_LONG)
def test_non_finite_command_long_is_denied(link, command, params):
    vehicle, ground, stored = link
    mode = vehicle.mode_name
    assert ground.command(command, *params, timeout=5.0) == C.MAV_RESULT_DENIED
    assert vehicle.mode_name == mode and not vehicle.autopilot.armed
    _still_answers(ground, stored)


@pytest.mark.parametrize("field", ["param2", "z"])
def test_non_finite_command_int_is_denied(link, field):
    vehicle, ground, stored = link
    values = {"param1": 1.0, "param2": 10.0, "z": 0.0, field: NAN}  # DO_SET_MODE AUTO, but for the NaN
    ground.send(C.MAVLink_command_int_message(1, 1, C.MAV_FRAME_GLOBAL, C.MAV_CMD_DO_SET_MODE, 0, 0,
                                              values["param1"], values["param2"], 0, 0, 0, 0, values["z"]))
    ack = ground.recv("COMMAND_ACK", timeout=5.0, where=lambda m: m.command == C.MAV_CMD_DO_SET_MODE)
    assert ack is not None and ack.result == C.MAV_RESULT_DENIED
    assert vehicle.mode_name == "MANUAL"
    _still_answers(ground, stored)


@pytest.mark.parametrize("name, value, current", [
    ("AIRSPEED_CRUISE", NAN, 22.0), ("AIRSPEED_CRUISE", INF, 22.0), ("AIRSPEED_CRUISE", 3e38, 22.0),
    ("WP_LOITER_RAD", NAN, 60.0), ("NAVL1_PERIOD", 1e-30, 17.0), ("SIM_TURN_RAD", -INF, 50.0),
])
def test_refused_param_set_keeps_the_current_value(link, name, value, current):
    vehicle, ground, stored = link
    ground.send(C.MAVLink_param_set_message(1, 1, name.encode(), value, C.MAV_PARAM_TYPE_REAL32))
    ground.send(C.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    reply = ground.recv("PARAM_VALUE", timeout=5.0, where=lambda m: m.param_id == name)
    assert reply is not None and reply.param_value == pytest.approx(current)
    # Whatever else arrived for this name (a finite refused value is answered with the kept one).
    assert all(m.param_value == pytest.approx(current) for m in ground.drain(("PARAM_VALUE",))
               if m.param_id == name)
    _still_answers(ground, stored)


def _upload_raw(ground: GroundClient, second) -> int | None:
    """Upload home then `second` (a raw MISSION_ITEM[_INT]); the final MISSION_ACK's result."""
    ground.drain()
    ground.send(C.MAVLink_mission_count_message(1, 1, 2, 0))
    first = _mission()[0].to_item_int(1, 1)
    for expected, msg in ((0, first), (1, second)):
        req = ground.recv(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), timeout=5.0)
        if req is None or req.get_type() == "MISSION_ACK" or req.seq != expected:
            return None
        ground.send(msg)
    ack = ground.recv("MISSION_ACK", timeout=5.0)
    return None if ack is None else ack.type


def _legacy_wp(x: float, y: float, z: float = 100.0, p1: float = 0.0):
    return C.MAVLink_mission_item_message(1, 1, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_CMD_NAV_WAYPOINT,
                                          0, 1, p1, 0, 0, 0, x, y, z, 0)


def _int_item(command: int, p=(0.0, 0.0, 0.0, 0.0), z: float = 100.0):
    return C.MAVLink_mission_item_int_message(1, 1, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command, 0, 1,
                                              *p, LAT, LON, z, 0)


@pytest.mark.parametrize("item, result", [
    pytest.param(_legacy_wp(NAN, HOME[1]), C.MAV_MISSION_INVALID_PARAM5_X, id="legacy-lat-nan"),
    pytest.param(_legacy_wp(-INF, HOME[1]), C.MAV_MISSION_INVALID_PARAM5_X, id="legacy-lat-inf"),
    pytest.param(_legacy_wp(HOME[0], NAN), C.MAV_MISSION_INVALID_PARAM6_Y, id="legacy-lon-nan"),
    pytest.param(_legacy_wp(HOME[0], HOME[1], z=NAN), C.MAV_MISSION_INVALID_PARAM7, id="legacy-alt-nan"),
    pytest.param(_legacy_wp(HOME[0], HOME[1], p1=INF), C.MAV_MISSION_INVALID_PARAM1, id="legacy-param1-inf"),
    pytest.param(_int_item(C.MAV_CMD_NAV_WAYPOINT, z=INF), C.MAV_MISSION_INVALID_PARAM7, id="int-alt-inf"),
    pytest.param(_int_item(C.MAV_CMD_NAV_LOITER_TURNS, (NAN, 0, 60, 0)), C.MAV_MISSION_INVALID_PARAM1,
                 id="int-turns-nan"),
    pytest.param(_int_item(C.MAV_CMD_NAV_LOITER_TURNS, (1, 0, INF, 0)), C.MAV_MISSION_INVALID_PARAM3,
                 id="int-radius-inf"),
    pytest.param(_int_item(C.MAV_CMD_DO_CHANGE_SPEED, (0, NAN, -1, 0)), C.MAV_MISSION_INVALID_PARAM2,
                 id="int-speed-nan"),
])
def test_non_finite_mission_item_is_refused_with_its_field(link, item, result):
    vehicle, ground, stored = link
    assert _upload_raw(ground, item) == result
    _still_answers(ground, stored)


def test_a_cut_frame_does_not_swallow_the_next_datagram(link):
    vehicle, ground, stored = link
    # A MAVLink 2 header claiming a 255-byte payload, in a 10-byte datagram.
    ground.sock.sendto(bytes([0xFD, 255, 0, 0, 7, 255, 190, 0, 0, 0]), ground.addr)
    ground.drain()
    # Sent once, never repeated: only parsing each datagram on its own answers it.
    ground.send(C.MAVLink_mission_request_list_message(1, 1, 0))
    count = ground.recv("MISSION_COUNT", timeout=5.0)
    assert count is not None and count.count == len(stored)
    _still_answers(ground, stored)


def test_codec_drops_a_frame_cut_by_the_datagram_end():
    sender = C.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = C.MAVLink_heartbeat_message(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(sender)
    codec = Codec()
    assert codec.decode(frame[:-3]) == []
    assert [m.get_type() for m in codec.decode(frame)] == ["HEARTBEAT"]
    assert [m.get_type() for m in codec.decode(frame + frame[:5])] == ["HEARTBEAT"]
    assert [m.get_type() for m in codec.decode(frame)] == ["HEARTBEAT"]
