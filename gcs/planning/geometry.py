"""Plane geometry of Dubins-style paths: directed circles, tangents, arcs and lines.

Conventions: angles in radians counter-clockwise from +x; a directed circle turns
left (counter-clockwise, d = +1) or right (clockwise, d = -1). For heading theta the
tangent point of a directed circle is c + d*r*(sin theta, -cos theta): for a left
tour c + r(sin, -cos), for a right tour c + r(-sin, cos).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi
LEFT, RIGHT = 1, -1


def wrap(a: float) -> float:
    """Angle into [0, 2 pi)."""
    a = math.fmod(a, TWO_PI)
    return a + TWO_PI if a < 0 else a


def wrap_pi(a: float) -> float:
    """Angle into [-pi, pi)."""
    return wrap(a + math.pi) - math.pi


@dataclass(frozen=True)
class Circle:
    cx: float
    cy: float
    r: float
    d: int  # +1 left (CCW), -1 right (CW)

    def point(self, phi: float) -> tuple[float, float]:
        return self.cx + self.r * math.cos(phi), self.cy + self.r * math.sin(phi)

    def angle_of(self, x: float, y: float) -> float:
        return math.atan2(y - self.cy, x - self.cx)

    def heading_at(self, phi: float) -> float:
        """Heading of travel at angular position phi."""
        return wrap(phi + self.d * math.pi / 2)

    def tangent_point(self, theta: float) -> tuple[float, float]:
        s, c = math.sin(theta), math.cos(theta)
        return self.cx + self.d * self.r * s, self.cy - self.d * self.r * c

    def sweep(self, phi_from: float, phi_to: float) -> float:
        """Angle travelled from phi_from to phi_to in this circle's direction, [0, 2 pi)."""
        return wrap(self.d * (phi_to - phi_from))


def turning_circle(x: float, y: float, theta: float, r: float, d: int) -> Circle:
    """The circle a vehicle at pose (x, y, theta) follows when turning with radius r."""
    return Circle(x - d * r * math.sin(theta), y + d * r * math.cos(theta), r, d)


@dataclass(frozen=True)
class Tangent:
    theta: float  # heading along the line
    start: tuple[float, float]
    end: tuple[float, float]
    length: float


def tangent_circles(a: Circle, b: Circle) -> Tangent | None:
    """The line leaving directed circle a and joining directed circle b, both tangentially.

    For directed circles it is unique when it exists: with D = b.c - a.c at angle psi,
    sin(theta - psi) = (d_a r_a - d_b r_b) / |D| and cos(theta - psi) >= 0.
    """
    dx, dy = b.cx - a.cx, b.cy - a.cy
    dist = math.hypot(dx, dy)
    if dist == 0.0:
        return None
    s = (a.d * a.r - b.d * b.r) / dist
    if abs(s) > 1.0:
        return None
    theta = math.atan2(dy, dx) + math.asin(s)
    p, q = a.tangent_point(theta), b.tangent_point(theta)
    return Tangent(wrap(theta), p, q, dist * math.sqrt(max(0.0, 1.0 - s * s)))


def tangent_to_point(a: Circle, x: float, y: float) -> Tangent | None:
    """The line leaving directed circle a tangentially and ending at the point (x, y)."""
    dx, dy = x - a.cx, y - a.cy
    dist = math.hypot(dx, dy)
    if dist < a.r * (1 - 1e-12):
        return None
    # atan2 of the legs rather than asin(r / dist), which loses half the digits near tangency
    line = math.sqrt(max(0.0, (dist - a.r) * (dist + a.r)))
    theta = math.atan2(dy, dx) + math.atan2(a.d * a.r, line)
    return Tangent(wrap(theta), a.tangent_point(theta), (x, y), line)


# --- path pieces ------------------------------------------------------------------

@dataclass(frozen=True)
class Arc:
    circle: Circle
    phi0: float  # angular position at the start
    sweep: float  # >= 0, in the circle's direction
    role: str = "path"
    airspace: int | None = None

    @property
    def length(self) -> float:
        return self.circle.r * self.sweep

    @property
    def start(self) -> tuple[float, float]:
        return self.circle.point(self.phi0)

    @property
    def end(self) -> tuple[float, float]:
        return self.circle.point(self.phi0 + self.circle.d * self.sweep)

    @property
    def start_heading(self) -> float:
        return self.circle.heading_at(self.phi0)

    @property
    def end_heading(self) -> float:
        return self.circle.heading_at(self.phi0 + self.circle.d * self.sweep)

    def at(self, s: float) -> tuple[float, float, float]:
        phi = self.phi0 + self.circle.d * s / self.circle.r
        x, y = self.circle.point(phi)
        return x, y, self.circle.heading_at(phi)

    def points(self, s: np.ndarray) -> np.ndarray:
        """Points (m, 2) at the arc lengths s, as `at` places them (densify.along)."""
        c = self.circle
        phi = self.phi0 + c.d * np.asarray(s, dtype=float) / c.r
        return np.column_stack([c.cx + c.r * np.cos(phi), c.cy + c.r * np.sin(phi)])


@dataclass(frozen=True)
class Line:
    start: tuple[float, float]
    end: tuple[float, float]
    role: str = "path"

    @property
    def length(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def heading(self) -> float:
        return wrap(math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0]))

    def at(self, s: float) -> tuple[float, float, float]:
        h = self.heading
        return self.start[0] + s * math.cos(h), self.start[1] + s * math.sin(h), h

    def points(self, s: np.ndarray) -> np.ndarray:
        """Points (m, 2) at the lengths s from the start, as `at` places them (densify.along)."""
        h, s = self.heading, np.asarray(s, dtype=float)
        return np.column_stack([self.start[0] + s * math.cos(h), self.start[1] + s * math.sin(h)])


Piece = Arc | Line


def point_segment_distance(px, py, ax, ay, bx, by) -> float:
    vx, vy = bx - ax, by - ay
    vv = vx * vx + vy * vy
    t = 0.0 if vv == 0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / vv))
    return math.hypot(px - ax - t * vx, py - ay - t * vy)


def point_arc_distance(px, py, arc: Arc) -> float:
    """Distance from a point to an arc (not the whole circle)."""
    c = arc.circle
    phi = math.atan2(py - c.cy, px - c.cx)
    if c.sweep(arc.phi0, phi) <= arc.sweep:
        return abs(math.hypot(px - c.cx, py - c.cy) - c.r)
    (sx, sy), (ex, ey) = arc.start, arc.end
    return min(math.hypot(px - sx, py - sy), math.hypot(px - ex, py - ey))


def turn_to_point(a: Circle, r: float, x: float, y: float, branch: int) -> tuple[float, Circle, float] | None:
    """The C C ending: leave directed circle a at angular position phi onto the circle of
    radius r turning the other way (tangent to a there, outside it), and reach (x, y) on it.

    The second circle's centre q lies on the circle of radius a.r + r about a's centre
    and at distance r from the point; `branch` (+1/-1) picks which of the two
    intersections. Returns (phi, second circle, sweep on it) or None when the point is
    not within the annulus a.r <= |p - c| <= a.r + 2r.
    """
    big = a.r + r
    dx, dy = x - a.cx, y - a.cy
    dist = math.hypot(dx, dy)
    if dist == 0.0:
        return None
    cos_g = (big * big + dist * dist - r * r) / (2 * big * dist)
    if abs(cos_g) > 1.0 + 1e-12:
        return None
    phi = math.atan2(dy, dx) + branch * math.acos(max(-1.0, min(1.0, cos_g)))
    q = Circle(a.cx + big * math.cos(phi), a.cy + big * math.sin(phi), r, -a.d)
    return phi, q, q.sweep(phi + math.pi, q.angle_of(x, y))
