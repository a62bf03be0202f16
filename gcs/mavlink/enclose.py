"""A polygon that contains a zone in fewer vertices: what goes up as a fence when the zone
itself does not fit the vehicle's fence storage.

The fence only has to keep the vehicle out of the zone, so a larger polygon will do. The
zone, buffered by a tolerance t (plus SLACK_M), is simplified (Douglas-Peucker) with
tolerance t, for t doubling from half a metre until the result fits (then bisected):
simplifying moves the boundary by at most t, so the buffered zone's simplification
surrounds the zone (checked, after rounding the vertices to the 1e-7 degrees the fence
items carry). The convex hull (pushed out by SLACK_M) is taken instead when it fits and
adds less area, and as the last resort the smallest rotated rectangle.

Geometry is in metres on a stereographic plane about the zone. SLACK_M covers the vertices'
rounding (about 1 cm) and the difference between this plane's straight edges and the
vehicle's (ArduPlane tests its fence on a flat-Earth plane about its origin: millimetres
for edges of kilometres).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from gcs.frame import Frame

SLACK_M = 0.5
FIRST_TOLERANCE_M = 0.5
GROWTH = 2.0  # the search for a tolerance that fits doubles it...
REFINE = 6  # ...then bisects the last step (2^(1/64): within 1.1 %)
BEYOND = (1.25, 1.5, 2.0)  # larger tolerances tried after the least that fits
QUAD_SEGS = 4  # the buffer's arcs, in chords per quarter circle
WIDER = (0.0, 0.25, 0.5)  # the buffer widened by these fractions of t when the first does not contain the zone
OFFSET_SAMPLES = 5000  # the outward offset is measured at this many points of the boundary at most


@dataclass(frozen=True)
class Enclosure:
    """A polygon containing the zone: vertices (lat, lon) on the 1e-7 degree grid, and what it costs."""

    latlon: list[tuple[float, float]]
    method: str  # "simplified", "convex hull" or "rotated rectangle"
    tolerance_m: float  # the simplification's tolerance (0 for the hull and the rectangle)
    zone_area_m2: float
    added_area_m2: float
    offset_m: float  # an upper bound on the farthest point of the polygon from the zone

    def describe(self) -> str:
        how = f"simplified with tolerance {self.tolerance_m:.1f} m" if self.method == "simplified" else self.method
        return (f"{len(self.latlon)} vertices ({how}) containing it: {self.added_area_m2:,.0f} m² added "
                f"({100.0 * self.added_area_m2 / self.zone_area_m2:.1f} % of its {self.zone_area_m2:,.0f} m²), "
                f"at most {self.offset_m:.1f} m outside it")


def enclose(ring: list[tuple[float, float]], max_vertices: int) -> Enclosure | None:
    """The tightest polygon of at most `max_vertices` vertices found that contains the zone whose
    boundary passes through `ring` (lat, lon; straight between points, so densify geodesic edges
    first), or None when fewer than 3 vertices are allowed."""
    if max_vertices < 3:
        return None
    lat = np.array([p[0] for p in ring], dtype=float)
    lon = np.array([p[1] for p in ring], dtype=float)
    frame = Frame.stereographic(0.5 * (lat.min() + lat.max()), float(lon[0]), 0.0)
    x, y = frame.forward(lat, lon)
    zone = shapely.Polygon(np.column_stack([x, y]))
    lo_x, lo_y, hi_x, hi_y = zone.bounds
    size = math.hypot(hi_x - lo_x, hi_y - lo_y)
    # Simplifying is not monotone in t (a larger t may drop a vertex that cost area), so the
    # first tolerance that fits (to within 1 %) and a few larger ones are tried, the least area kept.
    fits, below = [], None
    t = max(FIRST_TOLERANCE_M, 1e-5 * size)
    while t <= size and not fits:
        got = _simplified(frame, zone, t, max_vertices)
        if got is None:
            below, t = t, t * GROWTH
        else:
            fits.append((got, t))
    if fits and below is not None:
        hi = t
        for _ in range(REFINE):
            mid = math.sqrt(below * hi)
            got = _simplified(frame, zone, mid, max_vertices)
            if got is None:
                below = mid
            else:
                fits.append((got, mid))
                hi = mid
        t = hi
    for k in BEYOND if fits else ():
        got = _simplified(frame, zone, t * k, max_vertices)
        if got is not None:
            fits.append((got, t * k))
    best = min(((shape, "simplified", tol) for shape, tol in fits), key=lambda c: c[0].area, default=None)
    hull = _fitting(frame, zone, zone.convex_hull.buffer(SLACK_M, join_style="mitre", mitre_limit=4.0),
                    max_vertices)
    if hull is not None and (best is None or hull.area < best[0].area):
        best = (hull, "convex hull", 0.0)
    if best is None:
        box = _fitting(frame, zone, zone.minimum_rotated_rectangle.buffer(SLACK_M, join_style="mitre"),
                       max_vertices)
        best = None if box is None else (box, "rotated rectangle", 0.0)
    if best is None:
        return None
    shape, method, tol = best
    coords = np.asarray(shape.exterior.coords)[:-1]
    la, lo = frame.inverse(coords[:, 0], coords[:, 1])
    return Enclosure([(float(a), float(b)) for a, b in zip(la, lo)], method, tol, zone.area,
                     shape.area - zone.area, _offset(shape, zone))


def _simplified(frame: Frame, zone: shapely.Polygon, t: float, max_vertices: int) -> shapely.Polygon | None:
    # The buffer's chords lie cos(pi / 4 QUAD_SEGS) inside its arcs: widened so that they are t + SLACK_M
    # out. GEOS's simplification can stray a little more than t from a ring (measured: 36.5 m at t = 32 m),
    # so a result that fits but does not contain the zone is tried again on a wider buffer.
    grown = (t + SLACK_M) / math.cos(math.pi / (4 * QUAD_SEGS))
    for wider in WIDER:
        shape = zone.buffer(grown + wider * t, quad_segs=QUAD_SEGS).simplify(t)
        if len(shape.exterior.coords) - 1 > max_vertices:
            return None
        got = _fitting(frame, zone, shape, max_vertices)
        if got is not None:
            return got
    return None


def _fitting(frame: Frame, zone: shapely.Polygon, shape, max_vertices: int) -> shapely.Polygon | None:
    """`shape` as the fence stores it (its outer ring, vertices on the 1e-7 degree grid), if that
    is a valid polygon of 3..max_vertices vertices containing the zone; else None."""
    if not isinstance(shape, shapely.Polygon) or shape.is_empty:
        return None
    coords = np.asarray(shape.exterior.coords)[:-1]
    if not 3 <= len(coords) <= max_vertices:
        return None
    lat, lon = frame.inverse(coords[:, 0], coords[:, 1])
    x, y = frame.forward(np.round(np.asarray(lat) * 1e7) / 1e7, np.round(np.asarray(lon) * 1e7) / 1e7)
    stored = shapely.Polygon(np.column_stack([x, y]))
    return stored if stored.is_valid and stored.contains(zone) else None


def _offset(shape: shapely.Polygon, zone: shapely.Polygon) -> float:
    """An upper bound on the largest distance from a point of `shape` to the zone: the
    boundary sampled every `step` (the farthest point of a polygon from a set inside it lies on
    its boundary), plus step / 2 for what lies between samples (distance is 1-Lipschitz)."""
    step = max(0.1, shape.length / OFFSET_SAMPLES)
    pts = shapely.points(np.asarray(shapely.segmentize(shape.exterior, step).coords))
    return float(shapely.distance(pts, zone).max()) + 0.5 * step
