"""Fences on the real ArduPlane (SITL): polygon and circle exclusion zones stored and read back
item for item, and the fence capacity the `ardupilot-plane` profile states (84 items, 672 bytes).

Needs ARDUPLANE (the SITL binary); skips without it. No flight: uploads only, after start-up.
"""
from __future__ import annotations

import math
import random

import pytest

from gcs.errors import TransferError
from gcs.mavlink.items import FENCE
from gcs.mavlink.link import Vehicle
from gcs.mavlink.mission import plan_fence
from gcs.mavlink.profiles import ARDUPLANE_FENCE_ITEMS, get_profile
from sitl.harness import wait_ready
from sitl.process import Sitl, binary_from_env, check_binary, free_instance
from test_fence import _to_latlon, square, wavy_zone, with_zones
from test_fence import base  # noqa: F401  (the fixture)

ARDUPLANE = binary_from_env()
pytestmark = pytest.mark.skipif(ARDUPLANE is None, reason="ARDUPLANE not set")


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    check_binary(ARDUPLANE)
    with Sitl(ARDUPLANE, tmp_path_factory.mktemp("sitl-fence"), instance=free_instance(),
              home=(22.7376833, 89.057125, 10.0, 0.0), speedup=20) as s:
        wait_ready(s)
        yield s


def _upload(url: str, items) -> list:
    with Vehicle.connect(url, timeout_s=20.0) as v:
        v.upload(items, FENCE)
        return v.download(FENCE)


def test_arduplane_stores_polygon_and_circle_fences_as_built(sitl, base):  # noqa: F811
    plan = with_zones(base, circles=[("C", 22.0, 88.0, 5000.0)],
                      polys=[("P", square(22.5, 88.5, 0.05)), ("Q", square(22.7, 88.2, 0.02)[:3])])
    fence = plan_fence(plan, get_profile("ardupilot-plane").limits())
    assert fence.left_out == []
    back = _upload(sitl.gcs_url, fence.items)
    assert [(b.command, b.param1, b.x, b.y) for b in back] == \
           [(f.command, f.param1, f.x, f.y) for f in fence.items]


def test_arduplane_stores_the_polygon_a_500_vertex_zone_goes_up_as(sitl, base):  # noqa: F811
    # with a circle, so the polygon fills the room that is left (83 items, 672 bytes at most)
    zone = _to_latlon((base.pursuer.lat, base.pursuer.lon), wavy_zone(600.0, 0.0))
    fence = plan_fence(with_zones(base, circles=[("C", 22.0, 88.0, 5000.0)], polys=[("Wavy", zone)]),
                       get_profile("ardupilot-plane").limits())
    assert fence.simplified == ["Wavy"] and fence.left_out == []
    back = _upload(sitl.gcs_url, fence.items)
    assert [(b.command, b.param1, b.x, b.y) for b in back] == \
           [(f.command, f.param1, f.x, f.y) for f in fence.items]
    # a rough 500-vertex ring alone: its polygon takes 82 vertices, 663 of the 672 bytes
    rng = random.Random(1)
    rough = [[22.0 + (0.02 + 0.0003 * rng.random()) * math.sin(t), 88.0 + (0.02 + 0.0003 * rng.random()) * math.cos(t)]
             for t in (2 * math.pi * k / 500 for k in range(500))]
    fence = plan_fence(with_zones(base, polys=[("Rough", rough)]), get_profile("ardupilot-plane").limits())
    assert fence.simplified == ["Rough"] and len(fence.items) == 82
    assert len(_upload(sitl.gcs_url, fence.items)) == 82


def test_arduplane_fence_capacity_is_what_the_profile_says(sitl, base):  # noqa: F811
    # 52 circles: 52 items (within 84) but 4 + 52 x 13 + 1 = 681 bytes, past 672: refused on completion.
    circles = [(f"c{k}", 22.0 - 0.01 * k, 88.0, 100.0) for k in range(52)]
    too_big = plan_fence(with_zones(base, circles=circles)).items
    with pytest.raises(TransferError) as err:
        _upload(sitl.gcs_url, too_big)
    assert err.value.mission_result == "MAV_MISSION_ERROR"
    # 51 circles fit (668 bytes), as plan_fence for the profile chooses them.
    chosen = plan_fence(with_zones(base, circles=circles), get_profile("ardupilot-plane").limits())
    assert len(chosen.items) == 51 and chosen.left_out
    assert len(_upload(sitl.gcs_url, chosen.items)) == 51
    # One item past the item capacity: refused at MISSION_COUNT with NO_SPACE ("Only 84 items are
    # supported"), which gcs's transfer cannot tell from "still initialising": hence plan_fence
    # keeps a fence within the profile's fence_items.
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    conn = mavutil.mavlink_connection(sitl.gcs_url, source_system=250, source_component=190)
    try:
        conn.wait_heartbeat(timeout=20)
        conn.mav.mission_count_send(1, 1, ARDUPLANE_FENCE_ITEMS + 1, mavlink.MAV_MISSION_TYPE_FENCE)
        ack = conn.recv_match(type="MISSION_ACK", blocking=True, timeout=10,
                              condition=f"MISSION_ACK.mission_type == {mavlink.MAV_MISSION_TYPE_FENCE}")
    finally:
        conn.close()
    assert ack is not None and ack.type == mavlink.MAV_MISSION_NO_SPACE
