"""Absorb a delay: fly exactly V_P T when the shortest admissible path is shorter.

When the meeting point only becomes admissible at the earliest intercept time T*
(the target leaves an airspace, or an airspace stops hiding its track), the shortest
path to it is shorter than V_P T*, and a fixed-wing pursuer cannot wait. The delay is
absorbed by extending the start turn, where it is clear: turn k whole circles plus an
angle alpha on a start turning circle, then fly the shortest admissible path from
there. The total R (2 pi k + alpha) + L(alpha) is continuous in alpha except where L
jumps, and grows from L* at alpha = 0 towards L* + 2 pi R; alpha is bracketed on a
grid, the root solved on a fixed structure where the graph agrees (else by regula
falsi on the graph), and a bracket across a jump of L is rejected. Whole circles are
used only when the whole start circle is clear of airspaces. Keeping the hold at the
start keeps the intercept at the earliest T and the rest of the structure as the
search found it. The meeting point is first put exactly on the clearance circle the
target leaves (exit_crossing), so rounding decides none of this (docs/planner.md).
In wind every length here is a cost, V_P times a flight time (wind.py): the hold's turns
are timed through the wind like every other arc.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.errors import InfeasibleError
from gcs.planning.geometry import TWO_PI, Arc, turning_circle
from gcs.planning.graph import Graph, Problem, Route, build_path
from gcs.planning.search import Solution, illinois
from gcs.planning.wind import arc_cost, path_cost

# Grids over the clear part of the start turn: a coarse one first (the total grows
# nearly monotonically with alpha), the fine one only when the coarse one's brackets
# all straddle jumps of L.
GRIDS = (16, 64)
ROOT_STEPS = 100  # Illinois steps on a bracket; it converges in a few dozen
FIXED_ROUNDS = 4  # rounds of fixed-structure roots before Illinois on the graph itself
# The meeting point of a delayed intercept is where it first becomes admissible: on a
# clearance circle the target leaves. The time search stops within eps (1e-9 of the
# scale) inside it, where every clearance test of the delay search would be decided by
# rounding; the crossing itself, solved exactly, is searched instead when it lies this
# close (relative to the scale) to the found time.
SNAP = 1e-6


@dataclass(frozen=True)
class Hold:
    direction: int  # start circle the hold turns on: +1 left, -1 right
    full_turns: int
    extra_angle: float  # radians beyond the whole turns
    merged: bool  # the path after the hold continues on the same circle
    next_direction: int  # direction of the turn the shortest path starts with
    shortest_length: float
    delay_s: float
    hold_length: float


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
    vx, vy = prob.tvx, prob.tvy
    vv = vx * vx + vy * vy
    if vv == 0:
        return T
    gx, gy = prob.target_at(T)
    best = T
    for o in prob.obstacles:
        if abs(math.hypot(gx - o.cx, gy - o.cy) - o.rc) > SNAP * prob.scale:
            continue
        # |p0 + v t - c| = rc: the later root is where the target leaves the circle
        wx, wy = prob.tx - o.cx, prob.ty - o.cy
        b = wx * vx + wy * vy
        disc = b * b - vv * (wx * wx + wy * wy - o.rc * o.rc)
        if disc < 0:
            continue
        t_out = (-b + math.sqrt(disc)) / vv
        if T <= t_out <= T + SNAP * prob.scale / math.sqrt(vv):
            best = max(best, t_out)
    if best > T and not math.isfinite(graph.lengths_to(*(np.atleast_1d(v) for v in prob.target_at(best)))[0][0]):
        return T
    return best


def absorb(prob: Problem, graph: Graph, sol: Solution, check=None) -> Solution:
    T = exit_crossing(prob, graph, sol.time)
    gx, gy = prob.target_at(T)
    if T != sol.time:
        length = float(graph.lengths_to(np.array([gx]), np.array([gy]))[0][0])
        sol = replace(sol, time=T, length=length, slack=prob.vp * T - length)
    total_needed = prob.vp * T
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
            x, y = c.point(phi0 + d * alpha)
            sub = replace(prob, x0=x, y0=y, theta0=c.heading_at(phi0 + d * alpha))
            g2 = Graph(sub, base=graph)
            reach = g2.lengths_to(np.array([gx]), np.array([gy]))
            held = arc_cost(prob.wind, c.r, h0, d, alpha)
            return held + float(reach.length[0]), (sub, g2, int(reach.node[0]), int(reach.circle[0]),
                                                   int(reach.ending[0]))

        for n in GRIDS:
            # scanned in order and stopped at the first root: the least extra turning
            alphas = np.linspace(0.0, extent * (1 - 1e-9), n + 1)
            f1 = total(float(alphas[0]))[0] - want
            for i in range(n):
                f0, f1 = f1, total(float(alphas[i + 1]))[0] - want
                if not (math.isfinite(f0) and math.isfinite(f1)) or not (f0 < 0 <= f1):
                    continue
                lo, hi = float(alphas[i]), float(alphas[i + 1])
                for _ in range(FIXED_ROUNDS):
                    # the root on the structure at a bracket end; if the shortest path there
                    # has another, that root still narrows the bracket for the next round
                    root = next(_fixed_roots(prob, graph, c, phi0, d, want, lo, hi, total, (gx, gy)), None)
                    if root is None:
                        break
                    value, found = total(root)
                    if abs(value - want) <= tol:
                        return _assemble(prob, sol, c, ci, phi0, d, k, root, *found, total_needed)
                    if not (lo < root < hi and math.isfinite(value)):
                        break
                    if value < want:
                        lo, f0 = root, value - want
                    else:
                        hi, f1 = root, value - want
                root = _root(lambda a: total(a)[0] - want, lo, hi, f0, f1)
                value, found = total(root)
                if abs(value - want) > tol:
                    continue  # the bracket straddles a jump of L, not a root
                return _assemble(prob, sol, c, ci, phi0, d, k, root, *found, total_needed)
    raise InfeasibleError(
        f"the earliest intercept (t = {T:.6g} s) needs a delay of {(total_needed - sol.length) / prob.vp:.6g} s "
        "that cannot be flown clear of the airspaces from the start turn")


class _Circles:
    """The circles of paths from another start pose: its two turning circles, then the
    airspaces' of `base` (the indices of a graph built from that pose), for build_path."""

    def __init__(self, base: Graph, prob: Problem):
        self.circles = [turning_circle(prob.x0, prob.y0, prob.theta0, prob.rmin, d) for d in (1, -1)] + \
            base.circles[2:]
        self.obstacle_of = base.obstacle_of


def _fixed_roots(prob, graph, c, phi0, d, want, lo, hi, total, goal):
    """Roots on the structures the shortest path has at either end of [lo, hi]: each trial
    builds one path instead of a graph. The caller checks each against the graph."""
    gx, gy = goal
    for end in (hi, lo):
        _, (_, g2, node, circle, ending) = total(end)
        route = g2.route_to(node, circle, ending)

        def f(alpha):
            phi = phi0 + d * alpha
            x, y = c.point(phi)
            sub = replace(prob, x0=x, y0=y, theta0=c.heading_at(phi))
            pieces = build_path(sub, _Circles(graph, sub), route, gx, gy)
            hold = arc_cost(prob.wind, c.r, c.heading_at(phi0), d, alpha)
            return math.inf if pieces is None else hold + path_cost(prob.wind, pieces) - want

        f_lo, f_hi = f(lo), f(hi)
        if math.isfinite(f_lo) and math.isfinite(f_hi) and f_lo < 0 <= f_hi:
            yield _root(f, lo, hi, f_lo, f_hi)


def _root(f, lo: float, hi: float, f_lo: float, f_hi: float) -> float:
    """Where f crosses zero in [lo, hi] (f(lo) < 0 <= f(hi)): the end with f >= 0."""
    return illinois(f, lo, hi, f_lo, f_hi, 1e-15, ROOT_STEPS)[1]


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
