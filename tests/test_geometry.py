"""Closed-form checks of the plane geometry every plan is built from."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.planning.geometry import (LEFT, RIGHT, Arc, Circle, Line, point_arc_distance, tangent_circles,
                          tangent_to_point, turning_circle, wrap, wrap_pi)

TOL = 1e-9


def on_circle(p, c: Circle) -> float:
    return abs(math.hypot(p[0] - c.cx, p[1] - c.cy) - c.r)


def test_turning_circle_lies_left_or_right_of_heading():
    assert turning_circle(0, 0, 0.0, 2.0, LEFT) == Circle(0.0, 2.0, 2.0, LEFT)
    c = turning_circle(0, 0, 0.0, 2.0, RIGHT)
    assert (c.cx, c.cy) == pytest.approx((0.0, -2.0))


def test_tangent_point_is_on_the_circle_with_the_travel_heading():
    # DEVELOPERS' convention: left tour c + r(sin, -cos), right tour c + r(-sin, cos)
    for d in (LEFT, RIGHT):
        c = Circle(4.0, 8.0, 2.0, d)
        for theta in (0.0, 0.7, 2.5, 4.0):
            p = c.tangent_point(theta)
            assert on_circle(p, c) < TOL
            assert wrap_pi(c.heading_at(c.angle_of(*p)) - theta) == pytest.approx(0.0, abs=TOL)


def test_paper_entry_formula_is_not_a_tangent_point():
    # (x_b - cos(theta)/b, y_b + sin(theta)/b) with b = 1/rho: on the circle, but the
    # heading there is not theta, so the following arc is not centred on the obstacle.
    c = Circle(4.0, 8.0, 2.0, LEFT)
    theta = 0.7
    paper = (c.cx - c.r * math.cos(theta), c.cy + c.r * math.sin(theta))
    travel = c.heading_at(c.angle_of(*paper))
    assert abs(wrap_pi(travel - theta)) > 0.1


def test_outer_tangent_of_equal_circles_is_parallel_to_the_centre_line():
    a, b = Circle(0, 0, 1, LEFT), Circle(10, 0, 1, LEFT)
    t = tangent_circles(a, b)
    assert t.theta == pytest.approx(0.0)
    assert t.start == pytest.approx((0.0, -1.0))
    assert t.end == pytest.approx((10.0, -1.0))
    assert t.length == pytest.approx(10.0)


def test_inner_tangent_length_is_closed_form():
    a, b = Circle(0, 0, 1, LEFT), Circle(10, 0, 2, RIGHT)
    t = tangent_circles(a, b)
    assert t.length == pytest.approx(math.sqrt(100 - 9))
    assert on_circle(t.start, a) < TOL and on_circle(t.end, b) < TOL


def test_inner_tangent_does_not_exist_for_overlapping_circles():
    assert tangent_circles(Circle(0, 0, 3, LEFT), Circle(4, 0, 3, RIGHT)) is None
    assert tangent_circles(Circle(0, 0, 3, LEFT), Circle(4, 0, 3, LEFT)) is not None


def test_tangent_to_point_inside_circle_does_not_exist():
    assert tangent_to_point(Circle(0, 0, 2, LEFT), 1.0, 0.5) is None


def test_tangent_to_point_length_is_pythagoras():
    t = tangent_to_point(Circle(0, 0, 3, RIGHT), 0.0, 5.0)
    assert t.length == pytest.approx(4.0)
    dx, dy = t.end[0] - t.start[0], t.end[1] - t.start[1]
    assert math.atan2(dy, dx) == pytest.approx(wrap_pi(t.theta))


circles = st.builds(Circle, st.floats(-50, 50), st.floats(-50, 50), st.floats(0.1, 10),
                    st.sampled_from([LEFT, RIGHT]))


@settings(max_examples=300, deadline=None)
@given(circles, circles)
def test_every_tangent_leaves_and_joins_in_the_circles_direction(a, b):
    t = tangent_circles(a, b)
    if t is None:
        return
    assert on_circle(t.start, a) < 1e-7 and on_circle(t.end, b) < 1e-7
    for c, p in ((a, t.start), (b, t.end)):
        assert abs(wrap_pi(c.heading_at(c.angle_of(*p)) - t.theta)) < 1e-7
    if t.length > 1e-6:
        line = Line(t.start, t.end)
        assert abs(wrap_pi(line.heading - t.theta)) < 1e-6


def test_arc_endpoints_headings_and_length():
    c = Circle(0, 0, 2, RIGHT)
    arc = Arc(c, math.pi / 2, math.pi / 2)  # from the top, clockwise a quarter turn
    assert arc.start == pytest.approx((0.0, 2.0))
    assert arc.end == pytest.approx((2.0, 0.0), abs=TOL)
    assert arc.start_heading == pytest.approx(0.0)
    assert arc.end_heading == pytest.approx(wrap(-math.pi / 2))
    assert arc.length == pytest.approx(math.pi)


def test_sweep_runs_in_the_circle_direction():
    assert Circle(0, 0, 1, LEFT).sweep(0.0, 0.5) == pytest.approx(0.5)
    assert Circle(0, 0, 1, RIGHT).sweep(0.0, 0.5) == pytest.approx(2 * math.pi - 0.5)


def test_point_arc_distance_uses_the_arc_not_the_whole_circle():
    arc = Arc(Circle(0, 0, 1, LEFT), 0.0, math.pi / 2)  # first quadrant
    assert point_arc_distance(3.0, 3.0, arc) == pytest.approx(math.hypot(3, 3) - 1)
    assert point_arc_distance(-3.0, 0.0, arc) == pytest.approx(math.hypot(3, 1))
