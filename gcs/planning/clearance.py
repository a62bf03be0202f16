"""Airspace clearance: is a point, a line, a circle or an arc clear of every airspace?

The planner keeps out of each airspace's clearance circle (centre, radius rc = the
airspace's radius plus the safety margin); touching it is allowed within `eps`. Every
test exists twice: a scalar form on plain floats, for checking one path, and a
vectorised form on numpy arrays of any shape, for the tangent graph, which checks
thousands of lines and arcs at once. tests/test_clearance.py checks that both forms
agree, and that they agree with the exact distances of geometry.py.

An arc is tested through its circle's blocked intervals: the counter-clockwise angular
intervals (lo, length) of the circle that lie inside some clearance circle. They
depend on the circle only, so the graph computes them once per circle and tests every
arc on it with two comparisons per interval.

Polygon airspaces (polygon.py) join every test: a problem's clearance is the union of
its clearance circles and its rounded polygons.

The independent verifier (verify.py) keeps its own distance check on the plan
document and does not use this module (docs/planner.md, "Verification").
"""
from __future__ import annotations

import math

import numpy as np

from gcs.planning.geometry import TWO_PI, Arc, Circle, Line, Piece, point_segment_distance, wrap
from gcs.planning.polygon import PolygonSet


class Clearance:
    """The clearance circles of a problem's airspaces, and every clearance test on them.

    `obstacles` are anything with `cx`, `cy` and `rc` (graph.Obstacle); `polygons` are
    polygon.PolygonZone (all with one margin).
    """

    def __init__(self, obstacles, eps: float, polygons=(), share: "Clearance | None" = None):
        """`share`: another problem's clearance whose polygon computations are reused."""
        self.circles = [(o.cx, o.cy, o.rc) for o in obstacles]
        self.eps = eps
        self.poly = PolygonSet(list(polygons), eps, share.poly if share is not None else None) if polygons else None
        self.ox = np.array([c[0] for c in self.circles])
        self.oy = np.array([c[1] for c in self.circles])
        self.orc = np.array([c[2] for c in self.circles])
        self._blocked: dict[Circle, list[tuple[float, float]]] = {}

    # --- scalar --------------------------------------------------------------------

    def point_clear(self, x: float, y: float) -> bool:
        return all(math.hypot(x - cx, y - cy) >= rc - self.eps for cx, cy, rc in self.circles) and \
            (self.poly is None or bool(self.poly.points_clear(x, y)))

    def line_clear(self, p, q) -> bool:
        return all(point_segment_distance(cx, cy, *p, *q) >= rc - self.eps for cx, cy, rc in self.circles) and \
            (self.poly is None or bool(self.poly.segments_clear(*p, *q)))

    def circle_clear(self, centre, r: float) -> bool:
        """The whole circle of radius r about `centre` (a loiter) clear? Its disc must keep
        out of every clearance circle, and at least the margin from every polygon."""
        return all(math.hypot(cx - centre[0], cy - centre[1]) >= rc + r - self.eps for cx, cy, rc in self.circles) \
            and (self.poly is None or bool(self.poly.discs_clear(*centre, r)))

    def blocked(self, c: Circle) -> list[tuple[float, float]]:
        """CCW angular intervals (lo, length) of circle c inside some clearance circle."""
        out = self._blocked.get(c)
        if out is None:
            out = self._blocked[c] = self._intervals(c)
        return out

    def _intervals(self, c: Circle) -> list[tuple[float, float]]:
        eps, out = self.eps, []
        for ox, oy, rc in self.circles:
            dist = math.hypot(ox - c.cx, oy - c.cy)
            if dist >= c.r + rc - eps or dist + rc <= c.r + eps:
                continue  # apart, or the clearance circle lies inside c (an airspace's own tour circle)
            if dist + c.r <= rc + eps:
                out.append((0.0, TWO_PI))  # the whole circle is inside
                continue
            cos_a = (c.r * c.r + dist * dist - rc * rc) / (2 * c.r * dist)
            half = math.acos(max(-1.0, min(1.0, cos_a)))
            shrink = eps / c.r  # touching is allowed
            if half > shrink:
                psi = math.atan2(oy - c.cy, ox - c.cx)
                out.append((wrap(psi - half + shrink), 2 * (half - shrink)))
        if self.poly is not None:
            out += self.poly.intervals(c.cx, c.cy, c.r)
        return out

    def arc_clear(self, c: Circle, phi_from: float, sweep: float) -> bool:
        """The arc of c from angular position phi_from, `sweep` radians in c's direction."""
        return arc_free(self.blocked(c), phi_from, sweep, c.d)

    def path_clear(self, pieces: list[Piece]) -> bool:
        for p in pieces:
            if isinstance(p, Line):
                if not self.line_clear(p.start, p.end):
                    return False
            elif isinstance(p, Arc) and not self.arc_clear(p.circle, p.phi0, p.sweep):
                return False
        return True

    # --- vectorised ----------------------------------------------------------------

    def inside(self, x, y) -> np.ndarray:
        """Points (arrays of any shape) inside each clearance circle: shape + (airspaces,)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        out = np.hypot(x[..., None] - self.ox, y[..., None] - self.oy) < self.orc - self.eps
        return out if self.poly is None else np.concatenate([out, self.poly.inside(x, y)], axis=-1)

    def points_clear(self, x, y) -> np.ndarray:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        out = ~(np.hypot(x[..., None] - self.ox, y[..., None] - self.oy) < self.orc - self.eps).any(axis=-1)
        return out if self.poly is None else out & self.poly.points_clear(x, y)

    def circles_clear(self, cx, cy, r: float) -> np.ndarray:
        """Whole circles of radius r about (cx, cy) (arrays of any shape) clear? (circle_clear)"""
        cx, cy = np.asarray(cx, dtype=float), np.asarray(cy, dtype=float)
        out = (np.hypot(cx[..., None] - self.ox, cy[..., None] - self.oy) >= self.orc + r - self.eps).all(axis=-1)
        return out if self.poly is None else out & self.poly.discs_clear(cx, cy, r)

    def segments_clear(self, px, py, qx, qy) -> np.ndarray:
        """Segments p->q (arrays broadcasting to one shape) clear of every clearance circle?"""
        px, py, qx, qy = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (px, py, qx, qy)))
        if self.poly is not None:
            out = self._segments_clear_circles(px, py, qx, qy)
            if out.any():
                out[out] = self.poly.segments_clear(px[out], py[out], qx[out], qy[out])
            return out
        return self._segments_clear_circles(px, py, qx, qy)

    def _segments_clear_circles(self, px, py, qx, qy) -> np.ndarray:
        if not self.circles:
            return np.ones(px.shape, dtype=bool)
        vx, vy = (qx - px)[..., None], (qy - py)[..., None]
        vv = vx * vx + vy * vy
        wx, wy = self.ox - px[..., None], self.oy - py[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(np.where(vv > 0, (wx * vx + wy * vy) / vv, 0.0), 0, 1)
        dist = np.hypot(wx - t * vx, wy - t * vy)
        return (dist >= self.orc - self.eps).all(axis=-1)

    def arcs_clear(self, cx, cy, r, lo, sweep) -> np.ndarray:
        """Arcs on circles that are not known in advance (centre cx, cy, radius r; CCW start
        `lo`, `sweep`; arrays broadcasting to one shape): the blocked intervals of
        `_intervals`, computed on the fly for every circle at once."""
        cx, cy, r, lo, sweep = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (cx, cy, r, lo, sweep)))
        out = self._arcs_clear_circles(cx, cy, r, lo, sweep)
        if self.poly is not None:
            for i in np.flatnonzero(out.ravel()):
                j = np.unravel_index(i, out.shape)
                blocked = self.poly.intervals(float(cx[j]), float(cy[j]), float(r[j]))
                if blocked:
                    out[j] = arc_free(blocked, float(lo[j]), float(sweep[j]), 1)
        return out

    def _arcs_clear_circles(self, cx, cy, r, lo, sweep) -> np.ndarray:
        if not self.circles:
            return np.ones(cx.shape, dtype=bool)
        eps, r_ = self.eps, r[..., None]
        dist = np.hypot(self.ox - cx[..., None], self.oy - cy[..., None])
        meet = (dist < r_ + self.orc - eps) & (dist + self.orc > r_ + eps)
        whole = meet & (dist + r_ <= self.orc + eps)
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_a = (r_ * r_ + dist * dist - self.orc * self.orc) / (2 * r_ * dist)
        half = np.arccos(np.clip(np.nan_to_num(cos_a, nan=1.0), -1.0, 1.0)) - eps / r_
        psi = np.arctan2(self.oy - cy[..., None], self.ox - cx[..., None])
        b_len = np.where(whole, TWO_PI, np.where(meet & (half > 0), 2 * half, 0.0))
        b_lo = np.mod(psi - np.maximum(half, 0.0), TWO_PI)
        return arcs_free(b_lo, b_len, lo, sweep)

    def blocked_table(self, circles: list[Circle]) -> tuple[np.ndarray, np.ndarray]:
        """Blocked intervals of many circles as (lo, length) arrays, padded with length 0."""
        bl = [self.blocked(c) for c in circles]
        nb = max([1] + [len(b) for b in bl])
        lo, ln = np.zeros((len(circles), nb)), np.zeros((len(circles), nb))
        for k, b in enumerate(bl):
            for j, (a, n) in enumerate(b):
                lo[k, j], ln[k, j] = a, n
        return lo, ln


def arc_free(blocked, phi_from: float, sweep: float, d: int) -> bool:
    """Scalar: the arc from phi_from, `sweep` in direction d, meets none of `blocked`."""
    lo = phi_from if d > 0 else wrap(phi_from - sweep)
    for b_lo, b_len in blocked:
        if b_len >= TWO_PI or wrap(b_lo - lo) < sweep or wrap(lo - b_lo) < b_len:
            return False
    return True


def arcs_free(b_lo, b_len, lo, sweep) -> np.ndarray:
    """Vectorised arc_free on arcs given by their counter-clockwise start `lo` and `sweep`.

    b_lo, b_len carry the intervals on their last axis (length 0 = no interval) and
    broadcast against lo[..., None]; so do lo and sweep against each other.
    """
    lo, sweep = np.asarray(lo, dtype=float)[..., None], np.asarray(sweep, dtype=float)[..., None]
    hit = (np.mod(b_lo - lo, TWO_PI) < sweep) | (np.mod(lo - b_lo, TWO_PI) < b_len) | (b_len >= TWO_PI)
    return ~(hit & (b_len > 0)).any(axis=-1)
