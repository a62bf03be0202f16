"""Points along a path: the one densifier of lines, arcs and circles.

Planar geometry only (plane units, radians counter-clockwise from +x). The planner's
scale factor, the GeoJSON track, the mission builder's arc waypoints and the plot all
sample paths through here; each picks its own number of pieces (a step in length or
in angle), this module places the points. A part of n pieces has n + 1 points, both
ends included. The planner's own pieces (gcs.planning.geometry) are placed by their
arc-length parametrisation (`along`, with their vectorised `points`), so the plan's numbers do not depend on how a
document segment is drawn; plan document segments by their closed form (`segment`).
"""
from __future__ import annotations

import math

import numpy as np


def count(extent: float, step: float) -> int:
    """Pieces of at most `step` that cover `extent` (at least one)."""
    return max(1, math.ceil(extent / step - 1e-9))


def along(points, length: float, n: int, end) -> np.ndarray:
    """n + 1 points of a part parametrised by arc length: points(length * i / n) for i < n
    (`points` maps an array of lengths to an (m, 2) array at once), then `end`."""
    return np.vstack([points(length * np.arange(n) / n), np.asarray(end, dtype=float)[None, :2]])


def line(p, q, n: int) -> np.ndarray:
    """n + 1 points from p to q, evenly spaced: shape (n + 1, 2)."""
    t = np.arange(n + 1)[:, None] / n
    return np.asarray(p, dtype=float) * (1 - t) + np.asarray(q, dtype=float) * t


def arc(center, radius: float, phi0: float, sweep: float, n: int) -> np.ndarray:
    """n + 1 points on the circle from angular position phi0 through the signed angle `sweep`."""
    a = phi0 + sweep * np.arange(n + 1) / n
    return np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])


def circle(center, radius: float, n: int) -> np.ndarray:
    """A closed ring of n pieces (the first point repeated at the end)."""
    return arc(center, radius, 0.0, 2 * math.pi, n)


def segment(seg, n: int) -> np.ndarray:
    """n + 1 points along a plan document segment (gcs.plan LineSegment or ArcSegment)."""
    if seg.type == "line":
        return line(seg.start, seg.end, n)
    cx, cy = seg.center
    phi0 = math.atan2(seg.start[1] - cy, seg.start[0] - cx)
    sweep = (seg.length / seg.radius if seg.radius > 0 else 0.0) * (1.0 if seg.turn == "L" else -1.0)
    return arc(seg.center, seg.radius, phi0, sweep, n)


def join(parts) -> np.ndarray:
    """Consecutive parts that share their end points, as one polyline (shape (m, 2))."""
    parts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in parts]
    if not parts:
        return np.zeros((0, 2))
    return np.concatenate([p[:-1] for p in parts] + [parts[-1][-1:]])
