"""The clearance model: scalar and vectorised forms agree, and both agree with exact distances."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gcs.planning.clearance import Clearance, arc_free, arcs_free
from gcs.planning.geometry import TWO_PI, Arc, Circle, Line, point_arc_distance, point_segment_distance, wrap
from gcs.planning.graph import Obstacle

EPS = 1e-9
BORDER = 1e-6  # cases this close to touching are left out: float rounding decides them

coord = st.floats(-100.0, 100.0, allow_nan=False)
radius = st.floats(1.0, 40.0, allow_nan=False)
obstacle = st.builds(lambda x, y, r: Obstacle(x, y, r, r, "a"), coord, coord, radius)
obstacles = st.lists(obstacle, min_size=0, max_size=5)
point = st.tuples(coord, coord)
circle = st.builds(Circle, coord, coord, radius, st.sampled_from([1, -1]))
angle = st.floats(0.0, TWO_PI, allow_nan=False, exclude_max=True)
sweep = st.floats(0.0, TWO_PI - 1e-6, allow_nan=False)


def margin(obs, dist_fn) -> float:
    """Smallest (distance - clearance radius) over the airspaces."""
    return min((dist_fn(o) - o.rc for o in obs), default=math.inf)


@settings(max_examples=300, deadline=None)
@given(obstacles, st.lists(point, min_size=1, max_size=20))
def test_points_scalar_and_vectorised_agree_with_the_distance(obs, pts):
    clear = Clearance(obs, EPS)
    x, y = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    vec = clear.points_clear(x, y)
    assert vec.shape == x.shape
    for (px, py), v in zip(pts, vec):
        m = margin(obs, lambda o: math.hypot(px - o.cx, py - o.cy))
        assume(abs(m) > BORDER)
        assert clear.point_clear(px, py) == bool(v) == (m >= 0)


@settings(max_examples=300, deadline=None)
@given(obstacles, st.lists(st.tuples(point, point), min_size=1, max_size=20))
def test_segments_scalar_and_vectorised_agree_with_the_distance(obs, segs):
    clear = Clearance(obs, EPS)
    px, py, qx, qy = (np.array([s[i][j] for s in segs]) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
    vec = clear.segments_clear(px, py, qx, qy)
    # any shape: a (1, n) row against an (m, 1) column broadcasts to (m, n)
    assert clear.segments_clear(px[None, :], py[None, :], qx[:, None], qy[:, None]).shape == (len(segs),) * 2
    for (p, q), v in zip(segs, vec):
        m = margin(obs, lambda o: point_segment_distance(o.cx, o.cy, *p, *q))
        assume(abs(m) > BORDER)
        assert clear.line_clear(p, q) == bool(v) == (m >= 0)


@settings(max_examples=400, deadline=None)
@given(obstacles, circle, st.lists(st.tuples(angle, sweep), min_size=1, max_size=10))
def test_arcs_scalar_and_vectorised_agree_with_the_distance(obs, c, arcs):
    clear = Clearance(obs, EPS)
    b_lo, b_len = clear.blocked_table([c])
    phi = np.array([a[0] for a in arcs])
    sw = np.array([a[1] for a in arcs])
    lo = phi if c.d > 0 else np.mod(phi - sw, TWO_PI)
    vec = arcs_free(b_lo[0], b_len[0], lo, sw)
    for (phi0, s), v in zip(arcs, vec):
        arc = Arc(c, phi0, s)
        m = margin(obs, lambda o: point_arc_distance(o.cx, o.cy, arc))
        assume(abs(m) > BORDER * 1e3)  # blocked intervals are angles: their rounding is r times larger
        assert clear.arc_clear(c, phi0, s) == bool(v) == (m >= 0)
        assert clear.path_clear([arc]) == (m >= 0)


@settings(max_examples=200, deadline=None)
@given(obstacles, point, radius)
def test_a_loiter_circle_is_clear_when_it_keeps_out_of_every_clearance_circle(obs, c, r):
    m = margin(obs, lambda o: math.hypot(o.cx - c[0], o.cy - c[1]) - r)
    assume(abs(m) > BORDER)
    assert Clearance(obs, EPS).circle_clear(c, r) == (m >= 0)


def test_touching_is_clear_and_entering_is_not():
    clear = Clearance([Obstacle(0.0, 0.0, 10.0, 10.0, "a")], EPS)
    assert clear.line_clear((-20.0, 10.0), (20.0, 10.0))  # tangent to the clearance circle
    assert not clear.line_clear((-20.0, 9.99), (20.0, 9.99))
    assert clear.point_clear(10.0, 0.0) and not clear.point_clear(9.99, 0.0)
    # an airspace's own tour circle (radius >= its clearance radius) is not blocked by it
    assert clear.blocked(Circle(0.0, 0.0, 10.0, 1)) == []
    # a circle through the airspace is blocked on the side facing it, symmetric about the centre line
    (lo, length), = clear.blocked(Circle(15.0, 0.0, 10.0, 1))
    assert wrap(lo + length / 2) == pytest.approx(math.pi)
    assert not arc_free([(lo, length)], math.pi / 2, math.pi, 1)  # CCW over the top, through the far side
    assert arc_free([(lo, length)], math.pi / 2, math.pi, -1)  # CW, away from it


def test_a_path_is_clear_only_when_every_piece_is():
    clear = Clearance([Obstacle(0.0, 0.0, 5.0, 5.0, "a")], EPS)
    around = Arc(Circle(0.0, 0.0, 6.0, 1), 0.0, math.pi)
    assert clear.path_clear([around, Line((-6.0, 0.0), (-6.0, -10.0))])
    assert not clear.path_clear([around, Line((-6.0, 0.0), (6.0, 0.0))])
    empty = Clearance([], EPS)
    assert empty.segments_clear(np.zeros(3), np.zeros(3), np.ones(3), np.ones(3)).all()
    assert empty.points_clear(np.zeros(2), np.zeros(2)).all()
