"""gcs missions flown by ArduPlane SITL (the real autopilot) from a state it reaches in flight.

Needs the SITL binary in the environment variable ARDUPLANE (`.ci/run` sets it when
../shared/ardupilot-sitl/arduplane exists); without it every test here skips. When it is
set but does not run, the tests fail. Each case takes off, settles on a straight leg,
plans from the predicted start state, uploads with gcs on SERIAL1 and starts the mission
as the aircraft passes the start point (tests/sitl/harness.py); it is flown once and
its figures are checked by several tests. Home at sea level, loiter encoding.

Thresholds: within 10 m of the target at the planned time (the issues ask 15; sea level, and two cases at
1,500 m), and the flown track never inside an airspace, the exit leg and final loiter included.
"""
from __future__ import annotations

import pytest

from sitl.cases import CASES, paper_at
from sitl.harness import FlightSetup, fly
from sitl.process import Sitl, binary_from_env, check_binary, free_instance, long_flights

ARDUPLANE = binary_from_env()
pytestmark = pytest.mark.skipif(ARDUPLANE is None, reason="ARDUPLANE not set")

HOME = (47.0, 8.0, 0.0, 90.0)  # sea level, runway heading east
SPEEDUP = 25.0  # leaves headroom on a busy machine (SITL at 50x needs both cores to itself)
# The issues ask 15 m at the planned time; with SITL's turn deficit compensated (harness.SITL_TURN,
# docs/mavlink.md "Turn deficit") every case meets 10 m, which is what is asserted.
AT_PLANNED_LIMIT_M = 10.0
CLOSEST_LIMIT_M = 15.0
# gcs commands the planned true airspeed as EAS, TAS / k. The harness measures k on the far leg as
# true airspeed over the commanded AIRSPEED_CRUISE (FlightSetup.airspeed_ratio "commanded"): this
# SITL's airspeed sensor model applies EAS2TAS twice, and TAS / VFR_HUD.airspeed (gcs's own rule,
# right on a real aircraft) measures only one of them (1.0049 for 1.0083 here, 1.077 for 1.169 at
# 1,600 m). Measured over two runs: crossing 3.1-3.7 m, delayed 4.8-4.9 m, ex1b 0.7-1.4 m, tail-chase
# 7.4 m at sea level; crossing 3.9 m and delayed 5.1-6.6 m at 1,500 m. Before the compensation the
# delayed case was 10.4-12.1 m, 0.45-0.55 s late (SITL flies its 150 m loiters 6.5 m wide), and ex1b
# (at 28 m/s) 63 m.


def test_arduplane_binary_runs():
    check_binary(ARDUPLANE)


def _case(name: str):
    """(scenario builder, setup): the harness cases at 22 m/s; ex1b, a scaled paper case with 50 m turns,
    at 20 m/s (tests/sitl/cases.py paper_at) and planned for the vehicle's limits."""
    if name in CASES:
        return CASES[name], FlightSetup()
    build, speed = paper_at(name)
    return build, FlightSetup(speed_mps=speed, vehicle_limits=True)


_long = pytest.mark.skipif(not long_flights(), reason="a longer SITL flight: set GCS_SITL_LONG=1")
# CI flies three: the crossing, the delayed case and the tail-chase; ex1b with GCS_SITL_LONG=1. At 20 m/s
# ex1b's 50 m turns are within 15 % of the tightest circle L1 holds outside its commanded one (43.6 m,
# docs/mavlink.md "Turn deficit"), and on a loaded machine SITL once flew one of them a whole extra
# circle (+16 s; 0.7-1.4 m in the other runs): a marginal case, not one for every CI run.
FLOWN = ["crossing", "delayed", "tail-chase", pytest.param("ex1b", marks=_long)]


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Fly each case once, on demand; SITL is always stopped when a flight ends."""
    check_binary(ARDUPLANE)
    done: dict = {}
    live: list[Sitl] = []

    def get(case: str):
        if case not in done:
            sitl = Sitl(ARDUPLANE, tmp_path_factory.mktemp(f"sitl-{case}"), instance=free_instance(),
                        home=HOME, speedup=SPEEDUP)
            live.append(sitl)
            try:
                with sitl:
                    done[case] = fly(sitl, *_case(case))
                print(f"\n{case}: {done[case].report.line()}")
            except Exception as err:  # SitlError, or a gcs error on upload
                done[case] = err  # every test of this case fails with it; the case is not flown again
        if isinstance(done[case], Exception):
            raise done[case]
        return done[case]

    yield get
    for sitl in live:  # normally already stopped by the `with`
        sitl.stop()


@pytest.mark.parametrize("case", FLOWN)
def test_meets_the_target_at_the_planned_time(case, flights):
    r = flights(case).report
    assert r.at_planned_m <= AT_PLANNED_LIMIT_M, r.line()


@pytest.mark.parametrize("case", [
    pytest.param("crossing", marks=_long), "delayed"])
def test_at_1500_m_the_measured_ratio_meets_the_target_at_the_planned_time(case, tmp_path):
    check_binary(ARDUPLANE)
    with Sitl(ARDUPLANE, tmp_path, instance=free_instance(), home=(47.0, 8.0, 1500.0, 90.0),
              speedup=SPEEDUP) as sitl:
        f = fly(sitl, *_case(case))
    assert f.mission.eas2tas.source == "measured", f.mission.report
    print(f"\n{case} at 1,500 m: k {f.mission.eas2tas.ratio:.4f}, {f.report.line()}")
    assert f.report.at_planned_m <= AT_PLANNED_LIMIT_M, f.report.line()
    assert f.report.clearance_m >= 0.0, f.report.line()


@pytest.mark.parametrize("case", FLOWN)
def test_flown_track_stays_outside_every_airspace(case, flights):
    f = flights(case)
    r = f.report
    assert r.exit_flown, f"the end of the exit leg was never reached: {r.line()}"
    # The whole recorded flight: path, intercept, exit leg and a circle of the final loiter.
    assert r.flown_s > f.plan.intercept.time_s + f.plan.exit.length / f.plan.pursuer.speed_mps
    bad = {k: round(v, 1) for k, v in r.clearance_by_airspace.items() if v < 0.0}
    assert not bad, f"the track entered airspaces by {bad} m"


@pytest.mark.parametrize("case", FLOWN)
def test_mission_starts_at_the_planned_start_point(case, flights):
    # The harness itself: the MISSION_SET_CURRENT message reached the autopilot within a
    # second of the start point and the path was then tracked (closest pass < 15 m).
    r = flights(case).report
    assert 0.0 <= r.start_delay_s < 1.0, r.start_delay_s
    assert r.closest_m < CLOSEST_LIMIT_M, r.line()
