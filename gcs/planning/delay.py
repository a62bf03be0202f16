"""Absorb a delay: fly exactly V_P T when the shortest admissible path is shorter.

When the meeting point only becomes admissible at the earliest intercept time T*
(the target leaves an airspace, or an airspace stops hiding its track), the shortest
path to it is shorter than V_P T*, and a fixed-wing pursuer cannot wait. The delay is
absorbed, in this order of preference:

1. On the start turn, where it is clear: k whole circles plus an angle alpha on a start
   turning circle, then the shortest admissible path from there. The total
   R (2 pi k + alpha) + L(alpha) is continuous in alpha except where L jumps, and grows
   from L* towards L* + 2 pi R. It is scanned on a grid; the structure of the shortest
   path at a grid point is followed along the grid with one path per step (no graph),
   which skips the grid points where it stays clear and short, and its root is confirmed
   by one graph. Brackets are solved on the structures at their ends (else briefly by
   regula falsi on the graph), and a bracket across a jump of L is rejected. Whole
   circles only when the whole start circle is clear.
2. As m whole loops of one radius r >= R_min, 2 pi r m = the delay, tangent to a straight
   of the shortest path where the whole loop is clear (the most clearance of all places).
3. As k whole turns on the circle the path follows around an airspace, where that whole
   circle is clear, the rest on the start turn (1) or as loops (2).

Loops cost no graph, so they are tried between the start turn's coarse and fine grids.
Each keeps the intercept at the earliest T. The meeting point is first put exactly on
the clearance circle the target leaves (exit_crossing), so rounding decides none of
this (docs/planner.md). The planner meets the target later only when none applies.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.errors import InfeasibleError
from gcs.planning.geometry import TWO_PI, Arc, Line, tangent_to_point, turn_to_point, turning_circle
from gcs.planning.graph import Graph, Problem, Route, build_path, ground_speeds, snap_sweep
from gcs.planning.search import Solution, at_time, illinois, leave_time
from gcs.planning.wind import arc_cost, path_cost

# Grids over the clear part of the start turn: a coarse one first (the total grows
# nearly monotonically with alpha), the fine one only when the coarse one's brackets
# all straddle jumps of L and no loop fits on a straight.
GRIDS = (16, 64)
# Illinois steps on a bracket of a fixed structure: a root took at most 10 over 200 random
# delayed scenarios; a jump of the structure (a wrapped arc coming round) some 50, wasted.
ROOT_STEPS = 24
# Illinois on the graph itself (a graph per step), after the fixed structures found no
# root: it rarely finds one then (3 times in the planner tests, none in 300 random delayed
# scenarios), and on a jump of L it would take forty-odd steps to narrow the bracket to
# rounding, so it stops after GRAPH_ROOT_STEPS.
GRAPH_ROOT_STEPS = 8
FIXED_ROUNDS = 4  # rounds of fixed-structure roots before Illinois on the graph itself
FIXED_SPLIT = 8  # steps a fixed structure is followed across a bracket from its end
# The meeting point of a delayed intercept is where it first becomes admissible: on a
# clearance circle the target leaves. The time search stops within eps (1e-9 of the
# scale) inside it, where every clearance test of the delay search would be decided by
# rounding; the crossing itself, solved exactly, is searched instead when it lies this
# close (relative to the scale) to the found time.
SNAP = 1e-6
# Loops on a straight (when the start turn cannot take the delay): LOOP_SPOTS tangent points
# along each straight, and up to LOOP_COUNTS loop counts, the tightest first.
LOOP_SPOTS, LOOP_COUNTS = 33, 3
# A grid point of the start turn where no bracket can end is skipped (no graph) when the
# obstacle-free shortest path from there (a lower bound on every admissible one) already
# puts the total above V_P T by this much (relative to the scale): only its sign counts.
SKIP = 1e-9
GRAPHS_KEPT = 512  # graphs from start-turn poses kept across calls (a few MB at most)


@dataclass(frozen=True)
class Hold:
    direction: int  # start circle the hold turns on: +1 left, -1 right
    full_turns: int
    extra_angle: float  # radians beyond the whole turns
    merged: bool  # the path after the hold continues on the same circle
    next_direction: int  # direction of the turn the shortest path starts with
    shortest_length: float
    delay_s: float
    hold_length: float  # everything flown to absorb the delay
    on_start: bool = True  # the path begins with a hold arc on the start circle
    elsewhere: tuple["Extra", ...] = ()  # loops and whole turns flown along the path


@dataclass(frozen=True)
class Extra:
    """Whole turns flown along the path: `loop` on a straight, or `airspace` on the
    circle the path follows around an airspace."""
    kind: str
    turns: int
    radius: float
    direction: int
    length: float
    airspace: int | None = None


def _clear_extent(graph: Graph, ci: int, phi0: float) -> float:
    """How far (radians) one can turn on start circle ci before entering an airspace."""
    c = graph.circles[ci]
    if graph.clear.arc_clear(c, phi0, TWO_PI - 1e-9):
        return TWO_PI
    lo, hi = 0.0, TWO_PI
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if graph.clear.arc_clear(c, phi0, mid):
            lo = mid
        else:
            hi = mid
    return lo


def exit_crossing(prob: Problem, graph: Graph, T: float) -> float:
    """The exact time at or just after T when the target leaves a clearance circle it is
    (within SNAP of the scale) on, if its meeting point is admissible then; else T."""
    v = math.hypot(prob.tvx, prob.tvy)
    if v == 0:
        return T
    gx, gy = prob.target_at(T)
    best = T
    for o in prob.obstacles:
        if abs(math.hypot(gx - o.cx, gy - o.cy) - o.rc) > SNAP * prob.scale:
            continue
        t_out = leave_time(prob, o)
        if t_out is not None and T <= t_out <= T + SNAP * prob.scale / v:
            best = max(best, t_out)
    if best > T and not math.isfinite(graph.lengths_to(*(np.atleast_1d(v) for v in prob.target_at(best)))[0][0]):
        return T
    return best


def absorb(prob: Problem, graph: Graph, sol: Solution, check=None, graphs: dict | None = None) -> Solution:
    """Fly exactly V_P T to the earliest meeting point: on the start turn where it can,
    else as loops on a straight of the shortest path, else as whole turns on an airspace's
    circle with the rest on the start turn or as loops (module docstring). `graphs` keeps
    the graphs from poses on the start turn for another call with the same problem and
    another meeting time (they do not depend on the target)."""
    T = exit_crossing(prob, graph, sol.time)
    gx, gy = prob.target_at(T)
    if T != sol.time:
        length = float(graph.lengths_to(np.array([gx]), np.array([gy]))[0][0])
        sol = replace(sol, time=T, length=length, slack=prob.vp * T - length)
    total_needed = prob.vp * T
    graphs = {} if graphs is None else graphs
    # the start turn's coarse grid, then loops (cheap: no graph), then its fine grid
    found = _on_start_turn(prob, graph, sol, total_needed, check, graphs, GRIDS[:1])
    if found is None:
        shortest = at_time(prob, graph, T)
        if shortest is not None and graph.clear.path_clear(shortest.pieces):
            shortest = replace(shortest, grid_points=sol.grid_points, evaluations=sol.evaluations,
                               notes=sol.notes)
            found = _loops(prob, graph, shortest, total_needed)
        found = found or _on_start_turn(prob, graph, sol, total_needed, check, graphs, GRIDS[1:])
        if found is None and shortest is not None and graph.clear.path_clear(shortest.pieces):
            found = _airspace_turns(prob, graph, sol, shortest, total_needed, check, graphs)
    if found is None:
        raise InfeasibleError(
            f"the earliest intercept (t = {T:.6g} s) needs a delay of {(total_needed - sol.length) / prob.vp:.6g} s "
            "that cannot be flown clear of the airspaces (on the start turn, as loops on a straight, or as "
            "whole turns on an airspace's circle)")
    return found


def _on_start_turn(prob: Problem, graph: Graph, sol: Solution, total_needed: float, check=None,
                   graphs: dict | None = None, grids=GRIDS) -> Solution | None:
    """The hold as k whole turns plus an angle on a start circle, then the shortest path
    from there, flying `total_needed` in all; None if no such hold is clear."""
    gx, gy = prob.target_at(sol.time)
    tol = 1e-10 * max(prob.scale, total_needed)
    first = graph.circles[sol.route.circles[0]].d
    for d in (first, -first):
        ci = 0 if d > 0 else 1
        c = graph.circles[ci]
        phi0 = c.angle_of(prob.x0, prob.y0)
        extent = _clear_extent(graph, ci, phi0)
        h0 = c.heading_at(phi0)
        turn = arc_cost(prob.wind, c.r, h0, d, TWO_PI)  # a whole turn costs the same from any heading
        k = int((total_needed - sol.length) // turn) if extent >= TWO_PI else 0
        want = total_needed - k * turn

        @functools.lru_cache(maxsize=64)  # the root finders ask for bracket ends again
        def total(alpha):
            if check:
                check("absorbing the delay")
            if alpha == 0.0:  # the start pose itself: the problem's own graph
                sub, g2 = prob, graph
            else:
                x, y = c.point(phi0 + d * alpha)
                sub = replace(prob, x0=x, y0=y, theta0=c.heading_at(phi0 + d * alpha))
                g2 = graphs.get((d, alpha)) if graphs is not None else None
                if g2 is None:
                    g2 = Graph(sub, base=graph)
                    if graphs is not None and len(graphs) < GRAPHS_KEPT:
                        graphs[(d, alpha)] = g2
            reach = g2.lengths_to(np.array([gx]), np.array([gy]))
            held = arc_cost(prob.wind, c.r, h0, d, alpha)
            return held + float(reach.length[0]), (sub, g2, int(reach.node[0]), int(reach.circle[0]),
                                                   int(reach.ending[0]))

        def above(alpha):
            """Is the total at alpha surely above `want`, by the obstacle-free bound?"""
            phi = phi0 + d * alpha
            x, y = c.point(phi)
            rest = _dubins_to_point(prob.rmin, x, y, c.heading_at(phi), gx, gy) / ground_speeds(prob)[1] * prob.vp
            return arc_cost(prob.wind, c.r, h0, d, alpha) + rest > want + SKIP * max(prob.scale, total_needed)

        def done(root):
            value, found = total(root)
            if abs(value - want) <= tol:
                return _assemble(prob, sol, c, ci, phi0, d, k, root, *found, total_needed)
            return None

        for n in grids:
            # scanned in order and stopped at the first root: the least extra turning
            alphas = np.linspace(0.0, extent * (1 - 1e-9), n + 1)
            f1 = total(float(alphas[0]))[0] - want
            tried, i = set(), -1
            while (i := i + 1) < n:
                # The structure of the shortest path at this grid point, followed (one path
                # per trial, not a graph) while it stays clear: where it is short of the total
                # so is the graph, so those grid points are skipped; at its root one graph
                # confirms it.
                if math.isfinite(f1) and f1 < 0:
                    root, last = _predicted(prob, graph, c, phi0, d, want, alphas, i, total, (gx, gy), tried)
                    if root is not None and (out := done(root)) is not None:
                        return out
                    if last >= n:
                        break  # short of the total on every grid point: no bracket
                    if last > i:
                        i = last
                        f1 = total(float(alphas[i]))[0] - want
                        if not (math.isfinite(f1) and f1 < 0):
                            i -= 1  # not so after all (rounding): scan on from here
                            continue
                a1 = float(alphas[i + 1])
                if not (math.isfinite(f1) and f1 < 0) and above(a1):
                    # no bracket ends here, and no graph is needed to know none starts here either
                    f0, f1 = f1, math.inf
                    continue
                f0, f1 = f1, total(a1)[0] - want
                if not (math.isfinite(f0) and math.isfinite(f1)) or not (f0 < 0 <= f1):
                    continue
                lo, hi = float(alphas[i]), float(alphas[i + 1])
                for _ in range(FIXED_ROUNDS):
                    # the root on the structure at a bracket end; if the shortest path there
                    # has another, that root still narrows the bracket for the next round
                    root = next(_fixed_roots(prob, graph, c, phi0, d, want, lo, hi, total, (gx, gy)), None)
                    if root is None:
                        break
                    if (out := done(root)) is not None:
                        return out
                    value = total(root)[0]
                    if not (lo < root < hi and math.isfinite(value)):
                        break
                    if value < want:
                        lo, f0 = root, value - want
                    else:
                        hi, f1 = root, value - want
                root = _root(lambda a: total(a)[0] - want, lo, hi, f0, f1, GRAPH_ROOT_STEPS)
                if (out := done(root)) is not None:
                    return out
                # else the bracket straddles a jump of L, not a root
    return None


class _Circles:
    """The circles of paths from another start pose: its two turning circles, then the
    airspaces' of `base` (the indices of a graph built from that pose), for build_path."""

    def __init__(self, base: Graph, prob: Problem):
        self.circles = [turning_circle(prob.x0, prob.y0, prob.theta0, prob.rmin, d) for d in (1, -1)] + \
            base.circles[2:]
        self.obstacle_of = base.obstacle_of


def _fixed(prob, graph, c, phi0, d, want, route, goal):
    """Total length minus `want` along a fixed route after a hold of alpha on circle c
    (inf where the route does not exist), and the path after the hold."""
    gx, gy = goal

    def f(alpha):
        phi = phi0 + d * alpha
        x, y = c.point(phi)
        sub = replace(prob, x0=x, y0=y, theta0=c.heading_at(phi))
        pieces = build_path(sub, _Circles(graph, sub), route, gx, gy)
        if pieces is None:
            return math.inf, None
        return arc_cost(prob.wind, c.r, c.heading_at(phi0), d, alpha) + path_cost(prob.wind, pieces) - want, pieces
    return f


def _fixed_roots(prob, graph, c, phi0, d, want, lo, hi, total, goal):
    """Roots on the structures the shortest path has at either end of [lo, hi]: each trial
    builds one path instead of a graph. A structure may jump (a wrapped arc comes round by
    2 pi) away from the end it came from, so its sign change is looked for on FIXED_SPLIT
    steps from that end. The caller checks each root against the graph."""
    for end in (hi, lo):
        _, (_, g2, node, circle, ending) = total(end)
        f = _fixed(prob, graph, c, phi0, d, want, g2.route_to(node, circle, ending), goal)
        steps = np.linspace(hi, lo, FIXED_SPLIT + 1) if end == hi else np.linspace(lo, hi, FIXED_SPLIT + 1)
        f_end = f(end)[0]
        if not math.isfinite(f_end):
            continue
        for a in steps[1:]:
            f_a = f(float(a))[0]
            if not math.isfinite(f_a):
                break
            if (f_a < 0) != (f_end < 0):
                a0, a1, f0, f1 = (float(a), end, f_a, f_end) if f_a < 0 else (end, float(a), f_end, f_a)
                if a0 > a1:
                    a0, a1, f0, f1 = a1, a0, f1, f0
                if f0 < 0 <= f1:
                    yield _root(lambda a: f(a)[0], a0, a1, f0, f1)
                break
            end, f_end = float(a), f_a


def _predicted(prob, graph, c, phi0, d, want, alphas, i, total, goal, tried):
    """Follow the structure the shortest path has at grid point i along the grid (each
    structure once): (its first root, if it stays clear up to it; the last grid point up
    to which it stays clear and short of the total)."""
    _, (_, g2, node, circle, ending) = total(float(alphas[i]))
    route = g2.route_to(node, circle, ending)
    key = (route.circles, route.ending)
    if key in tried or g2.circles[route.circles[0]].d == d:
        return None, i  # tried, or the hold's own circle: the total stays flat, then jumps
    tried.add(key)
    f = _fixed(prob, graph, c, phi0, d, want, route, goal)
    prev = total(float(alphas[i]))[0] - want
    for j in range(i + 1, len(alphas)):
        value, pieces = f(float(alphas[j]))
        if pieces is None or not math.isfinite(value) or not graph.clear.path_clear(pieces) \
                or not graph.end_turn_clear(pieces):
            return None, j - 1
        if value >= 0:
            return _root(lambda a: f(a)[0], float(alphas[j - 1]), float(alphas[j]), prev, value), j - 1
        prev = value
    return None, len(alphas) - 1


def _dubins_to_point(r: float, x: float, y: float, heading: float, gx: float, gy: float) -> float:
    """The shortest path from the pose to the point with turns of radius >= r, ignoring the
    airspaces: C S or C C with either first turn (Bui, Soueres, Boissonnat, Laumond 1994).
    Every admissible path of the graph is such a path, so it is at least this long; a sweep
    within rounding of a whole turn counts as none, which only lowers the bound."""
    best = math.inf
    for d in (1, -1):
        c = turning_circle(x, y, heading, r, d)
        phi = c.angle_of(x, y)
        t = tangent_to_point(c, gx, gy)
        if t is not None:
            best = min(best, r * snap_sweep(c.sweep(phi, c.angle_of(*t.start))) + t.length)
        for branch in (1, -1):
            cc = turn_to_point(c, r, gx, gy, branch)
            if cc is not None:
                best = min(best, r * (snap_sweep(c.sweep(phi, cc[0])) + snap_sweep(cc[2])))
    return best if math.isfinite(best) else math.hypot(gx - x, gy - y)  # (the point itself)


def _root(f, lo: float, hi: float, f_lo: float, f_hi: float, steps: int = ROOT_STEPS) -> float:
    """Where f crosses zero in [lo, hi] (f(lo) < 0 <= f(hi)): the end with f >= 0."""
    return illinois(f, lo, hi, f_lo, f_hi, 1e-15, steps)[1]


def _assemble(prob, sol, c, ci, phi0, d, k, alpha, sub, g2, node, circle, ending, total_needed) -> Solution:
    gx, gy = prob.target_at(sol.time)
    route2 = g2.route_to(node, circle, ending)
    rest = build_path(sub, g2, route2, gx, gy)
    first = rest[0]
    merged = first.circle.d == d  # same direction at the same pose: the same circle
    sweep = TWO_PI * k + alpha
    if merged:
        pieces = [Arc(c, phi0, sweep + first.sweep, "hold")] + rest[1:]
    else:
        pieces = [Arc(c, phi0, sweep, "hold")] + rest
    length = path_cost(prob.wind, pieces)
    hold = Hold(d, k, alpha, merged, first.circle.d, sol.length,
                (total_needed - sol.length) / prob.vp, c.r * sweep)
    out = Solution(sol.time, Route((ci,) + route2.circles[1:], route2.ending), pieces, length,
                   total_needed - length, sol.grid_points, sol.evaluations, sol.notes + [
                       f"delay of {hold.delay_s:.6g} s absorbed by {k} whole turn(s) and "
                       f"{math.degrees(alpha):.6g} degrees more on the start turn"])
    out.hold = hold
    return out


def _loops(prob: Problem, graph: Graph, shortest: Solution, total_needed: float) -> Solution | None:
    """The delay as m whole loops of one radius r >= R_min (2 pi r m = the delay) on a
    straight of the path, tangent to it and clear of every airspace: the place with the
    most clearance over every straight, both sides and LOOP_SPOTS points along each,
    trying the tightest loops first. None if the delay is under one R_min loop or no
    loop fits."""
    delay = total_needed - shortest.length
    per_radius = arc_cost(prob.wind, 1.0, 0.0, 1, TWO_PI)  # a whole loop's cost per unit radius (2 pi in still air)
    m_most = int(delay // (per_radius * prob.rmin))
    cl = graph.clear
    for m in range(m_most, max(0, m_most - LOOP_COUNTS), -1):
        r = max(delay / (per_radius * m), prob.rmin)  # never below R_min by rounding
        best = None
        for i, line in enumerate(shortest.pieces):
            if not isinstance(line, Line) or line.length <= graph.eps:
                continue
            h = line.heading
            s = line.length * (np.arange(LOOP_SPOTS) + 0.5) / LOOP_SPOTS
            px, py = line.start[0] + s * math.cos(h), line.start[1] + s * math.sin(h)
            for side in (1, -1):  # turning_circle's centre, vectorised
                cx, cy = px - side * r * math.sin(h), py + side * r * math.cos(h)
                margin = (np.hypot(cx[:, None] - cl.ox, cy[:, None] - cl.oy) - cl.orc - r).min(axis=1) \
                    if cl.ox.size else np.full(s.size, np.inf)
                j = int(np.argmax(margin))
                if margin[j] >= 0 and (best is None or margin[j] > best[0]):
                    best = (float(margin[j]), i, float(s[j]), side)
        if best is None:
            continue
        _, i, at, side = best
        line = shortest.pieces[i]
        x, y, h = line.at(at)
        loop = turning_circle(x, y, h, r, side)
        if not cl.circle_clear((loop.cx, loop.cy), r):
            continue
        pieces = shortest.pieces[:i] + [Line(line.start, (x, y)), Arc(loop, loop.angle_of(x, y), TWO_PI * m, "hold"),
                                        Line((x, y), line.end)] + shortest.pieces[i + 1:]
        extra = Extra("loop", m, r, side, r * TWO_PI * m)
        return _with_extra(prob, shortest, pieces, extra, total_needed, None,
                           f"{m} loop(s) of radius {r:.6g} on a straight")
    return None


def _airspace_turns(prob: Problem, graph: Graph, sol: Solution, shortest: Solution, total_needed: float,
                    check=None, graphs: dict | None = None) -> Solution | None:
    """The delay as k whole turns on the circle the path follows around an airspace, where
    that whole circle is clear, and the rest on the start turn or as loops."""
    tol = 1e-10 * max(prob.scale, total_needed)
    for arc in shortest.pieces:
        if not (isinstance(arc, Arc) and arc.airspace is not None):
            continue
        c = arc.circle
        if not graph.clear.arc_clear(c, arc.phi0, TWO_PI - 1e-9):
            continue
        turn = arc_cost(prob.wind, c.r, 0.0, 1, TWO_PI)  # V_P x a whole turn's time (from any heading)
        for k in range(int((total_needed - shortest.length) // turn), 0, -1):
            extra = Extra("airspace", k, c.r, c.d, k * (TWO_PI * c.r), arc.airspace)
            rest = total_needed - k * turn
            if rest - shortest.length <= tol:
                held = shortest
            else:
                held = _on_start_turn(prob, graph, sol, rest, check, graphs) or _loops(prob, graph, shortest, rest)
            if held is None:
                continue
            j = next((j for j, p in enumerate(held.pieces) if isinstance(p, Arc) and p.airspace == arc.airspace
                      and p.circle == c and p.role != "hold"), None)
            if j is None:
                continue  # the path after the start turn's hold goes another way
            p = held.pieces[j]
            pieces = held.pieces[:j] + [Arc(c, p.phi0, TWO_PI * k, "hold", p.airspace)] + held.pieces[j:]
            return _with_extra(prob, held, pieces, extra, total_needed, held.hold,
                               f"{k} whole turn(s) on the circle around airspace {prob.zone_name(arc.airspace)}")
    return None


def _with_extra(prob, base: Solution, pieces, extra: Extra, total_needed: float, hold: Hold | None,
                text: str) -> Solution:
    """`base` with `extra` flown along it (pieces): the Solution and its Hold."""
    length = path_cost(prob.wind, pieces)
    shortest = hold.shortest_length if hold else base.length
    delay_s = (total_needed - shortest) / prob.vp
    if hold is None:
        hold = Hold(extra.direction, extra.turns, 0.0, False, extra.direction, shortest, delay_s, extra.length,
                    on_start=False, elsewhere=(extra,))
        notes = base.notes + [f"delay of {delay_s:.6g} s absorbed by {text}"]
    else:
        hold = replace(hold, delay_s=delay_s, hold_length=hold.hold_length + extra.length,
                       elsewhere=hold.elsewhere + (extra,))
        # the note of the part held before, restated with the whole delay
        notes = base.notes[:-1] + [f"delay of {delay_s:.6g} s absorbed by {text}, and "
                                   + base.notes[-1].split(" absorbed by ", 1)[1]]
    out = Solution(base.time, base.route, pieces, length, total_needed - length, base.grid_points, base.evaluations,
                   notes)
    out.hold = hold
    return out
