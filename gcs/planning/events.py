"""Where the shortest admissible length L(T) can jump, and how fast it moves in between.

The target moves on a line, G(T) = P + V T. The graph (its nodes, Dijkstra distances and
edges) does not depend on T; only the ending from a node to G does. Each ending (a C S
line or a C C turn from one node) has a length continuous in G, and its admissibility
changes only where one of its pieces starts or stops touching a clearance boundary, or
where the ending itself appears or ends. Every such place is G on a line or a circle
that does not depend on T, so its times are roots of a linear or quadratic equation:

- G on a clearance circle, a polygon vertex's clearance circle or an edge's offset line
  (the target entering or leaving an airspace);
- G on the circle of radius rho or rho + 2R about a circle of the graph (a C S ending
  needs G outside the circle, a C C ending G in that annulus; inside a start circle only
  a C C reaches it);
- G on a common tangent of a graph circle and a clearance circle (the final line grazing
  an airspace: G entering or leaving its shadow), on the tangent ray at the ends of a
  circle's blocked intervals (the final line's start entering one), and on the tangent
  ray at a node (the first arc wrapping from 2 pi to 0);
- for C C endings, G on the R circle about a fixed second-circle centre Q: where the
  switch point reaches a node or a blocked interval's end (Q at that angle), and where
  the second circle touches a clearance circle or offset line (Q at distance R +- rc).

The set is a superset (some of these change nothing); only events inside the interval
searched are kept. Between two consecutive events every admissible ending stays
admissible, and at an event L is no higher than on either side (admissibility is closed:
touching is allowed), so L at the event bounds both neighbouring intervals.

Rates between events (still air): a C S ending's length has gradient the unit vector
along its final line, so it moves at most V_T; a C C ending's gradient g satisfies
g . h_S = g . h_G = 1 (h_S, h_G: headings at the switch and at G), so |g| = 1/|cos(v/2)|
for a second arc v, unbounded at v = pi (the annulus's outer edge). Instead of a rate,
its variation over an interval is bounded exactly: writing G in polar form (beta, dist)
about the circle's centre, the switch angle is beta +- gamma(dist) and the second arc
v(dist), so a C C length varies by at most rho (|d beta| + |d gamma|) + R |d v|, with the
ranges of gamma and v taken over the range of dist on the interval (`cc_variation`).
In wind each cost is V_P x a flight time: the bounds are scaled by the largest cost per
ground length, V_P / Vg_min, and the heading sensitivity of the line's ground speed.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.planning.graph import Graph, Problem, ground_speeds

TWO_PI = 2.0 * math.pi


def _circle_times(prob: Problem, cx, cy, r, t0: float, t1: float) -> np.ndarray:
    """Times in [t0, t1] at which the target is on the circles (arrays)."""
    vx, vy = prob.tvx, prob.tvy
    a = vx * vx + vy * vy
    if a == 0:
        return np.empty(0)
    wx, wy = prob.tx - np.asarray(cx, dtype=float), prob.ty - np.asarray(cy, dtype=float)
    b = wx * vx + wy * vy
    disc = b * b - a * (wx * wx + wy * wy - np.asarray(r, dtype=float) ** 2)
    ok = disc >= 0
    s = np.sqrt(np.where(ok, disc, 0.0))
    t = np.concatenate([((-b - s) / a)[ok], ((-b + s) / a)[ok]])
    return t[(t >= t0) & (t <= t1)]


def _line_times(prob: Problem, px, py, ux, uy, t0: float, t1: float, ahead: bool = False) -> np.ndarray:
    """Times in [t0, t1] at which the target crosses the lines through p along u; with
    `ahead` only where it is on the ray from p along u."""
    px, py, ux, uy = (np.asarray(v, dtype=float) for v in (px, py, ux, uy))
    den = prob.tvx * uy - prob.tvy * ux
    ok = den != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -((prob.tx - px) * uy - (prob.ty - py) * ux) / np.where(ok, den, 1.0)
    if ahead:
        gx, gy = prob.target_at(t)
        ok &= (gx - px) * ux + (gy - py) * uy >= 0
    t = t[ok]
    return t[(t >= t0) & (t <= t1)]


def _discs(prob: Problem):
    """Clearance circles: circle airspaces (rc) and every polygon vertex (margin)."""
    xs = [o.cx for o in prob.obstacles] + [v[0] for z in prob.polygons for v in z.xy]
    ys = [o.cy for o in prob.obstacles] + [v[1] for z in prob.polygons for v in z.xy]
    rs = [o.rc for o in prob.obstacles] + [z.margin for z in prob.polygons for _ in z.xy]
    return np.array(xs, dtype=float), np.array(ys, dtype=float), np.array(rs, dtype=float)


def _offset_lines(prob: Problem):
    """Polygon edges as (point, unit direction, margin) rows."""
    rows = []
    for z in prob.polygons:
        b = np.roll(z.xy, -1, axis=0)
        u = b - z.xy
        n = np.hypot(u[:, 0], u[:, 1])
        u = u / np.where(n > 0, n, 1.0)[:, None]
        rows += [(a[0], a[1], e[0], e[1], z.margin) for a, e in zip(z.xy, u)]
    return np.array(rows, dtype=float).reshape(-1, 5)


def goal_circles(graph: Graph) -> np.ndarray:
    """The circles some goal node is on: the only ones an ending leaves from."""
    return np.unique(graph.node_circle[graph.gnodes])


def annulus_entered(prob: Problem, cx, cy, rho) -> np.ndarray:
    """Whether the target's track (as a whole line) comes within rho + 2R of each centre:
    the circles a C C ending can leave from at some time."""
    vv = prob.tvx * prob.tvx + prob.tvy * prob.tvy
    if vv == 0:
        return np.zeros(np.shape(cx), dtype=bool)
    wx, wy = prob.tx - cx, prob.ty - cy
    with np.errstate(invalid="ignore", over="ignore"):
        miss2 = wx * wx + wy * wy - (wx * prob.tvx + wy * prob.tvy) ** 2 / vv  # squared closest approach
        far = miss2 > (rho + 2 * prob.rmin) ** 2 * (1 + 1e-9)
    return ~far  # kept where rounding cannot tell


def event_times(prob: Problem, graph: Graph, t0: float, t1: float) -> np.ndarray:
    """Sorted distinct times in [t0, t1] at which L(T) may jump (module docstring)."""
    if prob.vt == 0 or t1 < t0:
        return np.empty(0)
    R = prob.rmin
    out = []
    ox, oy, orc = _discs(prob)
    lines = _offset_lines(prob)
    out.append(_circle_times(prob, ox, oy, orc, t0, t1))
    for s in (1.0, -1.0) if lines.size else ():  # the target at distance m from an edge's line
        px, py = lines[:, 0] - s * lines[:, 4] * lines[:, 3], lines[:, 1] + s * lines[:, 4] * lines[:, 2]
        out.append(_line_times(prob, px, py, lines[:, 2], lines[:, 3], t0, t1))
    ks = goal_circles(graph)
    cx, cy, rho, d = graph.cx[ks], graph.cy[ks], graph.cr[ks], graph.cd[ks]
    out.append(_circle_times(prob, cx, cy, rho, t0, t1))
    near = annulus_entered(prob, cx, cy, rho)  # the C C events only about these
    out.append(_circle_times(prob, cx[near], cy[near], rho[near] + 2 * R, t0, t1))
    # the final line grazing a clearance circle: common tangents of (circle, disc), G beyond the disc
    if ox.size and ks.size:
        c_x, c_y, c_r, c_d = (v[:, None] for v in (cx, cy, rho, d))
        dx, dy = ox[None, :] - c_x, oy[None, :] - c_y
        dist = np.hypot(dx, dy)
        delta = np.arctan2(dy, dx)
        for s2 in (1.0, -1.0):
            k = s2 * orc[None, :] - c_r
            with np.errstate(divide="ignore", invalid="ignore"):
                ok = (dist > 0) & (np.abs(k) <= dist)
                half = np.arccos(np.clip(k / np.where(dist > 0, dist, 1.0), -1.0, 1.0))
            for sa in (1.0, -1.0):
                a = delta + sa * half
                nx, ny = np.cos(a), np.sin(a)
                # tangent points: T1 = C - r n (n . C - c = r), T2 = O - s2 rc n
                t1x, t1y = c_x - c_r * nx, c_y - c_r * ny
                t2x, t2y = ox[None, :] - s2 * orc[None, :] * nx, oy[None, :] - s2 * orc[None, :] * ny
                ux, uy = -ny, nx  # along the line; the circle's own direction at T1 decides the sense
                hx, hy = -c_d * (t1y - c_y), c_d * (t1x - c_x)
                sense = np.where(ux * hx + uy * hy >= 0, 1.0, -1.0)
                ux, uy = ux * sense, uy * sense
                beyond = (t2x - t1x) * ux + (t2y - t1y) * uy >= 0
                sel = ok & beyond
                out.append(_line_times(prob, t2x[sel], t2y[sel], ux[sel], uy[sel], t0, t1, ahead=True))
    # tangent rays at blocked-interval ends and at the nodes (a first arc wrapping)
    phis, cs = [], []
    b_lo, b_len = graph.b_lo[ks], graph.b_len[ks]
    has = b_len > 0
    for ends in (b_lo, b_lo + b_len):
        rows, cols = np.nonzero(has)
        phis.append(ends[rows, cols])
        cs.append(ks[rows])
    nodes_on = np.isin(graph.node_circle[graph.gnodes], ks)
    phis.append(graph.node_phi[graph.gnodes][nodes_on])
    cs.append(graph.node_circle[graph.gnodes][nodes_on])
    phi, c = np.concatenate(phis), np.concatenate(cs).astype(int)
    px, py = graph.cx[c] + graph.cr[c] * np.cos(phi), graph.cy[c] + graph.cr[c] * np.sin(phi)
    ux, uy = -graph.cd[c] * np.sin(phi), graph.cd[c] * np.cos(phi)
    out.append(_line_times(prob, px, py, ux, uy, t0, t1, ahead=True))
    # C C: the second circle's centre Q on the circle (C, rho + R) at those angles
    cc = np.isin(c, ks[near])
    c, phi = c[cc], phi[cc]
    big = graph.cr[c] + R
    out.append(_circle_times(prob, graph.cx[c] + big * np.cos(phi), graph.cy[c] + big * np.sin(phi), R, t0, t1))
    if near.any():
        out.append(_second_arc_contacts(prob, cx[near], cy[near], rho[near], ox, oy, orc, lines, t0, t1))
    t = np.concatenate(out)
    return np.unique(t[np.isfinite(t)])


def _second_arc_contacts(prob, cx, cy, rho, ox, oy, orc, lines, t0, t1) -> np.ndarray:
    """C C endings: G where the second circle (radius R, centre Q on the circle (C, rho + R))
    touches a clearance circle (|Q - O| = R +- rc) or an edge's offset line."""
    R = prob.rmin
    big = rho + R
    qs = []
    if ox.size and cx.size:
        c_x, c_y, c_b = cx[:, None], cy[:, None], big[:, None]
        dx, dy = ox[None, :] - c_x, oy[None, :] - c_y
        dist = np.hypot(dx, dy)
        delta = np.arctan2(dy, dx)
        for rq in (R + orc, np.abs(R - orc)):
            with np.errstate(divide="ignore", invalid="ignore"):
                cos_a = (c_b * c_b + dist * dist - rq[None, :] ** 2) / (2 * c_b * dist)
            ok = (dist > 0) & (np.abs(cos_a) <= 1)
            a = np.arccos(np.clip(np.where(ok, cos_a, 1.0), -1, 1))
            for s in (1.0, -1.0):
                ang = (delta + s * a)[ok]
                qs.append((np.broadcast_to(c_x, ok.shape)[ok] + np.broadcast_to(c_b, ok.shape)[ok] * np.cos(ang),
                           np.broadcast_to(c_y, ok.shape)[ok] + np.broadcast_to(c_b, ok.shape)[ok] * np.sin(ang)))
    if lines.size and cx.size:
        px, py, ux, uy, m = (lines[:, i][None, :] for i in range(5))
        nx, ny = -uy, ux
        c_x, c_y, c_b = cx[:, None], cy[:, None], big[:, None]
        foot = (c_x - px) * nx + (c_y - py) * ny  # signed distance of C from the edge's line
        along = (c_x - px) * ux + (c_y - py) * uy
        for off in (R + m, R - m, -R + m, -R - m):
            h = off - foot  # Q = C + h n + s w u with |Q - C| = big
            w2 = c_b * c_b - h * h
            ok = np.broadcast_to(w2 >= 0, h.shape)
            w = np.sqrt(np.where(w2 >= 0, w2, 0.0))
            for s in (1.0, -1.0):
                qx = px + (along + s * w) * ux + off * nx
                qy = py + (along + s * w) * uy + off * ny
                qs.append((np.broadcast_to(qx, ok.shape)[ok], np.broadcast_to(qy, ok.shape)[ok]))
    if not qs:
        return np.empty(0)
    qx = np.concatenate([q[0] for q in qs])
    qy = np.concatenate([q[1] for q in qs])
    return _circle_times(prob, qx, qy, R, t0, t1)


# --- rate bounds between events --------------------------------------------------

def line_rate(prob: Problem) -> float:
    """Bound on |dL/dT| of a C S ending: V_T in still air; in wind V_T x the largest
    |grad (V_P l / Vg(theta))| = V_P / Vg sqrt(1 + (Vg' / Vg)^2) over courses."""
    if prob.wind is None:
        return prob.vt
    k = prob.wind.ratio
    g_min = 1.0 - k
    dg = k * (1.0 + k / math.sqrt(1.0 - k * k))  # |d(Vg/Va)/d theta| at most
    return prob.vt / g_min * math.sqrt(1.0 + (dg / g_min) ** 2)


class Variation:
    """How much a C C ending's length can vary over time intervals (module docstring)."""

    def __init__(self, prob: Problem, graph: Graph):
        ks = goal_circles(graph)
        self.prob = prob
        # only the circles whose C C annulus the target's track enters at all
        cx, cy, rho = graph.cx[ks], graph.cy[ks], graph.cr[ks]
        keep = annulus_entered(prob, cx, cy, rho)
        self.cx, self.cy, self.rho = cx[keep][:, None], cy[keep][:, None], rho[keep][:, None]
        self.scale = 1.0 if prob.wind is None else 1.0 / ground_speeds(prob)[0] * prob.vp
        self.shift = 0.0 if prob.wind is None else 2.0  # in wind an arc shifted along its circle costs more

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The largest variation of any C C ending over each interval [a, b] (arrays)."""
        prob, R = self.prob, self.prob.rmin
        if self.cx.size == 0:
            return np.zeros(np.shape(a))
        ax, ay = prob.target_at(a[None, :])
        bx, by = prob.target_at(b[None, :])
        da = np.hypot(ax - self.cx, ay - self.cy)
        db = np.hypot(bx - self.cx, by - self.cy)
        vv = prob.tvx ** 2 + prob.tvy ** 2
        tc = -((prob.tx - self.cx) * prob.tvx + (prob.ty - self.cy) * prob.tvy) / vv
        cx_, cy_ = prob.target_at(tc)
        dc = np.hypot(cx_ - self.cx, cy_ - self.cy)
        inner = (tc > a[None, :]) & (tc < b[None, :])
        lo = np.where(inner, dc, np.minimum(da, db))
        hi = np.maximum(da, db)
        rho = self.rho
        outer = rho + 2 * R
        near = (hi >= rho) & (lo <= outer)
        lo, hi = np.clip(lo, rho, outer), np.clip(hi, rho, outer)
        big = rho + R

        def gamma(x):
            return np.arccos(np.clip((big * big + x * x - R * R) / (2 * big * x), -1.0, 1.0))

        def second(x):
            return np.arccos(np.clip((big * big + R * R - x * x) / (2 * big * R), -1.0, 1.0))

        star = np.sqrt(rho * rho + 2 * rho * R)  # gamma is largest there
        g_lo, g_hi = gamma(lo), gamma(hi)
        g_max = np.where((lo < star) & (star < hi), gamma(np.broadcast_to(star, lo.shape)), np.maximum(g_lo, g_hi))
        d_gamma = g_max - np.minimum(g_lo, g_hi)
        d_v = np.abs(second(hi) - second(lo))
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_b = ((ax - self.cx) * (bx - self.cx) + (ay - self.cy) * (by - self.cy)) / (da * db)
        d_beta = np.arccos(np.clip(np.where(np.isfinite(cos_b), cos_b, -1.0), -1.0, 1.0))
        w = self.scale * (rho * (d_beta + d_gamma) + R * (d_v + self.shift * (d_beta + d_gamma)))
        return np.where(near, w, 0.0).max(axis=0)


def excluded(vp: float, k: float, a, b, la, lb, w) -> np.ndarray:
    """Intervals [a, b] (arrays) on which L(T) > V_P T is certain, from L's values at the
    ends (la, lb; inf where there is no path), the C S rate bound k and the C C variation w:
    L(t) >= max(L(a) - k (t - a), L(b) - k (b - t)) - w there, a convex bound whose least
    margin over V_P t is at an end or where its two lines cross."""
    a, b, la, lb, w = (np.asarray(v, dtype=float) for v in (a, b, la, lb, w))

    def margin(t):
        with np.errstate(invalid="ignore"):
            low = np.maximum(la - k * (t - a), lb - k * (b - t)) - w
        return low - vp * t

    ok = (margin(a) > 0) & (margin(b) > 0)
    if k > 0:
        with np.errstate(invalid="ignore"):
            star = np.clip((la - lb + k * (a + b)) / (2 * k), a, b)
        star = np.where(np.isfinite(star), star, b)
        ok &= margin(star) > 0
    return ok | (np.isinf(la) & np.isinf(lb))
