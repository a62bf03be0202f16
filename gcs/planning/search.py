"""The earliest intercept: when and along which structure the pursuer meets the target.

The shortest admissible length L(T) to the target's position at time T comes from the
tangent graph (graph.py) for many T at once. The earliest T with L(T) <= V_P T is
bracketed on the grid and the events where L can jump (events.py), in time order; every
interval before the bracket is proved free by the rate bounds or split until it is, the
bracket is narrowed the same way, and the root is polished on the fixed structure found there.
Where that structure only becomes admissible inside the bracket (L jumps down), the
earliest admissible time is bisected and the slack is left to delay.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.errors import InfeasibleError
from gcs.planning.geometry import Arc, Line, Piece
from gcs.planning.events import Variation, event_times, excluded, line_rate
from gcs.planning.graph import Graph, Problem, Reach, Route, build_path, default_horizon, ground_speeds
from gcs.planning.wind import path_cost

GRID_MIN, GRID_MAX = 64, 4096
CHUNK = 128
REFINE_LEVELS, REFINE_POINTS = 4, 17
SPLIT = REFINE_POINTS - 1  # parts an interval the rate bounds cannot exclude is split into
TINY = 1e-12  # of the horizon: intervals narrower than this are not split further


# --- earliest intercept -----------------------------------------------------------

@dataclass
class Solution:
    time: float
    route: Route
    pieces: list[Piece]
    length: float  # its cost: V_P x flight time, the length in still air (graph.Problem.wind)
    slack: float  # V_P T - L: > 0 means the pursuer must absorb a delay
    grid_points: int = 0
    evaluations: int = 0
    notes: list[str] = field(default_factory=list)
    hold: object = None  # delay.Hold when a delay was absorbed


def earliest_intercept(prob: Problem, graph: Graph | None = None, check=None) -> Solution:
    """Earliest T with an admissible path no longer than V_P T. `check(stage)` may raise
    to enforce a time budget."""
    graph = graph or Graph(prob)
    horizon = prob.horizon or default_horizon(prob)
    step = time_step(prob)
    if not (math.isfinite(horizon) and math.isfinite(horizon / step)):
        raise InfeasibleError("the scenario's lengths and speeds are too far apart in magnitude to plan "
                              f"(horizon {horizon:.3g} s with a {step:.3g} s resolution)")
    m = int(min(GRID_MAX, max(GRID_MIN, math.ceil(horizon / step))))
    evals = 0

    def g(ts):
        nonlocal evals
        evals += len(ts)
        gx, gy = prob.target_at(ts)
        clear = graph.clear.points_clear(gx, gy)
        within = prob.vp * ts  # only whether L(T) <= V_P T is asked, and the path where it is
        if clear.all():
            reach = graph.lengths_to(gx, gy, within)
        else:  # a target inside an airspace has no admissible path: only the others are solved
            none = np.full(ts.shape, -1)
            reach = Reach(np.full(ts.shape, np.inf), none, none.copy(), np.zeros(ts.shape, dtype=int))
            if clear.any():
                part = graph.lengths_to(gx[clear], gy[clear], within[clear])
                for whole, some in zip(reach, part):
                    whole[clear] = some
        return reach.length - prob.vp * ts, reach

    found = _certified(prob, graph, horizon, m, g, check)
    if found is None:
        raise InfeasibleError(_no_intercept_reason(prob, graph, horizon))
    lo, hi = found
    if hi == 0:
        return _solve_at(prob, graph, 0.0, g, m, evals)
    crossed = _crossing(prob, graph, lo, hi, m, evals)
    if crossed is not None:
        return crossed
    return _refine(prob, graph, lo, hi, g, m, evals)


def _certified(prob: Problem, graph: Graph, horizon: float, m: int, g, check=None) -> tuple[float, float] | None:
    """A bracket (lo, hi] of the earliest T with L(T) <= V_P T: L(hi) <= V_P hi, and
    L > V_P T proved on [0, lo] (events.py); None when there is none in the horizon.

    The samples are the search grid and every event (where L may jump) after the first
    time a straight line could reach the target; they are evaluated in time order in
    chunks. Each interval between samples before the first hit is excluded by the rate
    bounds (`events.excluded`) or split in SPLIT parts, again and again, until its parts
    are excluded, one holds a hit (which is then the earliest) or they are as narrow as the
    final bracket. The bracket is then narrowed the same way to the grid spacing over
    SPLIT^REFINE_LEVELS.
    """
    start = _straight_reach(prob, horizon)
    if start is None:
        return None
    if check:  # every evaluation, splits included, counts against the time budget
        g = _checked(g, check)
    grid = np.linspace(0.0, horizon, m)
    ev = event_times(prob, graph, start, horizon)
    samples = np.unique(np.concatenate([grid[grid >= start], ev, [start]]))
    if start > 0:  # nothing before `start` can be reached: its first sample bounds nothing before it
        samples = samples[samples >= start]
    k_rate, var = line_rate(prob), Variation(prob, graph)
    width = (horizon / max(m - 1, 1)) / (REFINE_POINTS - 1) ** REFINE_LEVELS
    tiny = TINY * max(1.0, horizon)
    prev = None  # (t, L) of the last sample of the previous chunk
    for c0 in range(0, samples.size, CHUNK):
        ts = samples[c0:c0 + CHUNK]
        gv, reach = g(ts)
        lengths = reach.length
        if prev is not None:
            ts, lengths, gv = np.r_[prev[0], ts], np.r_[prev[1], lengths], np.r_[prev[1] - prob.vp * prev[0], gv]
        hit = np.flatnonzero(gv <= 0)
        if prev is None and hit.size and hit[0] == 0:
            return (0.0, 0.0) if ts[0] == 0 else (max(0.0, ts[0] - tiny), ts[0])
        end = hit[0] if hit.size else ts.size - 1
        a, b, la, lb = ts[:end], ts[1:end + 1], lengths[:end], lengths[1:end + 1]
        ok = excluded(prob.vp, k_rate, a, b, la, lb, var(a, b))
        for i in np.flatnonzero(~ok):
            if i == end - 1 and hit.size:
                break  # the interval ending at the hit: narrowed below
            inner = _first_hit(prob, var, k_rate, g, a[i], la[i], b[i], lb[i], width, tiny)
            if inner is not None:
                return inner
        if hit.size:
            return _narrow(prob, var, k_rate, g, ts[end - 1], lengths[end - 1], ts[end], lengths[end], width, tiny)
        prev = (ts[-1], lengths[-1])
    return None


def _checked(g, check):
    def checked(ts):
        check("the intercept-time search")
        return g(ts)
    return checked


def _first_hit(prob, var, k_rate, g, a, la, b, lb, width, tiny):
    """The earliest bracket in (a, b) (both ends with L > V_P T), or None when the
    interval is proved free of intercepts by splitting it."""
    if b - a <= max(width, tiny):
        # not split below the bracket's resolution: near the C C annulus's outer edge the
        # variation bound shrinks only as the square root of the width, and splitting on to
        # rounding level takes hundreds of thousands of evaluations as L - V_P T nears zero
        return None
    ts = np.linspace(a, b, SPLIT + 1)
    _, reach = g(ts[1:-1])
    lengths = np.r_[la, reach.length, lb]
    gv = lengths - prob.vp * ts
    hit = np.flatnonzero(gv[1:-1] <= 0)
    end = hit[0] + 1 if hit.size else SPLIT
    sa, sb, sla, slb = ts[:end], ts[1:end + 1], lengths[:end], lengths[1:end + 1]
    ok = excluded(prob.vp, k_rate, sa, sb, sla, slb, var(sa, sb))
    for i in np.flatnonzero(~ok):
        if i == end - 1 and hit.size:
            break
        inner = _first_hit(prob, var, k_rate, g, sa[i], sla[i], sb[i], slb[i], width, tiny)
        if inner is not None:
            return inner
    if hit.size:
        return _narrow(prob, var, k_rate, g, ts[end - 1], lengths[end - 1], ts[end], lengths[end], width, tiny)
    return None


def _narrow(prob, var, k_rate, g, a, la, b, lb, width, tiny):
    """(a, b] holds the earliest hit (L(b) <= V_P b, L(a) > V_P a): split it until it is at
    most `width` wide, keeping the earliest part that is not proved free."""
    while b - a > width and b - a > tiny:
        ts = np.linspace(a, b, SPLIT + 1)
        _, reach = g(ts[1:-1])
        lengths = np.r_[la, reach.length, lb]
        gv = lengths - prob.vp * ts
        hit = np.flatnonzero(gv[1:] <= 0)[0] + 1  # b itself at the latest
        sa, sb, sla, slb = ts[:hit], ts[1:hit + 1], lengths[:hit], lengths[1:hit + 1]
        ok = excluded(prob.vp, k_rate, sa, sb, sla, slb, var(sa, sb))
        for i in np.flatnonzero(~ok[:-1]):
            inner = _first_hit(prob, var, k_rate, g, sa[i], sla[i], sb[i], slb[i], width, tiny)
            if inner is not None:
                return inner
        a, la, b, lb = ts[hit - 1], lengths[hit - 1], ts[hit], lengths[hit]
    return a, b


def _straight_reach(prob: Problem, horizon: float) -> float | None:
    """A time a little before the target first comes within the pursuer's fastest ground
    speed x T of its start (no path is shorter than the straight line, so no intercept is
    earlier), or None if it never does within the horizon: the first root of
    (V_T^2 - V^2) t^2 + 2 (P - P0) . V_T t + |P - P0|^2 <= 0."""
    vg = ground_speeds(prob)[1]
    wx, wy = prob.tx - prob.x0, prob.ty - prob.y0
    a = prob.vt ** 2 - vg * vg
    b = 2 * (wx * prob.tvx + wy * prob.tvy)
    c = wx * wx + wy * wy
    if c == 0:
        return 0.0
    disc = b * b - 4 * a * c
    if a < 0:  # the pursuer is faster: reachable from the positive root on
        t = (-b - math.sqrt(disc)) / (2 * a)
    elif disc < 0 or (a == 0 and b >= 0) or (a > 0 and b >= 0):
        return None
    elif a == 0:
        t = -c / b
    else:  # the target comes towards the pursuer and passes: reachable between the roots
        t = (-b - math.sqrt(disc)) / (2 * a)
    if t > horizon:
        return None
    return max(0.0, t * (1 - 1e-9) - 1e-12 * max(1.0, horizon))


def _solve_at(prob, graph, t, g, m, evals) -> Solution:
    """Intercept at the start: the target is where the pursuer already is."""
    start = (prob.x0, prob.y0)
    c = graph.circles[0]
    phi = c.angle_of(*start)
    return Solution(0.0, Route((0,)), [Arc(c, phi, 0.0, "start-turn"), Line(start, start)], 0.0, 0.0, m, evals,
                    notes=["the target starts at the pursuer's position"])


def _refine(prob: Problem, graph: Graph, lo: float, hi: float, g, m, evals) -> Solution:
    """Root of L(T) - V_P T on the structure found at `hi` (regula falsi, Illinois)."""
    _, reach = g(np.array([hi]))
    route = graph.route_to(int(reach.node[0]), int(reach.circle[0]), int(reach.ending[0]))

    def f(t):
        gx, gy = prob.target_at(t)
        pieces = build_path(prob, graph, route, gx, gy)
        if pieces is None:
            return math.inf, None
        return path_cost(prob.wind, pieces) - prob.vp * t, pieces

    f_lo, _ = f(lo)
    f_hi, _ = f(hi)
    if not math.isfinite(f_lo) or f_lo <= 0:
        # The structure only becomes admissible inside the bracket: L(T) jumps down,
        # and the pursuer arrives early. Bisect for where it becomes admissible.
        return _jump(prob, graph, route, lo, hi, f, m, evals)
    # L - V_P T falls through zero: the root finder wants the rising function
    a, b, fa, fb = illinois(lambda t: -f(t)[0], lo, hi, -f_lo, -f_hi, 1e-14)
    fa, fb = -fa, -fb
    # b is on the side with L <= V_P T; a only where it is as close to a root (not across a jump,
    # such as an arc's sweep snapping from 2 pi to 0 just before the wrap)
    t = b if abs(fb) <= abs(fa) or abs(fa) > 1e-9 * max(prob.scale, prob.vp * b) else a
    _, pieces = f(t)
    if pieces is None or not graph.clear.path_clear(pieces) or not graph.end_turn_clear(pieces):
        return _jump(prob, graph, route, lo, hi, f, m, evals)
    length = path_cost(prob.wind, pieces)
    return Solution(t, route, pieces, length, prob.vp * t - length, m, evals)


def illinois(f, lo: float, hi: float, f_lo: float, f_hi: float, rtol: float,
             steps: int = 200) -> tuple[float, float, float, float]:
    """Regula falsi (Illinois) on a bracket with f(lo) < 0 <= f(hi); returns the final
    bracket (lo, hi, f(lo), f(hi)), narrower than rtol * max(1, hi) unless f is zero at
    hi or the steps ran out. It keeps the bracket, so a jump of f is converged on too and
    the caller tells it from a root by the value. A non-finite f(hi) (no path there) is
    bisected, and so is a secant that rounding puts on an end of the bracket.
    """
    side = 0
    for _ in range(steps):
        c = (lo * f_hi - hi * f_lo) / (f_hi - f_lo) if math.isfinite(f_hi) else 0.5 * (lo + hi)
        if not lo < c < hi:
            c = 0.5 * (lo + hi)
            if not lo < c < hi:
                break
        fc = f(c)
        if fc < 0:
            lo, f_lo = c, fc
            if side == -1:
                f_hi /= 2
            side = -1
        else:
            hi, f_hi = c, fc
            if side == 1:
                f_lo /= 2
            side = 1
        if fc == 0 or hi - lo < rtol * max(1.0, hi):
            break
    return lo, hi, f_lo, f_hi


def _jump(prob, graph, route, lo, hi, f, m, evals) -> Solution:
    def admissible(t):
        val, pieces = f(t)
        return pieces is not None and val <= 0 and graph.clear.path_clear(pieces) and graph.end_turn_clear(pieces) and \
            math.isfinite(graph.lengths_to(*map(np.atleast_1d, prob.target_at(t))).length[0])

    crossed = _crossing(prob, graph, lo, hi, m, evals)
    if crossed is not None:
        return crossed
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
    length = path_cost(prob.wind, pieces)
    return Solution(b, route, pieces, length, prob.vp * b - length, m, evals, notes=[EARLY])


EARLY = "shortest admissible path is shorter than V_P T at the earliest intercept"


def _crossing(prob: Problem, graph: Graph, lo: float, hi: float, m, evals) -> Solution | None:
    """The intercept at the first time in (lo, hi] the target leaves a clearance circle it is
    inside at lo, if the pursuer can be there by then (the rest is a delay).

    Mostly that is how a meeting point becomes admissible; nothing before the crossing is
    (but its last eps, where rounding decides), so it is the earliest intercept, solved
    exactly. None if there is no such crossing or the pursuer cannot make it.
    """
    # the bracket may end at the leaving time itself, computed as an event (rounding apart)
    reach = hi + 1e-12 * max(1.0, hi)
    times = sorted(t for o in prob.obstacles if (t := _leaving(prob, o, lo)) is not None and t <= reach)
    if not times:
        return None
    t = times[0]
    gx, gy = prob.target_at(t)
    reach = graph.lengths_to(np.atleast_1d(gx), np.atleast_1d(gy))
    length = float(reach.length[0])
    if not (math.isfinite(length) and length <= prob.vp * t):
        return None
    route = graph.route_to(int(reach.node[0]), int(reach.circle[0]), int(reach.ending[0]))
    pieces = build_path(prob, graph, route, gx, gy)
    if pieces is None or not graph.clear.path_clear(pieces) or not graph.end_turn_clear(pieces):
        return None
    return Solution(t, route, pieces, length, prob.vp * t - length, m, evals, notes=[EARLY])


def leave_time(prob: Problem, o) -> float | None:
    """When the target leaves obstacle o's clearance circle (the later root of
    |p0 + v t - c| = rc), or None if its track misses the circle."""
    vx, vy = prob.tvx, prob.tvy
    vv = vx * vx + vy * vy
    wx, wy = prob.tx - o.cx, prob.ty - o.cy
    b = wx * vx + wy * vy
    disc = b * b - vv * (wx * wx + wy * wy - o.rc * o.rc)
    if vv == 0 or disc < 0:
        return None
    return (-b + math.sqrt(disc)) / vv


def _leaving(prob: Problem, o, t0: float) -> float | None:
    """The time after t0 the target leaves o's clearance circle, if it is inside at t0."""
    t = leave_time(prob, o)
    if t is None or t <= t0:
        return None
    gx, gy = prob.target_at(t0)
    return t if math.hypot(gx - o.cx, gy - o.cy) < o.rc else None


def at_time(prob: Problem, graph: Graph, t: float) -> Solution | None:
    """The shortest admissible path to the target's position at time t (slack V_P t - L),
    or None when there is none."""
    reach = graph.lengths_to(*map(np.atleast_1d, prob.target_at(t)))
    if not math.isfinite(reach.length[0]):
        return None
    route = graph.route_to(int(reach.node[0]), int(reach.circle[0]), int(reach.ending[0]))
    pieces = build_path(prob, graph, route, *prob.target_at(t))
    length = path_cost(prob.wind, pieces)
    return Solution(t, route, pieces, length, prob.vp * t - length)


def time_step(prob: Problem) -> float:
    """The search grid's spacing: half the smallest radius over the closing speed."""
    return min([prob.rmin] + [o.rho for o in prob.obstacles]) / (ground_speeds(prob)[1] + prob.vt) / 2


def _no_intercept_reason(prob: Problem, graph: Graph, horizon: float) -> str:
    ts = np.linspace(0.0, horizon, 257)
    gx, gy = prob.target_at(ts)
    for name, always in zip(prob.zone_names(), graph.clear.inside(gx, gy).all(axis=0)):
        if always:
            return f"the target stays inside airspace {name} for the whole {horizon:.6g} s horizon"
    if prob.wind is not None and prob.vt > 0:
        along = prob.vp * prob.wind.ground_factor(math.atan2(prob.tvy, prob.tvx))
        if along <= prob.vt:
            return (f"in this wind the pursuer's ground speed along the target's course ({along / prob.vp:.4g} of its "
                    f"airspeed {prob.speed_text(0)}) is not above the target's ({prob.speed_text(1)}): it cannot be "
                    f"caught from behind within the {horizon:.6g} s horizon")
    if prob.vp - prob.vt <= 1e-9 * prob.vp:  # equal within rounding, as default_horizon takes them
        return (f"the target ({prob.speed_text(1)}) is at least as fast as the pursuer ({prob.speed_text(0)}) "
                f"and cannot be caught within the {horizon:.6g} s horizon")
    return f"no admissible intercept within the {horizon:.6g} s horizon (every meeting point is blocked)"
