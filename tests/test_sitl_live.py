"""The live interception loop on ArduPlane SITL at sea level: a scripted target that turns 60 degrees
and speeds up 30 % halfway, seen at 1 Hz with 10 m noise and 1 s latency (tests/sitl/live.py).

Needs ARDUPLANE (as tests/test_sitl_flight.py); skips without it. The issue's figure: the
closest approach to the true target within 40 m, and no airspace entered. The other cases
(turn only, speed only, straight) fly in `python bench/live.py --sitl`.
"""
from __future__ import annotations

import pytest

from sitl.live import LIVE_CASES, fly_live
from sitl.process import Sitl, binary_from_env, check_binary, free_instance

ARDUPLANE = binary_from_env()
pytestmark = pytest.mark.skipif(ARDUPLANE is None, reason="ARDUPLANE not set")

HOME = (47.0, 8.0, 0.0, 90.0)  # sea level, runway heading east
SPEEDUP = 5.0  # the loop's latencies are wall time: at 5x a 0.3 s upload is 1.5 s of flight
MISS_LIMIT_M = 40.0


def test_the_loop_meets_a_turning_accelerating_target_on_arduplane(tmp_path):
    check_binary(ARDUPLANE)
    with Sitl(ARDUPLANE, tmp_path, instance=free_instance(), home=HOME, speedup=SPEEDUP) as sitl:
        f = fly_live(sitl, LIVE_CASES["both"])
    print(f"\nSITL both: {f.line()}")
    assert f.outcome == "intercept", f.line()
    assert f.closest_m <= MISS_LIMIT_M, f.line()
    assert all(c > 0.0 for c in f.clearance_m.values()), f.line()
    assert f.replans >= 1 and f.observations["accepted"] > 50
    assert f.eas2tas and f.eas2tas[-1]["source"] == "measured"
