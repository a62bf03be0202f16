"""Check a published l-vector by flying it through the corrected kinematics.

A published solution lists, per CS pair, a left arc, a right arc and a straight,
then the target's length. Flying it from the start pose (curvature 1/R_min on the
first pair, 1/rho_j around airspace j) shows whether it really intercepts: where it
ends relative to the target, whether its timing row holds, whether its airspace arcs
lie on the airspace circle (tangent entry) and whether it cuts into an airspace.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from gcs.scenario import LocalScenario

SAMPLES_PER_SEGMENT = 200


@dataclass
class LengthCheck:
    miss: float  # distance from the path's end to the target at the pursuer's arrival time
    timing_residual: float  # V_T * sum(pursuer) - V_P * l_target, in length units * speed
    target_end_gap: float  # where l_target puts the target vs where the path ends
    max_penetration: float  # deepest point inside any airspace (0 if none)
    penetrated: list[str]
    max_tangency_error: float  # largest distance of an airspace arc from its circle
    feasible: bool
    reasons: list[str]

    def to_dict(self):
        return asdict(self)


def check_lengths(scn: LocalScenario, lengths: list[float], *, tol: float = 0.05) -> LengthCheck:
    p, t = scn.pursuer, scn.target
    n = (len(lengths) - 1) // 3
    x, y, th = p.x, p.y, p.theta
    pts = [(x, y)]
    tangency = 0.0
    for j in range(n):
        left, right, straight = lengths[3 * j:3 * j + 3]
        if j == 0:
            r, centre = p.min_turn_radius, None
        else:
            a = scn.airspaces[j - 1]
            r, centre = max(a.radius, p.min_turn_radius), (a.x, a.y)
        for length, sign in ((left, 1.0), (right, -1.0)):
            if length <= 0:
                continue
            k = sign / r
            for i in range(SAMPLES_PER_SEGMENT):
                th2 = th + k * length / SAMPLES_PER_SEGMENT
                x += (math.sin(th2) - math.sin(th)) / k
                y -= (math.cos(th2) - math.cos(th)) / k
                th = th2
                pts.append((x, y))
                if centre:
                    tangency = max(tangency, abs(math.hypot(x - centre[0], y - centre[1]) - r))
        for i in range(1, SAMPLES_PER_SEGMENT + 1):
            s = straight * i / SAMPLES_PER_SEGMENT
            pts.append((x + s * math.cos(th), y + s * math.sin(th)))
        x, y = pts[-1]
    lp = sum(lengths[:-1])
    lt = lengths[-1]
    T = lp / p.speed
    tx, ty = t.x + t.speed * T * math.cos(t.theta), t.y + t.speed * T * math.sin(t.theta)
    gx, gy = t.x + lt * math.cos(t.theta), t.y + lt * math.sin(t.theta)
    miss = math.hypot(x - tx, y - ty)
    pen, names = 0.0, []
    for a in scn.airspaces:
        depth = a.radius - min(math.hypot(px - a.x, py - a.y) for px, py in pts)
        if depth > 1e-9:
            pen = max(pen, depth)
            names.append(a.name)
    reasons = []
    if miss > tol:
        reasons.append(f"ends {miss:.3g} from the target at its arrival time")
    timing = t.speed * lp - p.speed * lt
    if abs(timing) > tol * p.speed:
        reasons.append(f"timing row off by {timing:.3g} (V_T*sum l - V_P*l_T)")
    if pen > tol:
        reasons.append(f"cuts {pen:.3g} into {', '.join(names)}")
    if tangency > tol:
        reasons.append(f"airspace arc strays {tangency:.3g} from the airspace circle")
    return LengthCheck(miss, timing, math.hypot(x - gx, y - gy), pen, names, tangency, not reasons, reasons)
