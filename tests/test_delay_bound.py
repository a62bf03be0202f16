"""The obstacle-free bound that lets the delay search skip start-turn grid points.

A grid point of the start turn whose total (hold + shortest admissible path) is surely
above V_P T, by the shortest path with turns of at least R_min that ignores the airspaces,
builds no graph there (delay._on_start_turn): only its sign counts. The bound must never
exceed the graph's length (it would skip a point that matters), must equal it in the open,
and skipping must change no plan.
"""
import json
import math
import random
from pathlib import Path

import numpy as np
import pytest

from gcs.planning import delay
from gcs.planning.graph import Graph, Obstacle, Problem
from gcs.planning.planner import plan_scenario

DATA = Path(__file__).resolve().parent / "data"


def poses_and_points(rng, n):
    for _ in range(n):
        rmin = rng.uniform(0.3, 2.0)
        pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0, 2 * math.pi))
        # meeting points near the pose (inside its turning circles, where only C C reaches) and far
        pts = np.array([(pose[0] + rng.uniform(-8, 8) * s, pose[1] + rng.uniform(-8, 8) * s)
                        for s in (0.05, 0.3, 1.0) for _ in range(30)])
        yield rmin, pose, pts


def problem(rmin, pose, obstacles=()):
    return Problem(pose[0], pose[1], pose[2], 1.0, rmin, 0.0, 0.0, 0.0, 0.0, list(obstacles))


def test_in_the_open_the_bound_is_the_graphs_length():
    rng = random.Random(3)
    for rmin, pose, pts in poses_and_points(rng, 40):
        lengths = Graph(problem(rmin, pose)).lengths_to(pts[:, 0], pts[:, 1]).length
        bound = [delay._dubins_to_point(rmin, *pose, x, y) for x, y in pts]
        assert np.allclose(bound, lengths, rtol=1e-9, atol=1e-9)


def test_among_airspaces_the_bound_never_exceeds_the_graphs_length():
    rng = random.Random(5)
    finite = 0
    for rmin, pose, pts in poses_and_points(rng, 60):
        obstacles = []
        while len(obstacles) < rng.randint(1, 3):
            cx, cy, r = rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(0.5, 4)
            if math.hypot(cx - pose[0], cy - pose[1]) > r + 0.1:
                obstacles.append(Obstacle(cx, cy, max(r, rmin), r, f"a{len(obstacles)}", r))
        reach = Graph(problem(rmin, pose, obstacles)).lengths_to(pts[:, 0], pts[:, 1])
        for (x, y), length in zip(pts, reach.length):
            if math.isfinite(length):
                finite += 1
                assert delay._dubins_to_point(rmin, *pose, x, y) <= length * (1 + 1e-12) + 1e-12
    assert finite > 2000


@pytest.mark.parametrize("name, wind", [("delayed-loops.json", None), ("delayed-sweep.json", None),
                                        ("delayed-loops.json", 3.0)])
def test_skipping_grid_points_changes_no_plan_and_builds_fewer_graphs(monkeypatch, name, wind):
    scn = {**json.loads((DATA / name).read_text()), "time_budget_s": 60}
    if wind is not None:  # a wind of 0.1 V_a: the bound is divided by the fastest ground speed
        scn["wind"] = {"speed": 0.1 * scn["pursuer"]["speed"], "from_theta": wind}
    built = []
    real = delay.Graph

    class Counted(real):
        def __init__(self, *args, **kwargs):
            built.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(delay, "Graph", Counted)
    fast = plan_scenario(scn)
    n_fast = len(built)
    built.clear()
    monkeypatch.setattr(delay, "SKIP", math.inf)  # no grid point is ever skipped
    full = plan_scenario(scn)
    n_full = len(built)
    assert fast.delay is not None and fast.delay == full.delay
    assert fast.route == full.route and fast.intercept.time_s == full.intercept.time_s
    assert [(s.type, s.role, s.start, s.end, s.length) for s in fast.segments] == \
        [(s.type, s.role, s.start, s.end, s.length) for s in full.segments]
    assert n_fast <= n_full
    if name == "delayed-loops.json":  # the right start turn's totals after the jump lie above V_P T
        assert n_fast <= n_full - 10
