"""gcs interceptions flown by ArduPlane SITL in a steady wind (SIM_WIND_SPD / SIM_WIND_DIR).

Needs ARDUPLANE (tests/test_sitl_flight.py); skips without it. Home at sea level, mission 100 m
above it (SITL's wind is at full strength from SIM_WIND_T_ALT, 60 m, up), loiter encoding, 22 m/s
airspeed, 10 m/s wind. The issue's acceptance on SITL: within 25 m of the target at the planned
time with the wind-aware plan, against more than 100 m for the same scenario planned as if in
still air. One headwind and one tailwind start; three flights in all. Planned for ArduPlane's
limits (FlightSetup.vehicle_limits), so in wind every circle is on a stored loiter radius.
"""
from __future__ import annotations

import pytest

from sitl.cases import CASES
from sitl.harness import FlightSetup, fly
from sitl.process import Sitl, binary_from_env, check_binary, long_flights, free_instance

ARDUPLANE = binary_from_env()
pytestmark = pytest.mark.skipif(ARDUPLANE is None, reason="ARDUPLANE not set")

HOME = (47.0, 8.0, 0.0, 90.0)
SPEEDUP = 25.0
W = 10.0
AT_PLANNED_LIMIT_M = 25.0
STILL_AIR_MISS_M = 100.0


def _fly(tmp_path, from_deg: float, plan_wind: bool = True):
    check_binary(ARDUPLANE)
    with Sitl(ARDUPLANE, tmp_path, instance=free_instance(), home=HOME, speedup=SPEEDUP) as sitl:
        f = fly(sitl, CASES["crossing"], FlightSetup(wind_mps=W, wind_from_deg=from_deg, plan_wind=plan_wind,
                                                     vehicle_limits=True))
    print(f"\ncrossing, 10 m/s from {from_deg:g}, {'wind-aware' if plan_wind else 'still-air'} plan: "
          f"{f.report.line()}; its WIND {f.wind_estimate}")
    return f


@pytest.mark.parametrize("from_deg", [90.0, 270.0])
def test_the_wind_aware_plan_meets_the_target_within_25_m(tmp_path, from_deg):
    f = _fly(tmp_path, from_deg)
    assert f.plan.wind is not None and f.plan.wind.speed_mps == W
    # The ratio was measured against the planned wind: SITL's own at sea level (1.0047-1.0052 in
    # still air), where its converging EKF wind estimate gave 0.94-0.985.
    k = f.mission.eas2tas
    assert k.source == "measured" and abs(k.ratio - 1.005) < 0.005, k
    r = f.report
    assert r.exit_flown and r.clearance_m > 0.0, r.line()
    assert r.at_planned_m <= AT_PLANNED_LIMIT_M, r.line()


@pytest.mark.skipif(not long_flights(), reason="a longer SITL flight: set GCS_SITL_LONG=1")
def test_the_still_air_plan_misses_by_over_100_m(tmp_path):
    f = _fly(tmp_path, 90.0, plan_wind=False)
    assert f.plan.wind is None
    assert f.report.at_planned_m > STILL_AIR_MISS_M, f.report.line()
