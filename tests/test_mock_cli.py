"""`python -m sitl_mock`: prints its address first, serves MAVLink, rejects bad options clearly."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest

from sitl_mock.testing import GroundClient
from sitl_mock.wire import mavlink as C


def test_module_prints_its_port_and_answers_as_an_arduplane():
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--listen", "udpin:127.0.0.1:0",
                             "--home", "23.0,90.0,12", "--boot-delay", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        match = re.fullmatch(r"listening on udpin:127\.0\.0\.1:(\d+)\n", first)
        assert match, first
        with GroundClient(int(match.group(1))) as g:
            hb = g.hello(timeout=10)
            assert hb is not None
            assert (hb.type, hb.autopilot, hb.custom_mode) == (C.MAV_TYPE_FIXED_WING, C.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)
            assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
            home = g.download()[0]
            assert (home.x, home.y, home.z) == (230000000, 900000000, 12.0)
    finally:
        proc.kill()
        proc.wait(timeout=10)


@pytest.mark.parametrize("args, message", [
    (["--listen", "tcp:127.0.0.1:5760"], "expected udpin:HOST:PORT"),
    (["--loss", "1.5"], "loss: probability 1.5 is outside 0..1"),
    (["--home", "1,2"], "expected LAT,LON,ALT"),
    (["--profile", "px4"], "invalid choice"),
    (["--speedup", "0"], "speedup: must be > 0"),
])
def test_bad_options_exit_2_with_the_reason(args, message):
    proc = subprocess.run([sys.executable, "-m", "sitl_mock", *args], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_like_sitl_flies_with_arduplane_sitls_navigation_parameters():
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--listen", "udpin:127.0.0.1:0", "--like-sitl"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        match = re.fullmatch(r"listening on udpin:127\.0\.0\.1:(\d+)\n", proc.stdout.readline())
        assert match
        with GroundClient(int(match.group(1))) as g:
            assert g.hello(timeout=10) is not None
            values = {}
            for name in ("NAVL1_PERIOD", "WP_LOITER_RAD"):
                g.send(C.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
                msg = g.recv("PARAM_VALUE", timeout=5, where=lambda m, n=name: m.param_id.rstrip("\x00") == n)
                values[name] = msg.param_value
            assert values == {"NAVL1_PERIOD": 15.0, "WP_LOITER_RAD": 80.0}  # plane.parm's, not 17 and 60
    finally:
        proc.kill()
        proc.wait(timeout=10)
