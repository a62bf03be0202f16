"""The fence a plan uploads: polygon zones as MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION items, circles
as exclusion circles, the zones nearest the path when all exceed the vehicle's fence storage, a polygon
too big for it as a simplified polygon that contains it; the mock stores and returns them byte-exact,
refuses what ArduPlane refuses and reports breaches of the simplified polygon; QGC export of both."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.frame import Frame
from gcs.mavlink.items import FENCE, MissionItem
from gcs.mavlink.link import Vehicle
from gcs.mavlink.mission import FENCE_END_BYTES, FENCE_HEADER_BYTES, build_fence, fence_bytes, plan_fence
from gcs.mavlink.profiles import ARDUPLANE_FENCE_BYTES, ARDUPLANE_FENCE_ITEMS, get_profile
from gcs.outputs.export import export_plan
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario
from gcs.errors import TransferError
from sitl_mock import MockVehicle

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PLANE = get_profile("ardupilot-plane").limits()
FENCE_HEADER_AND_END = FENCE_HEADER_BYTES + FENCE_END_BYTES


@pytest.fixture(scope="module")
def base() -> Plan:
    return plan_scenario(load_scenario(EXAMPLES / "bangladesh.json"))


def square(lat: float, lon: float, half_deg: float) -> list[list[float]]:
    return [[lat - half_deg, lon - half_deg], [lat - half_deg, lon + half_deg],
            [lat + half_deg, lon + half_deg], [lat + half_deg, lon - half_deg]]


def with_zones(plan: Plan, circles: list[tuple[str, float, float, float]] = (),
               polys: list[tuple[str, list[list[float]]]] = ()) -> Plan:
    """The plan document with these airspaces (circles: name, lat, lon, radius_m; polygons: name,
    [lat, lon] vertices), in the fields the planner writes for them."""
    fr = Frame.from_doc(plan.frame)
    docs = []
    for name, lat, lon, r in circles:
        x, y = fr.forward(lat, lon)
        docs.append({"name": name, "x": float(x), "y": float(y), "radius": r, "clearance_radius": r + 10,
                     "tour_radius": r + 10, "lat": lat, "lon": lon, "radius_m": r, "margin_m": 10.0})
    for name, ring in polys:
        xs, ys = fr.forward([p[0] for p in ring], [p[1] for p in ring])
        lat = sum(p[0] for p in ring) / len(ring)
        lon = sum(p[1] for p in ring) / len(ring)
        x, y = fr.forward(lat, lon)
        r = max(math.hypot(a - float(x), b - float(y)) for a, b in zip(xs, ys))
        docs.append({"name": name, "x": float(x), "y": float(y), "radius": r, "clearance_radius": r + 10,
                     "tour_radius": r + 10, "lat": lat, "lon": lon, "radius_m": r, "margin_m": 10.0,
                     "polygon": [[float(a), float(b)] for a, b in zip(xs, ys)], "polygon_latlon": ring})
    return Plan.model_validate({**plan.model_dump(mode="json"), "airspaces": docs})


def test_polygon_zone_is_vertex_items_with_the_count_in_param1_and_circles_as_before(base):
    ring = square(22.5, 88.5, 0.05)
    plan = with_zones(base, circles=[("C", 22.0, 88.0, 5000.0)], polys=[("P", ring)])
    fence = plan_fence(plan, PLANE)
    assert fence.report == [] and fence.left_out == []
    circle, *vertices = fence.items
    assert circle.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION and circle.param1 == 5000.0
    assert [v.command for v in vertices] == [mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION] * 4
    assert all(v.param1 == 4.0 and v.frame == mavlink.MAV_FRAME_GLOBAL and v.mission_type == FENCE
               for v in vertices)
    assert [(v.x, v.y) for v in vertices] == [(round(a * 1e7), round(b * 1e7)) for a, b in ring]
    assert [it.seq for it in fence.items] == list(range(5))


def test_beyond_the_vehicles_fence_storage_the_zones_nearest_the_path_go_up(base):
    # 60 circles of 1 km, each further from the start than the last: 60 x 13 + 5 bytes > 672.
    lat0, lon0 = base.pursuer.lat, base.pursuer.lon
    circles = [(f"c{k:02d}", lat0 - 0.05 - 0.02 * k, lon0 - 0.2, 1000.0) for k in range(60)]
    fence = plan_fence(with_zones(base, circles=circles), PLANE)
    kept = (ARDUPLANE_FENCE_BYTES - 5) // fence_bytes(0)
    assert len(fence.items) == kept == 51
    assert fence.left_out == [f"c{k:02d}" for k in range(kept, 60)]  # the farthest
    assert fence.report[0].startswith(f"fence: {kept} of 60 zones, the nearest the path first")
    assert all("left out" in line and "bytes" in line for line in fence.report[1:])
    # a generic vehicle stores them all
    assert len(plan_fence(with_zones(base, circles=circles)).items) == 60


def test_a_polygon_over_the_item_capacity_goes_up_as_a_polygon_containing_it(base):
    big = [[22.0 + 0.1 * math.sin(t), 88.0 + 0.1 * math.cos(t)]
           for t in (2 * math.pi * k / 90 for k in range(90))]
    fence = plan_fence(with_zones(base, circles=[("C", 22.0, 87.0, 500.0)], polys=[("Big", big)]), PLANE)
    assert fence.left_out == [] and fence.simplified == ["Big"]
    vertices = [it for it in fence.items if it.command == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION]
    assert 3 <= len(vertices) <= ARDUPLANE_FENCE_ITEMS - 1 and all(v.param1 == len(vertices) for v in vertices)
    assert _contains(vertices, big)
    assert any(line.startswith("fence: Big (") and "past the 84 fence items" in line and "m² added" in line
               for line in fence.report)


def test_a_polygon_with_no_room_left_is_left_out_and_said(base):
    # 51 circles fill the 672 bytes but for 2: not even a triangle (26 bytes) fits after them
    lat0, lon0 = base.pursuer.lat, base.pursuer.lon
    circles = [(f"c{k:02d}", lat0 - 0.05 - 0.02 * k, lon0 - 0.2, 1000.0) for k in range(51)]
    fence = plan_fence(with_zones(base, circles=circles, polys=[("Far", square(lat0 + 2.0, lon0, 0.01))]), PLANE)
    assert fence.left_out == ["Far"] and fence.simplified == [] and len(fence.items) == 51
    assert any(line.startswith("fence: Far (") and "left out: 34 bytes past the 672" in line for line in fence.report)


def wavy_zone(north0: float, east0: float) -> list[tuple[float, float]]:
    """A 500-vertex zone, metres (east, north) about (east0, north0): an 800 m square whose
    edges are saw-toothed (6 m teeth every 6.7 m), with a 4 m wide slot from the middle of its
    south edge 550 m into it."""
    def teeth(a, b, n, out):
        return [(a[0] + (b[0] - a[0]) * k / n + out[0] * 6.0 * (k % 2), a[1] + (b[1] - a[1]) * k / n
                 + out[1] * 6.0 * (k % 2)) for k in range(n)]
    ring = (teeth((-400, 0), (-2, 0), 68, (0, -1)) + [(-2, 0), (-2, 550), (2, 550)]
            + teeth((2, 0), (400, 0), 68, (0, -1)) + teeth((400, 0), (400, 800), 120, (1, 0))
            + teeth((400, 800), (-400, 800), 120, (0, 1)) + teeth((-400, 800), (-400, 0), 121, (-1, 0)))
    return [(east0 + e, north0 + n) for e, n in ring]


def _to_latlon(home: tuple[float, float], en: list[tuple[float, float]]) -> list[list[float]]:
    fr = Frame.local(home[0], home[1], 0.0, 1.0)
    lat, lon = fr.inverse([p[0] for p in en], [p[1] for p in en])
    return [[float(a), float(b)] for a, b in zip(lat, lon)]


def _contains(vertices, ring: list[list[float]]) -> bool:
    """The fence polygon (items) contains the zone (lat, lon ring), on an equidistant plane."""
    fr = Frame.local(ring[0][0], ring[0][1], 0.0, 1.0)
    fx, fy = fr.forward([v.x * 1e-7 for v in vertices], [v.y * 1e-7 for v in vertices])
    zx, zy = fr.forward([p[0] for p in ring], [p[1] for p in ring])
    return shapely.Polygon(np.column_stack([fx, fy])).contains(shapely.Polygon(np.column_stack([zx, zy])))


def test_a_500_vertex_zone_goes_up_as_a_polygon_that_contains_it_and_fits(base):
    home = (base.pursuer.lat, base.pursuer.lon)
    zone = _to_latlon(home, wavy_zone(600.0, 0.0))
    assert len(zone) == 500
    fence = plan_fence(with_zones(base, circles=[("C", 22.0, 88.0, 5000.0)], polys=[("Wavy", zone)]), PLANE)
    assert fence.simplified == ["Wavy"] and fence.left_out == []
    circle, *vertices = sorted(fence.items, key=lambda it: it.command != mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
    assert circle.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION and circle.param1 == 5000.0
    n = len(vertices)
    assert 3 <= n and n + 1 <= ARDUPLANE_FENCE_ITEMS
    assert FENCE_HEADER_AND_END + fence_bytes(0) + fence_bytes(n) <= ARDUPLANE_FENCE_BYTES
    assert all(v.param1 == n and v.frame == mavlink.MAV_FRAME_GLOBAL for v in vertices)
    assert _contains(vertices, zone)
    # the report's figures, measured here independently: the area added and the farthest point out
    line = next(x for x in fence.report if x.startswith("fence: Wavy ("))
    assert "more than the 255 a fence polygon holds" in line and f"goes up as {n} vertices" in line
    fr = Frame.local(zone[0][0], zone[0][1], 0.0, 1.0)
    fx, fy = fr.forward([v.x * 1e-7 for v in vertices], [v.y * 1e-7 for v in vertices])
    zx, zy = fr.forward([p[0] for p in zone], [p[1] for p in zone])
    got, exact = shapely.Polygon(np.column_stack([fx, fy])), shapely.Polygon(np.column_stack([zx, zy]))
    added = float(line.split(": ")[-1].split(" m² added")[0].replace(",", "").split()[-1])
    assert added == pytest.approx(got.area - exact.area, rel=0.01)
    offset = float(line.split("at most ")[1].split(" m outside")[0])
    farthest = float(shapely.distance(shapely.points(np.asarray(shapely.segmentize(got.exterior, 0.05).coords)),
                                      exact).max())
    assert farthest <= offset <= farthest + 2.0
    # and the slot, 2 m either side of its axis, is inside the fence polygon though outside the zone
    axis = shapely.LineString([tuple(fr.forward(*_to_latlon(home, [(0.0, y)])[0])) for y in (600.0, 1100.0)])
    assert got.contains(axis) and not exact.intersects(axis)


def test_mock_stores_polygon_fences_and_returns_them_byte_exact(base):
    plan = with_zones(base, circles=[("C", 22.0, 88.0, 5000.0)],
                      polys=[("P", square(22.5, 88.5, 0.05)), ("Q", square(22.7, 88.2, 0.02)[:3])])
    fence = build_fence(plan)
    with MockVehicle(listen="udpin:127.0.0.1:0") as mock, \
            Vehicle.connect(f"udpout:127.0.0.1:{mock.port}", timeout_s=5) as v:
        assert v.upload(fence, FENCE).items_acked == len(fence) == 8
        back = v.download(FENCE)
    assert [(b.command, b.frame, b.param1, b.x, b.y) for b in back] == \
           [(f.command, f.frame, f.param1, f.x, f.y) for f in fence]


def test_mock_refuses_a_broken_polygon_and_a_fence_past_its_storage(base):
    fence = build_fence(with_zones(base, polys=[("P", square(22.5, 88.5, 0.05))]))
    broken = fence[:3]  # param1 says 4 vertices, 3 are sent
    circles = build_fence(with_zones(base, circles=[(f"c{k}", 22.0 - 0.01 * k, 88.0, 100.0) for k in range(60)]),
                          profile="generic")
    with MockVehicle(listen="udpin:127.0.0.1:0") as mock, \
            Vehicle.connect(f"udpout:127.0.0.1:{mock.port}", timeout_s=5) as v:
        for items in (broken, circles):
            with pytest.raises(TransferError) as err:
                v.upload(items, FENCE)
            assert err.value.mission_result == "MAV_MISSION_ERROR"
        assert v.download(FENCE) == []  # nothing stored


def test_qgc_export_writes_polygon_geofences(base):
    ring = square(22.5, 88.5, 0.05)
    doc = json.loads(export_plan(with_zones(base, circles=[("C", 22.0, 88.0, 5000.0)], polys=[("P", ring)]),
                                 "qgc"))
    fence = doc["geoFence"]
    assert fence["circles"] == [{"circle": {"center": [22.0, 88.0], "radius": 5000.0}, "inclusion": False,
                                 "version": 1}]
    assert fence["polygons"] == [{"inclusion": False, "polygon": ring, "version": 1}]


def test_the_mock_reports_a_breach_in_the_slot_the_simplified_polygon_closes(base):
    # The vehicle flies up the zone's 4 m slot: never in the zone, but inside the polygon that goes up
    # in its place, and the mock (as ArduPlane would) reports the breach of that polygon.
    home = (base.pursuer.lat, base.pursuer.lon)
    zone = _to_latlon(home, wavy_zone(600.0, 0.0))
    fence = plan_fence(with_zones(base, polys=[("Wavy", zone)]), PLANE)
    assert fence.simplified == ["Wavy"]
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    (wlat, wlon), (llat, llon) = _to_latlon(home, [(0.0, 1000.0), (0.0, 1100.0)])
    mission = [MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, 0, 0, 0, 0,
                           round(home[0] * 1e7), round(home[1] * 1e7), 10.0),
               MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, rel, 0, 5, 0, 0, round(wlat * 1e7), round(wlon * 1e7), 100.0),
               MissionItem(2, mavlink.MAV_CMD_NAV_LOITER_UNLIM, rel, 0, 0, 100, 0, round(llat * 1e7), round(llon * 1e7),
                           100.0)]
    with MockVehicle("udpin:127.0.0.1:0", home=(*home, 10.0), heading_deg=0.0, start_alt_m=100.0, speedup=50.0,
                     airspeed_mps=22.0, turn_radius_m=60.0, position_rate_hz=10.0) as mock, \
            Vehicle.connect(f"udpout:127.0.0.1:{mock.port}", timeout_s=5) as v:
        v.upload(mission)
        v.upload(fence.items, FENCE)
        v.start()
        track = v.track(until_seq=1, timeout_s=30.0)
        reached, breaches = list(v.reached), mock.autopilot.breach_count
    assert 1 in reached
    fr = Frame.local(zone[0][0], zone[0][1], 0.0, 1.0)
    vertices = fence.items
    fx, fy = fr.forward([it.x * 1e-7 for it in vertices], [it.y * 1e-7 for it in vertices])
    zx, zy = fr.forward([p[0] for p in zone], [p[1] for p in zone])
    tx, ty = fr.forward([p["lat"] for p in track], [p["lon"] for p in track])
    pts = shapely.points(np.column_stack([tx, ty]))
    exact, fenced = shapely.Polygon(np.column_stack([zx, zy])), shapely.Polygon(np.column_stack([fx, fy]))
    assert not shapely.intersects(pts, exact).any()  # never in the zone
    assert shapely.contains(fenced, pts).sum() >= 10  # but a while in the fence polygon (10 Hz positions)
    assert breaches == 1
