"""The mock's simulated traffic (ADSB_VEHICLE) and its handling of a new current item in flight."""
from __future__ import annotations

import math
import random
import socket
import statistics
import time

import pytest

from sitl_mock import MockVehicle
from sitl_mock.aircraft import AircraftState
from sitl_mock.autopilot import Autopilot, NavSettings
from sitl_mock.storage import Item
from sitl_mock.__main__ import build_parser, target_script
from sitl_mock.geo import LocalPlane, compass_deg
from sitl_mock.testing import GroundClient
from sitl_mock.traffic import TargetScript, Traffic
from sitl_mock.wire import mavlink as C

HOME = (-35.363262, 149.165237, 0.0)
PLANE = LocalPlane(HOME[0], HOME[1])


def _run(script: TargetScript, seconds: float, dt: float = 0.02):
    tr = Traffic(script, PLANE, random.Random(3))
    out = []
    for _ in range(int(round(seconds / dt))):
        for msg in tr.step(dt, None):
            out.append((tr.t, msg))
    return tr, out


def test_reports_follow_the_script_at_the_rate_with_the_stated_latency():
    script = TargetScript(HOME[0], HOME[1], 90.0, 15.0, turns=((10.0, 150.0),), speeds=((5.0, 20.0),),
                          rate_hz=1.0, latency_s=1.0, icao=0xABC123)
    tr, reports = _run(script, 60.0)
    assert len(reports) == 60
    assert all(b[0] - a[0] == pytest.approx(1.0, abs=0.021) for a, b in zip(reports, reports[1:]))
    for t, msg in reports:
        assert msg.ICAO_address == 0xABC123 and msg.tslc == 1
        e, n, psi, speed = tr.state_at(t - 1.0)
        lat, lon = PLANE.to_latlon(e, n)
        assert (msg.lat, msg.lon) == (round(lat * 1e7), round(lon * 1e7))
        assert msg.hor_velocity == round(speed * 100)
    _, _, psi, speed = tr.state_at(60.0)
    assert compass_deg(psi) == pytest.approx(150.0, abs=1e-6) and speed == pytest.approx(20.0)
    # 3 deg/s and 1 m/s^2: 3 s into the turn the course has moved 9 degrees; speed took 5 s
    assert compass_deg(tr.state_at(13.0)[2]) == pytest.approx(99.0, abs=0.1)
    assert tr.state_at(7.5)[3] == pytest.approx(17.5, abs=0.05)


def test_report_noise_has_the_given_sigma():
    script = TargetScript(HOME[0], HOME[1], 0.0, 10.0, noise_m=10.0, rate_hz=2.0)
    tr, reports = _run(script, 200.0)
    errs = []
    for t, msg in reports:
        e, n = PLANE.to_en(msg.lat / 1e7, msg.lon / 1e7)
        te, tn, _, _ = tr.state_at(t)
        errs += [e - te, n - tn]
    assert statistics.pstdev(errs) == pytest.approx(10.0, rel=0.1)
    assert abs(statistics.fmean(errs)) < 1.5


def test_command_line_builds_the_script_and_refuses_nonsense():
    args = build_parser().parse_args(["--target=-35.3,149.2,45,12", "--target-turn", "30:90",
                                      "--target-speed", "40:15.6", "--target-noise", "10",
                                      "--target-icao", "abc123", "--target-latency", "1"])
    s = target_script(args)
    assert (s.lat, s.lon, s.heading_deg, s.speed_mps) == (-35.3, 149.2, 45.0, 12.0)
    assert s.turns == ((30.0, 90.0),) and s.speeds == ((40.0, 15.6),) and s.icao == 0xABC123
    with pytest.raises(ValueError, match="rate_hz"):
        target_script(build_parser().parse_args(["--target=0,0,0,10", "--target-rate", "0"]))
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--target-turn", "30"])


def test_vehicle_sends_its_traffic_on_the_link():
    script = TargetScript(HOME[0], HOME[1] + 0.01, 270.0, 15.0, rate_hz=1.0, icao=0x123456)
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=20.0, target=script) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        msgs = [g.recv("ADSB_VEHICLE", timeout=5.0) for _ in range(3)]
    assert all(m is not None and m.ICAO_address == 0x123456 for m in msgs)
    lons = [m.lon for m in msgs]
    assert lons[0] > lons[1] > lons[2]  # flying west


def test_mission_set_current_message_resets_the_track_origin_and_the_command_does_not():
    """ArduPlane: the MISSION_SET_CURRENT message starts the item from where the aircraft is;
    MAV_CMD_DO_SET_MISSION_CURRENT tracks the new leg from the previous waypoint."""

    def wp(seq, north, east):
        lat, lon = PLANE.to_latlon(east, north)
        return Item(seq, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, param2=5.0,
                    x=round(lat * 1e7), y=round(lon * 1e7), z=100.0)

    outcome = {}
    for via_message in (True, False):
        start = AircraftState(0.0, 0.0, 100.0, math.pi / 2, 22.0)
        ap = Autopilot(PLANE, HOME, start, NavSettings())
        ap.set_mission([wp(1, 3000, 0), wp(2, 3000, 1000)])
        ap.arm(True)
        ap.start_mission()
        for _ in range(500):  # 10 s north toward item 1
            ap.step(0.02)
        here = ap.state.pos
        assert ap.set_current(2, reset_origin=via_message)
        outcome[via_message] = (ap.prev_wp, here)
    (origin_msg, here_msg), (origin_cmd, _) = outcome[True], outcome[False]
    assert math.dist(origin_msg, here_msg) < 1e-9
    assert math.dist(origin_cmd, PLANE.to_en(*PLANE.to_latlon(0, 3000))) < 0.01


def test_traffic_also_goes_to_every_out_ground_station():
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(0.2)
    mav = C.MAVLink(None)
    mav.robust_parsing = True
    script = TargetScript(HOME[0], HOME[1], 90.0, 15.0, icao=0x654321)
    got = []
    try:
        with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=20.0, target=script,
                         outs=(f"udpout:127.0.0.1:{listener.getsockname()[1]}",)):
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and len(got) < 2:
                try:
                    data = listener.recv(65536)
                except socket.timeout:
                    continue
                got += [m for m in mav.parse_buffer(data) or [] if m.get_type() == "ADSB_VEHICLE"]
    finally:
        listener.close()
    assert len(got) >= 2 and all(m.ICAO_address == 0x654321 for m in got)
