"""The live interception loop on ArduPlane SITL at sea level: a scripted target that turns 60 degrees
and speeds up 30 % halfway, seen at 1 Hz with 10 m noise and 1 s latency (tests/sitl/live.py).

Needs ARDUPLANE (as tests/test_sitl_flight.py); skips without it. The issue's figure: the
closest approach to the true target within 40 m, and no airspace entered; and an abort leaves
the aircraft loitering clear. The other cases (turn only, speed only, straight) fly in
`python bench/live.py --sitl`.
"""
from __future__ import annotations

from dataclasses import replace

import pytest

from sitl.live import LIVE_CASES, _dist, fly_live
from sitl.process import Sitl, binary_from_env, check_binary, long_flights, free_instance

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
    story = f.line() + "".join(f"\n  t={d.t:.1f} {d.action}: {d.reason}" for d in f.decisions
                               if d.action != "hold" or "confirmation" in d.reason)
    assert f.outcome == "intercept", story
    assert f.closest_m <= MISS_LIMIT_M, story
    assert all(c > 0.0 for c in f.clearance_m.values()), f.line()
    assert f.replans >= 1 and f.observations["accepted"] > 50
    assert f.eas2tas and f.eas2tas[-1]["source"] == "measured"


@pytest.mark.skipif(not long_flights(), reason="a longer SITL flight: set GCS_SITL_LONG=1")
def test_an_abort_leaves_arduplane_loitering_clear_of_the_airspace(tmp_path):
    """Aborted 60 s into the chase, on its way past the airspace: ArduPlane takes the one-loiter
    mission by MISSION_SET_CURRENT and circles its centre, never inside the airspace."""
    check_binary(ARDUPLANE)
    with Sitl(ARDUPLANE, tmp_path, instance=free_instance(), home=HOME, speedup=SPEEDUP) as sitl:
        f = fly_live(sitl, LIVE_CASES["both"], abort_after_s=60.0, watch_s=90.0)
    print(f"\nSITL abort: {f.reason}; {f.line()}")
    assert f.outcome == "aborted" and "NAV_LOITER_UNLIM" in f.reason, f.reason
    loiter = f.missions[-1].items[1]
    assert len(f.missions[-1].items) == 2 and loiter.command == 17  # MAV_CMD_NAV_LOITER_UNLIM
    assert all(c > 0.0 for c in f.clearance_m.values()), f.line()
    late = [(lat, lon) for t, lat, lon, item in f.after if t > f.t_end + 45.0]
    assert late and all(item == 1 for t, _, _, item in f.after if t > f.t_end + 5.0)
    radii = [_dist(lat, lon, loiter.x / 1e7, loiter.y / 1e7) for lat, lon in late]
    assert abs(sum(radii) / len(radii) - abs(loiter.param3)) < 25.0, (min(radii), max(radii), loiter.param3)


@pytest.mark.skipif(not long_flights(), reason="a longer SITL flight: set GCS_SITL_LONG=1")
def test_an_abort_leaves_arduplane_loitering_clear_of_a_polygon_zone(tmp_path):
    """The same chase past a concave (L-shaped) polygon zone instead of the circle, aborted 60 s in: the
    loiter and the way there are chosen against the polygon, and ArduPlane stays outside it."""
    check_binary(ARDUPLANE)
    ell = ((1200.0, 100.0), (1200.0, 700.0), (1800.0, 700.0), (1800.0, 500.0), (1400.0, 500.0), (1400.0, 100.0))
    case = replace(LIVE_CASES["both"], airspaces=(), polygons=(ell,))
    with Sitl(ARDUPLANE, tmp_path, instance=free_instance(), home=HOME, speedup=SPEEDUP) as sitl:
        f = fly_live(sitl, case, abort_after_s=60.0, watch_s=90.0)
    print(f"\nSITL polygon abort: {f.reason}; {f.line()}")
    assert f.outcome == "aborted" and "NAV_LOITER_UNLIM" in f.reason and " m beyond every" in f.reason, f.reason
    assert len(f.missions[-1].items) == 2 and f.missions[-1].items[1].command == 17
    assert all(c > 0.0 for c in f.clearance_m.values()), f.line()
    assert all(item == 1 for t, _, _, item in f.after if t > f.t_end + 5.0)
