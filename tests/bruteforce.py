"""A brute-force reference for close intercepts: every two-piece path from the start pose
(C S and C C, either turn first), sampled on a grid, checked against one airspace by
sampling, and the earliest time at which a sampled path ends on the target.

It shares nothing with gcs.planning; its resolution is `resolution(...)`, the bound the
planner's time must match within.
"""
from __future__ import annotations

import math

import numpy as np

N = 1200  # samples per piece


def earliest(x0, y0, th0, vp, r, target, airspace=None, n=N, horizon=None):
    """Earliest sampled intercept time over C S and C C paths (inf when none).

    target: (x, y, vx, vy); airspace: (cx, cy, clearance radius) or None.
    """
    tx, ty, vx, vy = target
    horizon = horizon or 4 * math.pi * r / vp
    first = np.linspace(0.0, 2 * math.pi * r, n, endpoint=False)
    best = math.inf
    for d in (1, -1):
        for kind in ("S", "C"):
            second = np.linspace(0.0, (vp * horizon if kind == "S" else 2 * math.pi * r), n)
            u, w = first[:, None], second[None, :]
            th1 = th0 + d * u / r
            x1 = x0 + d * r * (np.sin(th1) - math.sin(th0))
            y1 = y0 - d * r * (np.cos(th1) - math.cos(th0))
            if kind == "S":
                x2, y2 = x1 + w * np.cos(th1), y1 + w * np.sin(th1)
            else:
                th2 = th1 - d * w / r
                x2 = x1 - d * r * (np.sin(th2) - np.sin(th1))
                y2 = y1 + d * r * (np.cos(th2) - np.cos(th1))
            t = (u + w) / vp
            miss = np.hypot(x2 - (tx + vx * t), y2 - (ty + vy * t))
            ok = miss < tolerance(vp, r, n, kind, horizon)
            if airspace is not None:
                ok &= _clear(x0, y0, th0, r, d, kind, first, second, airspace)
            if ok.any():
                best = min(best, float(t[ok].min()))
    return best


def tolerance(vp, r, n, kind, horizon):
    """Largest distance from any point of a sampled path family to the nearest sample end."""
    step2 = (vp * horizon if kind == "S" else 2 * math.pi * r) / (n - 1)
    return 2 * math.pi * r / n + step2


def resolution(vp, vt, r, n=N, horizon=None):
    """How far (s) the brute force's earliest time can be from the family's true one."""
    horizon = horizon or 4 * math.pi * r / vp
    tol = max(tolerance(vp, r, n, k, horizon) for k in ("S", "C"))
    return 2 * tol / (vp - vt)


def _arc_distance(ox, oy, qx, qy, r, a0, sweep, d):
    """Exact distance from a point to the arc of centre q from angle a0, `sweep` in direction d."""
    rel = np.mod(d * (np.arctan2(oy - qy, ox - qx) - a0), 2 * math.pi)
    on = np.abs(np.hypot(ox - qx, oy - qy) - r)
    ends = np.minimum(np.hypot(ox - qx - r * np.cos(a0), oy - qy - r * np.sin(a0)),
                      np.hypot(ox - qx - r * np.cos(a0 + d * sweep), oy - qy - r * np.sin(a0 + d * sweep)))
    return np.where(rel <= sweep, on, ends)


def _clear(x0, y0, th0, r, d, kind, first, second, airspace):
    """Paths clear of the airspace: exact distances from its centre to both pieces."""
    cx, cy, rc = airspace
    u, w = first[:, None], second[None, :]
    c1x, c1y = x0 - d * r * math.sin(th0), y0 + d * r * math.cos(th0)
    a0 = math.atan2(y0 - c1y, x0 - c1x)
    ok = _arc_distance(cx, cy, c1x, c1y, r, a0, u / r, d) >= rc
    th1 = th0 + d * u / r
    x1, y1 = x0 + d * r * (np.sin(th1) - math.sin(th0)), y0 - d * r * (np.cos(th1) - math.cos(th0))
    if kind == "S":
        vx, vy = np.cos(th1), np.sin(th1)
        t = np.clip((cx - x1) * vx + (cy - y1) * vy, 0.0, w)
        dist = np.hypot(x1 + t * vx - cx, y1 + t * vy - cy)
    else:
        qx, qy = x1 + d * r * np.sin(th1), y1 - d * r * np.cos(th1)  # the other way's centre
        dist = _arc_distance(cx, cy, qx, qy, r, np.arctan2(y1 - qy, x1 - qx), w / r, -d)
    return ok & (dist >= rc)
