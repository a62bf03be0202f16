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


# --- three pieces: a minimum-radius turn touching a small airspace -------------------

def _segment_distance(ox, oy, px, py, qx, qy):
    vx, vy = qx - px, qy - py
    vv = np.maximum(vx * vx + vy * vy, 1e-300)
    t = np.clip(((ox - px) * vx + (oy - py) * vy) / vv, 0.0, 1.0)
    return np.hypot(px + t * vx - ox, py + t * vy - oy)


def earliest_touching(x0, y0, th0, vp, r, target, airspace, n=3600, steps=2500, horizon=None):
    """Earliest intercept over C S C S paths whose middle circle (radius r) touches the small
    clearance circle (cx, cy, rc < r) from outside it, at n touching directions psi: the
    start turn, the tangent to that circle, an arc on it and the tangent to the meeting
    point, each solved in closed form; the meeting time on `steps` times over the horizon.
    Returns (time, resolution): a touching circle's centre moves (r - rc) dpsi between
    samples, and a tangent path's length at most twice that, so the earliest time is
    within (r - rc) 2 pi / n / (vp - vt) + the time step of the family's."""
    tx, ty, vx, vy = target
    cx, cy, rc = airspace
    horizon = horizon or 4 * math.pi * r / vp
    ts = np.linspace(0.0, horizon, steps)
    gx, gy = tx + vx * ts, ty + vy * ts
    psi = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    wx, wy = cx - (r - rc) * np.cos(psi), cy - (r - rc) * np.sin(psi)
    best = math.inf
    for d0 in (1, -1):
        sx, sy = x0 - d0 * r * math.sin(th0), y0 + d0 * r * math.cos(th0)
        for dw in (1, -1):
            # the directed tangent: p = S + d0 r n(th), q = W + dw r n(th), n(th) = (sin, -cos);
            # (q - p) . n = 0 gives sin(th - alpha) = (d0 - dw) r / |W - S|
            dx, dy = wx - sx, wy - sy
            dist = np.hypot(dx, dy)
            s = (d0 - dw) * r / np.maximum(dist, 1e-300)
            ok = np.abs(s) <= 1
            th = np.arctan2(dy, dx) + np.arcsin(np.clip(s, -1, 1))
            line1 = dist * np.cos(th - np.arctan2(dy, dx))
            px, py = sx + d0 * r * np.sin(th), sy - d0 * r * np.cos(th)
            qx, qy = wx + dw * r * np.sin(th), wy - dw * r * np.cos(th)
            a0 = math.atan2(y0 - sy, x0 - sx)
            u1 = np.mod(d0 * (np.arctan2(py - sy, px - sx) - a0), 2 * math.pi)
            ok &= _arc_distance(cx, cy, sx, sy, r, a0, u1, d0) >= rc
            ok &= _segment_distance(cx, cy, px, py, qx, qy) >= rc
            for k in np.flatnonzero(ok):  # per touching direction, every meeting time at once
                ex, ey = gx - wx[k], gy - wy[k]
                dg = np.hypot(ex, ey)
                leg = np.sqrt(np.maximum(dg * dg - r * r, 0.0))
                th2 = np.arctan2(ey, ex) + dw * np.arctan2(r, leg)
                fx, fy = wx[k] + dw * r * np.sin(th2), wy[k] - dw * r * np.cos(th2)
                u2 = np.mod(dw * (np.arctan2(fy - wy[k], fx - wx[k]) - np.arctan2(qy[k] - wy[k], qx[k] - wx[k])),
                            2 * math.pi)
                length = r * u1[k] + line1[k] + r * u2 + leg
                hit = (dg >= r) & (length <= vp * ts) & (_segment_distance(cx, cy, fx, fy, gx, gy) >= rc)
                if hit.any():
                    best = min(best, float(ts[np.argmax(hit)]))
    res = 2 * (r - rc) * (2 * math.pi / n) / (vp - math.hypot(vx, vy)) + horizon / (steps - 1)
    return best, res
