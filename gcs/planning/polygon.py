"""Polygon airspaces: the rounded polygon a path keeps out of, and its clearance tests.

A polygon zone with clearance distance m is the Minkowski sum of the polygon and a
disc of radius m: straight edges offset by m, joined by arcs of radius m about the
convex vertices. A point is inside it when it is inside the polygon or within m of an
edge. Every test here is exact up to rounding:

* points and segments, many at once: only the zones whose enclosing disc (grown by m)
  a segment comes near are measured, with exact segment-to-edge distances and a
  crossing number for "inside";
* loiter discs: shapely's `dwithin` (GEOS's exact distance) through an STRtree;
* arcs: a circle's blocked intervals (the angular intervals of the circle inside the
  rounded polygon). The circle can only enter or leave it where it crosses a vertex
  circle (radius m), an offset line (+-m) or an edge's line, so those crossings are the
  critical angles; between two consecutive ones membership is constant, and the
  middle of each sub-arc decides it.

Touching is allowed within `eps`, like the circle airspaces (clearance.py). The
verifier (verify.py) measures polygons with its own code.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely import STRtree

TWO_PI = 2.0 * math.pi
ROUNDS = 3  # segment tests: zones measured one at a time along the segment before the rest at once
TREE_ABOVE = 64  # zones: beyond this many, segment candidates come from the STRtree ...
TREE_PAIRS = 1 << 14  # ... when the segments times the zones are more than this (a call costs)


@dataclass(frozen=True, eq=False)
class PolygonZone:
    """A polygon airspace in the plane: vertices counter-clockwise, clearance distance m."""

    name: str
    xy: np.ndarray  # (k, 2)
    margin: float  # the clearance distance the path keeps from the polygon (its margin)
    zone: int = -1  # its index in the plan's airspace order
    shape: shapely.Polygon = field(init=False, repr=False)

    def __post_init__(self):
        xy = np.asarray(self.xy, dtype=float)
        if _area2(xy) < 0:
            xy = xy[::-1].copy()
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "shape", shapely.Polygon(xy))

    def convex_vertices(self) -> list[int]:
        """Indices of the vertices where the boundary turns left (interior angle < pi): the
        only places a shortest path outside the polygon can touch it."""
        xy, n = self.xy, len(self.xy)
        out = []
        for i in range(n):
            a, b, c = xy[i - 1], xy[i], xy[(i + 1) % n]
            if (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) > 0:
                out.append(i)
        return out

    def normal_cone(self, i: int) -> tuple[float, float]:
        """(start angle, width) of the outward normals at vertex i: the directions in which
        the rounded polygon's arc about that vertex lies."""
        xy, n = self.xy, len(self.xy)
        a, b, c = xy[i - 1], xy[i], xy[(i + 1) % n]
        n_in = math.atan2(b[1] - a[1], b[0] - a[0]) - math.pi / 2  # outward normal of the incoming edge
        n_out = math.atan2(c[1] - b[1], c[0] - b[0]) - math.pi / 2
        return n_in % TWO_PI, (n_out - n_in) % TWO_PI

    def centre_radius(self) -> tuple[float, float, float]:
        """Centre of the vertices' bounding box and the radius about it enclosing the polygon."""
        lo, hi = self.xy.min(axis=0), self.xy.max(axis=0)
        c = 0.5 * (lo + hi)
        return float(c[0]), float(c[1]), float(np.max(np.hypot(*(self.xy - c).T)))


def _pt_seg(px, py, ax, ay, bx, by):
    """Distances from points p to segments ab (arrays broadcasting together)."""
    vx, vy = bx - ax, by - ay
    vv = vx * vx + vy * vy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.where(vv > 0, ((px - ax) * vx + (py - ay) * vy) / vv, 0.0), 0, 1)
    return np.hypot(px - ax - t * vx, py - ay - t * vy)


def _area2(xy: np.ndarray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


class PolygonSet:
    """The clearance tests on a problem's polygon zones (all with the same margin m)."""

    def __init__(self, zones: list[PolygonZone], eps: float, share: "PolygonSet | None" = None):
        """`share`: a set of the same tolerance and margin (some of the same zones) whose
        circles' blocked intervals, zone by zone, are reused (they depend on nothing else)."""
        self.zones = zones
        self.eps = eps
        self.margin = zones[0].margin if zones else 0.0
        same = share is not None and share.eps == eps and share.margin == self.margin
        self._intervals: dict = share._intervals if same else {}  # (zone, cx, cy, r) -> intervals
        self.reach = self.margin - eps  # closer than this is inside
        self.tree = STRtree([z.shape for z in zones])
        self._edges = [(z.xy, np.roll(z.xy, -1, axis=0)) for z in zones]
        # every zone's edges padded to one length (a repeated last vertex is a zero edge), and
        # each zone's bounding box grown by m: the vectorised tests' first, cheap filter
        k = max([len(z.xy) for z in zones] + [1])
        self.ax = np.array([np.pad(z.xy[:, 0], (0, k - len(z.xy)), mode="edge") for z in zones]).reshape(-1, k)
        self.ay = np.array([np.pad(z.xy[:, 1], (0, k - len(z.xy)), mode="edge") for z in zones]).reshape(-1, k)
        self.bx = np.array([np.pad(np.roll(z.xy[:, 0], -1), (0, k - len(z.xy)), mode="edge") for z in zones]
                           ).reshape(-1, k)
        self.by = np.array([np.pad(np.roll(z.xy[:, 1], -1), (0, k - len(z.xy)), mode="edge") for z in zones]
                           ).reshape(-1, k)
        # the padding repeats the closing edge, which changes no distance and, counted twice,
        # would flip the crossing number: it is masked there
        self.real = np.array([np.arange(k) < len(z.xy) for z in zones]).reshape(-1, k)
        lo = np.array([z.xy.min(axis=0) for z in zones]).reshape(-1, 2) - self.margin
        hi = np.array([z.xy.max(axis=0) for z in zones]).reshape(-1, 2) + self.margin
        self.bx0, self.by0, self.bx1, self.by1 = lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]
        self.box_tree = STRtree(shapely.box(self.bx0, self.by0, self.bx1, self.by1))
        cr = [z.centre_radius() for z in zones]
        self.dx, self.dy = np.array([c[0] for c in cr]), np.array([c[1] for c in cr])
        self.dr = np.array([c[2] for c in cr]) + self.margin  # the disc about each zone that holds it

    def __len__(self) -> int:
        return len(self.zones)

    # --- points, segments, discs -------------------------------------------------

    def points_clear(self, x, y) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return self.segments_clear(x, y, x, y)

    def inside(self, x, y) -> np.ndarray:
        """Points inside each zone's rounded polygon: shape + (zones,)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        out = np.zeros((x.size, len(self.zones)), dtype=bool)
        i, k = self._candidates(x.ravel(), y.ravel(), x.ravel(), y.ravel())
        hit = self._pairs_blocked(i, k, x.ravel(), y.ravel(), x.ravel(), y.ravel())
        out[i[hit], k[hit]] = True
        return out.reshape(x.shape + (len(self.zones),))

    def segments_clear(self, px, py, qx, qy) -> np.ndarray:
        """Segments p->q at least m - eps from every polygon, and not inside one."""
        px, py, qx, qy = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (px, py, qx, qy)))
        shape = px.shape
        px, py, qx, qy = (v.ravel() for v in (px, py, qx, qy))
        out = np.ones(px.size, dtype=bool)
        if not self.zones or px.size == 0:
            return out.reshape(shape)
        i, k = self._candidates(px, py, qx, qy)
        # of those, the pairs whose segment comes within the zone's enclosing disc
        vx, vy = qx[i] - px[i], qy[i] - py[i]
        wx, wy = self.dx[k] - px[i], self.dy[k] - py[i]
        vv = vx * vx + vy * vy
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(np.where(vv > 0, (wx * vx + wy * vy) / vv, 0.0), 0, 1)
        ex, ey = wx - t * vx, wy - t * vy
        near = ex * ex + ey * ey < self.dr[k] * self.dr[k]
        i, k, t = i[near], k[near], t[near]
        # most blocked segments are blocked by the first zone along them: the pairs are measured
        # in rounds by their zone's order along the segment, dropping segments already blocked
        order = np.lexsort((t, i))
        i, k = i[order], k[order]
        first = np.r_[0, np.flatnonzero(np.diff(i)) + 1]
        rank = np.arange(i.size) - np.repeat(first, np.diff(np.r_[first, i.size]))
        for r in range(ROUNDS + 1):
            sel = (rank == r) if r < ROUNDS else (rank >= r)
            sel &= out[i]
            if sel.any():
                out[i[sel][self._pairs_blocked(i[sel], k[sel], px, py, qx, qy)]] = False
        return out.reshape(shape)

    def _candidates(self, px, py, qx, qy, chunk: int = 1 << 22) -> tuple[np.ndarray, np.ndarray]:
        """(segment, zone) pairs whose bounding boxes overlap (the zone's grown by m):
        by broadcasting for a few zones or segments, through the STRtree for many."""
        x0, x1 = np.minimum(px, qx), np.maximum(px, qx)
        y0, y1 = np.minimum(py, qy), np.maximum(py, qy)
        if len(self.zones) > TREE_ABOVE and px.size * len(self.zones) > TREE_PAIRS:
            pairs = self.box_tree.query(shapely.box(x0, y0, x1, y1))
            return pairs[0], pairs[1]
        ii, kk = [], []
        step = max(1, chunk // max(1, len(self.zones)))
        for s in range(0, px.size, step):
            sl = slice(s, s + step)
            m = (x0[sl, None] <= self.bx1) & (x1[sl, None] >= self.bx0) & \
                (y0[sl, None] <= self.by1) & (y1[sl, None] >= self.by0)
            i, k = np.nonzero(m)
            ii.append(i + s), kk.append(k)
        return np.concatenate(ii), np.concatenate(kk)

    def _pairs_blocked(self, i, k, px, py, qx, qy) -> np.ndarray:
        """Per (segment i, zone k) pair: is the segment within m - eps of the polygon or
        inside it? Exact segment-segment distances (a proper crossing is distance 0)."""
        if i.size == 0:
            return np.zeros(0, dtype=bool)
        p_x, p_y, q_x, q_y = (v[i][:, None] for v in (px, py, qx, qy))
        a_x, a_y, b_x, b_y = self.ax[k], self.ay[k], self.bx[k], self.by[k]
        d = np.minimum(np.minimum(_pt_seg(p_x, p_y, a_x, a_y, b_x, b_y), _pt_seg(q_x, q_y, a_x, a_y, b_x, b_y)),
                       np.minimum(_pt_seg(a_x, a_y, p_x, p_y, q_x, q_y), _pt_seg(b_x, b_y, p_x, p_y, q_x, q_y)))
        o1 = (q_x - p_x) * (a_y - p_y) - (q_y - p_y) * (a_x - p_x)
        o2 = (q_x - p_x) * (b_y - p_y) - (q_y - p_y) * (b_x - p_x)
        o3 = (b_x - a_x) * (p_y - a_y) - (b_y - a_y) * (p_x - a_x)
        o4 = (b_x - a_x) * (q_y - a_y) - (b_y - a_y) * (q_x - a_x)
        cross = (o1 * o2 < 0) & (o3 * o4 < 0)
        near = ((d < self.reach) | cross).any(axis=1)
        # the start point inside the polygon (crossing number of its horizontal ray)
        straddle = ((a_y > p_y) != (b_y > p_y)) & self.real[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a_x + (p_y - a_y) * (b_x - a_x) / (b_y - a_y)
        odd = (straddle & (xc > p_x)).sum(axis=1) % 2 == 1
        return near | odd

    def discs_clear(self, cx, cy, r: float) -> np.ndarray:
        """Whole discs of radius r about (cx, cy) at least m from every polygon (a loiter)."""
        cx, cy = np.broadcast_arrays(np.asarray(cx, dtype=float), np.asarray(cy, dtype=float))
        out = np.ones(cx.size, dtype=bool)
        if self.zones and cx.size:
            pairs = self.tree.query(shapely.points(cx.ravel(), cy.ravel()), predicate="dwithin",
                                    distance=self.reach + r)
            out[np.unique(pairs[0])] = False
        return out.reshape(cx.shape)

    # --- arcs ----------------------------------------------------------------------

    def near(self, cx: float, cy: float, r: float) -> np.ndarray:
        """Zones that may meet the circle (its bounding box grown by the margin)."""
        if not self.zones:
            return np.zeros(0, dtype=int)
        g = r + self.margin
        return self.tree.query(shapely.box(cx - g, cy - g, cx + g, cy + g))

    def intervals(self, cx: float, cy: float, r: float) -> list[tuple[float, float]]:
        """CCW angular intervals (lo, length) of the circle inside some rounded polygon."""
        out = []
        for k in self.near(cx, cy, r):
            key = (self.zones[k], cx, cy, r)
            got = self._intervals.get(key)
            if got is None:
                got = self._intervals[key] = self._zone_intervals(int(k), cx, cy, r)
            out += got
        return out

    def _zone_intervals(self, k: int, cx: float, cy: float, r: float) -> list[tuple[float, float]]:
        a, b = self._edges[k]
        m, eps = self.margin, self.eps
        crit = []
        # crossings with the vertex circles (radius m)
        dx, dy = a[:, 0] - cx, a[:, 1] - cy
        d = np.hypot(dx, dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_h = (r * r + d * d - m * m) / (2 * r * d)
        ok = np.abs(cos_h) < 1
        h, psi = np.arccos(np.clip(cos_h[ok], -1, 1)), np.arctan2(dy[ok], dx[ok])
        crit += [psi - h, psi + h]
        # crossings with each edge's line and its two offset lines
        t = b - a
        ln = np.hypot(t[:, 0], t[:, 1])
        nx, ny = t[:, 1] / ln, -t[:, 0] / ln  # outward normal (counter-clockwise polygon)
        alpha = np.arctan2(ny, nx)
        base = (cx - a[:, 0]) * nx + (cy - a[:, 1]) * ny
        for s in (-m, 0.0, m):
            c = (s - base) / r
            ok = np.abs(c) < 1
            g = np.arccos(c[ok])
            crit += [alpha[ok] - g, alpha[ok] + g]
        ang = np.sort(np.mod(np.concatenate(crit), TWO_PI)) if crit else np.zeros(0)
        if ang.size == 0:
            ang = np.array([0.0])
        nxt = np.append(ang[1:], ang[0] + TWO_PI)
        mid = 0.5 * (ang + nxt)
        inside = self._inside_zone(k, cx + r * np.cos(mid), cy + r * np.sin(mid))
        if inside.all():
            return [(0.0, TWO_PI)]
        # merge runs of blocked sub-arcs, starting after a free one (the runs may wrap past 0),
        # then shrink each by eps at both ends: touching is allowed
        order = np.roll(np.arange(ang.size), -int(np.flatnonzero(~inside)[0]))
        out, lo, length, shrink = [], 0.0, 0.0, eps / r
        for j in list(order) + [order[0]]:
            if inside[j]:
                lo, length = (ang[j], 0.0) if length == 0.0 else (lo, length)
                length += nxt[j] - ang[j]
            elif length > 0.0:
                if length > 2 * shrink:
                    out.append((float((lo + shrink) % TWO_PI), float(length - 2 * shrink)))
                length = 0.0
        return out

    def _inside_zone(self, k: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Points within m - eps of zone k's polygon, or inside it (exact distances)."""
        a, b = self._edges[k]
        px, py = x[:, None], y[:, None]
        vx, vy = (b - a)[:, 0], (b - a)[:, 1]
        wx, wy = px - a[:, 0], py - a[:, 1]
        t = np.clip((wx * vx + wy * vy) / (vx * vx + vy * vy), 0, 1)
        dist = np.hypot(wx - t * vx, wy - t * vy).min(axis=1)
        # crossing number: edges straddling the point's horizontal, crossed to its right
        ay, by = a[:, 1], b[:, 1]
        straddle = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[:, 0] + (py - ay) * vx / (by - ay)
        odd = (straddle & (xc > px)).sum(axis=1) % 2 == 1
        return odd | (dist < self.reach)
