"""Aborting a live interception: the vehicle is left loitering clear of every airspace, or in RTL."""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import shapely

from gcs.frame import Frame
from gcs.live.abort import Geometry, clear_loiter, rtl_blocked
from gcs.live.link import MavlinkLink
from gcs.live.loop import InterceptLoop, LoopOptions
from gcs.live.path import ground_distance
from live_cases import HOME, ICAO, offset
from sitl_mock import MockVehicle
from sitl_mock.autopilot import MODES
from sitl_mock.traffic import TargetScript


def _airspace(north, east, r, name="a"):
    lat, lon = offset(north, east)
    return {"lat": lat, "lon": lon, "radius_m": r, "name": name}


def test_the_loiter_is_straight_ahead_when_nothing_is_near():
    g = Geometry(*offset(0.0, 0.0), 0.0, [_airspace(-5000.0, 0.0, 300.0)], 100.0, 10.0)
    where = clear_loiter(g, 100.0)
    assert ground_distance(where.lat, where.lon, *offset(200.0, 0.0)) < 0.5  # two radii north


def test_the_loiter_keeps_its_circle_and_its_way_clear_of_an_airspace_beside_the_vehicle():
    # Flying north along the edge of an airspace 20 m to the east (radius 300 + margin 10):
    # a circle straight ahead would cut into it, so the centre moves away from it.
    a = _airspace(0.0, 330.0, 300.0)
    g = Geometry(*offset(0.0, 0.0), 0.0, [a], 100.0, 10.0)
    where = clear_loiter(g, 100.0)
    x, y = g.frame.forward(where.lat, where.lon)
    c = np.array([float(x), float(y)])
    assert c[0] < -1.0  # west of the track: away from the airspace
    assert ground_distance(where.lat, where.lon, a["lat"], a["lon"]) >= 300.0 + 10.0 + 100.0
    # the figure reported: the least distance beyond radius + margin, along the way and of the loiter's disc
    way = g.way_to(c)
    ax, ay = (float(v) for v in g.frame.forward(a["lat"], a["lon"]))
    pts = np.array([p.at(s)[:2] for p in way for s in np.linspace(0.0, p.length, 2000)])
    least = min(float(np.hypot(pts[:, 0] - ax, pts[:, 1] - ay).min()) - 310.0,
                math.hypot(c[0] - ax, c[1] - ay) - 410.0)
    assert least >= 0.0 and where.clearance_m == pytest.approx(least, abs=0.05)


def _polygon(corners_ne, name="p"):
    return {"name": name, "polygon": [dict(zip(("lat", "lon"), offset(n, e))) for n, e in corners_ne]}


def _beyond_margin(g: Geometry, zone: dict, where, radius_m: float) -> tuple[float, float]:
    """Measured here on an equidistant plane about the vehicle: the least distance of the way
    (sampled every metre) and of the loiter's circle from the polygon."""
    fr = Frame.local(g.frame.lat0, g.frame.lon0, 0.0, 1.0)
    zx, zy = fr.forward([v["lat"] for v in zone["polygon"]], [v["lon"] for v in zone["polygon"]])
    poly = shapely.Polygon(np.column_stack([zx, zy]))
    x, y = g.frame.forward(where.lat, where.lon)
    way = g.way_to(np.array([float(x), float(y)]))
    lat, lon = g.frame.inverse(*np.array([p.at(s)[:2] for p in way
                                          for s in np.linspace(0.0, p.length, int(p.length) + 2)]).T)
    wx, wy = fr.forward(lat, lon)
    cx, cy = fr.forward(where.lat, where.lon)
    return (float(shapely.distance(shapely.points(np.column_stack([wx, wy])), poly).min()),
            float(shapely.distance(shapely.Point(float(cx), float(cy)), poly)) - radius_m)


def test_the_loiter_keeps_its_circle_and_its_way_clear_of_a_polygon_beside_the_vehicle():
    # Flying north 20 m west of a concave (L-shaped) zone: the circle straight ahead would cut into
    # it, so the loiter moves away; with the zone only as far as its enclosing circle the answer differs.
    zone = _polygon([(-200.0, 20.0), (-200.0, 600.0), (100.0, 600.0), (100.0, 220.0), (900.0, 220.0), (900.0, 20.0)])
    g = Geometry(*offset(0.0, 0.0), 0.0, [zone], 100.0, 10.0)
    where = clear_loiter(g, 100.0)
    assert where is not None
    x, _ = g.frame.forward(where.lat, where.lon)
    assert float(x) < -1.0  # west: away from the zone
    way_m, circle_m = _beyond_margin(g, zone, where, 100.0)
    assert way_m >= 10.0 - 0.01 and circle_m >= 10.0 - 0.01
    assert min(way_m, circle_m) - 10.0 == pytest.approx(where.clearance_m, abs=0.05)
    # the loiter straight ahead (two radii north) is refused: its circle comes within 20 m of the zone
    assert g.check(np.array([0.0, 200.0]), 100.0) is None
    # In the crook of an L whose enclosing circle holds the vehicle itself: the polygon is measured
    # exactly, so the loiter straight ahead is clear.
    ell = _polygon([(-1000.0, -600.0), (-1000.0, 600.0), (-800.0, 600.0), (-800.0, -400.0), (400.0, -400.0),
                    (400.0, -600.0)])
    where = clear_loiter(Geometry(*offset(0.0, 0.0), 0.0, [ell], 100.0, 10.0), 100.0)
    assert ground_distance(where.lat, where.lon, *offset(200.0, 0.0)) < 0.5
    assert where.clearance_m == pytest.approx(400.0 - 100.0 - 10.0, abs=0.05)  # to the long arm


def test_rtl_is_refused_when_the_way_home_crosses_a_polygon():
    here = offset(2000.0, 0.0)
    g = Geometry(*here, 0.0, [_polygon([(900.0, -300.0), (900.0, 300.0), (1100.0, 300.0), (1100.0, -300.0)])],
                 100.0, 10.0)
    assert "enters an airspace" in rtl_blocked(g, HOME[0], HOME[1], 100.0)
    g = Geometry(*here, 0.0, [_polygon([(900.0, 1300.0), (900.0, 1500.0), (1100.0, 1500.0), (1100.0, 1300.0)])],
                 100.0, 10.0)
    assert rtl_blocked(g, HOME[0], HOME[1], 100.0) is None


def test_rtl_is_refused_when_the_way_home_crosses_an_airspace():
    here = offset(2000.0, 0.0)
    g = Geometry(*here, 0.0, [_airspace(1000.0, 0.0, 200.0)], 100.0, 10.0)
    assert "enters an airspace" in rtl_blocked(g, HOME[0], HOME[1], 100.0)
    g = Geometry(*here, 0.0, [_airspace(1000.0, 1500.0, 200.0)], 100.0, 10.0)
    assert rtl_blocked(g, HOME[0], HOME[1], 100.0) is None


def _fly_then_abort(action, airspaces, abort_at_s, after_s=120.0, speedup=8.0):
    """The loop chases a target far to the north-east, is aborted at `abort_at_s` (vehicle time);
    then the vehicle is watched for `after_s`. Its track after the abort, the loop and the mock."""
    lat, lon = offset(3500.0, 2500.0)
    script = TargetScript(lat, lon, 270.0, 12.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=100.0)
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, heading_deg=0.0, start_alt_m=100.0, speedup=speedup,
                     airspeed_mps=22.0, turn_radius_m=50.0, target=script, seed=3) as v:
        link = MavlinkLink(f"udpout:127.0.0.1:{v.port}", adsb_icao=ICAO)
        try:
            loop = InterceptLoop(link, None, airspaces, LoopOptions(min_turn_radius_m=100.0, abort=action),
                                 abort=lambda: link.now() is not None and link.now() > abort_at_s)
            outcome = loop.run()
            track, end = [], link.now() + after_s
            while link.now() < end:
                link.poll(0.05)
                s = link.state()
                if not track or track[-1][0] != s.t:
                    track.append((s.t, s.lat, s.lon))
            mode, seq, breaches = v.autopilot.mode, v.autopilot.current_seq, v.autopilot.breach_count
        finally:
            link.close()
    return outcome, loop, track, mode, seq, breaches


def _clear_of(track, airspaces):
    return min(ground_distance(lat, lon, a["lat"], a["lon"]) - a["radius_m"]
               for _, lat, lon in track for a in airspaces)


def test_abort_on_the_mock_loiters_clear_of_the_airspace_it_is_passing():
    """Aborted while passing an airspace: the vehicle flies the new single-loiter mission and
    circles there, never entering the airspace."""
    airspaces = [_airspace(1500.0, 400.0, 300.0)]
    outcome, loop, track, mode, seq, breaches = _fly_then_abort("loiter", airspaces, abort_at_s=55.0)
    assert outcome == "aborted" and "NAV_LOITER_UNLIM" in loop.status.reason
    assert mode == MODES["AUTO"] and seq == 1  # the abort mission's loiter is the current item
    assert breaches == 0 and _clear_of(track, airspaces) > 0.0
    # after the first 60 s the vehicle circles a fixed centre at about the loiter radius
    late = [(lat, lon) for t, lat, lon in track if t > track[0][0] + 60.0]
    lat_c, lon_c = np.mean([p[0] for p in late]), np.mean([p[1] for p in late])
    radii = [ground_distance(lat, lon, lat_c, lon_c) for lat, lon in late]
    assert 80.0 < np.median(radii) < 125.0 and max(radii) - min(radii) < 40.0


def test_abort_on_the_mock_loiters_clear_of_the_polygon_zone_it_is_passing():
    """The same with a concave polygon zone (planned around, fenced and kept clear on the abort)."""
    zone = _polygon([(1200.0, 100.0), (1200.0, 700.0), (1800.0, 700.0), (1800.0, 500.0), (1400.0, 500.0),
                     (1400.0, 100.0)], "ell")
    outcome, loop, track, mode, seq, breaches = _fly_then_abort("loiter", [zone], abort_at_s=55.0)
    assert outcome == "aborted" and "NAV_LOITER_UNLIM" in loop.status.reason
    assert mode == MODES["AUTO"] and seq == 1 and breaches == 0
    fr = Frame.local(HOME[0], HOME[1], 0.0, 1.0)
    zx, zy = fr.forward([v["lat"] for v in zone["polygon"]], [v["lon"] for v in zone["polygon"]])
    tx, ty = fr.forward([p[1] for p in track], [p[2] for p in track])
    gap = shapely.distance(shapely.points(np.column_stack([tx, ty])), shapely.Polygon(np.column_stack([zx, zy])))
    # the loiter was chosen against the polygon (circles only, it was the one straight ahead, reported
    # "inf m beyond", and the vehicle passed within 9.7 m of the zone), and flown outside its 10 m margin
    beyond = float(loop.status.reason.split(" m beyond every airspace")[0].split(", ")[-1])
    assert 0.0 <= beyond < 1000.0 and float(gap.min()) > 10.0


def test_abort_to_rtl_on_the_mock_when_the_way_home_is_clear_and_loiter_when_it_is_not():
    airspaces = [_airspace(1500.0, 400.0, 300.0)]
    outcome, loop, track, mode, _, breaches = _fly_then_abort("rtl", airspaces, abort_at_s=30.0, after_s=80.0)
    assert outcome == "aborted" and loop.status.reason.endswith("RTL (the way home and the loiter there are clear)")
    assert mode == MODES["RTL"] and breaches == 0
    assert ground_distance(track[-1][1], track[-1][2], HOME[0], HOME[1]) < 200.0  # home, circling it

    # An airspace between the vehicle and home: RTL would cross it, so it loiters clear instead. (Wide
    # enough to lie across the way home from wherever the chase has led by then: the routes either
    # side of the first airspace are near-equal, and which one is flown depends on the re-plans.)
    airspaces = [_airspace(1500.0, 400.0, 300.0), _airspace(600.0, 150.0, 250.0, "behind")]
    outcome, loop, track, mode, seq, breaches = _fly_then_abort("rtl", airspaces, abort_at_s=60.0, after_s=40.0)
    assert outcome == "aborted" and "RTL refused: the way home" in loop.status.reason
    assert mode == MODES["AUTO"] and seq == 1 and breaches == 0 and _clear_of(track, airspaces) > 0.0


def test_ctrl_c_in_gcs_intercept_leaves_the_vehicle_loitering_clear(tmp_path):
    """SIGINT to a running `gcs intercept`: it uploads the clear loiter, exits 130 and says where."""
    lat, lon = offset(3500.0, 2500.0)
    script = TargetScript(lat, lon, 270.0, 12.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=100.0)
    airspaces = tmp_path / "airspaces.json"
    airspaces.write_text(json.dumps([_airspace(1500.0, 400.0, 300.0)]))
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=4.0, target=script, seed=3) as v:
        p = subprocess.Popen([sys.executable, "-m", "gcs.cli", "intercept", "--connect", f"udpout:127.0.0.1:{v.port}",
                              "--adsb", f"{ICAO:X}", "--airspaces", str(airspaces), "--timeout", "600"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 120
            while v.autopilot.t < 40.0 and time.monotonic() < deadline and p.poll() is None:
                time.sleep(0.1)
            assert p.poll() is None and v.autopilot.mode == MODES["AUTO"]
            p.send_signal(signal.SIGINT)
            out, err = p.communicate(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
        mode, seq, items = v.autopilot.mode, v.autopilot.current_seq, v.mission()
    assert p.returncode == 130, (out, err)
    assert out.startswith("aborted: abort requested: NAV_LOITER_UNLIM") and "aborting" in err
    assert mode == MODES["AUTO"] and seq == 1 and len(items) == 2
