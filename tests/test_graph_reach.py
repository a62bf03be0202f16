"""The tangent graph leaves out circles no admissible path can touch (Graph._in_reach) and
the final lines from circles without goal nodes: plans must be exactly those of the full
graph, and the left-out circles must really be out of reach."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.planning import graph as graph_module
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from zones_scale import field  # noqa: E402


def _plan(scn):
    d = plan_scenario(scn).model_dump(mode="json")
    return {k: d.get(k) for k in ("intercept", "segments", "delay", "exit")}


def _close(a, b, path=""):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b)):
            _close(u, v, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert abs(a - b) <= 1e-12 * max(1.0, abs(a)), (path, a, b)
    else:
        assert a == b, path


@pytest.mark.parametrize("n, seed", [(40, 0), (60, 1), (60, 2)])
def test_plans_equal_those_of_the_full_graph(monkeypatch, n, seed):
    scn = parse_scenario(field(n, seed))
    fast = _plan(scn)
    monkeypatch.setattr(graph_module.Graph, "_in_reach", lambda self: np.ones(len(self.circles), dtype=bool))
    full = _plan(scn)
    _close(fast, full)


def test_circles_left_out_are_beyond_every_admissible_path():
    scn = parse_scenario(field(60, 0))
    seen = []
    init = graph_module.Graph.__init__

    def spy(self, prob, base=None, reuse=None, grown=None):
        init(self, prob, base, reuse, grown)
        if base is None:
            seen.append(self)

    mp = pytest.MonkeyPatch()
    mp.setattr(graph_module.Graph, "__init__", spy)
    try:
        plan = plan_scenario(scn)
    finally:
        mp.undo()
    assert any(not g.useful.all() for g in seen)  # the restriction does something on this field
    t = plan.intercept.time_s
    for g in seen:
        prob = g.prob
        gx, gy = prob.target_at(t)
        # no left-out circle has a point p with |p - P0| + |p - G(T)| <= V_P T at the intercept time
        out = ~g.useful
        lb = np.hypot(g.cx[out] - prob.x0, g.cy[out] - prob.y0) + np.hypot(g.cx[out] - gx, g.cy[out] - gy) - \
            2 * g.cr[out]
        if (prob.horizon or math.inf) >= t:
            assert (lb > prob.vp * t).all()
        # and no edge touches one
        assert not any(out[e.a] or out[e.b] for e in g.edges)
