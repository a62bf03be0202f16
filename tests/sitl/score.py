"""Figures of a flown track against its plan, in mission time (s since the planned start).

Used for ArduPlane SITL and for the mock alike, so the two are compared on one ruler:
distance to the target at the planned intercept time, closest approach (and when),
arrival at the intercept point against the plan, cross-track against the planned path,
and clearance from every airspace (true radius, no margin) over the whole recorded flight.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from gcs.frame import GEOD, Frame, target_position
from gcs.plan import ArcSegment, Plan

GRID_S = 0.05  # interpolation step between position reports
PATH_STEP = 1.0  # planned path sampled every metre for cross-track


@dataclass(frozen=True)
class FlightReport:
    planned_s: float
    at_planned_m: float  # distance to the target at the planned intercept time
    closest_m: float  # closest approach to the target...
    closest_t_s: float  # ...and its mission time
    time_error_s: float  # arrival at the intercept point minus the plan (+ = late)
    xtrack_max_m: float  # against the planned path, mission start to arrival
    xtrack_mean_m: float
    clearance_m: float  # smallest distance outside any airspace edge, whole flight (< 0: inside)
    clearance_by_airspace: dict[str, float] = field(default_factory=dict)
    mean_ground_speed_mps: float = math.nan  # mission start to arrival
    flown_s: float = 0.0  # mission time covered by the track
    exit_flown: bool = False  # the end of the exit leg was reached
    start_delay_s: float | None = None  # mission started this long after the planned start point

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        return (f"at planned time {self.at_planned_m:6.1f} m, closest {self.closest_m:5.1f} m at "
                f"{self.closest_t_s:5.1f} s, time error {self.time_error_s:+5.2f} s of {self.planned_s:.1f} s, "
                f"cross-track max {self.xtrack_max_m:5.1f} / mean {self.xtrack_mean_m:4.1f} m, "
                f"airspace clearance {self.clearance_m:6.1f} m, ground speed {self.mean_ground_speed_mps:5.2f} m/s, exit leg {'flown' if self.exit_flown else 'NOT flown'}")


def planned_path(plan: Plan, step: float = PATH_STEP) -> np.ndarray:
    """The path up to the intercept as a dense polyline in the plan's plane (plane units)."""
    pts = []
    unit = plan.frame.unit_m if plan.frame else 1.0
    for s in plan.segments:
        if s.role == "exit":
            continue
        n = max(2, math.ceil(s.length * unit / step) + 1)
        if isinstance(s, ArcSegment):
            cx, cy = s.center
            a0 = math.atan2(s.start[1] - cy, s.start[0] - cx)
            sweep = (s.length / s.radius) * (1.0 if s.turn == "L" else -1.0)
            a = a0 + sweep * np.linspace(0.0, 1.0, n)
            pts.append(np.column_stack([cx + s.radius * np.cos(a), cy + s.radius * np.sin(a)]))
        else:
            f = np.linspace(0.0, 1.0, n)[:, None]
            pts.append(np.asarray(s.start) + f * (np.asarray(s.end) - np.asarray(s.start)))
    return np.vstack(pts)


def distance_to_polyline(px: np.ndarray, py: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    ab2 = np.maximum((ab ** 2).sum(axis=1), 1e-12)
    out = np.empty(len(px))
    for i, (x, y) in enumerate(zip(px, py)):  # one point at a time keeps memory flat
        t = np.clip(((x - a[:, 0]) * ab[:, 0] + (y - a[:, 1]) * ab[:, 1]) / ab2, 0.0, 1.0)
        out[i] = np.sqrt(((a[:, 0] + t * ab[:, 0] - x) ** 2 + (a[:, 1] + t * ab[:, 1] - y) ** 2).min())
    return out


def score(plan: Plan, track: list[dict], t0_ms: float, *, exit_flown: bool = False,
          start_delay_s: float | None = None) -> FlightReport:
    """Score `track` (GLOBAL_POSITION_INT dicts) with mission time 0 at boot time t0_ms."""
    t_all = (np.array([p["time_boot_ms"] for p in track], dtype=float) - t0_ms) / 1000.0
    keep = t_all >= -1.0  # a second before the start bridges the interpolation at t = 0
    t = t_all[keep]
    if len(t) < 2 or t[-1] <= 0:
        raise ValueError(f"no track after the mission start ({len(track)} positions)")
    lat = np.array([p["lat"] for p in track])[keep]
    lon = np.array([p["lon"] for p in track])[keep]
    T, ic, tg = plan.intercept.time_s, plan.intercept, plan.target
    grid = np.union1d(np.arange(0.0, t[-1], GRID_S), [T] if T <= t[-1] else [])
    glat, glon = np.interp(grid, t, lat), np.interp(grid, t, lon)
    qlat, qlon = target_position(tg.lat, tg.lon, tg.heading_deg, tg.speed_mps, grid)
    gap = np.asarray(GEOD.inv(glon, glat, qlon, qlat)[2])
    at_planned = float(gap[np.searchsorted(grid, T)]) if T <= t[-1] else math.nan
    # Arrival: nearest pass of the intercept point while the mission is still about it.
    window = grid <= 1.5 * T + 30.0
    to_ic = np.asarray(GEOD.inv(glon[window], glat[window], np.full(window.sum(), ic.lon),
                                np.full(window.sum(), ic.lat))[2])
    arrival = float(grid[window][int(np.argmin(to_ic))])
    k = int(np.argmin(np.where(window, gap, np.inf)))

    frame = Frame.from_doc(plan.frame)
    on_path = (t >= 0.0) & (t <= arrival)
    px, py = frame.forward(lat[on_path], lon[on_path])
    xt = distance_to_polyline(np.atleast_1d(px), np.atleast_1d(py), planned_path(plan)) * frame.unit_m

    speeds = [math.hypot(p["vn"], p["ve"]) for p, k in zip(np.asarray(track)[keep], on_path) if k and "vn" in p]
    flown = t >= 0.0
    by_airspace = {}
    for a in plan.airspaces or []:
        d = np.asarray(GEOD.inv(lon[flown], lat[flown], np.full(flown.sum(), a.lon),
                                np.full(flown.sum(), a.lat))[2])
        by_airspace[a.name or f"airspace-{len(by_airspace) + 1}"] = float((d - a.radius_m).min())
    return FlightReport(
        planned_s=T, at_planned_m=at_planned, closest_m=float(gap[k]), closest_t_s=float(grid[k]),
        time_error_s=arrival - T, xtrack_max_m=float(xt.max()) if len(xt) else math.nan,
        xtrack_mean_m=float(xt.mean()) if len(xt) else math.nan,
        clearance_m=min(by_airspace.values(), default=math.inf), clearance_by_airspace=by_airspace,
        mean_ground_speed_mps=float(np.mean(speeds)) if speeds else math.nan, flown_s=float(t[-1]), exit_flown=exit_flown, start_delay_s=start_delay_s)
