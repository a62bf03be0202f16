"""The tangent graph's shortcuts for many zones must not change a plan: tangents and nodes
left out by time (Graph._to_goal), endings not tested above V_P T (lengths_to `within`),
the larger window's graph grown from the smaller one's, a moved start's graph reusing its
base's costs, and Dijkstra on scipy with the heap order's predecessors."""
import functools
import heapq
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.planning import planner
from gcs.planning.graph import Graph
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from zones_scale import differences, field, fingerprint  # noqa: E402


@functools.lru_cache(maxsize=None)
def _problem(n, seed, reach=(4000, 6000)):
    """The planar problem plan_scenario solves for a bench field, with its zones near a path
    of at most `t_g` (the first window)."""
    seen = []
    init = Graph.__init__

    def spy(self, prob, base=None, reuse=None, grown=None):
        init(self, prob, base, reuse, grown)
        if base is None and reuse is None and prob.polygons:
            seen.append(self)

    mp = pytest.MonkeyPatch()
    mp.setattr(Graph, "__init__", spy)
    try:
        plan_scenario(parse_scenario(field(n, seed, True, reach)))
    finally:
        mp.undo()
    return seen[0]


@pytest.mark.parametrize("n, seed, wind", [(60, 0, None), (60, 1, None), (100, 2, None),
                                           (60, 1, {"speed": 4.0, "from_theta": 2.5})])
def test_plans_equal_those_without_the_time_bounds(monkeypatch, n, seed, wind):
    """In wind every cost is V_P x a flight time and the bounds use the fastest ground speed."""
    scn = parse_scenario(field(n, seed) | ({"wind": wind} if wind else {}))
    fast = fingerprint(plan_scenario(scn))
    monkeypatch.setattr(Graph, "_to_goal", lambda self, x, y: np.full(np.shape(x), -np.inf))
    lengths_to = Graph.lengths_to
    monkeypatch.setattr(Graph, "lengths_to", lambda self, gx, gy, within=None: lengths_to(self, gx, gy))
    slow = fingerprint(plan_scenario(scn))
    assert differences(fast, slow) == []


def test_time_bounds_leave_out_tangents_and_end_nodes():
    g = _problem(100, 2)
    assert g._skipped.size > len(g.edges)  # most tangents in reach cannot reach the target in time
    ends = np.flatnonzero(np.isfinite(g.dist))
    assert 0 < g._in_time(ends).sum() < ends.size


def test_lengths_within_a_bound_are_exact_and_the_rest_above_it():
    g = _problem(100, 2)
    prob = g.prob
    ts = np.linspace(0.2, 1.0, 200) * prob.horizon
    gx, gy = prob.target_at(ts)
    full = g.lengths_to(gx, gy)
    within = prob.vp * ts
    fast = g.lengths_to(gx, gy, within)
    met = full.length <= within
    assert met.any() and (~met).any()
    for a, b in zip(full, fast):
        assert np.array_equal(a[met], b[met])
    assert (fast.length[~met] > within[~met]).all()


def test_a_grown_graph_is_the_graph_built_alone():
    g = _problem(100, 2)
    prob = g.prob
    full = replace(prob, horizon=None)
    small = planner._near(full, 0.8 * prob.horizon, 0.0)
    large = planner._near(full, 1.5 * prob.horizon, 0.0)
    assert len(small.polygons) < len(large.polygons)
    alone, grown = Graph(large), Graph(large, grown=Graph(small))
    assert alone.edges == grown.edges
    assert np.array_equal(alone.dist, grown.dist) and alone.pred == grown.pred


def test_a_moved_start_keeps_its_base_costs():
    g = _problem(60, 0)
    c = g.circles[0]
    phi = c.angle_of(g.prob.x0, g.prob.y0) + 0.7
    x, y = c.point(phi)
    moved = Graph(replace(g.prob, x0=x, y0=y, theta0=c.heading_at(phi)), base=g)
    lent = moved._relax
    own = moved._pairs(np.arange(len(moved.node_circle)))
    key = lambda r: np.lexsort((r[1], r[0]))  # noqa: E731
    for a, b in zip((v[key(lent)] for v in lent), (v[key(own)] for v in own)):
        assert np.array_equal(a, b)


def test_dijkstra_is_a_heap_dijkstra_with_its_predecessors():
    """Distances bit for bit, and each node's predecessor the first popped of those giving its
    distance (smallest distance, then smallest index), as a heap-ordered Dijkstra keeps."""
    g = _problem(100, 2)
    u, e, c = g._relax
    n = len(g.node_circle)
    out = [[] for _ in range(n)]
    for ui, vi, ci in zip(u.tolist(), (e + 2).tolist(), c.tolist()):
        out[ui].append((vi, ci))
    dist, pred, done = [math.inf] * n, [-1] * n, [False] * n
    dist[0] = dist[1] = 0.0
    heap = [(0.0, 0), (0.0, 1)]
    while heap:
        du, ui = heapq.heappop(heap)
        if done[ui]:
            continue
        done[ui] = True
        for vi, ci in out[ui]:
            if du + ci < dist[vi]:
                dist[vi], pred[vi] = du + ci, ui
                heapq.heappush(heap, (dist[vi], vi))
    assert np.array_equal(np.array(dist), g.dist)
    assert pred == g.pred
    assert np.isfinite(g.dist).sum() > 500


def test_relaxations_do_not_depend_on_how_many_pairs_are_made_at_once():
    g = _problem(100, 2)
    rows = np.arange(len(g.node_circle))
    whole, pieces = g._pairs(rows), g._pairs(rows, chunk=7)
    assert whole[0].size > 1000
    for a, b in zip(whole, pieces):
        assert np.array_equal(a, b)
