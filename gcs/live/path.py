"""A plan's ground path as a polyline with arc length: where the vehicle is along it, and what lies ahead.

The live loop extrapolates the vehicle along the path it is flying (not along a straight
line: it may be in a turn) and measures its progress to the intercept from where it is,
so a vehicle running late or early shows as a later or earlier intercept.
"""
from __future__ import annotations

import math

import numpy as np

from gcs import densify
from gcs.frame import GEOD, Frame
from gcs.plan import Plan

STEP_M = 2.0


class PlanPath:
    def __init__(self, plan: Plan):
        if plan.frame is None or not plan.segments or plan.pursuer is None:
            raise ValueError("the plan has no frame, segments or pursuer: it cannot be followed")
        self.frame = Frame.from_doc(plan.frame)
        unit = self.frame.unit_m
        parts, intercept_s, s = [], None, 0.0
        bounds_s, bounds_t = [0.0], [plan.segments[0].t_start]
        for seg in plan.segments:
            if seg.role == "exit" and intercept_s is None:
                intercept_s = s
            parts.append(densify.segment(seg, densify.count(seg.length * unit, STEP_M)))
            s += seg.length * unit
            bounds_s.append(s)
            bounds_t.append(seg.t_end)
        self.points = densify.join(parts)  # plane units
        steps = np.hypot(*np.diff(self.points, axis=0).T) * unit
        self.s = np.concatenate([[0.0], np.cumsum(steps)])  # metres along the path
        self.intercept_s = float(self.s[-1] if intercept_s is None else intercept_s)
        # Planned time along the path, linear within each segment: in wind the ground speed
        # differs from segment to segment (and along an arc), so time is not distance / speed.
        self._bounds = (np.array(bounds_s), np.array(bounds_t))
        self.speed_mps = plan.pursuer.speed_mps

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def locate(self, lat: float, lon: float, near_s: float | None = None, window_m: float = 500.0) -> tuple[float, float]:
        """(s, distance off the path in metres) of the path point nearest to lat/lon,
        searched within `window_m` of `near_s` when given (a path may pass near itself)."""
        x, y = self.frame.forward(lat, lon)
        d = np.hypot(self.points[:, 0] - float(x), self.points[:, 1] - float(y)) * self.frame.unit_m
        if near_s is not None:
            d = np.where(np.abs(self.s - near_s) <= window_m, d, np.inf)
        i = int(np.argmin(d))
        return float(self.s[i]), float(d[i])

    def at(self, s: float) -> tuple[float, float, float]:
        """lat, lon and compass course at `s` metres along the path (clamped to its ends)."""
        s = min(max(s, 0.0), self.length_m)
        i = int(np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2))
        a, b = self.points[i], self.points[i + 1]
        span = self.s[i + 1] - self.s[i]
        u = 0.0 if span <= 0 else (s - self.s[i]) / span
        p = a + (b - a) * u
        lat, lon = self.frame.latlon(p)
        lat2, lon2 = self.frame.latlon(b if u < 1 else b + (b - a))
        az, _, _ = GEOD.inv(lon, lat, lon2, lat2)
        return lat, lon, float(az % 360.0)

    def time_at(self, s: float) -> float:
        """Planned time (s from the plan's start) at `s` metres along the path."""
        return float(np.interp(s, *self._bounds))

    def time_to_intercept(self, s: float) -> float:
        return max(0.0, self.time_at(self.intercept_s) - self.time_at(s))


def extrapolate_straight(lat: float, lon: float, heading_deg: float, speed_mps: float, dt: float) -> tuple[float, float]:
    lon2, lat2, _ = GEOD.fwd(lon, lat, heading_deg, speed_mps * max(dt, 0.0))
    return float(lat2), float(lon2)


def ground_distance(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    return float(GEOD.inv(lon1, lat1, lon2, lat2)[2])


def compass(ve: float, vn: float) -> float:
    return math.degrees(math.atan2(ve, vn)) % 360.0
