"""The fence a plan uploads: polygon zones as MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION items, circles
as exclusion circles, the zones nearest the path when all exceed the vehicle's fence storage; the
mock stores and returns them byte-exact and refuses what ArduPlane refuses; QGC export of both."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.frame import Frame
from gcs.mavlink.items import FENCE
from gcs.mavlink.link import Vehicle
from gcs.mavlink.mission import build_fence, fence_bytes, plan_fence
from gcs.mavlink.profiles import ARDUPLANE_FENCE_BYTES, ARDUPLANE_FENCE_ITEMS, get_profile
from gcs.outputs.export import export_plan
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario
from gcs.errors import TransferError
from sitl_mock import MockVehicle

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PLANE = get_profile("ardupilot-plane").limits()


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


def test_a_polygon_over_the_item_capacity_is_left_out_and_said(base):
    big = [[22.0 + 0.1 * math.sin(t), 88.0 + 0.1 * math.cos(t)]
           for t in (2 * math.pi * k / 90 for k in range(90))]
    fence = plan_fence(with_zones(base, circles=[("C", 22.0, 87.0, 500.0)], polys=[("Big", big)]), PLANE)
    assert fence.left_out == ["Big"] and len(fence.items) == 1
    assert any(f"past the {ARDUPLANE_FENCE_ITEMS} fence items" in line for line in fence.report)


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
