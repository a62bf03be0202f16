"""The densifier and the longitude wrapper."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs import densify
from gcs.frame import wrap_lon
from gcs.plan import ArcSegment
from gcs.planning.geometry import Arc, Circle, Line


def test_count_covers_the_extent_in_steps_no_longer_than_step():
    assert densify.count(10.0, 2.0) == 5  # an exact multiple gets no extra piece
    assert densify.count(10.1, 2.0) == 6
    assert densify.count(0.0, 2.0) == 1


def test_a_document_arc_runs_from_its_start_to_its_end_on_its_circle():
    r, sweep = 50.0, 2.5
    start, end = (50.0, 0.0), (r * math.cos(-sweep), r * math.sin(-sweep))  # right turn about the origin
    seg = ArcSegment(start=start, end=end, center=(0.0, 0.0), radius=r, turn="R", length=r * sweep,
                     start_heading=-math.pi / 2, end_heading=-math.pi / 2 - sweep, t_start=0.0, t_end=1.0)
    pts = densify.segment(seg, 7)
    assert pts.shape == (8, 2)
    assert np.hypot(pts[:, 0], pts[:, 1]) == pytest.approx(r)
    assert pts[0] == pytest.approx(start) and pts[-1] == pytest.approx(end)
    chords = np.hypot(*np.diff(pts, axis=0).T)
    assert chords == pytest.approx(2 * r * math.sin(sweep / 7 / 2))  # evenly spaced


def test_planner_pieces_joined_share_their_joints_and_end_exactly():
    arc = Arc(Circle(0.0, 0.0, 10.0, 1), 0.0, math.pi / 2)
    line = Line(arc.end, (-30.0, 10.0))
    pts = densify.join(densify.along(p.points, p.length, n, p.end) for p, n in ((arc, 4), (line, 3)))
    assert len(pts) == 4 + 3 + 1
    assert tuple(pts[0]) == arc.start and tuple(pts[4]) == pytest.approx(arc.end)
    assert tuple(pts[-1]) == line.end
    assert densify.join([]).shape == (0, 2)


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0.1, 1e4), st.sampled_from([1, -1]),
       st.floats(-4, 4), st.floats(0, 20), st.integers(1, 400))
def test_along_places_the_points_of_the_pieces_own_parametrisation(cx, cy, r, d, phi0, sweep, n):
    """The vectorised samples are the pieces' own `at`, point by point, to 1e-12 of the scale."""
    arc = Arc(Circle(cx, cy, r, d), phi0, sweep)
    line = Line(arc.end, (cx + 3 * r, cy - 2 * r))
    for p in (arc, line):
        pts = densify.along(p.points, p.length, n, p.end)
        want = np.array([p.at(p.length * i / n)[:2] for i in range(n)] + [p.end])
        assert pts.shape == (n + 1, 2)
        assert np.max(np.abs(pts - want)) <= 1e-12 * (r + abs(cx) + abs(cy))


def test_circle_is_a_closed_ring():
    ring = densify.circle((3.0, 4.0), 2.0, 72)
    assert len(ring) == 73 and ring[0] == pytest.approx(ring[-1])
    assert np.hypot(ring[:, 0] - 3, ring[:, 1] - 4) == pytest.approx(2.0)


@given(st.floats(-1e4, 1e4), st.floats(-180.0, 180.0))
def test_wrap_lon_stays_within_half_a_turn_and_the_forms_agree(lon, around):
    w = wrap_lon(lon, around)
    assert isinstance(w, float)
    assert around - 180.0 <= w < around + 180.0 or math.isclose(w, around + 180.0)
    assert math.isclose(math.remainder(w - lon, 360.0), 0.0, abs_tol=1e-9)
    assert wrap_lon(np.array([lon, lon]), around)[1] == w


def test_wrap_lon_defaults_to_the_antimeridian_cut():
    assert wrap_lon(190.0) == -170.0 and wrap_lon(-180.0) == -180.0
    assert wrap_lon(179.0, -179.0) == -181.0  # continuous across the antimeridian
