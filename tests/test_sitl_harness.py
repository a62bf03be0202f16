"""The SITL harness without SITL: a binary that does not run is a clear failure, and the
flight figures measure what they say on tracks whose answers are known."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from gcs.frame import Frame
from gcs.planning.planner import plan_scenario
from sitl.cases import crossing
from sitl.harness import Start
from sitl.process import Sitl, SitlError, check_binary
from sitl.score import planned_path, score

START = Start(47.0, 8.05, 90.0, 22.0, 100.0, 0.0)


@pytest.fixture
def broken(tmp_path):
    exe = tmp_path / "arduplane"
    exe.write_text("#!/bin/sh\necho 'cannot open shared object' >&2\nexit 3\n")
    exe.chmod(0o755)
    return exe


def test_a_binary_that_does_not_run_is_an_error(broken, tmp_path):
    with pytest.raises(SitlError, match="exited 3.*cannot open shared object"):
        check_binary(broken)
    with pytest.raises(SitlError, match="not an executable file"):
        Sitl(tmp_path / "missing", tmp_path / "w", instance=1, home=(47, 8, 0, 0)).start()


def test_a_sitl_that_exits_at_start_fails_quickly_with_its_output(broken, tmp_path):
    t = time.monotonic()
    with pytest.raises(SitlError, match="exited with code 3.*cannot open shared object"):
        with Sitl(broken, tmp_path / "w", instance=1, home=(47, 8, 0, 0)):
            pass
    assert time.monotonic() - t < 30.0


def _flown(plan, offset_m: float = 0.0, late_s: float = 0.0) -> list[dict]:
    """Positions along the planned path at the planned speed (10 Hz), shifted and delayed."""
    frame = Frame.from_doc(plan.frame)
    path = planned_path(plan)
    step = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    speed = plan.pursuer.speed_mps
    t = np.arange(0.0, s[-1] / speed + 20.0, 0.1)
    d = np.clip(t - late_s, 0.0, None) * speed
    x, y = np.interp(d, s, path[:, 0]), np.interp(d, s, path[:, 1])
    # Shift sideways: normal of the path at each point.
    hx, hy = np.gradient(x), np.gradient(y)
    n = np.hypot(hx, hy) + 1e-12
    x, y = x - offset_m * hy / n, y + offset_m * hx / n
    lat, lon = frame.inverse(x, y)
    return [{"time_boot_ms": 5000.0 + 1000.0 * ti, "lat": a, "lon": o, "vn": 0.0, "ve": speed}
            for ti, a, o in zip(t, lat, lon)]


def test_a_track_that_follows_the_plan_scores_zero():
    plan = plan_scenario(crossing(START))
    r = score(plan, _flown(plan), t0_ms=5000.0)
    assert r.at_planned_m < 1.0 and r.closest_m < 1.0
    assert abs(r.time_error_s) < 0.1 and r.xtrack_max_m < 0.5
    assert 9.0 < r.clearance_m < 11.0  # the default 10 m margin round the one airspace


def test_an_offset_late_track_scores_its_offset_and_delay():
    plan = plan_scenario(crossing(START))
    r = score(plan, _flown(plan, offset_m=20.0, late_s=2.0), t0_ms=5000.0)
    assert r.xtrack_max_m == pytest.approx(20.0, abs=1.0)
    assert r.time_error_s == pytest.approx(2.0, abs=0.3)
    # Two seconds late at 22 m/s against a 12 m/s crossing target: tens of metres.
    assert 30.0 < r.at_planned_m < 60.0


def test_true_airspeed_takes_the_simulated_wind_blowing_from_its_direction():
    from sitl.harness import true_airspeed
    # 5 m/s from the west pushes an aircraft flying east at 22 m/s to 27 m/s over the ground,
    # and one flying north sideways: its true airspeed is what it flies through the air.
    assert true_airspeed({"vn": 0.0, "ve": 27.0}, (270.0, 5.0)) == pytest.approx(22.0)
    assert true_airspeed({"vn": 22.0, "ve": 5.0}, (270.0, 5.0)) == pytest.approx(22.0)
    assert true_airspeed({"vn": -17.0, "ve": 0.0}, (180.0, 5.0)) == pytest.approx(22.0)
def test_a_geographic_case_is_scaled_and_replaced_at_the_start_state():
    import json
    from pathlib import Path

    from gcs.frame import GEOD
    from sitl.cases import GEO_CASES
    src = json.loads((Path(__file__).resolve().parent.parent / "examples" / "bangladesh.json").read_text())
    start = Start(47.0, 8.05, 90.0, 22.0, 100.0, 0.0)
    got = GEO_CASES["bangladesh-uav"](start)
    p, q = src["pursuer"], got["pursuer"]
    assert (q["lat"], q["lon"], q["heading_deg"]) == (47.0, 8.05, 90.0)
    assert q["speed_mps"] == pytest.approx(p["speed_mps"] * 0.1) and q["min_turn_radius_m"] == pytest.approx(150.0)
    assert got["mode"] == "tour" and got["safety_margin_m"] == 15.0
    # Every point keeps its distance (x 0.015) and its bearing relative to the pursuer's course.
    for a, b in zip([src["target"], *src["airspaces"]], [got["target"], *got["airspaces"]]):
        az0, _, d0 = GEOD.inv(p["lon"], p["lat"], a["lon"], a["lat"])
        az1, _, d1 = GEOD.inv(q["lon"], q["lat"], b["lon"], b["lat"])
        assert d1 == pytest.approx(0.015 * d0, rel=1e-3)
        assert math.remainder((az1 - 90.0) - (az0 - p["heading_deg"]), 360.0) == pytest.approx(0.0, abs=0.05)
    assert got["target"]["heading_deg"] == pytest.approx((src["target"]["heading_deg"] - p["heading_deg"] + 90.0) % 360)
    assert [a["radius_m"] for a in got["airspaces"]] == pytest.approx([300.0, 300.0])
