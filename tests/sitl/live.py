"""The live interception loop on ArduPlane SITL, against a scripted manoeuvring target.

SITL's own ADS-B traffic is random, so the target is the mock's scripted one
(sitl_mock.traffic), fed to the loop as a live track: its ADSB_VEHICLE reports (1 Hz,
10 m noise, 1 s latency) become observations as the vehicle's clock reaches them, as
`gcs intercept --track` plays a file. The flight:
  1. take off and settle on a straight leg (tests/sitl/harness.py);
  2. place the target and airspaces relative to the aircraft then (the mock acceptance
     cases, tests/live_cases.py, turned onto the aircraft's course) and run the loop on
     SERIAL1 (gcs.live: the first mission replaces the takeoff one in flight, later ones
     follow by MISSION_SET_CURRENT) until it reaches the intercept item;
  3. the miss is the closest approach of the recorded track (GLOBAL_POSITION_INT on the
     loop's own link) to the true, noise-free target at the same vehicle time.
"""
from __future__ import annotations

import math
import random
import threading
from dataclasses import dataclass, field

import shapely

from gcs.frame import GEOD, Frame
from gcs.live.link import MavlinkLink
from gcs.live.loop import InterceptLoop, LoopOptions
from gcs.live.observations import Observation, from_adsb
from sitl_mock.geo import LocalPlane
from sitl_mock.traffic import TargetScript, Traffic

from .harness import FlightSetup, take_off, wait_ready
from .process import Sitl

TURN_RADIUS_M = 150.0  # as the planned SITL cases: ~18 deg of bank at 22 m/s
# The loop's default threshold, R_min / 4 = 37.5 m here, is a drift it accepts without a re-plan:
# nearly the whole 40 m the issue allows, before SITL's own tracking error. 20 m leaves room for it.
THRESHOLD_M = 20.0
STEP_S = 0.05  # the target's simulation step


@dataclass(frozen=True)
class LiveCase:
    """Relative to the aircraft when the loop starts: ahead / right in metres, course relative to its own."""

    target: tuple[float, float, float, float] = (3000.0, 2500.0, -90.0, 12.0)  # ahead, right, course, speed
    turns: tuple = ()  # (s after the loop starts, course change deg, + right)
    speeds: tuple = ()  # (s after the loop starts, new speed)
    airspaces: tuple = ((1500.0, 400.0, 300.0),)  # ahead, right, radius
    polygons: tuple = ()  # polygon zones: rings of (ahead, right)


HALFWAY_S = 70.0
LIVE_CASES = {
    "straight": LiveCase(),
    "turn": LiveCase(turns=((HALFWAY_S, -60.0),)),
    "speed": LiveCase(speeds=((HALFWAY_S, 15.6),)),
    "both": LiveCase(turns=((HALFWAY_S, -60.0),), speeds=((HALFWAY_S, 15.6),)),
}


class ScriptedFeed:
    """The scripted target as a live source: its ADS-B reports as observations, on the loop clock."""

    def __init__(self, script: TargetScript, t0: float, seed: int):
        self.plane = LocalPlane(script.lat, script.lon)
        self.traffic = Traffic(script, self.plane, random.Random(seed))
        self.t0, self.icao = t0, script.icao

    def due(self, now: float) -> list[Observation]:
        out = []
        while self.t0 + self.traffic.t + STEP_S <= now:
            for msg in self.traffic.step(STEP_S, None):
                obs = from_adsb(msg, self.icao, self.t0 + self.traffic.t)
                if obs is not None:
                    out.append(obs)
        return out

    def true_en(self, t: float) -> tuple[float, float]:
        e, n, _, _ = self.traffic.state_at(t - self.t0)
        return e, n


@dataclass
class LiveFlight:
    outcome: str
    closest_m: float
    closest_t: float
    clearance_m: dict[str, float]  # least distance outside each airspace's radius (a polygon: outside it)
    clearance_t: dict[str, tuple]  # when that was: (vehicle time, mission item then)
    replans: int
    latencies_s: list[float]
    observations: dict
    winds: list = field(default_factory=list)  # the wind each plan was made in (None: still air)
    uploads: list = field(default_factory=list)  # the loop's /live/upload records
    decisions: list = field(default_factory=list)  # its /live/decision records
    reason: str = ""  # the loop's last status reason
    t_end: float = 0.0  # vehicle time the loop ended
    missions: list = field(default_factory=list)  # every mission it uploaded (an abort's last)
    after: list = field(default_factory=list)  # (t, lat, lon, mission item) after the loop ended

    @property
    def eas2tas(self) -> list:
        return [u.eas2tas for u in self.uploads]

    def line(self) -> str:
        return (f"{self.outcome}: closest {self.closest_m:.1f} m, re-plans {self.replans}, observation-to-active "
                f"{min(self.latencies_s):.2f}-{max(self.latencies_s):.2f} s, clearance "
                + ", ".join(f"{k} {v:.0f} m (t={self.clearance_t[k][0]:.0f} s, item {self.clearance_t[k][1]})"
                            for k, v in self.clearance_m.items()))


def _place(lat: float, lon: float, course: float, ahead: float, right: float) -> tuple[float, float]:
    lon2, lat2, _ = GEOD.fwd(lon, lat, course + math.degrees(math.atan2(right, ahead)), math.hypot(ahead, right))
    return float(lat2), float(lon2)


def fly_live(sitl: Sitl, case: LiveCase, *, seed: int = 7, timeout_s: float = 400.0, replan: bool = True,
             setup: FlightSetup | None = None, abort_after_s: float | None = None,
             watch_s: float = 15.0) -> LiveFlight:
    """Fly the case with the loop (`replan=False`: its first plan only, never replaced); `setup`
    sets SITL's wind and parameters (tests/sitl/harness.py). `abort_after_s`: abort the loop
    that long after it starts (its `abort` option). The track is kept for `watch_s` after the
    loop ends."""
    wait_ready(sitl)
    take_off(sitl, setup or FlightSetup())
    track: list[tuple[float, float, float]] = []
    items: list[int] = [0]  # the mission item current at each track point

    def record(direction, msg):
        if direction != "rx" or msg.get_srcSystem() != 1:
            return
        if msg.get_type() == "GLOBAL_POSITION_INT":
            track.append((msg.time_boot_ms / 1000.0, msg.lat / 1e7, msg.lon / 1e7))
            items.append(items[-1])
        elif msg.get_type() == "MISSION_CURRENT":
            items[-1] = msg.seq

    # The monitor link is read all along (SITL stalls when a link's output is not read).
    stop = threading.Event()

    def drain():
        while not stop.is_set():
            sitl.pump(0.05)

    pump = threading.Thread(target=drain, name="sitl-monitor", daemon=True)
    pump.start()
    link = MavlinkLink(sitl.gcs_url, on_message=record, timeout_s=20.0)
    try:
        link.poll(1.0)
        s = link.state()
        course = s.course_deg
        lat, lon = _place(s.lat, s.lon, course, case.target[0], case.target[1])
        script = TargetScript(lat, lon, (course + case.target[2]) % 360.0, case.target[3], noise_m=10.0,
                              rate_hz=1.0, latency_s=1.0, icao=0xC0FFEE, alt_m=100.0,
                              turns=tuple((t, (course + case.target[2] + d) % 360.0) for t, d in case.turns),
                              speeds=case.speeds)
        feed = ScriptedFeed(script, s.t, seed)
        airspaces = [dict(zip(("lat", "lon"), _place(s.lat, s.lon, course, a, r)), radius_m=rad, name=f"a{i}")
                     for i, (a, r, rad) in enumerate(case.airspaces)]
        airspaces += [{"name": f"p{i}", "polygon": [dict(zip(("lat", "lon"), _place(s.lat, s.lon, course, a, r)))
                                                    for a, r in ring]} for i, ring in enumerate(case.polygons)]
        uploads, decisions, winds, missions = [], [], [], []

        class Capture:
            def write(self, topic, record, t_ns=None):
                if topic == "/live/upload":
                    uploads.append(record)
                elif topic == "/live/decision":
                    decisions.append(record)
                elif topic == "/mission":
                    missions.append(record)

            def plan(self, plan):
                winds.append(None if plan.wind is None else (plan.wind.speed_mps, plan.wind.from_deg))

        opts = LoopOptions(min_turn_radius_m=TURN_RADIUS_M, timeout_s=timeout_s,
                           threshold_m=THRESHOLD_M if replan else math.inf)
        t_abort = None if abort_after_s is None else s.t + abort_after_s
        loop = InterceptLoop(link, feed, airspaces, opts, recorder=Capture(),
                             abort=lambda: t_abort is not None and link.now() > t_abort)
        outcome = loop.run()
        t_end = link.now()
        end = t_end + watch_s  # the closest approach may come just after the intercept item
        while link.now() < end:
            link.poll(0.05)
            feed.due(link.now())
    finally:
        link.close()
        stop.set()
        pump.join(timeout=5.0)
    closest, when = math.inf, 0.0
    for (t1, la1, lo1), (t2, la2, lo2) in zip(track, track[1:]):
        if t2 <= t1 or t1 < feed.t0:
            continue
        # relative position at both ends, closest point of the straight relative motion between them
        a = _rel(feed, t1, la1, lo1)
        b = _rel(feed, t2, la2, lo2)
        d = (b[0] - a[0], b[1] - a[1])
        k = max(0.0, min(1.0, -(a[0] * d[0] + a[1] * d[1]) / (d[0] ** 2 + d[1] ** 2 or 1.0)))
        m = math.hypot(a[0] + k * d[0], a[1] + k * d[1])
        if m < closest:
            closest, when = m, t1 + k * (t2 - t1)
    clearance, clearance_t = {}, {}
    for a in airspaces:
        outside = _outside_polygon(a["polygon"]) if "polygon" in a else \
            (lambda la, lo, a=a: _dist(la, lo, a["lat"], a["lon"]) - a["radius_m"])
        d, t, item = min((outside(la, lo), t, items[i + 1]) for i, (t, la, lo) in enumerate(track) if t >= feed.t0)
        clearance[a["name"]], clearance_t[a["name"]] = d, (t, item)
    return LiveFlight(outcome, closest, when, clearance, clearance_t, loop.status.replans,
                      list(loop.status.latencies), loop.gate.counts(), winds, uploads, decisions,
                      reason=loop.status.reason, t_end=t_end, missions=missions,
                      after=[(t, la, lo, items[i + 1]) for i, (t, la, lo) in enumerate(track) if t >= t_end])


def _rel(feed: ScriptedFeed, t: float, lat: float, lon: float) -> tuple[float, float]:
    e, n = feed.plane.to_en(lat, lon)
    te, tn = feed.true_en(t)
    return e - te, n - tn


def _outside_polygon(ring: list[dict]):
    """Signed distance outside a polygon zone (negative inside), metres on an equidistant plane about it."""
    frame = Frame.local(ring[0]["lat"], ring[0]["lon"], 0.0, 1.0)
    x, y = frame.forward([v["lat"] for v in ring], [v["lon"] for v in ring])
    poly = shapely.Polygon(list(zip(x, y)))

    def outside(lat: float, lon: float) -> float:
        p = shapely.Point(*(float(v) for v in frame.forward(lat, lon)))
        return -poly.exterior.distance(p) if poly.contains(p) else poly.distance(p)
    return outside


def _dist(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    return float(GEOD.inv(lon1, lat1, lon2, lat2)[2])
