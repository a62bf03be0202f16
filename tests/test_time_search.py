"""The time search is certified: an intercept window narrower than the search grid is found.

Planted windows: a target faster than the pursuer that passes close ahead and leaves
(reachable only while it passes), and the same target seen only through a narrow gap
between two small airspaces. The search's earliest time is compared with a dense scan of
L(T) - V_P T (the graph's own lengths, 400,000 times): it must equal the scan's first
hit within the scan's spacing, where the grid alone (spacing `time_step`) missed several.
"""
import math
import random

import numpy as np
import pytest

from gcs.planning.events import event_times
from gcs.planning.graph import Graph, Obstacle, Problem
from gcs.planning.planner import plan_scenario
from gcs.planning.search import earliest_intercept, time_step

SCAN = 400_000


def scan(prob: Problem, graph: Graph, t_end: float):
    """First time f = L - V_P T <= 0 on a dense grid, the grid's spacing, and how long that
    first window lasts on the grid."""
    ts = np.linspace(0.0, t_end, SCAN)
    f = np.concatenate([graph.lengths_to(*prob.target_at(ts[c:c + 40_000])).length - prob.vp * ts[c:c + 40_000]
                        for c in range(0, SCAN, 40_000)])
    hit = np.flatnonzero(f <= 0)
    if not hit.size:
        return None, ts[1], 0.0
    after = np.flatnonzero(f[hit[0]:] > 0)
    width = ts[hit[0] + after[0]] - ts[hit[0]] if after.size else math.inf
    return ts[hit[0]], ts[1], width


def passing(rng: random.Random, gap: bool) -> Problem:
    """A target (3 to 8 times the pursuer's speed) crossing the pursuer's heading d ahead
    just after the pursuer could be there; with `gap`, behind two 0.3-radius airspaces
    with a 0.01-0.04 gap between their clearance circles on the pursuer's heading."""
    vt, d = rng.uniform(3, 8), rng.uniform(2, 5)
    # the straight reach |G - P0| <= T holds only for T - d in a window of width about
    # (2 d / vt^2) sqrt(1 - u) when the target is at (d, 0) at d (1 - u / (2 vt^2))
    t1 = d * (1 - rng.uniform(0.9, 0.99) / (2 * vt * vt))
    obs = []
    if gap:
        t1 = d * (1 + 10 ** rng.uniform(-4, -2))
        half, r = rng.uniform(0.005, 0.02), 0.3
        x = rng.uniform(0.35, 0.65) * d
        obs = [Obstacle(x, half + r, 1.0, r, "A"), Obstacle(x, -half - r, 1.0, r, "B")]
    return Problem(0.0, 0.0, 0.0, 1.0, 1.0, d, -vt * t1, 0.0, vt, obs, horizon=3 * t1)


@pytest.mark.parametrize("gap", [False, True])
def test_narrow_windows_are_found(gap):
    rng = random.Random(17 + gap)
    narrow = 0
    for _ in range(6):
        prob = passing(rng, gap)
        graph = Graph(prob)
        sol = earliest_intercept(prob, graph)
        first, h, width = scan(prob, graph, 2 * sol.time)
        assert first is not None
        # the scan's first hit is within h after the true earliest time
        assert first - h - 1e-9 <= sol.time <= first + 1e-9, (sol.time, first, h)
        narrow += width < time_step(prob)
    assert narrow >= 4  # windows shorter than the grid spacing were among them


def test_a_narrow_window_is_planned_and_verified():
    """End to end: the fast target seen through the gap is met there (or earlier, on a
    minimum-radius turn touching an airspace, turns.py), on a verified plan."""
    rng = random.Random(5)
    prob = passing(rng, True)
    sol = earliest_intercept(prob, Graph(prob))
    a, b = prob.obstacles
    scn = {"frame": "local", "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 1, "min_turn_radius": 1},
           "target": {"x": prob.tx, "y": prob.ty, "theta": math.pi / 2, "speed": prob.tvy},
           "airspaces": [{"name": o.name, "x": o.cx, "y": o.cy, "radius": o.rc} for o in (a, b)],
           "safety_margin": 0, "horizon_s": prob.horizon, "time_budget_s": 30}  # a delay is absorbed: slow
    plan = plan_scenario(scn)
    assert plan.verification.ok
    assert plan.intercept.time_s <= sol.time * (1 + 1e-12)
    first, h, width = scan(prob, Graph(prob), 2 * sol.time)
    assert width < time_step(prob) and abs(sol.time - first) <= h


def test_events_are_exact_crossings():
    """Events are where the target crosses a clearance circle, exactly (to rounding)."""
    o = Obstacle(3.0, 0.5, 1.0, 0.4, "A")
    prob = Problem(0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.1, [o], horizon=10.0)
    ev = event_times(prob, Graph(prob), 0.0, 10.0)
    on = [t for t in ev if abs(math.hypot(t - o.cx, 0.1 * t - o.cy) - o.rc) < 1e-12]
    assert len(on) == 2
