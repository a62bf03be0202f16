"""The exit leg: where the aircraft goes after the intercept.

An autopilot that reaches the end of its mission returns home, and that route can
cross an airspace. Every plan therefore continues past the intercept on a leg clear
of every airspace: straight on for `distance`, then a loiter circle of radius R_min
tangent to the leg's end. When straight on is blocked, the leg first turns on the
final turning circle (15-degree steps, up to a half turn, either side) and may be
shortened; the least turning, longest leg that is clear wins. Failing those, the
aircraft turns away at R_min straight from the intercept, onto a turning circle that is
clear as a whole, and loiters on it (half a turn is the leg). Leg and loiter are
checked against every clearance circle. None means no clear continuation exists; the
planner then searches for an intercept that has one (graph.Problem.exit_turn).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from gcs.planning.clearance import Clearance
from gcs.planning.geometry import Arc, Line, Piece, turning_circle
from gcs.planning.graph import Problem

TURN_STEP_DEG = 15
SHORTEN = (1.0, 0.5, 0.25)


@dataclass(frozen=True)
class ExitLeg:
    pieces: list[Piece]
    loiter_center: tuple[float, float]
    loiter_radius: float
    loiter_turn: int  # +1 left (counter-clockwise), -1 right
    turned_deg: float
    length: float


def plan_exit(prob: Problem, end: tuple[float, float], heading: float, distance: float) -> ExitLeg | None:
    clear = Clearance(prob.obstacles, 1e-9 * prob.scale, prob.polygons)
    r = prob.rmin
    steps = [0] + [s * k for k in range(TURN_STEP_DEG, 181, TURN_STEP_DEG) for s in (1, -1)]
    for frac in SHORTEN:
        length = distance * frac
        for deg in steps:
            pieces: list[Piece] = []
            x, y, h = end[0], end[1], heading
            if deg:
                d = 1 if deg > 0 else -1
                c = turning_circle(x, y, h, r, d)
                phi0 = c.angle_of(x, y)
                sweep = math.radians(abs(deg))
                if not clear.arc_clear(c, phi0, sweep):
                    continue
                arc = Arc(c, phi0, sweep, "exit")
                pieces.append(arc)
                x, y = arc.end
                h = arc.end_heading
            q = (x + length * math.cos(h), y + length * math.sin(h))
            if not clear.line_clear((x, y), q):
                continue
            for side in (1, -1):
                centre = (q[0] - side * r * math.sin(h), q[1] + side * r * math.cos(h))
                if clear.circle_clear(centre, r):
                    pieces.append(Line((x, y), q, "exit"))
                    return ExitLeg(pieces, centre, r, side, float(deg), sum(p.length for p in pieces))
    for d in (1, -1):  # a loiter reached by turning at once: the turning circle itself
        c = turning_circle(end[0], end[1], heading, r, d)
        if clear.circle_clear((c.cx, c.cy), r):
            arc = Arc(c, c.angle_of(*end), math.pi, "exit")
            return ExitLeg([arc], (c.cx, c.cy), r, d, 180.0 * d, arc.length)
    return None

