"""The tangent graph of an intercept problem.

A path is: an arc on one of the two start turning circles, tangent lines between
directed airspace circles with arcs along them, and a final tangent line to the
meeting point. All such paths form a graph whose nodes are the points where a path
joins a directed circle (one per tangent line) and whose edges are the tangent lines
clear of every airspace; moving along a circle between a node and a line's exit is
allowed where that arc is clear. The graph does not depend on the meeting point, so
Dijkstra from the start pose runs once, and the shortest admissible length to any
number of meeting points is then evaluated at once with numpy (`Graph.lengths_to`).

`avoid` mode uses every tangent between any circles (wrapping only what is in the
way, in any order); `tour` mode only the layered tangents start -> airspace 1 -> ...
-> airspace n, with the final line from the last airspace, so Dijkstra finds the best
of all 2^(n+1) turn combinations. Every line and arc is checked against every
airspace in both modes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from gcs.planning.clearance import Clearance, arcs_free
from gcs.planning.geometry import (TWO_PI, Arc, Circle, Line, Piece, tangent_circles, tangent_to_point, turn_to_point,
                                  turning_circle)
from gcs.planning.wind import Wind, arc_cost, line_cost


@dataclass(frozen=True)
class Obstacle:
    cx: float
    cy: float
    rho: float  # radius the path follows around it: max(clearance, R_min)
    rc: float  # clearance radius: airspace radius + margin
    name: str
    r: float = 0.0  # the airspace's own radius (without margin)
    # the index of the zone in the plan's airspace order: for Problem.turns the zone it turns
    # around; for an airspace circle its own place when the problem holds only some (-1: its index)
    zone: int = -1
    # Problem.turns: the clearance circle it turns about (x, y, radius) and, at a polygon
    # corner, the cone (start, width) of directions it may touch it in (turns.py)
    about: tuple | None = None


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
    # For messages: the pursuer's and target's speeds as the scenario gave them, and their
    # unit (wgs84 plans scale speeds by the projection's k; a user never saw those numbers).
    given_speeds: tuple[float, float] | None = None
    speed_unit: str = "units/s"
    # Polygon airspaces (polygon.PolygonZone; their zone indices follow the circles'), and
    # further circles a path may turn on (Obstacle with `zone`): the circles about polygon
    # corners and the minimum-radius circles tangent to small clearance boundaries (turns.py).
    polygons: list = field(default_factory=list)
    turns: list = field(default_factory=list)

    def speed_text(self, which: int) -> str:
        """Pursuer (0) or target (1) speed in the scenario's own numbers and unit."""
        v = self.given_speeds[which] if self.given_speeds else (self.vp, self.vt)[which]
        return f"{v:.6g} {self.speed_unit}"

    # A meeting point counts only where the pursuer can go on turning at R_min, on one
    # side or the other, clear of every airspace (a loiter reachable from the intercept).
    # Set when the first plan found no clear exit after the intercept.
    exit_turn: bool = False
    # A steady wind (planning over the ground, timed in the air mass, wind.py); None in still air.
    # Every cost below is then V_P times a flight time instead of a length.
    wind: Wind | None = None

    @property
    def vt(self) -> float:
        return math.hypot(self.tvx, self.tvy)

    def target_at(self, t):
        return self.tx + self.tvx * t, self.ty + self.tvy * t

    @property
    def scale(self) -> float:
        return max([self.rmin] + [o.rho for o in self.obstacles] + [o.rho for o in self.turns])

    def zone_names(self) -> list[str]:
        return [o.name for o in self.obstacles] + [z.name for z in self.polygons]

    def zone_name(self, k: int) -> str:
        """The name of zone k (an arc's `airspace`: the zone's index in the plan's order)."""
        for i, o in enumerate(self.obstacles):
            if (o.zone if o.zone >= 0 else i) == k:
                return o.name
        return next(t.name for t in list(self.polygons) + list(self.turns) if t.zone == k)


def ground_speeds(prob: Problem) -> tuple[float, float]:
    """The pursuer's slowest and fastest ground speeds (V_P both in still air)."""
    k = prob.wind.ratio if prob.wind else 0.0
    return prob.vp * (1.0 - k), prob.vp * (1.0 + k)


def default_horizon(prob: Problem) -> float:
    d0 = math.hypot(prob.tx - prob.x0, prob.ty - prob.y0)
    detour = 2 * math.pi * prob.rmin + sum((math.pi + 2) * o.rho for o in prob.obstacles) + \
        sum(z.shape.length + (math.pi + 2) * max(z.margin, prob.rmin) for z in prob.polygons)
    slowest = ground_speeds(prob)[0]
    # Equal speeds within rounding count as equal: the closing speed of a target as fast as
    # the pursuer, its speed rebuilt from components, can come out 1e-15 of it and put the
    # horizon at 1e16 s, where rounding then "meets" a parallel chase that never closes.
    if slowest - prob.vt > 1e-9 * slowest:
        return 2.0 * (d0 + detour) / (slowest - prob.vt) + 1e-9
    return 10.0 * (d0 + detour) / slowest


@dataclass(frozen=True)
class Edge:
    a: int
    b: int
    phi_exit: float  # angular position where the line leaves circle a
    phi_entry: float  # where it joins circle b
    length: float
    cost: float  # V_P x its flight time (its length in still air)


@dataclass
class Route:
    """Directed circles visited, in order: the start circle, then obstacle circles, and
    how the path ends: 0 a tangent line to the meeting point (C S), +1/-1 a turn the
    other way on an R_min circle through it (C C, the branch of `turn_to_point`)."""

    circles: tuple[int, ...]
    ending: int = 0


class Reach(NamedTuple):
    """Shortest admissible lengths to many points, and how each is reached."""

    length: np.ndarray
    node: np.ndarray
    circle: np.ndarray
    ending: np.ndarray


REACH_SAMPLES, REACH_MARGIN = 256, 1.01  # the circles in reach of an admissible path (Graph._in_reach)
DOMINANCE_FROM = 8  # nodes on a circle: from this many, dominated ones are dropped (Graph._undominated)
ENDINGS_KEPT = 16  # meeting points whose airspace circles' endings a graph keeps (Graph._fixed_endings)


def _joined(first, then):
    """The _endings of two row ranges, the second after the first, as one."""
    (ok, line_c, phi_exit), cc = (tuple(np.concatenate(v) for v in zip(first[0], then[0])),
                                  [c for c in (first[1], then[1]) if c is not None])
    return (ok, line_c, phi_exit), (tuple(np.concatenate(v) for v in zip(*cc)) if cc else None)


def snap_sweep(sw: float) -> float:
    # A zero-length arc must not turn into a full loop through rounding.
    return 0.0 if sw > TWO_PI - 1e-9 else sw


class Graph:
    """Tangent graph of a problem, with Dijkstra distances from the start pose.

    `base`, a graph of the same airspaces from another start pose, lends its
    airspace-to-airspace edges and blocked intervals: only the start circles' tangents
    are built again (the delay search moves the start along a turn many times).
    """

    def __init__(self, prob: Problem, base: "Graph | None" = None, reuse: "Graph | None" = None,
                 grown: "Graph | None" = None):
        """`reuse`: a graph of the same start whose airspaces include all of this one's; its
        tangents between circles both graphs have are kept without testing them again (one
        blocked only by an airspace this problem leaves out is missing, which is exact when
        that airspace is out of reach of every path that matters: planner._solve_turns).
        `grown`: a graph of the same start and mode whose airspaces are some of this one's
        (planner._solve_near's smaller window): a tangent between circles both graphs keep
        that is not one of its edges is blocked here too, and is not tested again; the
        graph is exactly the one built without it."""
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
                self.obstacle_of.append(o.zone if o.zone >= 0 else i)
        for o in prob.turns:
            for d in (1, -1):
                self.circles.append(Circle(o.cx, o.cy, o.rho, d))
                self.obstacle_of.append(o.zone)
        other = reuse or grown
        self.clear = base.clear if base is not None else \
            Clearance(obs, self.eps, prob.polygons, other.clear if other is not None else None)
        tour = prob.mode == "tour"
        self._vectorise(base)
        # base's circles and edges serve its moved start: its reach (about the first start) holds
        self.useful = np.concatenate([[True, True], base.useful[2:]]) if base is not None else self._in_reach()
        self._build_edges(tour, base, reuse, grown)
        # Circles the final line may leave from.
        if tour and n:
            self.goal_circles = [k for k, i in enumerate(self.obstacle_of) if i == n - 1]
        else:
            self.goal_circles = list(range(len(self.circles)))
        self._dijkstra()

    def _build_edges(self, tour: bool, base: "Graph | None" = None, reuse: "Graph | None" = None,
                     grown: "Graph | None" = None):
        """All tangent lines between directed circles that are clear of every airspace."""
        n_c = len(self.circles)
        obs_of = np.array([-1 if i is None else i for i in self.obstacle_of])
        group = np.arange(n_c) // 2  # the geometric circle: no tangent from a circle to itself
        n_a = 2 if base else n_c
        a, b = np.repeat(np.arange(n_a), n_c), np.tile(np.arange(n_c), n_a)  # every pair, a major
        keep = (group[b] >= 1) & (group[b] != group[a]) & self.useful[a] & self.useful[b]
        old = None
        if reuse is not None:  # only the tangents touching a circle the other graph lacks are built
            where = {c: k for k, c in enumerate(reuse.circles) if reuse.useful[k]}
            old = np.array([where.get(c, -1) for c in self.circles])
            # and those it left out by time (this horizon may be longer)
            keep &= (old[a] < 0) | (old[b] < 0) | np.isin(old[a] * len(reuse.circles) + old[b], reuse._skipped)
        if tour:  # start -> airspace 1 -> airspace 2 ...; the start's index is -1
            keep &= obs_of[b] == obs_of[a] + 1
        if grown is not None:  # more airspaces only block more: its missing tangents stay missing
            where = {c: k for k, c in enumerate(grown.circles) if grown.useful[k]}
            was = np.array([where.get(c, -1) for c in self.circles])
            n_old = len(grown.circles)
            known = (was[a] >= 0) & (was[b] >= 0)
            edges = np.array([e.a * n_old + e.b for e in grown.edges], dtype=int)
            keep &= ~known | np.isin(was[a] * n_old + was[b], np.r_[edges, grown._skipped])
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
        cost = line_cost(self.prob.wind, length, theta)
        phi_a = np.arctan2(py - cy[a], px - cx[a])
        phi_b = np.arctan2(qy - cy[b], qx - cx[b])
        # a line whose end lies on a blocked part of its circle starts or ends inside an airspace:
        # dropped before the (costlier) segment test
        ok &= ~self._on_blocked(a, phi_a) & ~self._on_blocked(b, phi_b)
        self._skipped = np.zeros(0, dtype=int)  # codes a * n + b of the tangents left out by time
        if base is None:
            # a line p -> q on no path of ground length |P0 - p| + |pq| + |q - G(T)| <= V T for
            # any T up to the horizon is on no admissible path (the moved starts of delays
            # fly a hold from P0 first): as _in_reach, it is left out, and not tested
            late = ok & (np.hypot(px - self.prob.x0, py - self.prob.y0) + length + self._to_goal(qx, qy) > self._tol())
            self._skipped = a[late] * n_c + b[late]
            ok &= ~late
        ok[ok] = self.clear.segments_clear(px[ok], py[ok], qx[ok], qy[ok])
        idx = np.flatnonzero(ok)
        phi_exit, phi_entry = phi_a, phi_b
        self.edges = [Edge(int(a[i]), int(b[i]), float(phi_exit[i]), float(phi_entry[i]), float(length[i]),
                           float(cost[i])) for i in idx]
        self._lent = None
        if base is not None:  # the airspace-to-airspace edges do not depend on the start
            kept = np.flatnonzero(base.e_a >= 2)
            moved = np.full(len(base.edges), -1)  # base's edge index -> this graph's
            moved[kept] = len(self.edges) + np.arange(kept.size)
            self._lent = (base, moved)
            self.edges += [base.edges[i] for i in kept]
        if old is not None:
            new = np.full(len(reuse.circles), -1)
            new[old[old >= 0]] = np.flatnonzero(old >= 0)
            self.edges += [replace(e, a=int(new[e.a]), b=int(new[e.b])) for e in reuse.edges
                           if new[e.a] >= 0 and new[e.b] >= 0 and self.useful[new[e.a]] and self.useful[new[e.b]]]
        # the edges as arrays, for the vectorised relaxation
        self.e_a = np.array([e.a for e in self.edges], dtype=int)
        self.e_exit = np.array([e.phi_exit for e in self.edges])
        self.e_cost = np.array([e.cost for e in self.edges])

    def _in_reach(self) -> np.ndarray:
        """The circles an admissible path can touch: the start circles, and those whose
        nearest points p satisfy |p - P0| + |p - G(T)| <= V T for some T up to the
        horizon H (V the fastest ground speed; |P0 - p| and |p - G(T)| are lower bounds
        on the two parts of any path through p, and a path is admissible only if its cost,
        at least its ground length over 1 + wind ratio, is at most V_P T). A path through
        another circle is never admissible at any T <= H, so its tangents can be left
        out: every length <= V_P T the search, delays and holds compare is unchanged.
        H gets a margin for the times just past it that delays look at (exit_crossing)."""
        prob = self.prob
        horizon = (prob.horizon or default_horizon(prob)) * REACH_MARGIN
        if not math.isfinite(horizon):  # refused by the search; every circle meanwhile
            return np.ones(len(self.circles), dtype=bool)
        vg = ground_speeds(prob)[1]
        ts = np.linspace(0.0, horizon, REACH_SAMPLES + 1)
        gx, gy = prob.target_at(ts)
        cx, cy, r = self.cx[:, None], self.cy[:, None], self.cr[:, None]
        f = np.hypot(cx - prob.x0, cy - prob.y0) + np.hypot(cx - gx, cy - gy) - 2 * r - vg * ts
        # between samples f falls at most (V + V_T) h / 2 below them
        slack = (vg + prob.vt) * (horizon / REACH_SAMPLES) / 2 + 1e-9 * (vg * horizon + prob.scale)
        useful = f.min(axis=1) <= slack
        useful[:2] = True
        return useful

    def _on_blocked(self, k, phi) -> np.ndarray:
        """Is angular position phi of circle k (arrays) strictly inside a blocked interval?"""
        b_lo, b_len = self.b_lo[k], self.b_len[k]
        rel = np.mod(phi[:, None] - b_lo, TWO_PI)
        return ((rel > 1e-9) & (rel < b_len - 1e-9)).any(axis=1)

    def _dijkstra(self):
        """Shortest costs from the start pose to every node, and each node's predecessor.

        A node u on circle k reaches the far end of each out-edge of k: the arc along k from
        u to the edge's exit (inf where blocked) plus the line. Those costs are computed for
        every (node, out-edge) pair at once and solved by scipy's Dijkstra. The predecessor
        is the one a heap-ordered Dijkstra keeps: of the nodes giving the shortest cost
        exactly, the first popped (smallest cost, then smallest index), so routes are
        reproducible."""
        phi0 = [c.angle_of(self.prob.x0, self.prob.y0) for c in self.circles[:2]]
        n_nodes = 2 + len(self.edges)
        self.node_circle = np.array([0, 1] + [e.b for e in self.edges], dtype=int)
        self.node_phi = np.array(phi0 + [e.phi_entry for e in self.edges])
        u, e, c = self._relax = self._relaxations()
        if u.size == 0 or u.max() < 2:
            # every line leaves a start circle (one airspace, or no line reaches another's circle):
            # a node's cost is that of the one step to it, as Dijkstra finds it (0 + c)
            dist = np.full(n_nodes, np.inf)
            dist[:2] = 0.0
            np.minimum.at(dist, e + 2, c)
        else:
            # one entry per (node, edge) pair: the rows' entries in CSR form directly (no duplicates to sum)
            by_row = np.argsort(u, kind="stable")
            indptr = np.r_[0, np.cumsum(np.bincount(u, minlength=n_nodes))]
            graph = csr_matrix((c[by_row], e[by_row] + 2, indptr), shape=(n_nodes, n_nodes))
            dist = dijkstra(graph, indices=[0, 1], min_only=True)
        pred = np.full(n_nodes, -1, dtype=int)
        v = e + 2
        tight = (dist[u] + c == dist[v]) & np.isfinite(dist[v])
        u, v = u[tight], v[tight]
        order = np.lexsort((u, dist[u], v))
        u, v = u[order], v[order]
        first = np.ones(v.size, dtype=bool)
        first[1:] = v[1:] != v[:-1]
        pred[v[first]] = u[first]
        pred[:2] = -1
        self.dist = dist
        self.pred = pred.tolist()
        goal = np.zeros(len(self.circles), dtype=bool)
        goal[self.goal_circles] = True
        ends = np.flatnonzero(np.isfinite(self.dist) & goal[self.node_circle])
        if self._lent is None:  # a moved start's lengths are compared with other bounds (delay.py)
            ends = ends[self._in_time(ends)]
        self.gnodes = self._undominated(ends)
        self._goal_rows = np.zeros(len(self.circles), dtype=bool)
        self._goal_rows[self.node_circle[self.gnodes]] = True

    def _in_time(self, nodes: np.ndarray) -> np.ndarray:
        """Which nodes can end an admissible path: dist[u] / V_P + |p_u - G(T)| / V <= T for
        some T up to the horizon (V the fastest ground speed), p_u the node's point. The rest
        only give lengths above V_P T, which the search, delays and holds never take (as
        _in_reach), and no node they dominate is then kept either."""
        k = self.node_circle[nodes]
        x = self.cx[k] + self.cr[k] * np.cos(self.node_phi[nodes])
        y = self.cy[k] + self.cr[k] * np.sin(self.node_phi[nodes])
        vg = ground_speeds(self.prob)[1]
        return vg * self.dist[nodes] / self.prob.vp + self._to_goal(x, y) <= self._tol()

    def _to_goal(self, x, y) -> np.ndarray:
        """min over T in [0, H] of |(x, y) - G(T)| - V T: the least by which the rest of a
        path from (x, y) can fall short of V T (H the horizon with _in_reach's margin, V the
        fastest ground speed). The function of T is convex: its minimum is at H when
        V >= V_T, else where its slope is zero, clipped to [0, H]; -inf without a horizon."""
        prob = self.prob
        horizon = (prob.horizon or default_horizon(prob)) * REACH_MARGIN
        if not math.isfinite(horizon):
            return np.full(np.shape(x), -np.inf)
        vg, vt = ground_speeds(prob)[1], prob.vt
        wx, wy = x - prob.tx, y - prob.ty
        ts = [np.zeros(np.shape(x)), np.full(np.shape(x), horizon)]
        if vt > vg:  # w - v T: a along v, b across it; slope s u / hypot(u, b) - V with u = s T - a
            a = (wx * prob.tvx + wy * prob.tvy) / vt
            b = np.abs(wx * prob.tvy - wy * prob.tvx) / vt
            q = vg / vt
            ts.append(np.clip((a + b * q / math.sqrt(1 - q * q)) / vt, 0.0, horizon))
        return np.min([np.hypot(wx - prob.tvx * t, wy - prob.tvy * t) - vg * t for t in ts], axis=0)

    def _tol(self) -> float:
        prob = self.prob
        horizon = (prob.horizon or default_horizon(prob)) * REACH_MARGIN
        return 1e-9 * (ground_speeds(prob)[1] * horizon + prob.scale) if math.isfinite(horizon) else math.inf

    def _relaxations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every (node u, out-edge e of u's circle) pair with a clear arc from u to e's exit,
        and its cost: the arc (by its courses in wind) plus the line. With a base graph, its
        pairs between airspace circles are the same (same nodes, edges and blocked arcs):
        only those from the start and from the nodes the new start lines reach are computed."""
        if self._lent is None:
            return self._pairs(np.arange(len(self.node_circle)))
        base, moved = self._lent
        bu, be, bc = base._relax
        node = np.concatenate(([-1, -1], np.where(moved >= 0, moved + 2, -1)))  # base's node index -> this graph's
        keep = (node[bu] >= 0) & (moved[be] >= 0)
        fresh = np.concatenate(([0, 1], 2 + np.flatnonzero(self.e_a < 2)))
        u, e, c = self._pairs(fresh)
        # (np.concatenate rather than np.r_: this runs for every pose of the delay search)
        return (np.concatenate((u, node[bu[keep]])), np.concatenate((e, moved[be[keep]])),
                np.concatenate((c, bc[keep])))

    def _pairs(self, rows: np.ndarray, chunk: int = 1 << 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """_relaxations for the nodes `rows`, a few circles at a time (about `chunk` pairs
        at once: most pairs are blocked, and only the clear ones are kept)."""
        n_c = len(self.circles)
        nodes = rows[np.argsort(self.node_circle[rows], kind="stable")]
        edges = np.argsort(self.e_a, kind="stable")
        n_in = np.bincount(self.node_circle[rows], minlength=n_c)
        n_out = np.bincount(self.e_a, minlength=n_c)
        in0, out0 = np.concatenate(([0], np.cumsum(n_in)[:-1])), np.concatenate(([0], np.cumsum(n_out)[:-1]))
        per = n_in * n_out
        ends = np.cumsum(per)
        step = max(1, chunk // max(1, self.b_lo.shape[1]))
        cuts = np.unique(np.concatenate(([0], np.searchsorted(ends, np.arange(step, ends[-1] if n_c else 0, step)),
                                         [n_c])))
        wind = self.prob.wind
        if wind is not None:
            node_integral = wind.course_integral(self.node_phi + self.cd[self.node_circle] * (math.pi / 2))
            exit_integral = wind.course_integral(self.e_exit + self.cd[self.e_a] * (math.pi / 2))
            turn = wind.turn()
        out = []
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            circ = np.arange(c0, c1)
            k = np.repeat(circ, per[c0:c1])
            first = ends[c0:c1] - per[c0:c1]  # each circle's first pair
            j = np.arange(k.size) + first[0] - np.repeat(first, per[c0:c1])
            u = nodes[in0[k] + j // np.maximum(n_out[k], 1)]
            e = edges[out0[k] + j % np.maximum(n_out[k], 1)]
            dirn, phi_u, pe = self.cd[k], self.node_phi[u], self.e_exit[e]
            sw = np.mod(dirn * (pe - phi_u), TWO_PI)
            sw = np.where(sw > TWO_PI - 1e-9, 0.0, sw)
            if wind is None:
                arc = self.cr[k] * sw
            else:  # the integral between the two courses, with the whole turns the sweep adds
                turns = np.round((dirn * sw + phi_u - pe) / TWO_PI)
                arc = self.cr[k] * dirn * (exit_integral[e] + turns * turn - node_integral[u])
            lo = np.where(dirn > 0, phi_u, np.mod(phi_u - sw, TWO_PI))
            ok = arcs_free(self.b_lo[k], self.b_len[k], lo, sw)
            out.append((u[ok], e[ok], (arc + self.e_cost[e])[ok]))
        if not out:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0)
        return tuple(np.concatenate(v) for v in zip(*out))

    def _undominated(self, nodes: np.ndarray) -> np.ndarray:
        """The nodes no other node on the same circle reaches more cheaply along a clear arc.

        A node u is dominated by w when flying from w along the circle to u is clear and
        shorter than dist[u]: every continuation from u is then at least as short from w (it
        passes u, or leaves before it), so u can be left out of the lengths to meeting points.
        Only circles with many nodes are examined (the savings are there), in still air."""
        if self.prob.wind is not None:  # arcs then cost by their courses, not their lengths: not used
            return nodes
        if nodes.size < DOMINANCE_FROM or np.bincount(self.node_circle[nodes]).max() < DOMINANCE_FROM:
            return nodes  # no circle has that many (most graphs of the delay search's poses)
        keep = np.ones(nodes.size, dtype=bool)
        nc = self.node_circle[nodes]
        order = np.argsort(nc, kind="stable")
        bounds = np.flatnonzero(np.diff(nc[order])) + 1
        tol = 1e-12 * self.prob.scale
        for grp in np.split(order, bounds):
            if grp.size < DOMINANCE_FROM:
                continue
            k = nc[grp[0]]
            u = nodes[grp]
            phi, dist = self.node_phi[u], self.dist[u]
            sw = np.mod(self.cd[k] * (phi[None, :] - phi[:, None]), TWO_PI)  # from w (rows) to u (columns)
            lo = phi[:, None] if self.cd[k] > 0 else np.mod(phi[None, :], TWO_PI)
            b_lo, b_len = self._blocked[k]
            clear = arcs_free(b_lo, b_len, lo, sw) if b_lo.size else np.ones(sw.shape, dtype=bool)
            better = clear & (dist[:, None] + self.cr[k] * sw < dist[None, :] - tol) & (sw > 0)
            keep[grp[better.any(axis=0)]] = False
        return nodes[keep]

    def _vectorise(self, base: "Graph | None" = None):
        c = self.circles
        if base is not None:  # only the start circles are new
            for name in ("cx", "cy", "cr"):
                setattr(self, name, getattr(base, name).copy())
            self.cd = base.cd
            for k in (0, 1):
                self.cx[k], self.cy[k], self.cr[k] = c[k].cx, c[k].cy, c[k].r
            lo, ln = self.clear.blocked_table(c[:2])
            width = max(lo.shape[1], base.b_lo.shape[1])
            self.b_lo, self.b_len = np.zeros((len(c), width)), np.zeros((len(c), width))
            for mine, start, theirs in ((self.b_lo, lo, base.b_lo), (self.b_len, ln, base.b_len)):
                mine[2:, :theirs.shape[1]] = theirs[2:]
                mine[:2, :start.shape[1]] = start
            self._blocked = [(lo_[ln_ > 0], ln_[ln_ > 0]) for lo_, ln_ in zip(self.b_lo[:2], self.b_len[:2])] + \
                base._blocked[2:]
            return
        self.cx = np.array([k.cx for k in c])
        self.cy = np.array([k.cy for k in c])
        self.cr = np.array([k.r for k in c])
        self.cd = np.array([k.d for k in c], dtype=float)
        self.b_lo, self.b_len = self.clear.blocked_table(c)
        # per circle, only its own intervals: most circles have none, and Dijkstra asks per node
        self._blocked = [(lo[ln > 0], ln[ln > 0]) for lo, ln in zip(self.b_lo, self.b_len)]

    # --- lengths to many meeting points at once --------------------------------

    def lengths_to(self, gx: np.ndarray, gy: np.ndarray, within: np.ndarray | None = None) -> Reach:
        """Shortest admissible length to each point, with the node, circle and ending.

        Two endings leave each node's circle: a tangent line (C S), or, where the point
        is within R_min-turning reach of the circle, a turn the other way on an R_min
        circle through it (C C). For a point at a fixed time the shortest path with a
        free final heading is C S or C C with a second arc of at least pi (Bui, Soueres,
        Boissonnat, Laumond 1994), so C C endings are kept only with that range.
        length is inf where no admissible path exists or the point itself lies inside
        an airspace's clearance circle.

        `within` (per point): a length above it is not needed and may come back larger or
        inf, so the endings whose lower bound (the least dist on their circle plus the
        final line, or plus the second arc) exceeds it are not tested for clearance. A
        length at most `within` is exactly the one without it.
        """
        gx, gy = np.atleast_1d(gx), np.atleast_1d(gy)
        least = None
        if within is not None:  # per circle, the least dist of a node lengths are measured from
            least = np.full(len(self.circles), np.inf)
            np.minimum.at(least, self.node_circle[self.gnodes], self.dist[self.gnodes])
        if within is None and gx.size == 1 and len(self.circles) > 2:
            # the endings of the airspace circles do not depend on the start: once per point
            (ok, line_c, phi_exit), cc = _joined(self._endings(slice(0, 2), gx, gy, goal=self._goal_rows),
                                                 self._fixed_endings(gx, gy))
            ok = ok & self._goal_rows[:, None]
        else:
            (ok, line_c, phi_exit), cc = self._endings(slice(None), gx, gy, least, within, self._goal_rows)

        nodes = self.gnodes
        if nodes.size == 0:
            none = np.full(gx.shape, -1)
            return Reach(np.full(gx.shape, np.inf), none, none, np.zeros(gx.shape, dtype=int))
        nc = self.node_circle[nodes]
        nphi = self.node_phi[nodes][:, None]
        first = self._first_arcs(nc, nphi, phi_exit, ok)
        total = np.where(first[1], self.dist[nodes][:, None] + first[0] + line_c[nc], np.inf)
        ending = np.zeros(total.shape, dtype=int)
        if cc is not None:  # only the nodes on circles some point is within reach of
            near, phi, second, branch, reach = cc
            sel = np.flatnonzero(np.isin(nc, near))
            slot = np.searchsorted(near, nc[sel])
            arc, valid = self._first_arcs(nc[sel], nphi[sel], phi, reach, slot)
            alt = np.where(valid, self.dist[nodes[sel]][:, None] + arc + second[slot], np.inf)
            better = alt < total[sel]
            total[sel] = np.where(better, alt, total[sel])
            ending[sel] = np.where(better, branch[slot], 0)
        best = np.argmin(total, axis=0)
        cols = np.arange(gx.size)
        length = np.where(self.clear.points_clear(gx, gy), total[best, cols], np.inf)
        return Reach(length, nodes[best], nc[best], ending[best, cols])

    def _fixed_endings(self, gx, gy):
        """_endings of the airspace circles (rows 2 on) to one point, kept per point by the graph
        whose airspace circles these are (`base` for a moved start), so the graphs of the delay
        search's many start poses compute them once."""
        owner = self._lent[0] if self._lent is not None else self
        # the planner may set exit_turn on a problem whose graph it keeps (planner._solve)
        key = (float(gx[0]), float(gy[0]), self.prob.exit_turn)
        cache = owner.__dict__.setdefault("_ending_cache", {})
        if key not in cache:
            if len(cache) >= ENDINGS_KEPT:
                cache.clear()
            cache[key] = owner._endings(slice(2, None), gx, gy, exit_turn=key[2])
        return cache[key]

    def _endings(self, rows: slice, gx, gy, least=None, within=None, goal=None, exit_turn=None):
        """The two endings of lengths_to from the circles `rows` to the points: per circle x
        point whether the final line is admissible (on the `goal` circles only, if given),
        its cost and the angular position it leaves from; and the C C endings (_turn_endings,
        None if none)."""
        cx, cy, r, d = (v[rows, None] for v in (self.cx, self.cy, self.cr, self.cd))
        b_lo, b_len = self.b_lo[rows], self.b_len[rows]
        dx, dy = gx[None, :] - cx, gy[None, :] - cy
        dist = np.hypot(dx, dy)
        ok = dist >= r * (1 - 1e-12)
        if goal is not None:  # the final lines from circles no goal node is on are never used
            ok &= goal[rows, None]
        # atan2 of the tangent's legs, not asin(r / dist): near tangency (a meeting point
        # on a circle) asin loses half the digits, atan2 with (dist - r)(dist + r) none.
        line = np.sqrt(np.maximum((dist - r) * (dist + r), 0.0))
        theta = np.arctan2(dy, dx) + np.arctan2(d * r, line)
        px, py = cx + d * r * np.sin(theta), cy - d * r * np.cos(theta)
        rel = np.mod(np.arctan2(py - cy, px - cx)[..., None] - b_lo[:, None, :], TWO_PI)
        ok &= ~((rel > 1e-9) & (rel < b_len[:, None, :] - 1e-9)).any(axis=-1)  # starts inside: see _on_blocked
        gxx, gyy = np.broadcast_to(gx[None, :], ok.shape), np.broadcast_to(gy[None, :], ok.shape)
        line_c = line_cost(self.prob.wind, line, theta)
        if least is not None:
            ok &= least[rows, None] + line_c <= within[None, :]
        ok[ok] = self.clear.segments_clear(px[ok], py[ok], gxx[ok], gyy[ok])
        if self.prob.exit_turn if exit_turn is None else exit_turn:
            ok[ok] = self.turn_clear(gxx[ok], gyy[ok], theta[ok])
        phi_exit = np.mod(theta - d * (math.pi / 2), TWO_PI)
        return (ok, line_c, phi_exit), self._turn_endings(gx, gy, dist, dx, dy, rows, least, within)

    def _first_arcs(self, nc, nphi, phi, ok, slot=None):
        """Arc lengths from each node along its circle to the angular positions phi
        (per circle x point, or per `slot` of the node's circle), and whether that arc is
        clear (and `ok` holds)."""
        slot = nc if slot is None else slot
        ndir = self.cd[nc][:, None]
        pe = phi[slot]
        sw = np.mod(ndir * (pe - nphi), TWO_PI)
        sw = np.where(sw > TWO_PI - 1e-9, 0.0, sw)
        lo = np.where(ndir > 0, nphi, np.mod(pe, TWO_PI))
        valid = ok[slot] & arcs_free(self.b_lo[nc][:, None, :], self.b_len[nc][:, None, :], lo, sw)
        return arc_cost(self.prob.wind, self.cr[nc][:, None], nphi + ndir * (math.pi / 2), ndir, sw), valid

    def _turn_endings(self, gx, gy, dist, dx, dy, rows=slice(None), least=None, within=None):
        """The C C endings of the circles `rows` (dist, dx, dy are theirs) some point is within
        reach of: those circles,
        and per circle x point the switch angle, second arc length, branch and
        admissibility; None when no point is within reach of any circle. Endings whose
        `least` dist on the circle plus the second arc exceeds `within` are not admitted
        (lengths_to)."""
        rmin = self.prob.rmin
        cr = self.cr[rows, None]
        inside = (dist >= cr * (1 - 1e-12)) & (dist <= cr + 2 * rmin)
        near = np.flatnonzero(inside.any(axis=1))
        if near.size == 0:
            return None
        inside, dist, dx, dy = inside[near], dist[near], dx[near], dy[near]
        near = near + (rows.start or 0)
        cx, cy, r, d = (v[near][:, None] for v in (self.cx, self.cy, self.cr, self.cd))
        big = r + rmin
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_g = (big * big + dist * dist - rmin * rmin) / (2 * big * dist)
        gamma = np.arccos(np.clip(np.nan_to_num(cos_g, nan=1.0), -1.0, 1.0))
        beta = np.arctan2(dy, dx)
        phi = second = branch = reach = None
        for b in (1, -1):
            ph = beta + b * gamma
            qx, qy = cx + big * np.cos(ph), cy + big * np.sin(ph)
            psi = np.arctan2(gy[None, :] - qy, gx[None, :] - qx)
            v = np.mod(-d * (psi - ph - math.pi), TWO_PI)  # the second circle turns the other way
            ok = inside & (v >= math.pi * (1 - 1e-12))
            lo = np.where(d > 0, np.mod(psi, TWO_PI), np.mod(ph + math.pi, TWO_PI))
            # the second circle turns -d from angular position ph + pi
            cost = arc_cost(self.prob.wind, rmin, ph + math.pi - d * (math.pi / 2), -d, v)
            if least is not None:
                ok &= least[near][:, None] + cost <= within[None, :]
            if ok.any():
                ok[ok] = self.clear.arcs_clear(qx[ok], qy[ok], rmin, lo[ok], v[ok])
            if phi is None:
                phi, second, reach = np.mod(ph, TWO_PI), cost, ok
                branch = np.full(ok.shape, b)
            else:
                use = ok & (~reach | (cost < second))
                phi = np.where(use, np.mod(ph, TWO_PI), phi)
                second = np.where(use, cost, second)
                branch = np.where(use, b, branch)
                reach = reach | ok
        return near, phi, second, branch, reach

    def turn_clear(self, x, y, heading) -> np.ndarray:
        """Is a turning circle of radius R_min, left or right, at the pose clear? (exit_turn)"""
        r = self.prob.rmin
        s, c = np.sin(heading), np.cos(heading)
        return self.clear.circles_clear(x - r * s, y + r * c, r) | self.clear.circles_clear(x + r * s, y - r * c, r)

    def end_turn_clear(self, pieces: list[Piece]) -> bool:
        """turn_clear at the end of a path, when the problem asks for it (exit_turn)."""
        if not self.prob.exit_turn or not pieces:
            return True
        last = pieces[-1]
        if isinstance(last, Line) and last.length > 1e-9 * self.prob.scale:
            heading = last.heading
        else:
            heading = next(p.end_heading for p in reversed(pieces) if isinstance(p, Arc))
        return bool(self.turn_clear(*last.end, heading))

    def route_to(self, node: int, circle: int, ending: int = 0) -> Route:
        chain = []
        u = node
        while u >= 0:
            chain.append(int(self.node_circle[u]))
            u = self.pred[u]
        chain.reverse()
        return Route(tuple(chain), int(ending))


# --- one fixed structure ---------------------------------------------------------

def build_path(prob: Problem, graph: Graph, route: Route, gx: float, gy: float) -> list[Piece] | None:
    """The path along a fixed sequence of directed circles to the point (gx, gy).

    A C C ending (route.ending != 0) is the last arc, the second arc, and a line of
    length zero at the meeting point, so every path is a sequence of (arcs, line) pairs.
    """
    pieces: list[Piece] = []
    cur_k = route.circles[0]
    cur = graph.circles[cur_k]
    phi = cur.angle_of(prob.x0, prob.y0)
    for nxt_k in route.circles[1:] + (None,):
        role = "start-turn" if graph.obstacle_of[cur_k] is None else "airspace"
        if nxt_k is None and route.ending:
            turn = turn_to_point(cur, prob.rmin, gx, gy, route.ending)
            if turn is None:
                return None
            phi_s, second, v = turn
            pieces.append(Arc(cur, phi, snap_sweep(cur.sweep(phi, phi_s)), role, graph.obstacle_of[cur_k]))
            pieces.append(Arc(second, phi_s + math.pi, snap_sweep(v), "end-turn"))
            pieces.append(Line((gx, gy), (gx, gy)))
            return pieces
        if nxt_k is None:  # the final line, to the meeting point
            t = tangent_to_point(cur, gx, gy)
        else:
            t = tangent_circles(cur, graph.circles[nxt_k])
        if t is None:
            return None
        sweep = snap_sweep(cur.sweep(phi, cur.angle_of(*t.start)))
        pieces.append(Arc(cur, phi, sweep, role, graph.obstacle_of[cur_k]))
        pieces.append(Line(t.start, t.end))
        if nxt_k is not None:
            cur_k, cur = nxt_k, graph.circles[nxt_k]
            phi = cur.angle_of(*t.end)
    return pieces
