"""Link acceptance: real UDP on 127.0.0.1 against the in-process mock vehicle."""
from __future__ import annotations

import socket
import threading

import pytest
from test_mission_plans import HOME, example_names, hand_plan, notes_plan, scaled_example

from gcs.mavlink import transfer as tr
from gcs.errors import LinkError, TransferError, TransferFailure
from gcs.mavlink.link import Vehicle, differences
from gcs.mavlink.session import VehicleSession
from gcs.mavlink.items import FENCE, MISSION, f32, same_frame
from gcs.mavlink.mission import build_fence, build_mission
from gcs.planning.planner import plan_scenario
from gcs.mavlink.profiles import get_profile
from gcs.scenario import parse_scenario
from sitl_mock import MockVehicle

FAST = tr.Timing(timeout_s=0.4, count_retries=4, item_retries=4, busy_window_s=5.0)


@pytest.fixture(scope="module")
def plans():
    # At an aircraft's size: the unit-scale examples' 1 m turns cannot be commanded.
    return {name: plan_scenario(parse_scenario(scaled_example(name))) for name in example_names()}


@pytest.fixture
def vehicle():
    v = MockVehicle(listen="udpin:127.0.0.1:0", speedup=50)
    v.start()
    try:
        yield v
    finally:
        v.stop()


def url(v: MockVehicle) -> str:
    return f"udpout:127.0.0.1:{v.port}"


def upload_plan(plan, to: str, *, fence=False, start=False, profile="ardupilot-plane", timeout_s=10.0,
                timing=None, on_message=None):
    """Build, connect once, upload, verify (and start)."""
    with VehicleSession.for_plan(plan, fence=fence, profile=profile, on_message=on_message) \
            .connect(to, timeout_s=timeout_s, timing=timing) as session:
        return session.run(start=start)


def assert_read_back_equal(sent, got, mission_type=MISSION):
    """Identical items; item 0 of a mission is the vehicle's home; *_INT frames equal their twins."""
    assert len(sent) == len(got)
    for s, g in zip(sent, got):
        if mission_type == MISSION and s.seq == 0:
            continue
        assert same_frame(s.frame, g.frame), (s, g)
        assert (s.seq, s.command, s.param1, s.param2, s.param3, s.param4, s.x, s.y, s.z, s.mission_type) == \
               (g.seq, g.command, g.param1, g.param2, g.param3, g.param4, g.x, g.y, g.z, g.mission_type)


def test_every_example_round_trips_in_both_encodings(vehicle, plans):
    with Vehicle.connect(url(vehicle), timeout_s=5) as v:
        for name, plan in plans.items():
            for mode in ("loiter", "waypoints"):
                mission = build_mission(plan, arc_mode=mode)
                res = v.upload(mission.items)
                assert res.items_acked == len(mission.items)
                assert_read_back_equal(mission.items, v.download())
            fence = build_fence(plan)
            v.upload(fence, FENCE)
            assert_read_back_equal(fence, v.download(FENCE), FENCE)


def test_bangladesh_uploads_with_a_clear_fallback_report(vehicle, plans):
    res = upload_plan(plans["bangladesh"], url(vehicle), fence=True)
    assert res.verified is True and res.mission.fallbacks == 3
    assert sum("cannot be stored" in line and "encoded as waypoints" in line for line in res.report) == 3
    assert len(res.fence_items) == 2 and res.fence_items[0].param1 == 20000.0


def test_generic_profile_round_trips_unquantised_values():
    plan = hand_plan([("L", 254.5, 33.3), ("S", 500.0)])
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50, profile="generic") as mock:
        res = upload_plan(plan, url(mock), profile="generic")
        assert res.verified is True
        (loiter,) = [i for i in mock.mission() if i.command == 18]
        assert loiter.param3 == -254.5 and loiter.param1 == f32(33.3 / 360.0)


def test_upload_completes_and_verifies_under_loss_duplicates_and_reordering(plans):
    # Shorter timeouts than the protocol's only to keep the test quick, but in the protocol's
    # proportions: the client waits 1.5 times the vehicle's re-request interval (ArduPilot asks
    # again after 1 s, the client's timeout is 1.5 s). A client timeout shorter than that
    # interval counts every lost request as two silences, and at 30 % loss the ten allowed in
    # a row then run out now and then, more often on a busy machine, whose stalls stretch the
    # vehicle's wall-clock interval. (The seed does not fix the fault pattern: the fault
    # generator also draws for telemetry, whose count depends on wall time.)
    timing = tr.Timing(timeout_s=0.5)
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50, loss=0.3, duplicate=0.1, reorder=0.1,
                     seed=11, request_resend_s=timing.timeout_s / 1.5) as mock:
        res = upload_plan(plans["ex2b"], url(mock), timeout_s=10, timing=timing)
        assert res.verified is True and res.retries > 0
        assert_read_back_equal(res.mission.items, mock.mission())


def test_silent_vehicle_fails_with_a_clear_error():
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    try:
        port = silent.getsockname()[1]
        with pytest.raises(TransferError, match="no HEARTBEAT from a vehicle on udpout:127.0.0.1:[0-9]+ within 2 s") as err:
            upload_plan(notes_plan(), f"udpout:127.0.0.1:{port}", timeout_s=2)
        assert err.value.failure is TransferFailure.NO_HEARTBEAT
    finally:
        silent.close()


def test_vehicle_that_ignores_the_mission_protocol_times_out_with_the_reason():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    stop = threading.Event()

    def heartbeat_only():
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        hb = mav.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
        buf = hb.pack(mav)
        while not stop.is_set():
            try:
                _, addr = sock.recvfrom(4096)
                sock.sendto(buf, addr)
            except OSError:
                pass

    t = threading.Thread(target=heartbeat_only, daemon=True)
    t.start()
    try:
        with Vehicle.connect(f"udpout:127.0.0.1:{sock.getsockname()[1]}", timeout_s=5, timing=FAST) as v:
            with pytest.raises(TransferError, match="no MISSION_REQUEST after 5 MISSION_COUNT") as err:
                v.upload(build_mission(notes_plan()).items)
            assert err.value.failure is TransferFailure.TIMEOUT
    finally:
        stop.set()
        t.join(timeout=2)
        sock.close()


def test_restart_mid_upload_is_a_clear_error_and_the_next_upload_succeeds():
    plan = notes_plan()
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=20, boot_delay_s=10.0) as mock:
        with Vehicle.connect(url(mock), timeout_s=5, timing=FAST) as v:
            items = build_mission(plan, arc_mode="waypoints").items
            # The vehicle boots initialising: the first upload rides out MAV_MISSION_NO_SPACE.
            v.upload(items)

            def progress(stage, done, total):
                if done == 4 and not progress.fired:
                    progress.fired = True
                    mock.restart()
            progress.fired = False
            other = build_mission(plan, arc_mode="loiter").items
            with pytest.raises(TransferError, match="mission upload failed"):
                v.upload(other, progress=progress)
            res = v.upload(other)
            assert res.items_acked == len(other)
            assert_read_back_equal(other, v.download())


def test_two_clients_at_once_never_leave_a_mixed_mission(plans):
    a = build_mission(plans["ex2a"], arc_mode="waypoints").items
    b = build_mission(plans["ex2d"], arc_mode="waypoints").items
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50) as mock:
        outcome = {}

        def client(name, items, component):
            try:
                with Vehicle.connect(url(mock), timeout_s=5, source_component=component, timing=FAST) as v:
                    outcome[name] = v.upload(items)
            except TransferError as err:
                outcome[name] = err

        threads = [threading.Thread(target=client, args=("a", a, 190)),
                   threading.Thread(target=client, args=("b", b, 191))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert set(outcome) == {"a", "b"}
        ok = [k for k, v in outcome.items() if not isinstance(v, Exception)]
        assert ok, outcome
        for k, v in outcome.items():
            if isinstance(v, Exception):
                assert "MAV_MISSION_DENIED" in str(v) or "timeout" in str(v)
        with Vehicle.connect(url(mock), timeout_s=5) as v:
            held = v.download()
        prof = get_profile()
        assert not differences(a, held, prof) or not differences(b, held, prof)


def test_start_flies_the_mission_to_the_intercept_waypoint_on_the_same_connection():
    plan = notes_plan()
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50, home=(HOME[0], HOME[1], 584.0),
                     heading_deg=90.0) as mock:
        with VehicleSession.for_plan(plan).connect(url(mock), timeout_s=5) as session:
            res = session.run(start=True)
            assert res.started and res.verified
            track = session.track(res.mission.intercept_seq, timeout_s=30.0)
            assert track and res.mission.intercept_seq in session.reached
        assert mock.mode_name == "AUTO"
        assert len(mock.peers) == 1  # upload, verify, start and telemetry: one source port


def test_on_message_sees_every_message_both_ways(vehicle):
    seen = []
    res = upload_plan(notes_plan(), url(vehicle), on_message=lambda d, m: seen.append((d, m.get_type(),
                                                                                         m.get_msgbuf())))
    tx = [t for d, t, _ in seen if d == "tx"]
    rx = [t for d, t, _ in seen if d == "rx"]
    n = len(res.mission.items)
    assert tx.count("MISSION_ITEM_INT") == n and tx.count("MISSION_COUNT") == 1
    assert rx.count("MISSION_REQUEST") == n and "MISSION_ACK" in rx and "HEARTBEAT" in rx
    assert tx.count("MISSION_REQUEST_INT") == n  # the verifying download
    assert all(isinstance(buf, (bytes, bytearray)) and buf[0] == 0xFD for _, _, buf in seen)


def test_unreachable_endpoints_are_link_errors():
    with pytest.raises(LinkError, match="cannot open tcp:127.0.0.1:9"):
        Vehicle.connect("tcp:127.0.0.1:9", timeout_s=1)
    with pytest.raises(LinkError, match="not connected"):
        VehicleSession.for_plan(notes_plan()).upload()
    with pytest.raises(LinkError, match="No such file"):
        Vehicle.connect("serial:/dev/nonexistent-gcs-test", timeout_s=1)


def test_a_download_answered_with_a_nan_position_is_a_clear_transfer_error():
    # A vehicle answering the legacy MISSION_ITEM (float degrees) with x = NaN: round(NaN * 1e7)
    # used to raise ValueError inside the link; the item is refused with its seq instead.
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    stop = threading.Event()

    def nan_vehicle():
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        parser = mavlink.MAVLink(None)
        hb = mav.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
        while not stop.is_set():
            try:
                data, addr = sock.recvfrom(4096)
            except OSError:
                continue
            sock.sendto(hb.pack(mav), addr)
            for msg in parser.parse_buffer(data) or []:
                kind = msg.get_type()
                if kind == "MISSION_REQUEST_LIST":
                    reply = mav.mission_count_encode(255, 0, 2, 0)
                elif kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
                    reply = mav.mission_item_encode(255, 0, msg.seq, 6, 16, 0, 1, 0, 5, 0, 0,
                                                    float("nan"), 8.0, 100.0, 0)
                else:
                    continue
                sock.sendto(reply.pack(mav), addr)

    t = threading.Thread(target=nan_vehicle, daemon=True)
    t.start()
    try:
        with Vehicle.connect(f"udpout:127.0.0.1:{sock.getsockname()[1]}", timeout_s=5, timing=FAST) as v:
            with pytest.raises(TransferError, match=r"item 0 has a non-finite x \(nan\)"):
                v.download()
    finally:
        stop.set()
        t.join(timeout=2)
        sock.close()


def test_a_vehicle_storing_other_items_fails_verification_as_a_nack():
    # Built for the generic profile (values kept exactly), sent to an ArduPlane that
    # quantises them: the upload is accepted, the read-back is not what was sent.
    plan = hand_plan([("L", 254.5, 33.3), ("S", 500.0)])
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50) as mock:
        with pytest.raises(TransferError, match=r"mission read-back differs from the upload: item \d+: param") as err:
            upload_plan(plan, url(mock), profile="generic")
    assert err.value.failure is TransferFailure.NACK and err.value.mission_result is None


class SlowVehicle(threading.Thread):
    """A vehicle on 127.0.0.1 that claims `count` items and answers each request for one,
    but only every `every`-th time it is asked: always making progress, never finishing soon."""

    def __init__(self, count: int, every: int = 1):
        super().__init__(daemon=True)
        from pymavlink.dialects.v20 import ardupilotmega as mavlink
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.count, self.every, self.asked, self.sent = count, every, 0, 0
        self.stop = threading.Event()

    def run(self):
        m = self.mav
        while not self.stop.is_set():
            try:
                data, peer = self.sock.recvfrom(4096)
            except OSError:
                continue
            for msg in m.parse_buffer(data) or []:
                out = [m.heartbeat_encode(1, 3, 0, 0, 4)]
                kind = msg.get_type()
                if kind == "MISSION_REQUEST_LIST":
                    out.append(m.mission_count_encode(255, 190, self.count, 0))
                elif kind == "MISSION_REQUEST_INT":
                    self.asked += 1
                    if self.asked % self.every == 0:
                        self.sent += 1
                        out.append(m.mission_item_int_encode(255, 190, msg.seq, 3, 16, 0, 1, 0, 0, 0, 0,
                                                             0, 0, 100, 0))
                for o in out:
                    self.sock.sendto(o.pack(m), peer)


def test_a_slow_vehicle_on_a_socket_is_cut_off_at_the_deadline():
    # Time is a counter stepped on every read (0.2 s each): the vehicle answers every third
    # request, so the download progresses and, by its own bound (60 s + 3 s per item for
    # 600 items), could run for half an hour. The connection's deadline ends it.
    ticks = iter(range(10**9))
    clock = lambda: 0.2 * next(ticks)  # noqa: E731
    slow = SlowVehicle(count=600, every=3)
    slow.start()
    try:
        with Vehicle.connect(f"udpout:127.0.0.1:{slow.port}", timeout_s=30, deadline_s=60.0, clock=clock,
                             timing=tr.Timing(timeout_s=5.0)) as v:
            with pytest.raises(TransferError, match="the upload's deadline passed") as err:
                v.download()
            assert err.value.failure is TransferFailure.TIMEOUT
            assert 0 < slow.sent < 600 and v.clock() <= 60.0 + 5.0
    finally:
        slow.stop.set()
        slow.join(5)
        slow.sock.close()


def test_a_slow_vehicle_claiming_more_items_than_the_profile_holds_is_refused_at_once():
    slow = SlowVehicle(count=65535)
    slow.start()
    try:
        with Vehicle.connect(f"udpout:127.0.0.1:{slow.port}", timeout_s=10) as v:
            with pytest.raises(TransferError, match="reports 65535 items, more than the 655") as err:
                v.download()
            assert err.value.failure is TransferFailure.SEQUENCE and slow.asked == 0
    finally:
        slow.stop.set()
        slow.join(5)
        slow.sock.close()
