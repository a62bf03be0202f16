"""Circles a path may turn on besides the start circles and the circle airspaces' own.

Polygon corners: a shortest path outside a polygon zone touches its rounded polygon
only on the arcs about its convex vertices (the boundary is concave at the others), so
each convex vertex gets the circle centred on it of radius max(m, R_min). With m >= R_min
that circle is the rounded polygon's own arc, and the tangents between consecutive
corners are its offset edges: the path hugs the zone exactly.

Small clearance boundaries: where the clearance radius rc (a circle airspace's radius
plus margin, or a polygon corner's margin m) is below R_min, the centred R_min circle
keeps R_min - rc more than needed. A minimum-radius turn may instead touch the boundary:
an R_min circle internally tangent to the clearance circle, centre at distance
R_min - rc from its centre in the direction opposite to where it touches. These
circles form a one-parameter family (the touching direction psi); the planner adds a
finite set of them where they shorten the path (`refine`): around the touching direction
the current path would have (the middle of the bend it makes there), psi_0 + k * step
for k = -SPREAD..SPREAD, twice, the second time about the best one found at a quarter of
the step. For a polygon corner psi is kept within the corner's normal cone (elsewhere
the circle would cut the adjacent edge's offset line), its two ends included.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.planning.geometry import Arc, Circle, Line, tangent_circles, tangent_to_point
from gcs.planning.graph import Obstacle
from gcs.planning.polygon import TWO_PI, PolygonZone

SPREAD = 4
STEPS = (math.pi / 16, math.pi / 64)
RING = 8  # touching directions about a small clearance circle the path passes but does not turn around
SCAN = 64  # touching directions over the whole circle bracketing the local optimum (best_direction)
GOLDEN = 60  # golden-section steps in the bracket: to about 1e-12 rad


def corner_circles(zone: PolygonZone, index: int, rho: float) -> list[Obstacle]:
    """The circles of radius rho (max(m, R_min), or the storable radius above) about the
    zone's convex vertices; `index` is the zone's place in the plan's airspace order."""
    out = []
    for i in zone.convex_vertices():
        x, y = float(zone.xy[i, 0]), float(zone.xy[i, 1])
        out.append(Obstacle(x, y, rho, zone.margin, zone.name, 0.0, index, (x, y, zone.margin, zone.normal_cone(i))))
    return out


def tangent_circle(about: tuple, rho: float, psi: float, name: str, zone: int) -> Obstacle:
    """The circle of radius rho containing the clearance circle `about` (x, y, rc, cone)
    and touching it at direction psi from its centre."""
    x, y, rc, _ = about
    k = rho - rc
    return Obstacle(x - k * math.cos(psi), y - k * math.sin(psi), rho, rc, name, 0.0, zone, about)


def small_arcs(prob, graph, pieces) -> list[tuple[Obstacle, tuple, float, int]]:
    """The arcs of a path on circles about clearance circles smaller than the circle: per
    arc its circle's obstacle, the clearance circle it turns about, the direction from
    the circle's centre to the arc's middle (where a tangent circle would touch), and the
    arc's index in `pieces`."""
    index = {c: k for k, c in enumerate(graph.circles)}
    n = len(prob.obstacles)
    out = []
    for i, p in enumerate(pieces):
        k = index.get(p.circle) if isinstance(p, Arc) else None
        if k is None or k < 2 or p.sweep <= 0:
            continue
        j = (k - 2) // 2
        o = prob.obstacles[j] if j < n else prob.turns[j - n]
        about = o.about if o.about is not None else (o.cx, o.cy, o.rc, None)
        if about[2] < o.rho * (1 - 1e-9):
            out.append((o, about, p.phi0 + p.circle.d * p.sweep / 2, i))
    return out


def more_circles(prob, graph, pieces, step: float) -> list[Obstacle]:
    """Tangent circles about each small clearance circle the path turns around, at the
    touching directions `candidates` gives about the middle of the path's arc there, and
    at the best touching direction over the whole circle for the path's neighbouring
    pieces (`best_direction`)."""
    out = []
    for o, about, psi0, i in small_arcs(prob, graph, pieces):
        best = best_direction(prob, pieces, i, about, o.rho)
        for psi in candidates(psi0, step, about[3]) + ([] if best is None else [best]):
            out.append(tangent_circle(about, o.rho, psi, o.name, o.zone if o.zone >= 0 else
                                      prob.obstacles.index(o)))
    return out


def passing_circles(prob, graph, pieces) -> list[Obstacle]:
    """Tangent circles about the small clearance circles the path comes within R_min of
    without turning around them, at RING directions over the whole circle (a polygon
    corner's: those within its normal cone, and its ends). A shorter path may turn there
    although the current one goes elsewhere; once it does, `more_circles` refines it."""
    turned = {about[:3] for _, about, _, _ in small_arcs(prob, graph, pieces)}
    pts = [p.at(p.length * k / 16)[:2] for p in pieces for k in range(17)] or [(prob.x0, prob.y0)]
    xy = np.array(pts)
    sources = [(o.cx, o.cy, o.rc, None, o.rho, o.name, o.zone if o.zone >= 0 else i)
               for i, o in enumerate(prob.obstacles) if o.rc < o.rho * (1 - 1e-9)]
    sources += [(*o.about, o.rho, o.name, o.zone) for o in prob.turns
                if o.about is not None and o.about[2] < o.rho * (1 - 1e-9) and (o.cx, o.cy) == o.about[:2]]
    out = []
    for x, y, rc, cone, rho, name, zone in sources:
        if (x, y, rc) in turned or np.min(np.hypot(xy[:, 0] - x, xy[:, 1] - y)) > rc + rho:
            continue
        psis = [TWO_PI * k / RING for k in range(RING)]
        if cone is not None:
            psis = [p for p in psis if (p - cone[0]) % TWO_PI <= cone[1]] + [cone[0], cone[0] + cone[1]]
        out += [tangent_circle((x, y, rc, cone), rho, psi, name, zone) for psi in psis]
    return out


def candidates(psi0: float, step: float, cone: tuple[float, float] | None) -> list[float]:
    """Touching directions about psi0, clipped to a cone (start, width) when given."""
    out = [psi0 + k * step for k in range(-SPREAD, SPREAD + 1)]
    if cone is None:
        return out
    lo, width = cone
    kept = [p for p in out if (p - lo) % TWO_PI <= width]
    return kept + [lo, lo + width]


def best_direction(prob, pieces, i: int, about: tuple, rho: float) -> float | None:
    """The touching direction psi minimising the local path through the arc pieces[i]
    when its circle is replaced by the tangent circle at psi: the circle before it (from
    where the path joins it), the tangents to and from the new circle, and the circle or
    meeting point after it (to where the path leaves it, which does not depend on how it
    was joined) stay; psi ranges over the whole
    circle (within a polygon corner's normal cone), scanned at SCAN points, then golden
    section about the best. None when the arc has no line on both sides (C C endings)."""
    if i < 2 or i + 1 >= len(pieces) or not isinstance(pieces[i - 1], Line) or not isinstance(pieces[i + 1], Line):
        return None
    before, arc = pieces[i - 2], pieces[i]
    if not isinstance(before, Arc):
        return None
    after = pieces[i + 2] if i + 2 < len(pieces) else None
    if after is not None and not isinstance(after, Arc):
        return None
    goal = pieces[i + 1].end
    d = arc.circle.d
    x, y, rc, cone = about
    k = rho - rc
    a = before.circle

    def length(psi: float) -> float:
        c = Circle(x - k * math.cos(psi), y - k * math.sin(psi), rho, d)
        t_in = tangent_circles(a, c)
        if t_in is None:
            return math.inf
        total = a.r * a.sweep(before.phi0, a.angle_of(*t_in.start)) + t_in.length
        t_out = tangent_to_point(c, *goal) if after is None else tangent_circles(c, after.circle)
        if t_out is None:
            return math.inf
        total += rho * c.sweep(c.angle_of(*t_in.end), c.angle_of(*t_out.start)) + t_out.length
        if after is not None:
            n = after.circle
            total += n.r * n.sweep(n.angle_of(*t_out.end), after.phi0 + n.d * after.sweep)
        return total

    lo, width = (0.0, TWO_PI) if cone is None else cone
    psis = [lo + width * j / SCAN for j in range(SCAN + (cone is not None))]
    vals = [length(p) for p in psis]
    j = min(range(len(vals)), key=vals.__getitem__)
    if not math.isfinite(vals[j]):
        return None
    h = width / SCAN
    u, v = psis[j] - h, psis[j] + h
    if cone is not None:
        u, v = max(u, lo), min(v, lo + width)
    g = (math.sqrt(5) - 1) / 2
    p, q = v - g * (v - u), u + g * (v - u)
    fp, fq = length(p), length(q)
    for _ in range(GOLDEN):
        if fp <= fq:
            v, q, fq = q, p, fp
            p = v - g * (v - u)
            fp = length(p)
        else:
            u, p, fp = p, q, fq
            q = u + g * (v - u)
            fq = length(q)
    return 0.5 * (u + v)
