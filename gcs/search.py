"""Global search over the discrete structure of intercept paths.

A path is: an arc on one of the two start turning circles, tangent lines between
directed obstacle circles with arcs along them, and a final tangent line to the
meeting point. All such paths form a graph whose nodes are the points where a path
joins a directed circle; the part that does not depend on the meeting point is
solved once with Dijkstra. The shortest admissible length L(T) to the target's
position at time T is then evaluated for many T at once (numpy), and the earliest T
with L(T) <= V_P T is bracketed on a grid and refined on the fixed structure.

`avoid` mode uses every tangent between any circles (wrapping only what is in the
way, in any order); `tour` mode only the layered tangents start -> airspace 1 -> ...
-> airspace n -> target, so the same machinery finds the best of all 2^(n+1) turn
combinations. Every line and arc is checked against every airspace in both modes.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InfeasibleError
from .geometry import (TWO_PI, Arc, Circle, Line, Piece, point_segment_distance,
                       tangent_circles, tangent_to_point, turning_circle, wrap)

GRID_MIN, GRID_MAX = 64, 4096
CHUNK = 128
REFINE_LEVELS, REFINE_POINTS = 4, 17


@dataclass(frozen=True)
class Obstacle:
    cx: float
    cy: float
    rho: float  # radius the path follows around it: max(clearance, R_min)
    rc: float  # clearance radius: airspace radius + margin
    name: str
    r: float = 0.0  # the airspace's own radius (without margin)


@dataclass
class Problem:
    """A planar intercept problem in consistent units (plane units, seconds)."""

    x0: float
    y0: float
    theta0: float
    vp: float
    rmin: float
    tx: float
    ty: float
    tvx: float
    tvy: float
    obstacles: list[Obstacle]
    mode: str = "avoid"
    horizon: float | None = None

    @property
    def vt(self) -> float:
        return math.hypot(self.tvx, self.tvy)

    def target_at(self, t):
        return self.tx + self.tvx * t, self.ty + self.tvy * t

    @property
    def scale(self) -> float:
        return max([self.rmin] + [o.rho for o in self.obstacles])


@dataclass(frozen=True)
class Edge:
    a: int
    b: int
    phi_exit: float  # angular position where the line leaves circle a
    phi_entry: float  # where it joins circle b
    length: float


@dataclass
class Route:
    """Directed circles visited, in order: the start circle, then obstacle circles."""

    circles: tuple[int, ...]


def snap_sweep(sw: float) -> float:
    # A zero-length arc must not turn into a full loop through rounding.
    return 0.0 if sw > TWO_PI - 1e-9 else sw


def blocked_intervals(c: Circle, obstacles: list[Obstacle], skip: int | None, eps: float):
    """CCW angular intervals (lo, length) of circle c inside some obstacle's clearance circle."""
    out = []
    for j, o in enumerate(obstacles):
        if j == skip:
            continue
        dist = math.hypot(o.cx - c.cx, o.cy - c.cy)
        if dist >= c.r + o.rc - eps or dist + o.rc <= c.r + eps:
            continue  # apart, or the obstacle lies inside the circle
        if dist + c.r <= o.rc + eps:
            out.append((0.0, TWO_PI))  # the whole circle is inside
            continue
        cos_a = (c.r * c.r + dist * dist - o.rc * o.rc) / (2 * c.r * dist)
        half = math.acos(max(-1.0, min(1.0, cos_a)))
        shrink = eps / c.r  # touching is allowed
        if half > shrink:
            psi = math.atan2(o.cy - c.cy, o.cx - c.cx)
            out.append((wrap(psi - half + shrink), 2 * (half - shrink)))
    return out


def arc_clear(blocked, phi_from: float, sweep: float, d: int) -> bool:
    lo = phi_from if d > 0 else wrap(phi_from - sweep)
    for b_lo, b_len in blocked:
        if b_len >= TWO_PI or wrap(b_lo - lo) < sweep or wrap(lo - b_lo) < b_len:
            return False
    return True


class Graph:
    """Tangent graph of a problem, with Dijkstra distances from the start pose."""

    def __init__(self, prob: Problem):
        self.prob = prob
        self.eps = 1e-9 * prob.scale
        obs = prob.obstacles
        n = len(obs)
        self.circles: list[Circle] = [
            turning_circle(prob.x0, prob.y0, prob.theta0, prob.rmin, d) for d in (1, -1)]
        self.obstacle_of: list[int | None] = [None, None]
        for i, o in enumerate(obs):
            for d in (1, -1):
                self.circles.append(Circle(o.cx, o.cy, o.rho, d))
                self.obstacle_of.append(i)
        self.blocked = [blocked_intervals(c, obs, self.obstacle_of[k], self.eps)
                        for k, c in enumerate(self.circles)]
        tour = prob.mode == "tour"
        self._vectorise()
        self._build_edges(tour)
        # Circles the final line may leave from.
        if tour and n:
            self.goal_circles = [k for k, i in enumerate(self.obstacle_of) if i == n - 1]
        else:
            self.goal_circles = list(range(len(self.circles)))
        self._dijkstra()

    def line_clear(self, p, q) -> bool:
        return all(point_segment_distance(o.cx, o.cy, *p, *q) >= o.rc - self.eps
                   for o in self.prob.obstacles)

    def _build_edges(self, tour: bool):
        """All tangent lines between directed circles that are clear of every airspace."""
        n_c = len(self.circles)
        obs_of = np.array([-1 if i is None else i for i in self.obstacle_of])
        a, b = (v.ravel() for v in np.meshgrid(np.arange(n_c), np.arange(n_c), indexing="ij"))
        keep = (obs_of[b] >= 0) & (obs_of[b] != obs_of[a])
        if tour:  # start -> airspace 1 -> airspace 2 ...; the start's index is -1
            keep &= obs_of[b] == obs_of[a] + 1
        a, b = a[keep], b[keep]
        cx, cy, r, d = self.cx, self.cy, self.cr, self.cd
        dx, dy = cx[b] - cx[a], cy[b] - cy[a]
        dist = np.hypot(dx, dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(dist > 0, (d[a] * r[a] - d[b] * r[b]) / dist, 2.0)
        ok = np.abs(s) <= 1.0
        s = np.clip(s, -1.0, 1.0)
        theta = np.arctan2(dy, dx) + np.arcsin(s)
        sin, cos = np.sin(theta), np.cos(theta)
        px, py = cx[a] + d[a] * r[a] * sin, cy[a] - d[a] * r[a] * cos
        qx, qy = cx[b] + d[b] * r[b] * sin, cy[b] - d[b] * r[b] * cos
        length = dist * np.sqrt(1.0 - s * s)
        if len(self.ox):
            ok &= self._segments_clear(px, py, qx, qy)
        idx = np.flatnonzero(ok)
        phi_exit = np.arctan2(py - cy[a], px - cx[a])
        phi_entry = np.arctan2(qy - cy[b], qx - cx[b])
        self.edges = [Edge(int(a[i]), int(b[i]), float(phi_exit[i]), float(phi_entry[i]), float(length[i]))
                      for i in idx]
        self.out = [[] for _ in self.circles]
        for e, edge in enumerate(self.edges):
            self.out[edge.a].append(e)
        # per circle, its out-edges as arrays for vectorised relaxation
        self._out_arr = []
        for k in range(n_c):
            es = np.array(self.out[k], dtype=int)
            self._out_arr.append((es, np.array([self.edges[e].phi_exit for e in es]),
                                  np.array([self.edges[e].length for e in es])))

    def _dijkstra(self):
        phi0 = [c.angle_of(self.prob.x0, self.prob.y0) for c in self.circles[:2]]
        n_nodes = 2 + len(self.edges)
        self.node_circle = np.array([0, 1] + [e.b for e in self.edges], dtype=int)
        self.node_phi = np.array(phi0 + [e.phi_entry for e in self.edges])
        dist = np.full(n_nodes, np.inf)
        pred = np.full(n_nodes, -1, dtype=int)
        dist[0] = dist[1] = 0.0
        done = np.zeros(n_nodes, dtype=bool)
        heap = [(0.0, 0), (0.0, 1)]
        while heap:
            du, u = heapq.heappop(heap)
            if done[u]:
                continue
            done[u] = True
            a = self.node_circle[u]
            es, pe, ln = self._out_arr[a]
            if es.size == 0:
                continue
            dirn, phi_u = self.cd[a], self.node_phi[u]
            sw = np.mod(dirn * (pe - phi_u), TWO_PI)
            sw = np.where(sw > TWO_PI - 1e-9, 0.0, sw)
            clear = self._arcs_clear(a, phi_u, sw)
            nd = du + self.cr[a] * sw + ln
            v = es + 2
            better = clear & (nd < dist[v])
            for vi, di in zip(v[better], nd[better]):
                dist[vi], pred[vi] = di, u
                heapq.heappush(heap, (float(di), int(vi)))
        self.dist = dist
        self.pred = pred.tolist()
        goal = np.zeros(len(self.circles), dtype=bool)
        goal[self.goal_circles] = True
        self.gnodes = np.flatnonzero(np.isfinite(self.dist) & goal[self.node_circle])

    def _arcs_clear(self, k: int, phi_from: float, sweeps: np.ndarray) -> np.ndarray:
        """Arcs on circle k from phi_from with the given sweeps: clear of airspaces?"""
        bl = self.blocked[k]
        if not bl:
            return np.ones(sweeps.shape, dtype=bool)
        lo = phi_from if self.cd[k] > 0 else np.mod(phi_from - sweeps, TWO_PI)
        ok = np.ones(sweeps.shape, dtype=bool)
        for b_lo, b_len in bl:
            if b_len >= TWO_PI:
                return np.zeros(sweeps.shape, dtype=bool)
            ok &= ~((np.mod(b_lo - lo, TWO_PI) < sweeps) | (np.mod(lo - b_lo, TWO_PI) < b_len))
        return ok

    def _vectorise(self):
        c = self.circles
        self.cx = np.array([k.cx for k in c])
        self.cy = np.array([k.cy for k in c])
        self.cr = np.array([k.r for k in c])
        self.cd = np.array([k.d for k in c], dtype=float)
        nb = max([1] + [len(b) for b in self.blocked])
        self.b_lo = np.zeros((len(c), nb))
        self.b_len = np.zeros((len(c), nb))
        for k, bl in enumerate(self.blocked):
            for j, (lo, ln) in enumerate(bl):
                self.b_lo[k, j], self.b_len[k, j] = lo, ln
        o = self.prob.obstacles
        self.ox = np.array([k.cx for k in o])
        self.oy = np.array([k.cy for k in o])
        self.orc = np.array([k.rc for k in o])

    # --- lengths to many meeting points at once --------------------------------

    def lengths_to(self, gx: np.ndarray, gy: np.ndarray):
        """Shortest admissible length to each point, with the node it is reached from.

        Returns (length, node, circle); length is inf where no admissible path exists
        or the point itself lies inside an airspace's clearance circle.
        """
        gx, gy = np.atleast_1d(gx), np.atleast_1d(gy)
        cx, cy, r, d = (v[:, None] for v in (self.cx, self.cy, self.cr, self.cd))
        dx, dy = gx[None, :] - cx, gy[None, :] - cy
        dist = np.hypot(dx, dy)
        ok = dist >= r * (1 - 1e-12)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.clip(np.where(dist > 0, d * r / dist, 0.0), -1.0, 1.0)
        theta = np.arctan2(dy, dx) + np.arcsin(s)
        px, py = cx + d * r * np.sin(theta), cy - d * r * np.cos(theta)
        line = np.sqrt(np.maximum(dist * dist - r * r, 0.0))
        if len(self.ox):
            ok &= self._segments_clear(px, py, gx[None, :], gy[None, :])
        phi_exit = np.mod(theta - d * (math.pi / 2), TWO_PI)

        nodes = self.gnodes
        nc = self.node_circle[nodes]
        nphi = self.node_phi[nodes][:, None]
        ndir = self.cd[nc][:, None]
        pe = phi_exit[nc]
        sw = np.mod(ndir * (pe - nphi), TWO_PI)
        sw = np.where(sw > TWO_PI - 1e-9, 0.0, sw)
        lo = np.where(ndir > 0, nphi, np.mod(pe, TWO_PI))
        blo, bln = self.b_lo[nc][:, None, :], self.b_len[nc][:, None, :]
        hit = (np.mod(blo - lo[..., None], TWO_PI) < sw[..., None]) | \
              (np.mod(lo[..., None] - blo, TWO_PI) < bln) | (bln >= TWO_PI)
        hit &= bln > 0
        valid = ok[nc] & ~hit.any(axis=2)
        total = np.where(valid, self.dist[nodes][:, None] + self.cr[nc][:, None] * sw + line[nc], np.inf)
        if total.shape[0] == 0:
            inf = np.full(gx.shape, np.inf)
            return inf, np.full(gx.shape, -1), np.full(gx.shape, -1)
        best = np.argmin(total, axis=0)
        length = total[best, np.arange(gx.size)]
        if len(self.ox):
            inside = (np.hypot(gx[:, None] - self.ox, gy[:, None] - self.oy) < self.orc - self.eps).any(axis=1)
            length = np.where(inside, np.inf, length)
        return length, nodes[best], nc[best]

    def _segments_clear(self, px, py, qx, qy):
        """Segments p->q (arrays of any shape) clear of every obstacle's clearance circle?"""
        vx, vy = qx - px, qy - py
        vv = vx * vx + vy * vy
        shape = (1,) * np.ndim(px) + (-1,)
        ox, oy, rc = (a.reshape(shape) for a in (self.ox, self.oy, self.orc))
        wx, wy = ox - px[..., None], oy - py[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(np.where(vv[..., None] > 0, (wx * vx[..., None] + wy * vy[..., None]) / vv[..., None], 0.0), 0, 1)
        dist = np.hypot(wx - t * vx[..., None], wy - t * vy[..., None])
        return (dist >= rc - self.eps).all(axis=-1)

    def route_to(self, node: int, circle: int) -> Route:
        chain = []
        u = node
        while u >= 0:
            chain.append(int(self.node_circle[u]))
            u = self.pred[u]
        chain.reverse()
        return Route(tuple(chain))


# --- one fixed structure ---------------------------------------------------------

def build_path(prob: Problem, graph: Graph, route: Route, gx: float, gy: float) -> list[Piece] | None:
    """The path along a fixed sequence of directed circles to the point (gx, gy)."""
    circles = [graph.circles[k] for k in route.circles]
    pieces: list[Piece] = []
    cur = circles[0]
    phi = cur.angle_of(prob.x0, prob.y0)
    role = "start-turn"
    for k, nxt in zip(route.circles[1:], circles[1:]):
        t = tangent_circles(cur, nxt)
        if t is None:
            return None
        pieces.append(_arc(cur, phi, cur.angle_of(*t.start), role, graph, route, pieces))
        pieces.append(Line(t.start, t.end))
        cur, phi, role = nxt, nxt.angle_of(*t.end), "airspace"
    t = tangent_to_point(cur, gx, gy)
    if t is None:
        return None
    pieces.append(_arc(cur, phi, cur.angle_of(*t.start), role, graph, route, pieces))
    pieces.append(Line(t.start, t.end))
    return pieces


def _arc(c: Circle, phi_from: float, phi_to: float, role, graph, route, pieces) -> Arc:
    k = route.circles[len(pieces) // 2]
    return Arc(c, phi_from, snap_sweep(c.sweep(phi_from, phi_to)), role, graph.obstacle_of[k])


def path_clear(graph: Graph, pieces: list[Piece]) -> bool:
    for p in pieces:
        if isinstance(p, Line):
            if not graph.line_clear(p.start, p.end):
                return False
        else:
            k = graph.circles.index(p.circle)
            if not arc_clear(graph.blocked[k], p.phi0, p.sweep, p.circle.d):
                return False
    return True


# --- earliest intercept -----------------------------------------------------------

@dataclass
class Solution:
    time: float
    route: Route
    pieces: list[Piece]
    length: float
    slack: float  # V_P T - L: > 0 means the pursuer must absorb a delay
    grid_points: int = 0
    evaluations: int = 0
    notes: list[str] = field(default_factory=list)
    hold: object = None  # delay.Hold when a delay was absorbed


def default_horizon(prob: Problem) -> float:
    d0 = math.hypot(prob.tx - prob.x0, prob.ty - prob.y0)
    detour = 2 * math.pi * prob.rmin + sum((math.pi + 2) * o.rho for o in prob.obstacles)
    if prob.vp > prob.vt:
        return 2.0 * (d0 + detour) / (prob.vp - prob.vt) + 1e-9
    return 10.0 * (d0 + detour) / prob.vp


def earliest_intercept(prob: Problem, graph: Graph | None = None, check=None) -> Solution:
    """Earliest T with an admissible path no longer than V_P T. `check(stage)` may raise
    to enforce a time budget."""
    graph = graph or Graph(prob)
    horizon = prob.horizon or default_horizon(prob)
    step = min([prob.rmin] + [o.rho for o in prob.obstacles]) / (prob.vp + prob.vt) / 2
    if not (math.isfinite(horizon) and math.isfinite(horizon / step)):
        raise InfeasibleError("the scenario's lengths and speeds are too far apart in magnitude to plan "
                              f"(horizon {horizon:.3g} s with a {step:.3g} s resolution)")
    m = int(min(GRID_MAX, max(GRID_MIN, math.ceil(horizon / step))))
    evals = 0

    def g(ts):
        nonlocal evals
        evals += len(ts)
        gx, gy = prob.target_at(ts)
        length, node, circle = graph.lengths_to(gx, gy)
        return length - prob.vp * ts, length, node, circle

    ts = np.linspace(0.0, horizon, m)
    k = None
    for c0 in range(0, m, CHUNK):  # in time order: most intercepts come early in the horizon
        if check:
            check("the intercept-time search")
        gv, *_ = g(ts[c0:c0 + CHUNK])
        hit = np.flatnonzero(gv <= 0)
        if hit.size:
            k = c0 + int(hit[0])
            break
    if k is None:
        raise InfeasibleError(_no_intercept_reason(prob, graph, horizon))
    if k == 0:
        return _solve_at(prob, graph, 0.0, g, m, evals)
    lo, hi = ts[k - 1], ts[k]
    for _ in range(REFINE_LEVELS):
        sub = np.linspace(lo, hi, REFINE_POINTS)
        gs, *_ = g(sub)
        j = int(np.flatnonzero(gs <= 0)[0]) if (gs <= 0).any() else REFINE_POINTS - 1
        j = max(j, 1)
        lo, hi = sub[j - 1], sub[j]
    return _refine(prob, graph, lo, hi, g, m, evals)


def _solve_at(prob, graph, t, g, m, evals) -> Solution:
    """Intercept at the start: the target is where the pursuer already is."""
    start = (prob.x0, prob.y0)
    c = graph.circles[0]
    phi = c.angle_of(*start)
    return Solution(0.0, Route((0,)), [Arc(c, phi, 0.0, "start-turn"), Line(start, start)], 0.0, 0.0, m, evals,
                    notes=["the target starts at the pursuer's position"])


def _refine(prob: Problem, graph: Graph, lo: float, hi: float, g, m, evals) -> Solution:
    """Root of L(T) - V_P T on the structure found at `hi` (regula falsi, Illinois)."""
    _, _, node, circle = g(np.array([hi]))
    route = graph.route_to(int(node[0]), int(circle[0]))

    def f(t):
        gx, gy = prob.target_at(t)
        pieces = build_path(prob, graph, route, gx, gy)
        if pieces is None:
            return math.inf, None
        return sum(p.length for p in pieces) - prob.vp * t, pieces

    f_lo, _ = f(lo)
    f_hi, pieces_hi = f(hi)
    if not math.isfinite(f_lo) or f_lo <= 0:
        # The structure only becomes admissible inside the bracket: L(T) jumps down,
        # and the pursuer arrives early. Bisect for where it becomes admissible.
        return _jump(prob, graph, route, lo, hi, f, m, evals)
    a, b, fa, fb, side = lo, hi, f_lo, f_hi, 0
    tol = 1e-14 * max(1.0, hi)
    for _ in range(200):
        c = (a * fb - b * fa) / (fb - fa)
        fc, _ = f(c)
        if fc > 0:
            a, fa = c, fc
            if side == -1:
                fb /= 2
            side = -1
        else:
            b, fb = c, fc
            if side == 1:
                fa /= 2
            side = 1
        if abs(b - a) < tol or fc == 0:
            break
    t = b if abs(fb) <= abs(fa) else a
    _, pieces = f(t)
    if pieces is None or not path_clear(graph, pieces):
        return _jump(prob, graph, route, lo, hi, f, m, evals)
    length = sum(p.length for p in pieces)
    return Solution(t, route, pieces, length, prob.vp * t - length, m, evals)


def _jump(prob, graph, route, lo, hi, f, m, evals) -> Solution:
    def admissible(t):
        val, pieces = f(t)
        return pieces is not None and val <= 0 and path_clear(graph, pieces) and \
            math.isfinite(graph.lengths_to(*map(np.atleast_1d, prob.target_at(t)))[0][0])

    a, b = lo, hi
    for _ in range(200):
        c = 0.5 * (a + b)
        if c in (a, b):
            break
        if admissible(c):
            b = c
        else:
            a = c
    _, pieces = f(b)
    length = sum(p.length for p in pieces)
    return Solution(b, route, pieces, length, prob.vp * b - length, m, evals,
                    notes=["shortest admissible path is shorter than V_P T at the earliest intercept"])


def _no_intercept_reason(prob: Problem, graph: Graph, horizon: float) -> str:
    ts = np.linspace(0.0, horizon, 257)
    gx, gy = prob.target_at(ts)
    for o in prob.obstacles:
        if (np.hypot(gx - o.cx, gy - o.cy) < o.rc).all():
            return f"the target stays inside airspace {o.name} for the whole {horizon:.6g} s horizon"
    if prob.vp <= prob.vt:
        return (f"the target ({prob.vt:.6g}/s) is at least as fast as the pursuer ({prob.vp:.6g}/s) "
                f"and cannot be caught within the {horizon:.6g} s horizon")
    return f"no admissible intercept within the {horizon:.6g} s horizon (every meeting point is blocked)"
