"""Mission-protocol server: ACK codes, one upload at a time, retransmission, restarts."""
from __future__ import annotations

import threading
import time

import pytest

from sitl_mock import MockVehicle
from sitl_mock.protocol import MissionServer, Peer
from sitl_mock.storage import MISSION_CAPACITY, Item
from sitl_mock.testing import GroundClient
from sitl_mock.wire import mavlink as C

HOME = (-35.363262, 149.165237, 584.0)
LAT, LON = int(HOME[0] * 1e7), int(HOME[1] * 1e7)
A = Peer(255, 190, ("127.0.0.1", 1001))
B = Peer(254, 190, ("127.0.0.1", 1002))


def _wp(seq: int, dlat: int = 0) -> Item:
    return Item(seq, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                x=LAT + 1000 * seq + dlat, y=LON, z=100.0)


def _mission(n: int, dlat: int = 0) -> list[Item]:
    return [_wp(i, dlat) for i in range(n)]


def _types(out) -> list[tuple]:
    """(message type, seq-or-result) pairs of the server's output."""
    pairs = []
    for msg, _ in out:
        kind = msg.get_type()
        pairs.append((kind, msg.type if kind == "MISSION_ACK" else getattr(msg, "seq", getattr(msg, "count", None))))
    return pairs


def _count(n: int, mission_type: int = 0):
    return C.MAVLink_mission_count_message(1, 1, n, mission_type)


# -- the state machine, stepped by hand ------------------------------------------------

@pytest.fixture
def server():
    return MissionServer("ardupilot-plane", lambda: HOME)


def _upload(server, peer, items, now=0.0):
    out = server.handle(_count(len(items)), peer, now)
    for it in items:
        out = server.handle(it.to_item_int(1, 1), peer, now)
    return out


def test_upload_asks_with_legacy_request_and_acks(server):
    assert _types(server.handle(_count(2), A, 0.0)) == [("MISSION_REQUEST", 0)]
    assert _types(server.handle(_wp(0).to_item_int(1, 1), A, 0.1)) == [("MISSION_REQUEST", 1)]
    assert _types(server.handle(_wp(1).to_item_int(1, 1), A, 0.2)) == [("MISSION_ACK", C.MAV_MISSION_ACCEPTED)]
    assert server.count(0) == 2


def test_second_client_is_denied_while_the_first_uploads(server):
    _upload(server, A, _mission(3))
    server.handle(_count(3), A, 1.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 1.1)
    assert _types(server.handle(_count(2), B, 1.2)) == [("MISSION_ACK", C.MAV_MISSION_DENIED)]
    assert _types(server.handle(_wp(1, 7).to_item_int(1, 1), B, 1.3)) == [("MISSION_ACK", C.MAV_MISSION_DENIED)]
    assert _types(server.handle(C.MAVLink_mission_request_list_message(1, 1, 0), B, 1.3)) == \
        [("MISSION_ACK", C.MAV_MISSION_DENIED)]
    server.handle(_wp(1).to_item_int(1, 1), A, 1.4)
    assert _types(server.handle(_wp(2).to_item_int(1, 1), A, 1.5)) == [("MISSION_ACK", C.MAV_MISSION_ACCEPTED)]
    assert [server.item(0, i).x for i in (1, 2)] == [_wp(1).x, _wp(2).x]


def test_uploader_may_restart_its_own_upload(server):
    server.handle(_count(5), A, 0.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 0.1)
    assert _types(server.handle(_count(2), A, 0.2)) == [("MISSION_REQUEST", 0)]
    assert _types(_upload(server, A, _mission(2), 0.3)) == [("MISSION_ACK", C.MAV_MISSION_ACCEPTED)]


def test_wrong_sequence_is_nacked_and_the_transfer_stays_open(server):
    server.handle(_count(3), A, 0.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 0.1)
    assert _types(server.handle(_wp(2).to_item_int(1, 1), A, 0.2)) == \
        [("MISSION_ACK", C.MAV_MISSION_INVALID_SEQUENCE)]
    assert server.receiving(0)
    assert _types(server.handle(_wp(1).to_item_int(1, 1), A, 0.3)) == [("MISSION_REQUEST", 2)]


def test_unsupported_command_ends_the_upload_and_keeps_the_old_mission(server):
    _upload(server, A, _mission(3))
    bad = Item(1, C.MAV_CMD_NAV_SPLINE_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, x=LAT, y=LON, z=50)
    server.handle(_count(2), A, 1.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 1.1)
    assert _types(server.handle(bad.to_item_int(1, 1), A, 1.2)) == [("MISSION_ACK", C.MAV_MISSION_UNSUPPORTED)]
    assert not server.receiving(0)
    assert server.count(0) == 3


def test_bad_frame_and_nan_params_have_their_own_codes(server):
    bad_frame = Item(1, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_LOCAL_NED, x=LAT, y=LON, z=50)
    server.handle(_count(2), A, 0.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 0.0)
    assert _types(server.handle(bad_frame.to_item_int(1, 1), A, 0.0)) == \
        [("MISSION_ACK", C.MAV_MISSION_UNSUPPORTED_FRAME)]
    nan_turns = Item(1, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, param1=float("nan"),
                     x=LAT, y=LON, z=50)
    server.handle(_count(2), A, 0.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 0.0)
    assert _types(server.handle(nan_turns.to_item_int(1, 1), A, 0.0)) == \
        [("MISSION_ACK", C.MAV_MISSION_INVALID_PARAM1)]


def test_capacity_and_initialisation_refuse_with_no_space(server):
    assert _types(server.handle(_count(MISSION_CAPACITY + 1), A, 0.0)) == [("MISSION_ACK", C.MAV_MISSION_NO_SPACE)]
    assert _types(server.handle(_count(MISSION_CAPACITY), A, 0.0)) == [("MISSION_REQUEST", 0)]
    server.restart()
    server.refuse_uploads = True
    assert _types(server.handle(_count(2), A, 0.0)) == [("MISSION_ACK", C.MAV_MISSION_NO_SPACE)]


def test_missing_item_is_requested_again_then_the_upload_is_cancelled(server):
    _upload(server, A, _mission(2))
    server.handle(_count(3), A, 10.0)
    server.handle(_wp(0).to_item_int(1, 1), A, 10.0)
    assert server.tick(10.5) == []
    assert _types(server.tick(11.1)) == [("MISSION_REQUEST", 1)]
    assert _types(server.tick(12.2)) == [("MISSION_REQUEST", 1)]
    assert _types(server.tick(18.1)) == [("MISSION_ACK", C.MAV_MISSION_OPERATION_CANCELLED)]
    assert not server.receiving(0)
    assert server.count(0) == 2  # the previous mission survives


def test_repeated_final_item_is_acked_again(server):
    _upload(server, A, _mission(2), now=1.0)
    assert _types(server.handle(_wp(1).to_item_int(1, 1), A, 1.5)) == [("MISSION_ACK", C.MAV_MISSION_ACCEPTED)]
    assert _types(server.handle(_wp(1).to_item_int(1, 1), B, 1.5)) == [("MISSION_ACK", C.MAV_MISSION_ERROR)]


def test_request_beyond_the_end_tells_the_real_count(server):
    _upload(server, A, _mission(2))
    out = server.handle(C.MAVLink_mission_request_int_message(1, 1, 5, 0), A, 0.0)
    assert _types(out) == [("MISSION_COUNT", 2), ("MISSION_ACK", C.MAV_MISSION_ERROR)]


def test_clear_all_is_refused_during_an_upload_and_keeps_home(server):
    _upload(server, A, _mission(3))
    server.handle(_count(3), A, 0.0)
    assert _types(server.handle(C.MAVLink_mission_clear_all_message(1, 1, 0), B, 0.0)) == \
        [("MISSION_ACK", C.MAV_MISSION_ERROR)]
    server.restart()
    assert _types(server.handle(C.MAVLink_mission_clear_all_message(1, 1, 0), B, 0.0)) == \
        [("MISSION_ACK", C.MAV_MISSION_ACCEPTED)]
    assert server.count(0) == 1 and server.item(0, 0).x == LAT


def test_rally_points_are_unsupported(server):
    assert _types(server.handle(_count(2, mission_type=2), A, 0.0)) == [("MISSION_ACK", C.MAV_MISSION_UNSUPPORTED)]


# -- over UDP ------------------------------------------------------------------------------

def test_two_clients_uploading_at_once_never_leave_a_mixed_mission():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME) as v, \
            GroundClient(v.port, sysid=201) as a, GroundClient(v.port, sysid=202) as b:
        assert a.hello() and b.hello()
        missions = {a: _mission(30, dlat=1), b: _mission(30, dlat=2)}
        results = {}
        threads = [threading.Thread(target=lambda c=c: results.__setitem__(c, c.upload(missions[c], timeout=15)))
                   for c in (a, b)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=20)
        codes = sorted(results.values())
        assert C.MAV_MISSION_ACCEPTED in codes
        stored = [it.x for it in v.mission()[1:]]
        winner = a if stored == [it.x for it in missions[a][1:]] else b
        assert stored == [it.x for it in missions[winner][1:]]
        loser = b if winner is a else a
        assert results[loser] in (C.MAV_MISSION_DENIED, C.MAV_MISSION_ACCEPTED)


def test_upload_and_download_survive_a_quarter_of_datagrams_lost():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, loss=0.25, seed=7,
                     request_resend_s=0.2) as v, GroundClient(v.port) as g:
        assert g.hello(timeout=5) is not None
        items = _mission(8)
        assert g.upload(items, timeout=30, quiet_s=0.3) == C.MAV_MISSION_ACCEPTED
        assert v.dropped > 0 and v.server.re_requests > 0  # lost items were asked for again
        assert [it.x for it in v.mission()[1:]] == [it.x for it in items[1:]]
        got = g.download(timeout=30, retry_s=0.2)
        assert got is not None and [it.x for it in got[1:]] == [it.x for it in items[1:]]


def test_vehicle_restart_mid_upload_keeps_the_last_complete_mission():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        first = _mission(4, dlat=1)
        assert g.upload(first) == C.MAV_MISSION_ACCEPTED
        g.send(_count(6))
        for seq in range(3):
            req = g.recv("MISSION_REQUEST", where=lambda m: m.seq == seq)
            assert req is not None
            g.send(_wp(seq, dlat=2).to_item_int(1, 1))
        assert g.recv("MISSION_REQUEST", where=lambda m: m.seq == 3) is not None  # item 2 is in
        v.restart()
        g.drain()
        g.send(_wp(3, dlat=2).to_item_int(1, 1))
        ack = g.recv("MISSION_ACK")
        assert ack is not None and ack.type == C.MAV_MISSION_ERROR  # no upload in progress any more
        assert g.recv("MISSION_REQUEST", timeout=1.5) is None
        got = g.download()
        assert [it.x for it in got[1:]] == [it.x for it in first[1:]]


def test_boot_delay_reports_initialising_and_refuses_uploads():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, boot_delay_s=4.0, speedup=4.0) as v, \
            GroundClient(v.port) as g:
        hb = g.hello()
        assert hb is not None and hb.custom_mode == 16
        assert g.upload(_mission(2), timeout=3) == C.MAV_MISSION_NO_SPACE
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_TEMPORARILY_REJECTED
        deadline = time.monotonic() + 5
        while v.sim_time < 4.0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert g.upload(_mission(2)) == C.MAV_MISSION_ACCEPTED
        assert g.recv("HEARTBEAT", timeout=2, where=lambda m: m.custom_mode == 0) is not None


def test_set_current_is_reported_in_mission_current():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        assert g.upload(_mission(4)) == C.MAV_MISSION_ACCEPTED
        g.send(C.MAVLink_mission_set_current_message(1, 1, 3))
        cur = g.recv("MISSION_CURRENT", where=lambda m: m.seq == 3)
        assert cur is not None and cur.total == 4
