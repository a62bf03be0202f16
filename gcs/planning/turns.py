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

from gcs.planning.geometry import Arc
from gcs.planning.graph import Obstacle
from gcs.planning.polygon import TWO_PI, PolygonZone

SPREAD = 4
STEPS = (math.pi / 16, math.pi / 64)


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


def small_arcs(prob, graph, pieces) -> list[tuple[Obstacle, tuple, float]]:
    """The arcs of a path on circles about clearance circles smaller than the circle: per
    arc its circle's obstacle, the clearance circle it turns about, and the direction from
    the circle's centre to the arc's middle (where a tangent circle would touch)."""
    index = {c: k for k, c in enumerate(graph.circles)}
    n = len(prob.obstacles)
    out = []
    for p in pieces:
        k = index.get(p.circle) if isinstance(p, Arc) else None
        if k is None or k < 2 or p.sweep <= 0:
            continue
        j = (k - 2) // 2
        o = prob.obstacles[j] if j < n else prob.turns[j - n]
        about = o.about if o.about is not None else (o.cx, o.cy, o.rc, None)
        if about[2] < o.rho * (1 - 1e-9):
            out.append((o, about, p.phi0 + p.circle.d * p.sweep / 2))
    return out


def more_circles(prob, graph, pieces, step: float) -> list[Obstacle]:
    """Tangent circles about each small clearance circle the path turns around, at the
    touching directions `candidates` gives about the middle of the path's arc there."""
    out = []
    for o, about, psi0 in small_arcs(prob, graph, pieces):
        for psi in candidates(psi0, step, about[3]):
            out.append(tangent_circle(about, o.rho, psi, o.name, o.zone if o.zone >= 0 else
                                      prob.obstacles.index(o)))
    return out


def candidates(psi0: float, step: float, cone: tuple[float, float] | None) -> list[float]:
    """Touching directions about psi0, clipped to a cone (start, width) when given."""
    out = [psi0 + k * step for k in range(-SPREAD, SPREAD + 1)]
    if cone is None:
        return out
    lo, width = cone
    kept = [p for p in out if (p - lo) % TWO_PI <= width]
    return kept + [lo, lo + width]
