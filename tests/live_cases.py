"""Live interception cases on the mock: a scripted ADS-B target, an airspace in the way, the loop flying it.

Shared by tests/test_live_loop.py and bench/live.py. The home is at sea level (so
EAS and TAS agree); the vehicle starts 100 m up heading north at 22 m/s; the target is
observed at 1 Hz with 10 m noise and 1 s latency, as ADSB_VEHICLE from the mock.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from gcs.frame import GEOD
from gcs.live.link import MavlinkLink
from gcs.live.loop import InterceptLoop, LoopOptions
from gcs.live.path import ground_distance
from sitl_mock import SITL_CALIBRATION, MockVehicle
from sitl_mock.traffic import TargetScript

HOME = (22.70, 89.50, 0.0)
ICAO = 0xC0FFEE
HALFWAY_S = 70.0  # about half the first plan's intercept time
# As ArduPlane SITL flies them (tests/sitl/live.py): R_min 150 m planned, the mock calibrated to
# SITL's roll response and turn deficit, its bank limited as plane.parm's LIM_ROLL_CD (65 deg).
SITL_TURN_RADIUS_M = 150.0
SITL_ROLL_LIMIT_DEG = 65.0


def offset(north: float, east: float) -> tuple[float, float]:
    lon, lat, _ = GEOD.fwd(HOME[1], HOME[0], math.degrees(math.atan2(east, north)), math.hypot(north, east))
    return float(lat), float(lon)


@dataclass(frozen=True)
class Case:
    heading_deg: float = 270.0
    speed_mps: float = 12.0
    turns: tuple = ()
    speeds: tuple = ()
    start: tuple[float, float] = (3000.0, 2500.0)  # north, east of home, m
    airspaces: tuple = ((1500.0, 400.0, 300.0),)  # north, east, radius


CASES = {
    "straight": Case(),
    "turn": Case(turns=((HALFWAY_S, 210.0),)),
    "speed": Case(speeds=((HALFWAY_S, 15.6),)),
    "both": Case(turns=((HALFWAY_S, 210.0),), speeds=((HALFWAY_S, 15.6),)),
}


@dataclass
class Result:
    outcome: str
    closest_m: float
    closest_t: float | None
    breaches: int
    replans: int
    uploads: list = field(default_factory=list)
    observations: dict = field(default_factory=dict)
    decisions: list = field(default_factory=list)
    clearance_m: dict = field(default_factory=dict)  # least distance outside each airspace's radius
    clearance_at: dict = field(default_factory=dict)  # when that was: (vehicle time, mission item then)


class _Capture:
    """A recorder stand-in that keeps the loop's records in memory (the MCAP path is tested apart)."""

    def __init__(self):
        self.records: list[tuple[str, object]] = []

    def write(self, topic, record, t_ns=None):
        self.records.append((topic, record))

    def plan(self, plan):
        self.records.append(("/plan", plan))


def fly(case: Case, *, speedup: float = 4.0, replan: bool = True, recorder=None, timeout_s: float = 400.0,
        seed: int = 7, like_sitl: bool = False) -> Result:
    """`like_sitl`: the SITL flight's R_min and the mock calibrated as ArduPlane SITL (SITL_CALIBRATION)."""
    lat, lon = offset(*case.start)
    script = TargetScript(lat, lon, case.heading_deg, case.speed_mps, turns=case.turns, speeds=case.speeds,
                          noise_m=10.0, rate_hz=1.0, latency_s=1.0, icao=ICAO, alt_m=HOME[2] + 100.0)
    airspaces = [dict(zip(("lat", "lon"), offset(n, e)), radius_m=r, name=f"a{i}")
                 for i, (n, e, r) in enumerate(case.airspaces)]
    rec = recorder if recorder is not None else _Capture()
    opts = LoopOptions(min_turn_radius_m=SITL_TURN_RADIUS_M if like_sitl else 100.0, timeout_s=timeout_s,
                       threshold_m=None if replan else math.inf)
    airframe = dict(turn_radius_m=22.0 ** 2 / (9.80665 * math.tan(math.radians(SITL_ROLL_LIMIT_DEG))),
                    **SITL_CALIBRATION) if like_sitl else dict(turn_radius_m=50.0)
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, heading_deg=0.0, start_alt_m=100.0, speedup=speedup,
                     airspeed_mps=22.0, target=script, seed=seed, **airframe) as v:
        track: list[tuple[float, float, float, int]] = []  # t, lat, lon, the mission item then
        item = [0]

        def watch(direction, msg):
            if callable(rec):
                rec(direction, msg)
            if direction != "rx":
                return
            if msg.get_type() == "GLOBAL_POSITION_INT":
                track.append((msg.time_boot_ms / 1000.0, msg.lat / 1e7, msg.lon / 1e7, item[0]))
            elif msg.get_type() == "MISSION_CURRENT":
                item[0] = msg.seq

        link = MavlinkLink(f"udpout:127.0.0.1:{v.port}", adsb_icao=ICAO, on_message=watch)
        try:
            loop = InterceptLoop(link, None, airspaces, opts, recorder=rec)
            outcome = loop.run()
            # The closest approach may come just after the intercept item is reached.
            end = time.monotonic() + 10.0 / speedup
            while time.monotonic() < end:
                link.poll(0.05)
        finally:
            link.close()
        uploads = [r.model_dump() for t, r in getattr(rec, "records", []) if t == "/live/upload"]
        decisions = [r.model_dump() for t, r in getattr(rec, "records", []) if t == "/live/decision"]
        clearance = {a["name"]: min((ground_distance(la, lo, a["lat"], a["lon"]) - a["radius_m"], (t, i))
                                    for t, la, lo, i in track) for a in airspaces}
        return Result(outcome, v.traffic.closest_m, v.traffic.closest_t, v.autopilot.breach_count,
                      loop.status.replans, uploads, loop.gate.counts(), decisions,
                      {k: c[0] for k, c in clearance.items()}, {k: c[1] for k, c in clearance.items()})
