"""Planning for a vehicle: arcs around airspaces on radii it stores as loiters.

ArduPlane stores loiter radii in whole metres up to 255 m and in tens of metres up to
2,550 m, and flies them enlarged by EAS2TAS^2 (NAVL1_LIM_BANK 0). Given the vehicle's
limits the planner puts every airspace arc on scale x (a storable radius), so the
mission builder can send it as LOITER_TURNS instead of falling back to waypoints.
"""
import json
import math

import pytest
from fastapi.testclient import TestClient

from api.config import Settings
from api.main import create_app
from gcs.cli import main
from gcs.mavlink.mission import build_mission
from gcs.mavlink.profiles import get_profile
from gcs.planning.planner import plan_scenario
from gcs.session.recorder import record_plan
from gcs.session.replay import replay

# The SITL 'crossing' geometry in metres: its airspace arc is 250 + 10 = 260 m.
CROSSING = {"frame": "local", "safety_margin": 10, "time_budget_s": 60,
            "origin": {"lat": -35.36, "lon": 149.16, "alt_m": 100.0},
            "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 22, "min_turn_radius": 150},
            "target": {"x": 1800, "y": -1200, "theta": math.pi / 2, "speed": 12},
            "airspaces": [{"name": "west", "x": 900, "y": -150, "radius": 250}]}
GEO = {"pursuer": {"lat": 47.0, "lon": 8.0, "alt_m": 100.0, "heading_deg": 90, "speed_mps": 22,
                   "min_turn_radius_m": 150},
       "target": {"lat": 46.99, "lon": 8.025, "heading_deg": 0, "speed_mps": 12},
       "airspaces": [{"name": "a", "lat": 46.998, "lon": 8.012, "radius_m": 240.24}], "time_budget_s": 60}


def airspace_arcs(plan):
    return [s for s in plan.segments if s.type == "arc" and s.role == "airspace"]


@pytest.mark.parametrize("scn", [CROSSING, GEO], ids=["local", "wgs84"])
def test_airspace_arcs_are_planned_on_storable_radii_and_flown_as_loiters(scn):
    limits = get_profile().limits(100.0)
    plain, fitted = plan_scenario(scn), plan_scenario(scn, limits=limits)
    assert airspace_arcs(plain) and not all(limits.storable_radius(a.radius_m / limits.loiter_radius_scale)
                                            for a in airspace_arcs(plain))
    assert fitted.verification.ok and fitted.limits == limits
    for arc in airspace_arcs(fitted):
        commanded = arc.radius_m / limits.loiter_radius_scale
        assert limits.storable_radius(round(commanded, 6)), commanded
        clearance = next(a.clearance_radius for a in fitted.airspaces if a.name == arc.airspace)
        assert arc.radius >= clearance  # at or above the clearance radius, never inside
    assert not waypoint_fallbacks(fitted)
    if scn is CROSSING:  # 260 m would fly as 262.5 m from the nearest storable radius: too far off
        assert waypoint_fallbacks(plain)


def waypoint_fallbacks(plan) -> list[str]:
    """The mission builder's notes on airspace arcs it could not send as LOITER_TURNS."""
    report = build_mission(plan, arc_mode="loiter", profile="ardupilot-plane").report
    labels = [f"{a.radius_m:.1f} m" for a in airspace_arcs(plan)]
    return [r for r in report if "encoded as waypoints" in r and any(lb in r for lb in labels)]


def test_the_next_storable_radius_includes_the_altitude_scaling():
    limits = get_profile().limits(684.0)
    k = limits.loiter_radius_scale
    assert k > 1.05
    assert limits.planned_radius(250.24) == pytest.approx(math.ceil(250.24 / k) * k)
    assert limits.planned_radius(310.3) == pytest.approx(math.ceil(310.3 / k / 10) * 10 * k)
    assert limits.planned_radius(3000.0) is None  # beyond 2,550 m nothing is storable
    assert get_profile("generic").limits().planned_radius(250.24) == 250.24


def test_without_limits_plans_are_as_before_and_record_none():
    plan = plan_scenario(CROSSING)
    assert plan.limits is None and "limits" not in plan.model_dump(mode="json")
    assert airspace_arcs(plan)[0].radius == pytest.approx(260.0)


def test_a_plan_made_for_a_vehicle_replays_for_the_same_vehicle(tmp_path):
    plan = plan_scenario(CROSSING, limits=get_profile().limits(100.0))
    path = tmp_path / "fitted.mcap"
    record_plan(path, plan)
    report = replay(path)
    assert report.ok, report.drift[:5]


def test_gcs_plan_profile_option(tmp_path, capsys):
    src = tmp_path / "s.json"
    src.write_text(json.dumps(CROSSING))
    assert main(["plan", str(src), "--profile", "ardupilot-plane", "--home-amsl", "0"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["limits"]["profile"] == "ardupilot-plane"
    arc = next(s for s in doc["segments"] if s["role"] == "airspace")
    # 260 m / 1.0097 = 257.5 m, above 255 m: stored in tens, so 260 m commanded, flown 262.5 m
    assert arc["radius"] == pytest.approx(260 * doc["limits"]["loiter_radius_scale"])


def test_api_plans_for_a_profile_when_asked(tmp_path):
    settings = Settings(data_dir=tmp_path / "data", max_body_bytes=64 * 1024, plan_executor="thread")
    with TestClient(create_app(settings)) as client:
        body = {**CROSSING, "time_budget_s": 10}  # the service's own cap
        plain = client.post("/v1/plans", json=body)
        fitted = client.post("/v1/plans", params={"profile": "ardupilot-plane"}, json=body)
        bad = client.post("/v1/plans", params={"profile": "ardupilot-copter"}, json=body)
    assert plain.status_code == 201 and "limits" not in plain.json()
    assert fitted.status_code == 201 and fitted.json()["limits"]["profile"] == "ardupilot-plane"
    assert bad.status_code == 422 and "profile" in bad.text
