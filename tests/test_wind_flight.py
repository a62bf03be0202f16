"""Interceptions flown by the mock in a steady wind: the wind-aware plan meets the target, the still-air one does not.

The issue's acceptance: 10 m/s wind, 22 m/s airspeed, loiter encoding, within 10 m of the target at
the planned time on the mock (tests/test_sitl_wind.py: 25 m on ArduPlane SITL), against more than
100 m for the same scenario planned as if in still air. The mock is configured as the SITL airframe
(tests/sitl/mock.py: NAVL1_PERIOD 15 s, 65 degree bank), the missions are built and uploaded on the
link (the airspeed ratio measured against the planned wind), and the flights are scored as SITL's
(tests/sitl/score.py). Flown 100 m above ground from an eastbound start. Planned for ArduPlane's
limits, as `gcs plan --profile ardupilot-plane` plans: in wind the start turn's enlarged radius
(R_min ((Va + W)/Va)^2 = 317.4 m for 150 m) goes up to the next radius the vehicle flies as a
stored loiter (320 m commanded, x1.0097 at 100 m: 323.1 m), so every arc flies as a loiter; as
waypoints in wind the delayed case from 270 deg arrived 2.7 s late (85 m), as loiters 0.15 s.
"""
from __future__ import annotations

import pytest

from sitl.cases import CASES, GEO_CASES
from sitl.harness import plan_for
from sitl.mock import MOCK_START, fly_mock

W = 10.0
AT_PLANNED_LIMIT_M = 10.0
STILL_AIR_MISS_M = 100.0
ALL = {**CASES, **GEO_CASES}


def _fly(case: str, from_deg: float, plan_wind: bool = True):
    scenario = ALL[case](MOCK_START)
    if plan_wind:
        scenario["wind"] = {"speed_mps": W, "from_deg": from_deg}
    plan = plan_for(scenario, 0.0, time_budget_s=30.0)  # planning time is not what is tested
    assert plan.ok, plan.reason
    assert (plan.wind is not None) == plan_wind
    return plan, fly_mock(plan, "loiter", 0.0, (W, from_deg))


@pytest.mark.parametrize("case, from_deg", [
    ("crossing", 0.0), ("crossing", 90.0), ("crossing", 135.0), ("lake-zurich", 0.0), ("lake-zurich", 270.0),
    ("delayed", 90.0),
    # downwind: late by 0.5-3.5 s while their 317.4 m circles flew as waypoints (not storable)
    ("crossing", 270.0), ("delayed", 270.0), ("tail-chase", 270.0),
])
def test_the_wind_aware_plan_meets_the_target_at_the_planned_time(case, from_deg):
    plan, r = _fly(case, from_deg)
    assert r.exit_flown, r.line()
    assert r.clearance_m > 0.0, r.line()
    assert r.at_planned_m <= AT_PLANNED_LIMIT_M, r.line()


@pytest.mark.parametrize("case, from_deg", [("crossing", 90.0), ("lake-zurich", 0.0)])
def test_the_same_scenario_planned_as_if_in_still_air_misses_by_over_100_m(case, from_deg):
    _, r = _fly(case, from_deg, plan_wind=False)
    assert r.at_planned_m > STILL_AIR_MISS_M, r.line()
