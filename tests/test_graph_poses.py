"""Graphs from moved start poses (the delay search's) keep the airspace circles' endings.

The final lines and C C endings from the airspace circles to a meeting point do not depend
on the start pose, so a graph keeps them per point (Graph._fixed_endings), shared with the
graphs built on it from other poses. What lengths_to gives from them must be exactly what
it measures afresh, and what a graph built from nothing at that pose gives: the same
lengths, nodes, circles and endings, to the last bit.
"""
import math
import random

import numpy as np

from gcs.planning.geometry import turning_circle
from gcs.planning.graph import Graph, Obstacle, Problem
from gcs.planning.wind import Wind

FRESH = np.array([np.inf])  # `within` = inf: every ending measured again, none taken from the kept ones


def random_problem(rng, mode):
    rmin = rng.uniform(0.3, 2.0)
    obstacles = []
    while len(obstacles) < rng.randint(1, 4):
        cx, cy, r = rng.uniform(-12, 12), rng.uniform(-12, 12), rng.uniform(0.5, 4)
        if math.hypot(cx, cy) > r + 2 * rmin + 0.2 and \
                all(math.hypot(cx - o.cx, cy - o.cy) > r + o.rc for o in obstacles):
            obstacles.append(Obstacle(cx, cy, max(r + 0.1, rmin), r + 0.1, f"a{len(obstacles)}", r))
    wind = Wind(0.1, rng.uniform(0, 2 * math.pi)) if rng.random() < 0.3 else None
    return Problem(0.0, 0.0, rng.uniform(0, 2 * math.pi), 5.0, rmin, 14.0, 3.0, -1.0, 0.5, obstacles,
                   mode=mode, horizon=60.0, wind=wind)


def same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(a, b))


def test_kept_endings_give_exactly_the_lengths_measured_afresh_from_random_poses():
    rng = random.Random(11)
    finite = compared = 0
    for i in range(60):
        prob = random_problem(rng, "tour" if i % 3 == 0 else "avoid")
        base = Graph(prob)
        points = [(rng.uniform(-15, 15), rng.uniform(-15, 15)) for _ in range(4)] + \
            [prob.target_at(t) for t in (1.0, 4.0)]
        for exit_turn in (False, True):
            prob.exit_turn = exit_turn  # as the planner sets it on a problem whose graph it keeps
            for _ in range(4):
                d = rng.choice((1, -1))
                c = turning_circle(prob.x0, prob.y0, prob.theta0, prob.rmin, d)
                phi = c.angle_of(prob.x0, prob.y0) + d * rng.uniform(0, 2 * math.pi)
                x, y = c.point(phi)
                sub = Problem(**{**prob.__dict__, "x0": x, "y0": y, "theta0": c.heading_at(phi)})
                alone = Graph(sub)  # built from nothing (everything is within the horizon's reach)
                for g in (base, Graph(sub, base=base)):
                    for gx, gy in points:
                        px, py = np.array([gx]), np.array([gy])
                        kept = g.lengths_to(px, py)
                        assert same(kept, g.lengths_to(px, py))  # and once more from what was kept
                        assert same(kept, g.lengths_to(px, py, FRESH))
                        if g is not base:
                            assert same(kept, alone.lengths_to(px, py, FRESH))
                        compared += 1
                        finite += bool(np.isfinite(kept.length[0]))
    assert compared == 60 * 2 * 4 * 2 * 6
    assert finite > compared // 3


def test_a_changed_exit_turn_is_not_answered_from_endings_kept_without_it():
    rng = random.Random(4)
    changed = 0
    for _ in range(40):
        prob = random_problem(rng, "avoid")
        graph = Graph(prob)
        # points just outside an airspace, where a path arriving may have no clear turn after
        o, at = prob.obstacles[0], rng.uniform(0, 2 * math.pi)
        px, py = np.array([o.cx + (o.rc + 0.05) * math.cos(at)]), np.array([o.cy + (o.rc + 0.05) * math.sin(at)])
        prob.exit_turn = False
        before = graph.lengths_to(px, py)
        prob.exit_turn = True
        after = graph.lengths_to(px, py)
        assert same(after, graph.lengths_to(px, py, FRESH))
        changed += not same(before, after)
    assert changed > 0


def test_where_every_line_leaves_a_start_circle_the_costs_are_scipys_dijkstra():
    """One airspace (or none within reach of another): Graph._dijkstra takes each node's one
    step instead of searching; the costs must be the search's to the bit (the predecessors
    follow from them)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    rng = random.Random(8)
    one_step = 0
    for i in range(80):
        prob = random_problem(rng, "tour" if i % 2 else "avoid")
        del prob.obstacles[1 + (i % 3 == 0):]  # one airspace, some with a second
        for g in (Graph(prob), Graph(Problem(**{**prob.__dict__, "theta0": prob.theta0 + 1.0}), base=Graph(prob))):
            u, e, c = g._relax
            n = len(g.node_circle)
            searched = dijkstra(csr_matrix((c, (u, e + 2)), shape=(n, n)), indices=[0, 1], min_only=True)
            assert np.array_equal(g.dist, searched)
            one_step += bool(u.size) and u.max() < 2
    assert one_step > 60
