"""Zone files (GeoJSON, ED-269) into scenario airspaces: conversion, every refusal at its path,
and `gcs plan --zones` / POST /v1/plans with a `zones` member planning around them."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.config import Settings
from api.main import create_app
from gcs.errors import ScenarioError
from gcs.zones import MAX_ZONES, import_zones, with_zones

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SQUARE = [[[90.0, 23.0], [90.01, 23.0], [90.01, 23.01], [90.0, 23.01], [90.0, 23.0]]]


def feature(geometry: dict, **props) -> dict:
    return {"type": "Feature", "properties": props, "geometry": geometry}


def collection(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def ed269_zone(**over) -> dict:
    zone = {"identifier": "EX1", "name": "Prison", "restriction": "PROHIBITED",
            "applicability": [{"permanent": "YES"}],
            "geometry": [{"uomDimensions": "M", "lowerLimit": 0, "lowerVerticalReference": "AGL",
                          "upperLimit": 120, "upperVerticalReference": "AGL",
                          "horizontalProjection": {"type": "Polygon", "coordinates": SQUARE}}]}
    zone.update(over)
    return zone


def issues(doc) -> dict[str, str]:
    with pytest.raises(ScenarioError) as err:
        import_zones(doc)
    return dict(err.value.issues)


# --- GeoJSON --------------------------------------------------------------------------------

def test_geojson_polygon_multipolygon_and_point_become_airspace_entries_lat_lon_swapped():
    doc = collection(
        feature({"type": "Polygon", "coordinates": SQUARE}, name="A", upper_m=120, reference="AGL"),
        feature({"type": "MultiPolygon", "coordinates": [SQUARE, SQUARE]}, name="M"),
        feature({"type": "Point", "coordinates": [90.2, 23.1, 15.0]}, name="P", radius_m=300),
    )
    got = import_zones(doc)
    assert got.format == "geojson" and [a["name"] for a in got.airspaces] == ["A", "M (1)", "M (2)", "P"]
    a = got.airspaces[0]
    # [lon, lat] in the file, {lat, lon} in the scenario; the closing position is dropped
    assert a["polygon"] == [{"lat": 23.0, "lon": 90.0}, {"lat": 23.0, "lon": 90.01},
                            {"lat": 23.01, "lon": 90.01}, {"lat": 23.01, "lon": 90.0}]
    assert a["upper_m"] == 120 and a["reference"] == "AGL" and "lower_m" not in a
    assert got.airspaces[3] == {"name": "P", "lat": 23.1, "lon": 90.2, "radius_m": 300}


def test_geojson_repeated_positions_are_dropped_and_a_bare_geometry_is_one_zone():
    ring = [[90.0, 23.0], [90.0, 23.0], [90.01, 23.0], [90.01, 23.01], [90.0, 23.0]]
    got = import_zones({"type": "Polygon", "coordinates": [ring]})
    assert len(got.airspaces) == 1 and len(got.airspaces[0]["polygon"]) == 3


def test_geojson_unsupported_constructs_are_reported_each_at_its_path():
    bad = issues(collection(
        feature({"type": "Polygon", "coordinates": SQUARE + SQUARE}),
        feature({"type": "LineString", "coordinates": [[90, 23], [91, 23]]}),
        feature({"type": "Point", "coordinates": [23.0, 190.0]}),
        feature({"type": "Polygon", "coordinates": [[[90, 23], [91, 23], [91, 24], [90, 24]]]}),
        {"type": "Feature", "properties": {}, "geometry": None},
    ))
    assert "hole" in bad["zones.features[0].geometry.coordinates[1]"]
    assert "LineString" in bad["zones.features[1].geometry.type"]
    assert "longitude first" in bad["zones.features[2].geometry.coordinates"]
    assert "radius_m" in bad["zones.features[2].properties.radius_m"]
    assert "ends where it starts" in bad["zones.features[3].geometry.coordinates[0]"]
    assert "no geometry" in bad["zones.features[4].geometry"]
    assert "crs" in next(iter(issues({**collection(), "crs": {"type": "name"}})))


def test_a_zone_file_is_bounded():
    point = feature({"type": "Point", "coordinates": [90.0, 23.0]}, radius_m=10)
    bad = issues(collection(*[point] * (MAX_ZONES + 1)))
    assert any(f"more than {MAX_ZONES} zones" in m for m in bad.values())


# --- ED-269 ---------------------------------------------------------------------------------

def test_ed269_circle_in_feet_with_a_time_window_and_mixed_references():
    zone = ed269_zone(applicability=[{"permanent": "NO", "startDateTime": "2026-12-15T08:00:00Z",
                                      "endDateTime": "2026-12-15T18:00:00+01:00"}],
                      geometry=[{"uomDimensions": "FT", "lowerLimit": 0, "lowerVerticalReference": "AGL",
                                 "upperLimit": 400, "upperVerticalReference": "AMSL",
                                 "horizontalProjection": {"type": "Circle", "center": [90.0, 23.0],
                                                          "radius": 1000}}])
    got = import_zones({"title": "t", "features": [zone]})
    (a,) = got.airspaces
    assert got.format == "ed269"
    assert a == {"name": "EX1 Prison", "lat": 23.0, "lon": 90.0, "radius_m": 304.8, "upper_m": 121.92,
                 "reference": "AMSL", "active": [{"start": "2026-12-15T08:00:00Z", "end": "2026-12-15T17:00:00Z"}]}
    # the conservative reading is said, with its path
    assert [n for n in got.notes if "from the ground" in n and "geometry[0]" in n]


def _active(schedule, start="2026-12-14T00:00:00Z", end="2026-12-21T00:00:00Z"):
    got = import_zones({"features": [ed269_zone(applicability=[
        {"permanent": "NO", "startDateTime": start, "endDateTime": end, "schedule": schedule}])]})
    return [a.get("active") for a in got.airspaces], got.notes


def test_ed269_daily_times_become_the_periods_they_give():
    # 2026-12-14 is a Monday: Mondays and Wednesdays 08-12 UTC in that week; the next Monday is past the end
    active, notes = _active([{"day": ["MON", "WED"], "startTime": "08:00", "endTime": "12:00:00"}])
    assert active == [[{"start": "2026-12-14T08:00:00Z", "end": "2026-12-14T12:00:00Z"},
                       {"start": "2026-12-16T08:00:00Z", "end": "2026-12-16T12:00:00Z"}]] and notes == []
    # past midnight, and clipped to the applicability's end
    active, _ = _active([{"day": "SUN", "startTime": "22:00", "endTime": "02:00"}])
    assert active == [[{"start": "2026-12-20T22:00:00Z", "end": "2026-12-21T00:00:00Z"}]]


def test_ed269_daily_times_never_open_or_too_many_are_said():
    active, notes = _active([{"day": ["SAT"], "startTime": "08:00", "endTime": "12:00"}],
                            start="2026-12-14T00:00:00Z", end="2026-12-18T00:00:00Z")
    assert active == [] and any("never active" in n for n in notes)
    active, notes = _active([{"day": "ANY", "startTime": "08:00", "endTime": "12:00"}], end="2027-12-31T00:00:00Z")
    assert active == [[{"start": "2026-12-14T00:00:00Z", "end": "2027-12-31T00:00:00Z"}]]
    assert any("more than 100 periods" in n and "conservative" in n for n in notes)
    bad = issues({"features": [ed269_zone(applicability=[{"permanent": "NO", "startDateTime": "2026-12-14T00:00:00Z",
                                                           "endDateTime": "2026-12-15T00:00:00Z",
                                                           "schedule": [{"day": "HOLIDAY", "startTime": "8"}]}])]})
    assert "HH:MM" in bad["zones.features[0].applicability[0].schedule[0]"]


def test_ed269_polygon_permanent_and_no_restriction_left_out():
    got = import_zones({"features": [ed269_zone(), ed269_zone(identifier="EX2", restriction="NO_RESTRICTION")]})
    (a,) = got.airspaces
    assert a["name"] == "EX1 Prison" and len(a["polygon"]) == 4 and "active" not in a
    assert (a["lower_m"], a["upper_m"], a["reference"]) == (0.0, 120.0, "AGL")
    assert any("NO_RESTRICTION" in n for n in got.notes)


def test_ed269_unsupported_constructs_are_reported_each_at_its_path():
    g = ed269_zone()["geometry"][0]
    bad = issues({"features": [
        ed269_zone(geometry=[{**g, "lowerVerticalReference": "WGS84", "upperVerticalReference": "WGS84"}]),
        ed269_zone(geometry=[{**g, "uomDimensions": "NM"}]),
        ed269_zone(geometry=[{**g, "horizontalProjection": {"type": "Ellipse"}}]),
        ed269_zone(geometry=[{**g, "lowerLimit": 30, "upperVerticalReference": "AMSL"}]),
        ed269_zone(applicability=[{"permanent": "NO", "startDateTime": "2026-12-15 08:00"}]),
        ed269_zone(restriction="MAYBE"),
    ]})
    assert "geoid" in bad["zones.features[0].geometry[0].lowerVerticalReference"]
    assert "M or FT" in bad["zones.features[1].geometry[0].uomDimensions"]
    assert "Polygon or Circle" in bad["zones.features[2].geometry[0].horizontalProjection.type"]
    assert "one reference" in bad["zones.features[3].geometry[0].lowerVerticalReference"]
    assert "ISO 8601" in bad["zones.features[4].applicability[0].startDateTime"]
    assert "endDateTime" in bad["zones.features[4].applicability[0]"]
    assert "PROHIBITED" in bad["zones.features[5].restriction"]


def test_neither_format_is_one_clear_issue():
    assert "neither GeoJSON" in issues({"zones": []})["zones"]
    assert "JSON object" in issues([1, 2])["zones"]


# --- merged into a scenario ------------------------------------------------------------------

def bangladesh() -> dict:
    return json.loads((EXAMPLES / "bangladesh.json").read_text())


def test_a_bad_zone_value_is_reported_at_its_path_in_the_zone_file():
    zones = import_zones(collection(feature({"type": "Point", "coordinates": [90.0, 23.0]}, name="Z",
                                            radius_m=-5)))
    with pytest.raises(ScenarioError) as err:
        with_zones(bangladesh(), zones)
    ((loc, msg),) = err.value.issues
    assert loc == "zones.features[0].properties.radius_m" and msg.startswith("Z: radius_m:")


def test_local_scenarios_refuse_zone_files():
    zones = import_zones(collection(feature({"type": "Point", "coordinates": [90.0, 23.0]}, radius_m=5)))
    local = json.loads((EXAMPLES / "ex1a.json").read_text())
    with pytest.raises(ScenarioError, match="geographic"):
        with_zones(local, zones)


# A circle on the Bangladesh path's third straight: the plan must go round it.
BLOCK = collection(feature({"type": "Point", "coordinates": [89.90, 23.58]}, name="Block", radius_m=6000))


def _gcs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs.cli", *args], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=120)


def test_gcs_plan_zones_plans_around_the_imported_zone(tmp_path):
    zfile = tmp_path / "zones.geojson"
    zfile.write_text(json.dumps(BLOCK))
    scn = tmp_path / "avoid.json"
    scn.write_text(json.dumps({**bangladesh(), "mode": "avoid"}))
    base = json.loads(_gcs("plan", str(scn)).stdout)
    r = _gcs("plan", str(scn), "--zones", str(zfile))
    assert r.returncode == 0, r.stderr
    plan = json.loads(r.stdout)
    assert plan["status"] == "ok" and plan["verification"]["ok"] is True
    assert [a["name"] for a in plan["airspaces"]] == ["Narail", "Narayanganj", "Block"]
    assert plan["scenario"]["airspaces"][-1]["radius_m"] == 6000
    assert plan["f"] > base["f"]  # the zone was in the way


def test_gcs_plan_zones_bad_file_exits_2_with_the_path(tmp_path):
    zfile = tmp_path / "zones.json"
    zfile.write_text(json.dumps(collection(feature({"type": "Polygon", "coordinates": SQUARE + SQUARE}))))
    r = _gcs("plan", str(EXAMPLES / "bangladesh.json"), "--zones", str(zfile))
    assert r.returncode == 2 and "zones.features[0].geometry.coordinates[1]" in r.stderr and "hole" in r.stderr


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path / "data", plan_executor="thread"))) as c:
        yield c


def test_post_plans_with_a_zones_member_plans_around_them(client):
    r = client.post("/v1/plans", json={**bangladesh(), "mode": "avoid", "zones": BLOCK})
    assert r.status_code == 201, r.text
    plan = r.json()
    assert plan["verification"]["ok"] is True and plan["airspaces"][-1]["name"] == "Block"
    assert "zones" not in plan["scenario"]  # the zones are in its airspaces


def test_post_plans_with_a_bad_zone_is_a_422_at_its_path(client):
    bad = collection(feature({"type": "Point", "coordinates": [89.9, 23.58]}, name="Block"))
    r = client.post("/v1/plans", json={**bangladesh(), "zones": bad})
    assert r.status_code == 422
    assert r.json()["issues"] == [{"loc": "zones.features[0].properties.radius_m",
                                   "msg": "a Point zone needs a radius_m property (metres)"}]


# --- the example zone files ----------------------------------------------------------------

ZONES = EXAMPLES / "zones"


def test_the_example_zone_file_says_the_same_in_both_formats():
    geo = import_zones(json.loads((ZONES / "dhaka-zones.geojson").read_text()))
    ed = import_zones(json.loads((ZONES / "dhaka-zones.ed269.json").read_text()))
    assert geo.format == "geojson" and ed.format == "ed269"
    assert len(geo.airspaces) == 36 and geo.airspaces == ed.airspaces and geo.notes == ed.notes == []
    assert sum("polygon" in a for a in geo.airspaces) >= 15  # polygons and circles both


@pytest.fixture(scope="module")
def dhaka_plan():
    from gcs.planning.planner import plan_scenario
    from gcs.zones import load_scenario
    scn, _ = load_scenario(ZONES / "dhaka.json", ZONES / "dhaka-zones.geojson")
    return plan_scenario(scn, time_budget_s=60)


def test_the_example_plans_around_its_zones_and_says_which_it_ignored(dhaka_plan):
    plan = dhaka_plan
    assert plan.ok and plan.verification.ok
    ignored = {i.name: i.reason for i in plan.ignored_airspaces}
    assert set(ignored) == {"STD01 National stadium event", "UNI01 University campus", "MKT01 Market (crowds)"}
    assert "not active" in ignored["STD01 National stadium event"] and "below" in ignored["UNI01 University campus"]
    assert len(plan.airspaces) == 33 and sum(bool(a.polygon_latlon) for a in plan.airspaces) >= 15


def test_the_examples_figure_draws_its_polygons_and_the_zones_left_out(dhaka_plan):
    from matplotlib.patches import Polygon as Patch

    from gcs.outputs.plot import figure

    ax = figure(dhaka_plan).axes[0]
    zones = [p for p in ax.patches if isinstance(p, Patch) and p.get_facecolor()[3] > 0]
    assert len(zones) >= 33
    left_out = [ln for ln in ax.lines if ln.get_color() == "#9e9e9e"]
    assert len(left_out) == 3 and left_out[0].get_label().startswith("zone left out")


def test_the_examples_fence_fits_arduplane_nearest_first_and_round_trips_on_the_mock(dhaka_plan):
    from gcs.mavlink.items import FENCE
    from gcs.mavlink.link import Vehicle
    from gcs.mavlink.mission import plan_fence
    from gcs.mavlink.profiles import get_profile
    from sitl_mock import MockVehicle

    fence = plan_fence(dhaka_plan, get_profile("ardupilot-plane").limits())
    kept = len(dhaka_plan.airspaces) - len(fence.left_out)
    assert 0 < kept < len(dhaka_plan.airspaces) and fence.report[0].startswith(f"fence: {kept} of 33 zones")
    with MockVehicle(listen="udpin:127.0.0.1:0") as mock, \
            Vehicle.connect(f"udpout:127.0.0.1:{mock.port}", timeout_s=5) as v:
        v.upload(fence.items, FENCE)
        back = v.download(FENCE)
    assert [(b.command, b.param1, b.x, b.y) for b in back] == [(f.command, f.param1, f.x, f.y) for f in fence.items]


def test_the_demo_runs_on_the_example_zones_with_polygon_fences(tmp_path):
    from gcs.commands.demo import DemoOptions, run_demo, summary

    res = run_demo(DemoOptions(out_dir=tmp_path, scenario=ZONES / "dhaka.json",
                               zones=ZONES / "dhaka-zones.ed269.json", speedup=100))
    assert res.reached and res.upload.verified is True
    qgc = json.loads((tmp_path / "mission.plan").read_text())["geoFence"]
    assert qgc["polygons"] and qgc["circles"]
    assert all(not p["inclusion"] and len(p["polygon"]) >= 3 for p in qgc["polygons"])
    text = summary(res)
    assert f"{len(qgc['circles'])} exclusion circles, {len(qgc['polygons'])} exclusion polygons" in text
    assert "the nearest the path first" in text  # the example's zones exceed ArduPlane's fence storage
    geo = json.loads((tmp_path / "plan.geojson").read_text())
    rings = [f for f in geo["features"] if f["properties"]["role"] == "airspace"]
    assert len(rings) == 33 and all(f["geometry"]["type"] == "Polygon" for f in rings)


def test_gcs_export_qgc_says_which_zones_its_fence_left_out(dhaka_plan, tmp_path):
    src = tmp_path / "dhaka.plan.json"
    src.write_text(dhaka_plan.model_dump_json())
    r = _gcs("export", str(src), "--format", "qgc", "--out", str(tmp_path / "dhaka.plan"))
    assert r.returncode == 0, r.stderr
    fence = json.loads((tmp_path / "dhaka.plan").read_text())["geoFence"]
    kept = len(fence["circles"]) + len(fence["polygons"])
    left = [line for line in r.stderr.splitlines() if "left out" in line]
    assert kept + len(left) == len(dhaka_plan.airspaces) and f"fence: {kept} of 33 zones" in r.stderr


def test_the_service_uploads_a_zone_plans_polygon_fence_and_reports_what_it_left_out(tmp_path):
    from sitl_mock import MockVehicle
    from sitl_mock.storage import FENCE
    from upload_wait import finished

    body = {**json.loads((ZONES / "dhaka.json").read_text()),
            "zones": json.loads((ZONES / "dhaka-zones.ed269.json").read_text())}
    with MockVehicle(listen="udpin:127.0.0.1:0", home=(23.73, 90.355, 10.0)) as mock:
        vehicles = [{"name": "mock", "connect": f"udpout:127.0.0.1:{mock.port}"}]
        with TestClient(create_app(Settings(data_dir=tmp_path / "data", plan_executor="thread",
                                            vehicles=vehicles))) as c:
            plan = c.post("/v1/plans", json=body)
            assert plan.status_code == 201, plan.text
            up = c.post(f"/v1/plans/{plan.json()['id']}/uploads", json={"vehicle": "mock", "fence": True})
            assert up.status_code == 202, up.text
            done = finished(lambda path: c.get(path).json(), up.json()["id"])
        stored = mock.mission(FENCE)
    assert done["state"] == "done" and done["verified"] is True, done
    assert any(line.startswith("fence: 28 of 33 zones") for line in done["report"])
    assert sum("left out" in line for line in done["report"]) == 5
    assert len(stored) == 70 and {it.command for it in stored} == {5002, 5004}  # polygon vertices, circles


def test_post_zones_converts_a_zone_file_with_its_notes_without_planning(client):
    doc = json.loads((ZONES / "dhaka-zones.ed269.json").read_text())
    doc["features"].append(ed269_zone(identifier="NR1", restriction="NO_RESTRICTION"))
    r = client.post("/v1/zones", json=doc)
    assert r.status_code == 200, r.text
    got = r.json()
    assert got["format"] == "ed269" and len(got["airspaces"]) == 36
    assert got["airspaces"] == import_zones(json.loads((ZONES / "dhaka-zones.geojson").read_text())).airspaces
    assert got["notes"] == ["zones.features[36] (NR1 Prison): restriction NO_RESTRICTION, not an airspace to "
                            "avoid: left out"]
    bad = client.post("/v1/zones", json={"type": "LineString", "coordinates": [[0, 0], [1, 1]]})
    assert bad.status_code == 422 and bad.json()["issues"][0]["loc"] == "zones.type"


def test_text_that_cannot_be_utf8_and_odd_json_types_are_issues_not_crashes(client):
    assert "surrogate" in issues(collection(feature({"type": "Point", "coordinates": [90, 23]}, name="\ud800",
                                                    radius_m=5)))["zones.features[0].properties.name"]
    bad = issues({"features": [ed269_zone(geometry=[{**ed269_zone()["geometry"][0], "uomDimensions": ["M"]}]),
                               ed269_zone(restriction=["PROHIBITED"]),
                               ed269_zone(applicability={"permanent": ["YES"]})]})
    assert "M or FT" in bad["zones.features[0].geometry[0].uomDimensions"]
    assert "PROHIBITED" in bad["zones.features[1].restriction"]
    assert "startDateTime and endDateTime" in bad["zones.features[2].applicability[0]"]
    r = client.post("/v1/zones", content=b'{"type": "Feature", "properties": {"name": "\\ud800"}, "geometry": null}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["issues"][0]["loc"] == "zones.properties.name"


def test_a_merged_scenario_past_the_airspace_bound_says_where_they_came_from():
    from gcs.scenario import MAX_AIRSPACES

    point = feature({"type": "Point", "coordinates": [90.0, 23.0]}, radius_m=10)
    zones = import_zones(collection(*[point] * (MAX_AIRSPACES - 1)))
    with pytest.raises(ScenarioError) as err:
        with_zones(bangladesh(), zones)  # its own 2 airspaces and the file's
    ((loc, msg),) = err.value.issues
    assert loc == "airspaces" and f"(2 in the scenario, {MAX_AIRSPACES - 1} from the zone file)" in msg
