"""Absorb a delay: fly exactly V_P T when the shortest admissible path is shorter.

When the meeting point only becomes admissible at the earliest intercept time T*
(the target leaves an airspace, or an airspace stops hiding its track), the shortest
path to it is shorter than V_P T*, and a fixed-wing pursuer cannot wait. The delay is
absorbed by extending the start turn, where it is clear: turn k whole circles plus an
angle alpha on a start turning circle, then fly the shortest admissible path from
there. The total R (2 pi k + alpha) + L(alpha) is continuous in alpha (almost
everywhere) and runs from L* at alpha = 0 to L* + 2 pi R at alpha = 2 pi, so every
delay has a solution; alpha is found by bracketing on a grid and bisection, and a
bracket across a jump of L is rejected. Whole circles are used only when the whole
start circle is clear of airspaces. Keeping the hold at the start keeps the intercept
at the earliest T and leaves the rest of the structure as the search found it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.errors import InfeasibleError
from gcs.planning.geometry import TWO_PI, Arc
from gcs.planning.graph import Graph, Problem, Route, build_path
from gcs.planning.search import Solution

GRID = 64
BISECTIONS = 80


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


def absorb(prob: Problem, graph: Graph, sol: Solution, check=None) -> Solution:
    T = sol.time
    gx, gy = prob.target_at(T)
    total_needed = prob.vp * T
    tol = 1e-10 * max(prob.scale, total_needed)
    first = graph.circles[sol.route.circles[0]].d
    for d in (first, -first):
        ci = 0 if d > 0 else 1
        c = graph.circles[ci]
        phi0 = c.angle_of(prob.x0, prob.y0)
        extent = _clear_extent(graph, ci, phi0)
        turn = TWO_PI * c.r
        k = int((total_needed - sol.length) // turn) if extent >= TWO_PI else 0
        want = total_needed - k * turn

        def total(alpha):
            if check:
                check("absorbing the delay")
            x, y = c.point(phi0 + d * alpha)
            sub = replace(prob, x0=x, y0=y, theta0=c.heading_at(phi0 + d * alpha))
            g2 = Graph(sub)
            reach = g2.lengths_to(np.array([gx]), np.array([gy]))
            return c.r * alpha + float(reach.length[0]), (sub, g2, g2.route_to(
                int(reach.node[0]), int(reach.circle[0]), int(reach.ending[0])))

        alphas = np.linspace(0.0, extent * (1 - 1e-9), GRID + 1)
        vals = [total(a)[0] - want for a in alphas]
        for i in range(GRID):
            f0, f1 = vals[i], vals[i + 1]
            if not (math.isfinite(f0) and math.isfinite(f1)) or not (f0 < 0 <= f1):
                continue
            lo, hi = alphas[i], alphas[i + 1]
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                if total(mid)[0] - want < 0:
                    lo = mid
                else:
                    hi = mid
            value, (sub, g2, route2) = total(hi)
            if abs(value - want) > tol:
                continue  # the bracket straddles a jump of L, not a root
            return _assemble(prob, sol, c, ci, phi0, d, k, hi, sub, g2, route2, total_needed)
    raise InfeasibleError(
        f"the earliest intercept (t = {T:.6g} s) needs a delay of {(total_needed - sol.length) / prob.vp:.6g} s "
        "that cannot be flown clear of the airspaces from the start turn")


def _assemble(prob, sol, c, ci, phi0, d, k, alpha, sub, g2, route2, total_needed) -> Solution:
    gx, gy = prob.target_at(sol.time)
    rest = build_path(sub, g2, route2, gx, gy)
    first = rest[0]
    merged = first.circle.d == d  # same direction at the same pose: the same circle
    sweep = TWO_PI * k + alpha
    if merged:
        pieces = [Arc(c, phi0, sweep + first.sweep, "hold")] + rest[1:]
    else:
        pieces = [Arc(c, phi0, sweep, "hold")] + rest
    length = sum(p.length for p in pieces)
    hold = Hold(d, k, alpha, merged, first.circle.d, sol.length,
                (total_needed - sol.length) / prob.vp, c.r * sweep)
    out = Solution(sol.time, Route((ci,) + route2.circles[1:], route2.ending), pieces, length,
                   total_needed - length, sol.grid_points, sol.evaluations, sol.notes + [
                       f"delay of {hold.delay_s:.6g} s absorbed by {k} whole turn(s) and "
                       f"{math.degrees(alpha):.6g} degrees more on the start turn"])
    out.hold = hold
    return out
