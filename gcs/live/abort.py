"""Where an aborted interception leaves the vehicle: a loiter clear of every airspace, or RTL.

- `loiter` (the default): a mission of one NAV_LOITER_UNLIM, uploaded while the vehicle
  flies and started with MISSION_SET_CURRENT like a re-plan. Its centre is the nearest
  one, ahead of the vehicle first, whose circle and whose way there (a turn at the
  planning R_min, then a straight) keep every airspace's clearance: a circle's radius plus
  the safety margin, a polygon's rounded polygon (the polygon plus a disc of the margin).
- `rtl`: ArduPlane's RTL mode, which flies straight home and circles there. Taken only
  when that way and the circle at home are clear; otherwise the clear loiter is flown
  instead (and the reason says so).

The tests are the planner's (gcs/planning/clearance.py, polygon zones through polygon.py):
exact for the turn's arc, the straight and the loiter's disc. Every airspace is kept clear
whatever its vertical limits or active times (leaving, the vehicle may climb or wait).
Geometry is on a stereographic plane about the vehicle, metres, angles CCW from east;
polygon edges (geodesics) are projected in pieces of at most EDGE_STEP_M.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import shapely

from gcs.frame import GEOD, Frame
from gcs.mavlink.items import MissionItem, f32
from gcs.mavlink.mission import Mission
from gcs.planning.clearance import Clearance
from gcs.planning.geometry import LEFT, RIGHT, Arc, Line, Piece, tangent_to_point, turning_circle
from gcs.planning.polygon import PolygonZone
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ACTIONS = ("loiter", "rtl")
STEP_M = 5.0  # sampling of the way to a loiter, for the clearance it reports
EDGE_STEP_M = 1000.0  # a projected geodesic leaves its chord by well under a millimetre within this
EPS_M = 1e-3  # touching a clearance within this counts as clear (as in the planner)
BEARINGS_DEG = [0.0] + [s * b for b in range(15, 181, 15) for s in (1, -1)][:-1]  # ahead first
DISTANCES = (2.0, 3.0, 4.0, 6.0, 9.0, 13.0)  # in loiter diameters... of max(loiter radius, R_min)


@dataclass(frozen=True)
class Where:
    lat: float
    lon: float
    clearance_m: float  # smallest distance beyond the airspaces' clearance, way and circle


class _Disc(NamedTuple):  # a circle airspace's clearance circle, as Clearance takes it
    cx: float
    cy: float
    rc: float


class Geometry:
    """The vehicle's pose and the airspaces (circles and polygons) on a plane about it."""

    def __init__(self, lat: float, lon: float, course_deg: float, airspaces: list[dict], turn_radius_m: float,
                 margin_m: float):
        self.frame = Frame.stereographic(lat, lon, 0.0)
        self.theta = math.radians(90.0 - course_deg)
        self.r_turn, self.margin = turn_radius_m, margin_m
        discs, polygons = [], []
        for a in airspaces:
            if "polygon" in a:
                polygons.append(PolygonZone(a.get("name") or "", self._ring(a["polygon"]), margin_m))
            else:
                x, y = self.frame.forward(a["lat"], a["lon"])
                discs.append(_Disc(float(x), float(y), a["radius_m"] + margin_m))
        self.clear = Clearance(discs, EPS_M, polygons)
        # the same zones for the clearance figure: a distance to each shape, less its reach
        self.shapes = [shapely.Point(d.cx, d.cy) for d in discs] + [z.shape for z in polygons]
        self.reach = np.array([d.rc for d in discs] + [margin_m] * len(polygons))

    def _ring(self, vertices: list[dict]) -> np.ndarray:
        lat, lon = [], []
        for a, b in zip(vertices, vertices[1:] + vertices[:1]):
            n = max(1, math.ceil(GEOD.inv(a["lon"], a["lat"], b["lon"], b["lat"])[2] / EDGE_STEP_M))
            mid = GEOD.npts(a["lon"], a["lat"], b["lon"], b["lat"], n - 1) if n > 1 else []
            lon += [a["lon"]] + [q[0] for q in mid]
            lat += [a["lat"]] + [q[1] for q in mid]
        x, y = self.frame.forward(lat, lon)
        return np.column_stack([x, y])

    def clearance(self, geom, extra: float = 0.0) -> float:
        """Least distance of a shapely geometry to any airspace beyond its clearance + extra (inf if none)."""
        if not self.shapes:
            return math.inf
        return float((shapely.distance(geom, self.shapes) - self.reach - extra).min())

    def way_to(self, c: np.ndarray) -> list[Piece] | None:
        """The shorter turn-then-straight way from the vehicle to c (None if c is inside both turns)."""
        best = None
        for d in (LEFT, RIGHT):
            circle = turning_circle(0.0, 0.0, self.theta, self.r_turn, d)
            tan = tangent_to_point(circle, float(c[0]), float(c[1]))
            if tan is None:
                continue
            phi0 = circle.angle_of(0.0, 0.0)
            arc = Arc(circle, phi0, circle.sweep(phi0, circle.angle_of(*tan.start)))
            if best is None or arc.length + tan.length < best[0]:
                best = (arc.length + tan.length, [arc, Line(tan.start, tan.end)])
        return None if best is None else best[1]

    def check(self, c: np.ndarray, loiter_radius_m: float) -> float | None:
        """Clearance of the way to c and the circle about it, or None if either enters an airspace."""
        way = self.way_to(c)
        if way is None or not self.clear.path_clear(way) or not self.clear.circle_clear(c, loiter_radius_m):
            return None
        return max(0.0, min(self.clearance(_sampled(way)), self.clearance(shapely.Point(c), loiter_radius_m)))

    def latlon(self, c: np.ndarray) -> tuple[float, float]:
        lat, lon = self.frame.inverse(c[0], c[1])
        return float(lat), float(lon)


def _sampled(way: list[Piece]) -> shapely.LineString:
    pts = [p.at(s)[:2] for p in way for s in np.linspace(0.0, p.length, max(2, int(p.length / STEP_M) + 1))]
    return shapely.LineString(pts)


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
              f"{where.clearance_m:.0f} m beyond every airspace and its margin"]
    return Mission([replace(home, seq=0), loiter], report, "loiter", profile)
