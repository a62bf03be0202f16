"""Planning around polygon airspaces, and minimum-radius circles tangent to small ones."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gcs.errors import InfeasibleError
from gcs.frame import GEOD, Frame
from gcs.plan import AirspaceDoc, LineSegment
from gcs.planning.graph import Obstacle, Problem
from gcs.planning.planner import _projected_polygon, plan_scenario
from gcs.planning.polygon import PolygonSet, PolygonZone
from gcs.planning.search import earliest_intercept
from gcs.planning.verify import polygon_distance, verify
from gcs.scenario import LatLon

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from zones_scale import field  # noqa: E402
from touching import best_touching  # noqa: E402

PURSUER = {"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1}


def local(target, airspaces, **extra):
    # a generous budget: these tests check plans, not speed, on a shared machine
    return {"frame": "local", "pursuer": PURSUER, "target": target, "airspaces": airspaces, "time_budget_s": 30, **extra}


def square(x0, y0, x1, y1):
    return [{"x": x0, "y": y0}, {"x": x1, "y": y0}, {"x": x1, "y": y1}, {"x": x0, "y": y1}]


# --- the rounded polygon --------------------------------------------------------------

CONCAVE = np.array([[0, 0], [4, 0], [4, 3], [3, 3], [3, 1], [1, 1], [1, 3], [0, 3]], dtype=float)  # a U


def _sampled(zone: PolygonZone, cx, cy, r, th):
    """Brute force: points of the circle inside the rounded polygon, by distance to the polygon."""
    import shapely
    pts = shapely.points(cx + r * np.cos(th), cy + r * np.sin(th))
    return shapely.distance(zone.shape, pts) < zone.margin


@settings(max_examples=60, deadline=None)
@given(st.floats(-3, 7), st.floats(-3, 6), st.floats(0.05, 5), st.floats(0.0, 1.5))
def test_blocked_intervals_match_a_sampled_rounded_polygon(cx, cy, r, m):
    zone = PolygonZone("u", CONCAVE, max(m, 1e-3))
    blocked = PolygonSet([zone], 1e-12).intervals(cx, cy, r)
    th = np.linspace(0, 2 * math.pi, 4000, endpoint=False)
    inside = _sampled(zone, cx, cy, r, th)
    mine = np.zeros(th.size, dtype=bool)
    for lo, length in blocked:
        mine |= np.mod(th - lo, 2 * math.pi) < length
    # disagreement only within a sample step of an interval's end (the sampling's own resolution)
    bad = np.flatnonzero(mine != inside)
    for i in bad:
        assert min(abs((th[i] - e + math.pi) % (2 * math.pi) - math.pi)
                   for lo, length in blocked for e in (lo, lo + length)) < 2 * math.pi / 4000 * 2


def test_segment_tests_agree_with_the_verifiers_distances():
    zone = PolygonZone("u", CONCAVE, 0.4)
    ps = PolygonSet([zone], 1e-12)
    rng = np.random.default_rng(3)
    p, q = rng.uniform(-2, 6, (3000, 2)), rng.uniform(-2, 6, (3000, 2))
    clear = ps.segments_clear(p[:, 0], p[:, 1], q[:, 0], q[:, 1])
    poly = [tuple(v) for v in zone.xy]
    for (a, b), c in zip(zip(map(tuple, p), map(tuple, q)), clear):
        seg = LineSegment(start=a, end=b, length=math.dist(a, b), heading=0.0, t_start=0.0, t_end=0.0)
        assert c == (polygon_distance(seg, poly) >= 0.4 - 1e-12)


# --- planning --------------------------------------------------------------------------

def test_margin_at_least_the_turn_radius_hugs_the_rounded_polygon():
    plan = plan_scenario(local({"x": 20, "y": 0.5, "theta": 1.5, "speed": 1},
                               [{"name": "box", "polygon": square(6, -2, 9, 3)}], safety_margin=1.5))
    assert plan.verification.ok
    assert abs(plan.verification.clearance["box"]) < 1e-6  # touches the margin, never enters it
    arcs = [s for s in plan.segments if s.role == "airspace"]
    assert arcs and all(s.airspace == "box" and abs(s.radius - 1.5) < 1e-12 for s in arcs)
    assert {tuple(s.center) for s in arcs} <= {(6.0, -2.0), (9.0, -2.0), (9.0, 3.0), (6.0, 3.0)}
    doc = plan.airspaces[0]
    assert doc.polygon == [(6.0, -2.0), (9.0, -2.0), (9.0, 3.0), (6.0, 3.0)]
    assert abs(doc.clearance_radius - doc.radius - 1.5) < 1e-12


def test_concave_zone_planned_from_inside_its_pocket():
    # the pursuer starts in the U's pocket (inside its convex hull) heading into it: it must turn
    # round in the pocket, leave it and go round the zone to a target behind the U's base
    u = [{"x": float(x), "y": float(y)} for x, y in CONCAVE * 4 - [8, 6]]
    plan = plan_scenario({"frame": "local", "pursuer": {**PURSUER, "x": 0.0, "y": 0.0, "theta": math.pi / 2},
                          "target": {"x": 0, "y": -12, "theta": math.pi, "speed": 0.5},
                          "airspaces": [{"name": "U", "polygon": u}], "safety_margin": 0.3,
                          "time_budget_s": 30})
    assert plan.verification.ok and plan.verification.clearance["U"] >= -1e-9
    assert plan.intercept.time_s > 12 / 5  # it went round, not through
    assert plan.solver.nlp.max_relative_difference < 1e-6


def test_nlp_agrees_on_polygon_and_tangent_circle_plans():
    for margin in (0.0, 0.3, 1.5):
        plan = plan_scenario(local({"x": 20, "y": 0.5, "theta": 1.5, "speed": 1}, [
            {"name": "box", "polygon": square(6, -2, 9, 3)},
            {"name": "L", "polygon": [{"x": 12, "y": -3}, {"x": 16, "y": -3}, {"x": 16, "y": 4}, {"x": 15, "y": 4},
                                      {"x": 15, "y": -2}, {"x": 12, "y": -2}]},
            {"name": "c", "x": 3, "y": 0.2, "radius": 0.2}], safety_margin=margin))
        assert plan.verification.ok
        assert plan.solver.nlp.max_relative_difference < 1e-6
        assert plan.solver.nlp.constraint_violation < 1e-6


def test_verifier_catches_a_path_through_a_polygon_corner():
    plan = plan_scenario(local({"x": 20, "y": 0.5, "theta": 1.5, "speed": 1},
                               [{"name": "box", "polygon": square(6, -2, 9, 3)}], safety_margin=0.5))
    assert plan.verification.ok
    line = max((s for s in plan.segments if s.type == "line" and s.role == "path"), key=lambda s: s.length)
    mid = ((line.start[0] + line.end[0]) / 2, (line.start[1] + line.end[1]) / 2)
    # a small triangle whose corner pokes 1 mm across that line; its enclosing circle would not tell
    n = (-math.sin(line.heading), math.cos(line.heading))
    tip = (mid[0] - 0.001 * n[0], mid[1] - 0.001 * n[1])
    base = [(mid[0] + 0.5 * n[0] + 0.3 * math.cos(line.heading) * s, mid[1] + 0.5 * n[1] +
             0.3 * math.sin(line.heading) * s) for s in (-1, 1)]
    poke = AirspaceDoc(name="poke", x=mid[0], y=mid[1], clearance_radius=0.6, tour_radius=0.6, radius=0.6, lat=0.0,
                       lon=0.0, radius_m=0.6, margin_m=0.0, polygon=[tip, base[1], base[0]])
    rep = verify(plan.segments, plan.pursuer, plan.target, [*plan.airspaces, poke], plan.intercept.time_s)
    assert not rep.ok and any("poke" in f for f in rep.failures)
    assert rep.clearance["poke"] < -0.5  # entering the zone itself fails whatever its margin


def test_pursuer_inside_a_polygon_is_refused():
    with pytest.raises(InfeasibleError, match="starts inside airspace box"):
        plan_scenario(local({"x": 20, "y": 0, "theta": 0, "speed": 1}, [{"name": "box", "polygon": square(-1, -1, 1, 1)}]))
    with pytest.raises(InfeasibleError, match="within the safety margin of airspace box"):
        plan_scenario(local({"x": 20, "y": 0, "theta": 0, "speed": 1}, [{"name": "box", "polygon": square(0.1, -1, 1, 1)}],
                            safety_margin=0.2))


# --- small airspaces: tangent circles ---------------------------------------------------

def test_tangent_circle_beats_the_centred_circle_and_matches_a_brute_force():
    # a 0.2-radius airspace (R_min 1) right in the way: going round it on the R_min circle centred
    # on it is 3.6 % slower than turning on an R_min circle that touches it
    scn = local({"x": 6, "y": 0.3, "theta": 0.0, "speed": 1}, [{"name": "small", "x": 3, "y": 0.0, "radius": 0.2}])
    plan = plan_scenario(scn)
    assert plan.verification.ok and plan.solver.nlp.max_relative_difference < 1e-6
    arc = next(s for s in plan.segments if s.role == "airspace")
    assert abs(math.dist(arc.center, (3.0, 0.0)) - 0.8) < 1e-9  # internally tangent: R_min - 0.2
    assert abs(plan.verification.clearance["small"]) < 1e-6  # it touches the airspace
    o = Obstacle(3.0, 0.0, 1.0, 0.2, "small", 0.2)
    prob = Problem(0, 0, 0, 5, 1, 6, 0.3, 1.0, 0.0, [o])
    centred = earliest_intercept(prob).time
    assert plan.intercept.time_s < centred * 0.97

    brute = best_touching(prob, (3.0, 0.0, 0.2, None), 1.0, "s")  # every touching direction
    assert abs(plan.intercept.time_s - brute) < 1e-6 * brute


# --- geographic polygons ---------------------------------------------------------------

def _ll(e, n):
    lon, lat, _ = GEOD.fwd(8.0, 47.0, 90.0, e)
    lon, lat, _ = GEOD.fwd(lon, lat, 0.0, n)
    return {"lat": lat, "lon": lon}


def test_geographic_polygon_is_clear_on_the_ellipsoid():
    scn = {"pursuer": {"lat": 47.0, "lon": 8.0, "heading_deg": 90, "speed_mps": 22, "min_turn_radius_m": 150},
           "target": {**_ll(6000, 300), "heading_deg": 0, "speed_mps": 4}, "safety_margin_m": 10,
           "airspaces": [{"name": "P", "polygon": [_ll(2500, -800), _ll(3500, -800), _ll(3500, 900), _ll(2500, 900)]}]}
    plan = plan_scenario(scn)
    assert plan.verification.ok and plan.verification.geodesic.ok
    # the track keeps the margin on the ground, less the sampling bound of the geodesic check
    assert plan.verification.geodesic.min_clearance_m["P"] > 10 - 10 / 8 - 1e-3
    assert plan.airspaces[0].polygon_latlon[0] == (scn["airspaces"][0]["polygon"][0]["lat"],
                                                   scn["airspaces"][0]["polygon"][0]["lon"])


def test_projected_edges_stay_within_the_stated_bound_of_their_chords():
    frame = Frame.stereographic(47.0, 8.0, 100.0)
    ring = [LatLon(**_ll(e, n)) for e, n in ((-60e3, -50e3), (70e3, -40e3), (40e3, 80e3))]  # long edges, far out
    xy, bound = _projected_polygon(frame, ring)
    assert len(xy) > 3 and bound <= 2e-3
    import shapely
    poly = shapely.Polygon(xy)
    for i in range(3):
        a, b = ring[i], ring[(i + 1) % 3]
        pts = GEOD.npts(a.lon, a.lat, b.lon, b.lat, 400)
        x, y = frame.forward([p[1] for p in pts], [p[0] for p in pts])
        d = shapely.distance(poly.exterior, shapely.points(x, y))
        assert float(np.max(d)) <= bound


# --- scale (not timed: bench/zones_scale.py measures) -------------------------------------

def test_hundreds_of_polygon_zones_plan_and_verify():
    plan = plan_scenario(field(300, 0, reach_m=(1500, 2000)))
    assert plan.status == "ok" and plan.verification.ok
    assert len(plan.airspaces) == 300 and len(plan.verification.clearance) == 300  # every zone verified
    assert min(plan.verification.clearance.values()) >= -1e-6
    note = next(n for n in plan.solver.search.notes if n.startswith("planned around the"))
    assert int(note.split()[3]) < 300


@pytest.mark.parametrize("wind", [None, {"speed": 4.0, "from_theta": 2.5}])
def test_leaving_out_zones_out_of_reach_changes_no_plan(monkeypatch, wind):
    import gcs.planning.planner as planner
    scn = field(30, 2, reach_m=(1500, 2000))
    if wind:
        scn["wind"] = wind
    pruned = plan_scenario(scn)
    note = next(n for n in pruned.solver.search.notes if n.startswith("planned around the"))
    assert int(note.split()[3]) < 30
    monkeypatch.setattr(planner, "PRUNE_ABOVE", 10 ** 6)  # every zone in the graph
    full = plan_scenario(scn)
    assert pruned.route == full.route
    assert abs(pruned.intercept.time_s - full.intercept.time_s) < 1e-9 * full.intercept.time_s


def test_geodesic_check_measures_an_exit_loiter_to_the_polygon_not_its_enclosing_circle():
    from types import SimpleNamespace

    from pyproj import Geod

    from gcs.planning.verify import _ring_polygon_clearance
    geod = Geod(ellps="WGS84")
    # a 1 km square about (0, 0): its enclosing circle has a 707 m radius
    corners = [geod.fwd(0.0, 0.0, az, 500.0 * math.sqrt(2))[:2] for az in (45.0, 135.0, 225.0, 315.0)]
    zone = SimpleNamespace(lat=0.0, lon=0.0, radius_m=500.0 * math.sqrt(2), margin_m=10.0,
                           polygon_latlon=[(la, lo) for lo, la in corners])
    lon, lat, _ = geod.fwd(0.0, 0.0, 90.0, 1000.0)  # a loiter centred 1 km east
    # clear by 200 m; the check's figure is a lower bound (points beyond the margin count only
    # by their distance to the enclosing circle), never more than the truth
    assert 0 < _ring_polygon_clearance(geod, zone, lon, lat, 300.0) <= 200.0
    assert _ring_polygon_clearance(geod, zone, lon, lat, 600.0) < 0  # its ring crosses the square
