"""A plan across the antimeridian (Fiji, 179.9 E / -179.9): GeoJSON is cut at +-180 (RFC 7946
section 3.1.9) in the plan, its export and the session log; missions and their files are not."""
from __future__ import annotations

import json

import pytest

from gcs.frame import line_vertices, split_antimeridian
from gcs.mavlink.mission import build_fence, build_mission
from gcs.outputs.export import export_plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from gcs.session.log import SessionWriter, read_session
from gcs.session.recorder import SessionRecorder

# Pursuer west of the antimeridian flying east, target east of it flying west-south-west,
# and an airspace straddling it (centre 179.99 E, 4 km: its circle reaches -179.97).
FIJI = {
    "name": "fiji", "frame": "wgs84", "mode": "avoid",
    "pursuer": {"lat": -16.95, "lon": 179.80, "alt_m": 300, "heading_deg": 90, "speed_mps": 40,
                "min_turn_radius_m": 800},
    "target": {"lat": -17.02, "lon": -179.82, "heading_deg": 250, "speed_mps": 15},
    "airspaces": [{"name": "Taveuni", "lat": -16.985, "lon": 179.99, "radius_m": 4000}],
}


@pytest.fixture(scope="module")
def plan():
    p = plan_scenario(parse_scenario(FIJI))
    assert p.ok and p.verification.ok and p.verification.geodesic.ok, p.verification
    return p


def _role(fc: dict, role: str) -> dict:
    return next(f["geometry"] for f in fc["features"] if f["properties"]["role"] == role)


def _lines(fc: dict) -> list[list]:
    out = []
    for f in fc["features"]:
        g = f["geometry"]
        if g["type"] == "LineString":
            out.append(g["coordinates"])
        elif g["type"] == "MultiLineString":
            out.extend(g["coordinates"])
        elif g["type"] == "Polygon":
            out.extend(g["coordinates"])
        elif g["type"] == "MultiPolygon":
            out.extend(ring for poly in g["coordinates"] for ring in poly)
    return out


def _one_side(coords: list) -> bool:
    """Every vertex on one side of the antimeridian (the cut points at +-180 belong to it)."""
    inner = [lon for lon, *_ in coords if abs(lon) != 180.0]
    return all(lon > 0 for lon in inner) or all(lon < 0 for lon in inner)


def _check_cut(fc: dict) -> None:
    for coords in _lines(fc):
        assert _one_side(coords), coords
        assert all(abs(b[0] - a[0]) < 1.0 for a, b in zip(coords, coords[1:]))  # no jump round the world
    track = _role(fc, "pursuer")
    assert track["type"] == "MultiLineString" and len(track["coordinates"]) == 2
    west, east = track["coordinates"]
    assert west[0][0] == pytest.approx(179.80) and west[-1][0] == 180.0 and east[0][0] == -180.0
    assert west[-1][1] == east[0][1]  # the two parts join at the same latitude
    assert -17.1 < east[0][1] < -16.9
    airspace = _role(fc, "airspace")
    assert airspace["type"] == "MultiPolygon" and len(airspace["coordinates"]) == 2
    for (ring,) in airspace["coordinates"]:
        assert ring[0] == ring[-1] and len(ring) >= 4
    (wring,), (ering,) = airspace["coordinates"]
    cut_w = sorted(lat for lon, lat in wring if lon == 180.0)
    cut_e = sorted(lat for lon, lat in ering if lon == -180.0)
    assert len(set(cut_w)) == 2 and sorted(set(cut_w)) == sorted(set(cut_e))  # same chord on both sides
    assert _role(fc, "target")["type"] == "LineString"  # wholly east of 180: left as it was


def test_plan_geojson_is_cut_at_the_antimeridian(plan):
    _check_cut(plan.geojson)
    # the pursuer's vertices, read through either geometry, still end at the intercept
    end = line_vertices(_role(plan.geojson, "pursuer"))[-1]
    assert (end[1], end[0]) == pytest.approx((plan.intercept.lat, plan.intercept.lon), abs=1e-9)
    assert split_antimeridian(plan.geojson) == plan.geojson  # cutting twice changes nothing


def test_geojson_export_and_session_log_are_cut_too(plan, tmp_path):
    _check_cut(json.loads(export_plan(plan, "geojson")))
    log = tmp_path / "fiji.mcap"
    with SessionWriter(log) as w:
        SessionRecorder(w).plan(plan)
    _check_cut(json.loads(read_session(log).last("/plan/geojson")["geojson"]))


def test_missions_and_mission_files_stay_continuous(plan):
    mission, fence = build_mission(plan), build_fence(plan)
    lons = [it.y / 1e7 for it in mission.items[1:]]
    assert any(lon > 179 for lon in lons) and any(lon < -179 for lon in lons)  # it does cross
    assert not any(abs(lon) == 180.0 for lon in lons)  # and no item was added at the cut
    wpl = export_plan(plan, "waypoints").splitlines()[1:]
    assert len(wpl) == len(mission.items)
    assert [float(r.split("\t")[9]) for r in wpl] == pytest.approx([it.y / 1e7 for it in mission.items], abs=1e-8)
    qgc = json.loads(export_plan(plan, "qgc"))
    assert len(qgc["mission"]["items"]) == len(mission.items) - 1
    assert [c["circle"]["center"][1] for c in qgc["geoFence"]["circles"]] == [f.y / 1e7 for f in fence]


def test_split_keeps_a_line_on_one_side_unchanged_and_cuts_each_crossing():
    line = {"type": "LineString", "coordinates": [[179.0, 10.0], [-179.0, 12.0], [179.0, 14.0]]}
    fc = split_antimeridian({"type": "FeatureCollection",
                             "features": [{"type": "Feature", "properties": {}, "geometry": line}]})
    parts = fc["features"][0]["geometry"]["coordinates"]
    assert parts == [[[179.0, 10.0], [180.0, 11.0]], [[-180.0, 11.0], [-179.0, 12.0], [-180.0, 13.0]],
                     [[180.0, 13.0], [179.0, 14.0]]]
    inside = {"type": "LineString", "coordinates": [[-10.0, 0.0], [10.0, 0.0]]}
    same = split_antimeridian({"type": "FeatureCollection",
                               "features": [{"type": "Feature", "properties": {}, "geometry": inside}]})
    assert same["features"][0]["geometry"] is inside
