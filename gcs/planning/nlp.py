"""The interception NLP (the reference model (2)) for a chosen structure, with CasADi + IPOPT.

Variables, for a route that wraps k airspaces: per CS pair j = 0..k an arc length a_j
and a line length s_j, and the target's length l_T; all >= 0. Constraints, with the
corrected (tangent) entry points: after the line of pair j-1 the pursuer stands at
c_j + d_j rho_j (sin theta, -cos theta) for its heading theta (2 equations per wrapped
airspace), the last line ends on the target's track (2 equations), and the timing
V_T * sum(pursuer lengths) = V_P * l_T. The system is square, so the objective
sum(l) only selects among isolated solutions: warm-started from the geometric
solution IPOPT must land on it, which is the cross-check this module provides.

Lengths are normalised by the turning radius (as OMPL does for Dubins paths) so the
same tolerances serve a 1-unit paper example and a 10 km real one. One solver is
built per number of wrapped airspaces and reused with parameters.

In a steady wind (gcs/planning/wind.py) the timing constraint and the objective are the
flight time: V_T * (V_P x the pursuer's time) = V_P * l_T, each line timed at the ground
speed on its course and each arc by Gauss-Legendre quadrature of 1 / Vg over its course
(PANELS panels of NODES nodes; the first arc, a hold or a start turn merged with one, gets
PANELS more per whole turn of the hold), independent of the planner's elliptic integrals.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": 0,
    "ipopt.tol": 1e-12,
    "ipopt.constr_viol_tol": 1e-12,
    "ipopt.max_iter": 200,
    "ipopt.bound_push": 1e-14,
    "ipopt.bound_frac": 1e-14,
}


@dataclass
class NlpResult:
    status: str
    success: bool
    iterations: int
    arcs: list[float]
    lines: list[float]
    target_length: float
    solve_s: float
    hold: float = 0.0
    turn: float = 0.0  # the second arc of a C C ending
    constraint_violation: float = 0.0  # max |g| at the returned point, normalised units


_LOCAL = threading.local()
ON_CIRCLE = 1e-9  # a final line at most this long (in turn radii) ends on its circle
AWAY = 1e-7  # a solution this far from the guess (relative to its sum) landed elsewhere
PANELS, NODES = 4, 16
_GAUSS = np.polynomial.legendre.leggauss(NODES)


def _solver(k: int, hold: bool, turn: bool, wind_turns: int | None = None):
    """The solver for a shape, built once per thread: CasADi/IPOPT function objects must
    not be called from two threads at once. `wind_turns`: None in still air, else the
    whole turns of the hold (0 without one)."""
    cache = _LOCAL.__dict__.setdefault("solvers", {})
    key = (k, hold, turn, wind_turns)
    if key not in cache:
        cache[key] = _build(k, hold, turn) if wind_turns is None else _build(k, hold, turn, wind_turns)
    return cache[key]


def _ground(wind, course):
    """Vg / Va on a course (wind = (W / Va, psi_w) symbols)."""
    ratio, toward = wind
    a = course - toward
    return ratio * ca.cos(a) + ca.sqrt(1 - (ratio * ca.sin(a)) ** 2)


def _arc_cost(wind, length, rad, th, d, panels: int):
    """V_P x the time of an arc of this length and radius from course th, turning d."""
    x, w = _GAUSS
    total = 0
    for p in range(panels):
        for xi, wi in zip(x, w):
            course = th + d * (length / rad) * (p + (1 + xi) / 2) / panels
            total += (wi / 2) / _ground(wind, course)
    return length / panels * total


def _build(k: int, hold: bool, turn: bool, wind_turns: int | None = None):
    """Solver for a route wrapping k airspaces; `hold` adds a second start-circle arc,
    `turn` a C C ending.

    With a hold (a delayed intercept, see delay.py) the first CS pair is C C S: the
    start turn, then the turn the shortest path leaves from. The caller fixes l_T
    (or, with the meeting point on the last circle, the final line: solve), which keeps
    the system square. With a C C ending the last pair is C C S: after its
    arc the path turns the other way with radius R_min (one more variable, the last
    variable) and the caller fixes that pair's line at zero, which keeps it square.
    """
    n_var = 2 * (k + 1) + 1 + (1 if hold else 0) + (1 if turn else 0)
    x = ca.SX.sym("l", n_var)
    n_p = 5 + 4 * k + 4 + (1 if hold else 0)
    p = ca.SX.sym("p", n_p + (2 if wind_turns is not None else 0))
    wind = None if wind_turns is None else (p[n_p], p[n_p + 1])
    arcs, lines, lt = x[0:k + 1], x[k + 1:2 * k + 2], x[2 * k + 2]
    px, py, th, r0, d0 = p[0], p[1], p[2], p[3], p[4]
    g = []
    cost = 0  # in wind: V_P x the pursuer's flight time
    if hold:  # the hold arc on the start circle comes first
        if wind is not None:
            cost += _arc_cost(wind, x[2 * k + 3], r0, th, d0, PANELS * (wind_turns + 2))
        th1 = th + d0 * x[2 * k + 3] / r0
        px = px + d0 * r0 * (ca.sin(th1) - ca.sin(th))
        py = py - d0 * r0 * (ca.cos(th1) - ca.cos(th))
        th, d0 = th1, p[5 + 4 * k + 4]
    rad, d = r0, d0
    for j in range(k + 1):
        th1 = th + d * arcs[j] / rad
        if wind is not None:
            first = j == 0 and not hold  # a hold merged with the start turn is this arc
            cost += _arc_cost(wind, arcs[j], rad, th, d, PANELS * (wind_turns + 2 if first else 1))
        px = px + d * rad * (ca.sin(th1) - ca.sin(th))
        py = py - d * rad * (ca.cos(th1) - ca.cos(th))
        if turn and j == k:  # the ending's second arc: radius r0, the other way
            if wind is not None:
                cost += _arc_cost(wind, x[n_var - 1], r0, th1, -d, PANELS)
            th2 = th1 - d * x[n_var - 1] / r0
            px = px - d * r0 * (ca.sin(th2) - ca.sin(th1))
            py = py + d * r0 * (ca.cos(th2) - ca.cos(th1))
            th1 = th2
        if wind is not None:
            cost += lines[j] / _ground(wind, th1)
        px, py, th = px + lines[j] * ca.cos(th1), py + lines[j] * ca.sin(th1), th1
        if j < k:
            cx, cy, rad, d = p[5 + 4 * j], p[6 + 4 * j], p[7 + 4 * j], p[8 + 4 * j]
            g += [px - (cx + d * rad * ca.sin(th)), py - (cy - d * rad * ca.cos(th))]
    tx, ty, tth, ratio = p[5 + 4 * k], p[6 + 4 * k], p[7 + 4 * k], p[8 + 4 * k]
    g += [px - (tx + lt * ca.cos(tth)), py - (ty + lt * ca.sin(tth))]
    if wind is None:
        pursuer = ca.sum1(arcs) + ca.sum1(lines) + (x[2 * k + 3] if hold else 0) + (x[n_var - 1] if turn else 0)
        f = ca.sum1(x)
    else:  # timed through the wind; the objective is the time
        pursuer = f = cost
    g += [ratio * pursuer - lt]  # ratio = V_T / V_P
    nlp = {"x": x, "p": p, "f": f, "g": ca.vertcat(*g)}
    name = f"intercept_{k}{'_hold' if hold else ''}{'_turn' if turn else ''}"
    return ca.nlpsol(name + ("" if wind is None else f"_wind{wind_turns}"), "ipopt", nlp, IPOPT_OPTIONS)


def solve(start, rmin, start_dir, wrapped, target, target_heading, speed_ratio, guess,
          hold: tuple[float, int] | None = None, turn: float | None = None, extra: float = 0.0,
          wind: tuple[float, float, int] | None = None) -> NlpResult:
    """Solve the model for one structure.

    start: (x, y, theta); wrapped: [(cx, cy, rho, d)] in route order; target: (x, y);
    guess: (arcs, lines, target_length) from the geometric solution; hold: (length of
    the hold arc on the start circle, direction of the turn after it), with l_T fixed
    (freed instead of the final line when the meeting point is on the last circle);
    turn: the length of a C C ending's second arc (the last line is then fixed at 0);
    extra: a length flown besides the structure (loops or whole turns absorbing a delay),
    which only enters the timing constraint (in wind: V_P x its flight time);
    wind: (W / V_P, direction it blows to, whole turns of the hold) or None in still air.
    """
    k = len(wrapped)
    s = rmin  # length unit
    p = [start[0] / s, start[1] / s, start[2], 1.0, float(start_dir)]
    for cx, cy, rho, d in wrapped:
        p += [cx / s, cy / s, rho / s, float(d)]
    p += [target[0] / s, target[1] / s, target_heading, speed_ratio]
    arcs, lines, lt = guess
    x0 = np.concatenate([np.asarray(arcs) / s, np.asarray(lines) / s, [lt / s]])
    lbx, ubx = np.zeros(x0.size), np.full(x0.size, np.inf)
    if hold:
        p.append(float(hold[1]))
        x0 = np.append(x0, hold[0] / s)
        lbx, ubx = np.append(lbx, 0.0), np.append(ubx, np.inf)
        lbx[2 * k + 2] = ubx[2 * k + 2] = lt / s  # the intercept time is fixed by the delay
    if turn is not None:
        x0 = np.append(x0, turn / s)
        lbx, ubx = np.append(lbx, 0.0), np.append(ubx, np.inf)
        lbx[2 * k + 1] = ubx[2 * k + 1] = 0.0  # the C C ending has no line
    # the timing constraint (last): ratio * (pursuer + extra) - l_T = 0
    g0 = np.zeros(2 * k + 3)
    g0[-1] = -speed_ratio * extra / s
    if wind is not None:
        p += [wind[0], wind[1]]
    solver = _solver(k, hold is not None, turn is not None, None if wind is None else int(wind[2]))
    tries = [(lbx, ubx, g0, g0)]
    if turn is None and (hold or extra > 0) and lines[-1] <= ON_CIRCLE * s:
        # The meeting point lies on the last circle (a delayed intercept where the target
        # leaves it). There the end point moves along the track only to second order in the
        # final line: the Jacobian is singular and IPOPT creeps to the line's bound in ten-odd
        # iterations. So the line is fixed at zero and l_T freed (the end is where the track
        # crosses the circle); with a hold the timing fixes the hold, without one (loops along
        # the path: a parameter) it is redundant, checked at the solution (constraint_violation)
        # instead of imposed. Should it land on the track's other crossing, the first model.
        lbr, ubr = lbx.copy(), ubx.copy()
        lbr[2 * k + 1] = ubr[2 * k + 1] = x0[2 * k + 1] = 0.0
        lbr[2 * k + 2], ubr[2 * k + 2] = 0.0, np.inf
        lbg, ubg = g0.copy(), g0.copy()
        if not hold:
            lbg[-1], ubg[-1] = -np.inf, np.inf
        tries.insert(0, (lbr, ubr, lbg, ubg))
    t0 = time.perf_counter()
    iterations = 0
    for lb, ub, lg, ug in tries:
        out = solver(x0=x0, p=p, lbx=lb, ubx=ub, lbg=lg, ubg=ug)
        stats = solver.stats()
        iterations += int(stats["iter_count"])
        xs = np.asarray(out["x"]).ravel()
        if np.max(np.abs(xs - x0)) <= AWAY * max(1.0, float(np.abs(x0).sum())):
            break
    dt = time.perf_counter() - t0
    xs = xs * s
    return NlpResult(stats["return_status"], bool(stats["success"]), iterations,
                     xs[:k + 1].tolist(), xs[k + 1:2 * k + 2].tolist(), float(xs[2 * k + 2]), dt,
                     float(xs[2 * k + 3]) if hold else 0.0, float(xs[-1]) if turn is not None else 0.0,
                     float(np.max(np.abs(np.asarray(out["g"]).ravel() - g0))) if out["g"].numel() else 0.0)
