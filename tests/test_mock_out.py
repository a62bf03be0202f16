"""`--out udpout:HOST:PORT`: the mock finds ground stations that only listen, as SITL's --out does.

A mission and fence are uploaded by gcs over `--listen`; then MAVSDK (udpin://), pymavlink
(udpin:) and MAVProxy (udpin:, commands on stdin), each only listening on its own port, find
the vehicle from its unasked heartbeats and download what was stored. Real UDP on 127.0.0.1.
"""
from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs.mavlink.session import VehicleSession
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from test_mission_plans import scaled_example
from sitl_mock import MockVehicle
from test_mock_thirdparty import _mavproxy, _wait

ROOT = Path(__file__).resolve().parent.parent
HOME = (22.7376833, 89.057125, 10.0)  # ex2a's origin


def _ex2a():
    """ex2a at an aircraft's size (unit-scale 1 m turns cannot be commanded), at its own origin."""
    d = scaled_example("ex2a")
    d["origin"] = {"lat": HOME[0], "lon": HOME[1], "alt_m": 100.0}
    return plan_scenario(parse_scenario(d))

MAVSDK_CLIENT = r"""
import json, sys
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw import MissionRaw
mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
print("connection", mavsdk.add_any_connection(f"udpin://127.0.0.1:{sys.argv[1]}"), file=sys.stderr)
system = mavsdk.first_autopilot(20.0)
if system is None:
    sys.exit("no autopilot found")
items = MissionRaw(system).download_mission()
print(json.dumps([[i.seq, i.frame, i.command, i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z]
                  for i in items]))
"""


def _free_port() -> int:
    """A port the OS has just handed out (the listener binds it a moment later)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _row(item) -> list:
    return [item.seq, item.frame, item.command, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z]


@pytest.fixture(scope="module")
def uploaded():
    """A mock sending to two listening ports, with ex2a's mission and fence uploaded over --listen."""
    outs = (_free_port(), _free_port())
    plan = _ex2a()
    with MockVehicle("udpin:127.0.0.1:0", outs=tuple(f"udpout:127.0.0.1:{p}" for p in outs),
                     home=HOME) as vehicle:
        session = VehicleSession.for_plan(plan, fence=True)
        with session.connect(f"udpout:127.0.0.1:{vehicle.port}"):
            session.run(verify=True)
        yield vehicle, session, outs


def test_unknown_scheme_for_out_is_refused_with_the_option_named():
    with pytest.raises(ValueError, match=r"--out address 'udpin:127.0.0.1:9'.*udpout:HOST:PORT"):
        MockVehicle("udpin:127.0.0.1:0", outs=("udpin:127.0.0.1:9",))
    with pytest.raises(ValueError, match="port 0 out of range 1-65535"):
        MockVehicle("udpin:127.0.0.1:0", outs=("udpout:127.0.0.1:0",))


def test_pymavlink_listening_downloads_the_uploaded_mission(uploaded):
    vehicle, session, outs = uploaded
    port = outs[1]  # pymavlink has sent nothing: it finds the vehicle from its heartbeats alone
    master = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, dialect="ardupilotmega")
    try:
        hb = master.wait_heartbeat(timeout=10)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        master.mav.mission_request_list_send(1, 1, 0)
        count = master.recv_match(type="MISSION_COUNT", blocking=True, timeout=5)
        assert count is not None and count.count == len(session.mission.items)
        rows = []
        for seq in range(count.count):
            master.mav.mission_request_int_send(1, 1, seq, 0)
            item = master.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=5,
                                     condition=f"MISSION_ITEM_INT.seq=={seq}")
            assert item is not None, f"no MISSION_ITEM_INT {seq}"
            rows.append(_row(item))
        master.mav.mission_ack_send(1, 1, 0, 0)
    finally:
        master.close()
    assert rows == [pytest.approx(_row(i)) for i in vehicle.mission()]
    assert [r[2] for r in rows[1:]] == [i.command for i in session.mission.items[1:]]


def test_mavsdk_listening_downloads_the_uploaded_mission(uploaded):
    pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk) is not installed")
    vehicle, session, outs = uploaded
    proc = subprocess.run([sys.executable, "-c", MAVSDK_CLIENT, str(outs[0])], capture_output=True, text=True,
                          timeout=90)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(proc.stdout.strip().splitlines()[-1])
    # MAVSDK's raw download gives item 0 (home) too: exactly what the vehicle stored.
    assert rows == [pytest.approx(_row(i)) for i in vehicle.mission()]
    assert len(rows) == len(session.mission.items)


def test_mock_cli_out_is_listed_by_mavproxy_from_stdin_commands(tmp_path):
    """`python -m sitl_mock --out` with MAVProxy listening: `wp list` and `fence list` typed after
    the link is up list the uploaded mission and fence (with --cmd they would run too early)."""
    port = _free_port()
    mock = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--listen", "udpin:127.0.0.1:0",
                             "--out", f"udpout:127.0.0.1:{port}", "--home", ",".join(map(str, HOME))],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    proc = None
    try:
        listen = mock.stdout.readline().strip()
        assert mock.stdout.readline().strip() == f"sending to udpout:127.0.0.1:{port}"
        plan = _ex2a()
        session = VehicleSession.for_plan(plan, fence=True)
        with session.connect("udpout:" + listen.removeprefix("listening on udpin:")):
            session.run(verify=True)
        proc, lines = _mavproxy(f"udpin:127.0.0.1:{port}", tmp_path)
        assert _wait(lambda: any("online system 1" in line for line in lines), 30), "".join(lines)
        proc.stdin.write(b"wp list\n")
        proc.stdin.flush()
        n = len(session.mission.items)
        assert _wait(lambda: len(_listed(lines)) >= n, 20), "".join(lines)
        proc.stdin.write(b"fence list\n")
        proc.stdin.flush()
        assert _wait(lambda: len(_listed(lines)) >= n + len(session.fence), 20), "".join(lines)
    finally:
        if proc is not None:
            proc.kill()
            proc.wait(timeout=10)
        mock.kill()
        mock.wait(timeout=10)
    text = "".join(lines)
    assert f"Requesting {n} waypoints" in text and f"Requesting {len(session.fence)} fence items" in text
    listed = _listed(lines)
    assert listed[0][:2] == (16, 0) and listed[0][2:4] == pytest.approx(HOME[:2])  # item 0: the vehicle's home
    # ArduPlane reads frame 6 (GLOBAL_RELATIVE_ALT_INT) back as 3, its non-_INT twin.
    expected = [(i.command, {6: 3}.get(i.frame, i.frame), i.x / 1e7, i.y / 1e7)
                for i in session.mission.items[1:] + session.fence]
    assert [(c, f, pytest.approx(lat, abs=1e-9), pytest.approx(lon, abs=1e-9)) for c, f, lat, lon in listed[1:]] \
        == expected


def _listed(lines: list[str]) -> list[tuple]:
    """(command, frame, lat, lon) of each item row MAVProxy printed ("16 3 22.7 89.0 100.0 p1=...")."""
    rows = []
    for line in list(lines):
        m = re.match(r"(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) -?[\d.]+ p1=", line.strip())
        if m:
            rows.append((int(m[1]), int(m[2]), float(m[3]), float(m[4])))
    return rows
