"""The verifier measures each airspace only from the segments that can come nearest it: its
figures and verdicts must be exactly those of measuring every segment against every zone,
on planned paths and on paths that cut through zones moved onto them."""
import math
import random
import sys
from pathlib import Path

import pytest

from gcs.planning import verify as V
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from zones_scale import field  # noqa: E402


def _check(plan, airspaces, loiter=None):
    return V.verify(plan.segments, plan.pursuer, plan.target, airspaces, plan.intercept.time_s,
                    loiter=loiter, wind=plan.wind)


def _every_segment(airspaces, segments) -> dict[str, float]:
    return {a.name: min(V._clearance(a, s) for s in segments) for a in airspaces}


def _loiter_entries(loiter, airspaces, tol) -> list[str]:
    (lx, ly), lr = loiter.center, loiter.radius
    centre = V.LineSegment(start=(lx, ly), end=(lx, ly), length=0.0, heading=0.0, t_start=0.0, t_end=0.0)
    out = []
    for a in airspaces:
        if a.polygon:
            cl = V.polygon_distance(centre, a.polygon) - lr - (a.clearance_radius - a.radius)
        else:
            cl = math.hypot(lx - a.x, ly - a.y) - lr - a.clearance_radius
        if cl < -tol:
            out.append(f"exit loiter enters airspace {a.name} by {-cl:.3g} units")
    return out


def _moved(a, x, y):
    dx, dy = x - a.x, y - a.y
    poly = [(px + dx, py + dy) for px, py in a.polygon] if a.polygon else None
    return a.model_copy(update={"x": x, "y": y, "polygon": poly})


@pytest.fixture(scope="module", params=[(60, 0, True), (60, 1, True), (40, 2, False)],
                ids=["polygons-0", "polygons-1", "circles-2"])
def planned(request):
    n, seed, polygons = request.param
    return seed, plan_scenario(parse_scenario(field(n, seed, polygons)))


def test_planned_paths_report_every_zones_least_clearance(planned):
    _, plan = planned
    rep = _check(plan, plan.airspaces, plan.exit.loiter)
    assert rep.ok, rep.failures
    assert rep.clearance == _every_segment(plan.airspaces, plan.segments)
    assert rep.min_clearance == min(rep.clearance.values())
    assert rep == plan.verification.model_copy(update={"geodesic": None})


def test_zones_moved_onto_the_path_fail_it_as_measured_on_every_segment(planned):
    seed, plan = planned
    rng = random.Random(seed)
    path, failed = plan.segments, 0
    for trial in range(12):
        zones = list(plan.airspaces)
        for k in rng.sample(range(len(zones)), 3):
            s = rng.choice(path)
            (ax, ay), (bx, by) = s.start, s.end
            t, reach = rng.random(), zones[k].clearance_radius * rng.uniform(0.0, 2.0)
            ang = rng.uniform(0, 2 * math.pi)
            zones[k] = _moved(zones[k], ax + t * (bx - ax) + reach * math.cos(ang),
                              ay + t * (by - ay) + reach * math.sin(ang))
        rep = _check(plan, zones)
        every = _every_segment(zones, path)
        assert rep.clearance == every, trial
        entered = [f"path enters airspace {a.name} by {-every[a.name]:.3g} units"
                   for a in zones if every[a.name] < -rep.tolerance]
        assert rep.failures == entered and rep.ok == (not entered), trial
        failed += bool(entered)
    assert failed >= 6  # most moves cut into a zone; the others pass within their margins


def test_zones_moved_onto_the_exit_loiter_fail_it_as_measured_against_every_zone(planned):
    seed, plan = planned
    loiter = plan.exit.loiter
    rng = random.Random(100 + seed)
    (lx, ly), lr = loiter.center, loiter.radius
    failed = 0
    for trial in range(12):
        zones = list(plan.airspaces)
        for k in rng.sample(range(len(zones)), 3):
            d, ang = lr + zones[k].clearance_radius * rng.uniform(-1.0, 2.0), rng.uniform(0, 2 * math.pi)
            zones[k] = _moved(zones[k], lx + d * math.cos(ang), ly + d * math.sin(ang))
        rep = _check(plan, zones, loiter)
        loiter_failures = [f for f in rep.failures if f.startswith("exit loiter")]
        assert loiter_failures == _loiter_entries(loiter, zones, rep.tolerance), trial
        assert rep.clearance == _every_segment(zones, plan.segments), trial
        failed += bool(loiter_failures)
    assert failed >= 6


def test_no_segments_leave_every_zone_unreached(planned):
    _, plan = planned
    assert V._clearances(plan.airspaces, []) == [math.inf] * len(plan.airspaces)


def _on_the_ellipsoid(f: dict) -> dict:
    """A bench field placed about 23.73 N 90.355 E (metres east and north to degrees)."""
    lat0, lon0 = 23.73, 90.355

    def ll(x, y):
        return {"lat": lat0 + y / 111_000.0, "lon": lon0 + x / (111_000.0 * math.cos(math.radians(lat0)))}

    p, t = f["pursuer"], f["target"]
    return {"frame": "wgs84", "time_budget_s": 60, "safety_margin_m": 10.0,
            "pursuer": {**ll(p["x"], p["y"]), "heading_deg": 90.0, "speed_mps": 20, "min_turn_radius_m": 60},
            "target": {**ll(t["x"], t["y"]), "heading_deg": (90 - math.degrees(t["theta"])) % 360, "speed_mps": 5},
            "airspaces": [{"name": z["name"], "polygon": [ll(v["x"], v["y"]) for v in z["polygon"]]}
                          for z in f["airspaces"]]}


def test_geodesic_check_measures_each_zone_from_its_nearest_vertex_of_all():
    from pyproj import Geod

    from gcs.frame import line_vertices

    plan = plan_scenario(parse_scenario(_on_the_ellipsoid(field(40, 3))))
    assert plan.verification.geodesic.ok
    geod = Geod(ellps="WGS84")
    track = [c for f in plan.geojson["features"] if f["properties"].get("role") in ("pursuer", "exit")
             for c in line_vertices(f["geometry"])]
    loiter = next(f for f in plan.geojson["features"] if f["properties"].get("role") == "exit-loiter")
    r = loiter["properties"]["radius_m"]
    rng, failed = random.Random(3), 0
    for trial in range(8):
        zones = list(plan.airspaces)
        for k in rng.sample(range(len(zones)), 3):
            lon, lat = rng.choice(track)
            dlat, dlon = rng.uniform(-0.003, 0.003), rng.uniform(-0.003, 0.003)
            a = zones[k]
            zones[k] = a.model_copy(update={"lat": lat + dlat, "lon": lon + dlon, "polygon_latlon": [
                (pla - a.lat + lat + dlat, plo - a.lon + lon + dlon) for pla, plo in a.polygon_latlon]})
        every = [min(geod.inv([a.lon] * len(track), [a.lat] * len(track), [c[0] for c in track],
                              [c[1] for c in track])[2]) for a in zones]
        assert V._centre_distances(geod, zones, track) == every, trial
        rep = V.verify_geodesic(plan.model_copy(update={"airspaces": zones}))
        inside = [a.name for a, d in zip(zones, every) if d < a.radius_m]
        for a, d in zip(zones, every):
            ring = geod.inv(a.lon, a.lat, *loiter["geometry"]["coordinates"])[2] - r - a.radius_m
            if a.name not in inside and ring >= 0:
                assert rep["min_clearance_m"][a.name] == min(d - a.radius_m, ring), (trial, a.name)
        assert all(f.split()[-1] in inside for f in rep["failures"]), trial
        failed += not rep["ok"]
    assert failed >= 4
