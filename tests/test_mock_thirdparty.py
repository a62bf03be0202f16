"""Third-party ground stations work against the mock: pymavlink's mavwp/mavutil and MAVProxy.

Each client runs in its own process (as it would in the field), over real UDP, and
is killed in `finally` if it overruns.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sitl_mock import MockVehicle

HOME = (22.7376833, 89.057125, 10.0)

# A small mission in QGC WPL 110 text: home, waypoint, partial-turn loiter, big loiter.
WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t22.7376833\t89.057125\t10.0\t1
1\t0\t3\t16\t7\t4.5\t0\t0\t22.7400000\t89.0600000\t100.0\t1
2\t0\t3\t18\t0.999\t0\t-305\t0.5\t22.7450000\t89.0650000\t100.0\t1
3\t0\t3\t18\t1.5\t0\t75\t1\t22.7500000\t89.0700000\t100.0\t1
"""
# What ArduPlane keeps of it (params 1-4 of items 1-3), per the measured table.
STORED = [(0.0, 4.0, 0.0, 0.0), (0.99609375, 0.0, -300.0, 1.0), (1.0, 0.0, 75.0, 1.0)]

PYMAVLINK_CLIENT = r"""
import json, sys
from pymavlink import mavutil, mavwp
port, wpl_in, wpl_out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
master = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, dialect="ardupilotmega")
master.mav.heartbeat_send(6, 8, 0, 0, 0)
if master.wait_heartbeat(timeout=5) is None:
    sys.exit("no heartbeat")
loader = mavwp.MAVWPLoader()
loader.load(wpl_in)
master.waypoint_count_send(loader.count())
for _ in range(loader.count()):
    req = master.recv_match(type=["MISSION_REQUEST"], blocking=True, timeout=5)
    if req is None:
        sys.exit("no MISSION_REQUEST")
    master.mav.send(loader.wp(req.seq))
ack = master.recv_match(type=["MISSION_ACK"], blocking=True, timeout=5)
if ack is None or ack.type != 0:
    sys.exit(f"upload not accepted: {ack}")
# The classic download loop: MISSION_REQUEST_LIST, then MISSION_REQUEST per item.
master.waypoint_request_list_send()
count = master.recv_match(type=["MISSION_COUNT"], blocking=True, timeout=5)
back = mavwp.MAVWPLoader()
for i in range(count.count):
    master.waypoint_request_send(i)
    item = master.recv_match(type=["MISSION_ITEM"], blocking=True, timeout=5,
                             condition=f"MISSION_ITEM.seq=={i}")
    if item is None:
        sys.exit(f"no MISSION_ITEM {i}")
    back.add(item)
back.save(wpl_out)
print(json.dumps({"count": count.count}))
"""


@pytest.fixture
def vehicle():
    with MockVehicle("udpin:127.0.0.1:0", home=HOME) as v:
        yield v


def _params(item) -> tuple:
    return (item.param1, item.param2, item.param3, item.param4)


def test_pymavlink_mavwp_upload_and_download_loop(vehicle, tmp_path):
    wpl_in, wpl_out = tmp_path / "in.txt", tmp_path / "out.txt"
    wpl_in.write_text(WPL)
    env = {**os.environ, "MAVLINK20": "1"}  # how pymavlink users select MAVLink 2
    proc = subprocess.run([sys.executable, "-c", PYMAVLINK_CLIENT, str(vehicle.port), str(wpl_in), str(wpl_out)],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"count": 4}
    stored = vehicle.mission()
    assert [pytest.approx(_params(it)) for it in stored[1:]] == STORED
    rows = [line.split("\t") for line in wpl_out.read_text().splitlines()[1:]]
    assert [tuple(float(v) for v in r[4:8]) for r in rows[1:]] == [pytest.approx(p, abs=1e-6) for p in STORED]
    assert float(rows[0][8]) == pytest.approx(HOME[0]) and float(rows[0][10]) == pytest.approx(HOME[2])


def _mavproxy(master: str, cwd) -> tuple[subprocess.Popen, list[str]]:
    """MAVProxy reading commands from a pipe instead of a terminal; --cmd would run them
    before the vehicle is detected, when the wp module still ignores the replies."""
    beside = Path(sys.executable).with_name("mavproxy.py")  # the running venv's copy first
    exe = str(beside) if beside.exists() else shutil.which("mavproxy.py")
    if exe is None:
        pytest.skip("MAVProxy (mavproxy.py) is not installed")
    proc = subprocess.Popen([sys.executable, exe, f"--master={master}", "--no-state"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=cwd)
    lines: list[str] = []

    def read():
        for raw in proc.stdout:
            lines.append(raw.decode(errors="replace"))

    threading.Thread(target=read, daemon=True).start()
    return proc, lines


def _wait(pred, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_mavproxy_wp_load_and_save(vehicle, tmp_path):
    wpl_in, wpl_out = tmp_path / "in.txt", tmp_path / "out.txt"
    wpl_in.write_text(WPL)
    proc, lines = _mavproxy(f"udpout:127.0.0.1:{vehicle.port}", tmp_path)
    try:
        assert _wait(lambda: any("online system 1" in line for line in lines), 30), "".join(lines)
        proc.stdin.write(f"wp load {wpl_in}\n".encode())
        proc.stdin.flush()
        assert _wait(lambda: len(vehicle.mission()) == 4, 20), "".join(lines)
        proc.stdin.write(f"wp save {wpl_out}\n".encode())
        proc.stdin.flush()
        assert _wait(lambda: any("Saved 4 waypoints" in line for line in lines), 20), "".join(lines)
    finally:
        proc.kill()
        proc.wait(timeout=10)
    rows = [line.split("\t") for line in wpl_out.read_text().splitlines()[1:]]
    assert len(rows) == 4
    assert [tuple(float(v) for v in r[4:8]) for r in rows[1:]] == [pytest.approx(p, abs=1e-6) for p in STORED]
    assert not any("fence breach" in line for line in lines)
