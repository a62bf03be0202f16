"""Where an aborted interception leaves the vehicle: a loiter clear of every airspace, or RTL.

- `loiter` (the default): a mission of one NAV_LOITER_UNLIM, uploaded while the vehicle
  flies and started with MISSION_SET_CURRENT like a re-plan. Its centre is the nearest
  one, ahead of the vehicle first, whose circle and whose way there (a turn at the
  planning R_min, then a straight) keep every airspace's radius plus the safety margin.
- `rtl`: ArduPlane's RTL mode, which flies straight home and circles there. Taken only
  when that way and the circle at home are clear; otherwise the clear loiter is flown
  instead (and the reason says so).

Geometry is on a stereographic plane about the vehicle, metres, angles CCW from east.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.frame import Frame
from gcs.mavlink.items import MissionItem, f32
from gcs.mavlink.mission import Mission
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ACTIONS = ("loiter", "rtl")
STEP_M = 5.0  # sampling of the way to a loiter
BEARINGS_DEG = [0.0] + [s * b for b in range(15, 181, 15) for s in (1, -1)][:-1]  # ahead first
DISTANCES = (2.0, 3.0, 4.0, 6.0, 9.0, 13.0)  # in loiter diameters... of max(loiter radius, R_min)


@dataclass(frozen=True)
class Where:
    lat: float
    lon: float
    clearance_m: float  # smallest distance beyond radius + margin, way and circle


class Geometry:
    """The vehicle's pose and the airspaces on a plane about it."""

    def __init__(self, lat: float, lon: float, course_deg: float, airspaces: list[dict], turn_radius_m: float,
                 margin_m: float):
        self.frame = Frame.stereographic(lat, lon, 0.0)
        self.theta = math.radians(90.0 - course_deg)
        self.r_turn, self.margin = turn_radius_m, margin_m
        circles = [a for a in airspaces if "radius_m" in a]
        if circles:
            x, y = self.frame.forward([a["lat"] for a in circles], [a["lon"] for a in circles])
            self.centres = np.column_stack([x, y])
            self.radii = np.array([a["radius_m"] + margin_m for a in circles])
        else:
            self.centres, self.radii = np.zeros((0, 2)), np.zeros(0)

    def clearance(self, pts: np.ndarray, extra: float = 0.0) -> float:
        """Least distance of the points to any airspace beyond its radius + margin + extra (inf if none)."""
        if not len(self.radii):
            return math.inf
        d = np.hypot(pts[:, None, 0] - self.centres[None, :, 0], pts[:, None, 1] - self.centres[None, :, 1])
        return float((d - self.radii[None, :] - extra).min())

    def way_to(self, c: np.ndarray) -> np.ndarray | None:
        """Points of the shorter turn-then-straight way from the vehicle to c (None if c is inside both turns)."""
        best = None
        for side in (1.0, -1.0):  # left (CCW), right (CW)
            o = np.array([-math.sin(self.theta), math.cos(self.theta)]) * self.r_turn * side
            v = c - o
            d = float(np.hypot(*v))
            if d < self.r_turn:
                continue
            beta, alpha = math.atan2(v[1], v[0]), math.acos(self.r_turn / d)
            g0 = math.atan2(-o[1], -o[0])
            g1 = beta - side * alpha
            sweep = ((g1 - g0) * side) % (2 * math.pi)
            n = max(2, int(sweep * self.r_turn / STEP_M) + 1)
            g = g0 + side * np.linspace(0.0, sweep, n)
            arc = o + self.r_turn * np.column_stack([np.cos(g), np.sin(g)])
            t = arc[-1]
            m = max(2, int(np.hypot(*(c - t)) / STEP_M) + 1)
            pts = np.vstack([arc, t + np.linspace(0.0, 1.0, m)[:, None] * (c - t)])
            length = sweep * self.r_turn + float(np.hypot(*(c - t)))
            if best is None or length < best[0]:
                best = (length, pts)
        return None if best is None else best[1]

    def check(self, c: np.ndarray, loiter_radius_m: float) -> float | None:
        """Clearance of the way to c and the circle about it, or None if either enters an airspace."""
        pts = self.way_to(c)
        if pts is None:
            return None
        got = min(self.clearance(pts), self.clearance(c[None, :], loiter_radius_m))
        return got if got >= 0.0 else None

    def latlon(self, c: np.ndarray) -> tuple[float, float]:
        lat, lon = self.frame.inverse(c[0], c[1])
        return float(lat), float(lon)


def clear_loiter(g: Geometry, loiter_radius_m: float) -> Where | None:
    """The nearest clear loiter centre, ahead first; None if there is none within 13 diameters."""
    size = 2.0 * max(loiter_radius_m, g.r_turn)
    for k in DISTANCES:
        for b in BEARINGS_DEG:
            a = g.theta + math.radians(b)
            c = np.array([math.cos(a), math.sin(a)]) * k * size / 2.0
            got = g.check(c, loiter_radius_m)
            if got is not None:
                lat, lon = g.latlon(c)
                return Where(lat, lon, got)
    return None


def rtl_blocked(g: Geometry, home_lat: float, home_lon: float, loiter_radius_m: float) -> str | None:
    """Why RTL is not clear (the way home or the circle there), or None."""
    x, y = g.frame.forward(home_lat, home_lon)
    if g.check(np.array([float(x), float(y)]), loiter_radius_m) is None:
        return "the way home or the loiter at home enters an airspace"
    return None


def loiter_mission(home: MissionItem, where: Where, alt_rel_m: float, commanded_m: float, flown_m: float,
                   profile: str) -> Mission:
    """Home, then one NAV_LOITER_UNLIM (clockwise) at `where`, commanded so that it flies `flown_m`."""
    loiter = MissionItem(1, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0,
                         f32(commanded_m), 0.0, round(where.lat * 1e7), round(where.lon * 1e7), f32(alt_rel_m))
    commanded = f" (commanded {commanded_m:.0f} m)" if round(commanded_m) != round(flown_m) else ""
    report = [f"abort: NAV_LOITER_UNLIM radius {flown_m:.0f} m{commanded} at {where.lat:.6f}, {where.lon:.6f}, "
              f"{where.clearance_m:.0f} m beyond every airspace's radius and margin"]
    return Mission([replace(home, seq=0), loiter], report, "loiter", profile)
