"""gcs against OMPL: the intercept time of gcs's exact search beside OMPL's Dubins state space
with RRT* (an anytime, asymptotically optimal sampling planner).

OMPL plans to a fixed goal, so the moving target is handled by bisection on the intercept
time: for a trial T, RRT* plans to the target's position at T with a free final heading (a
goal region: that position within GOAL_TOL, any yaw) and T is accepted when it finds a path no
longer than V_P*T within its time allowance. States are valid outside every airspace plus the
safety margin. OMPL is stochastic and only converges in the limit, so the ratio OMPL/gcs is
reported (medians over independent runs; OMPL seeds its
generator once per process, so runs differ but are not reproducible), never asserted.

    pip install -e '.[bench]'
    python bench/ompl_compare.py [--runs 3] [--time 0.5] [--steps 7]
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

from gcs.planning.planner import plan_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PAPER = ["ex1a", "ex1b", "ex1c", "ex2a", "ex2b", "ex2c", "ex2d"]
GOAL_TOL = 1e-3  # in units of R_min


def local(x, y, heading_deg, speed, airspaces=(), v=5.0, r=1.0):
    return {"frame": "local", "mode": "avoid",
            "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": v, "min_turn_radius": r},
            "target": {"x": x, "y": y, "theta": math.radians(heading_deg), "speed": speed},
            "airspaces": [{"x": a[0], "y": a[1], "radius": a[2]} for a in airspaces]}


def cases():
    for name in PAPER:
        scn = json.loads((EXAMPLES / f"{name}.json").read_text())
        yield name, {k: scn[k] for k in ("frame", "pursuer", "target", "airspaces")} | {"mode": "avoid"}
    # close targets (issue #17's table): V 5, R 1, pursuer at the origin heading +x
    for i, c in enumerate([((0.3, 0.9), 90, 0.5), ((0.6, -0.5), 180, 0.8), ((-0.4, 1.3), 0, 1.0),
                           ((0.2, -1.2), 143, 0.3)]):
        yield f"close{i + 1}", local(*c[0], c[1], c[2])
    # a small airspace (radius below R_min) between the pursuer and a close target
    yield "small-airspace", local(3.0, 0.4, 100, 0.5, airspaces=[(1.6, 0.1, 0.3)])


class OmplIntercept:
    """One scenario set up for repeated RRT* trials to the target's position at a trial time."""

    def __init__(self, scn, allowance):
        from ompl import base as ob, geometric as og
        self.ob, self.og, self.allowance = ob, og, allowance
        p, t = scn["pursuer"], scn["target"]
        self.p, self.r, self.v = p, p["min_turn_radius"], p["speed"]
        self.tx, self.ty = t["x"], t["y"]
        self.tvx, self.tvy = t["speed"] * math.cos(t["theta"]), t["speed"] * math.sin(t["theta"])
        margin = scn.get("safety_margin", 0.0)
        self.air = [(a["x"], a["y"], a["radius"] + margin) for a in scn["airspaces"]]

    def setup(self, horizon):
        ob = self.ob
        xs = [self.p["x"], self.tx, self.tx + self.tvx * horizon] + [a[0] for a in self.air]
        ys = [self.p["y"], self.ty, self.ty + self.tvy * horizon] + [a[1] for a in self.air]
        pad = 4 * self.r + max((a[2] for a in self.air), default=0.0)
        self.space = ob.DubinsStateSpace(self.r)
        b = ob.RealVectorBounds(2)
        b.setLow(0, min(xs) - pad), b.setHigh(0, max(xs) + pad)
        b.setLow(1, min(ys) - pad), b.setHigh(1, max(ys) + pad)
        self.space.setBounds(b)
        self.bounds = b

    def feasible(self, T):
        """Does RRT* find a clear path to the target's position at T no longer than V_P*T?"""
        ob, og = self.ob, self.og
        ss = og.SimpleSetup(self.space)
        si = ss.getSpaceInformation()
        if self.air:
            air = self.air
            ss.setStateValidityChecker(
                lambda s: all(math.hypot(s.getX() - ax, s.getY() - ay) >= ar for ax, ay, ar in air))
            si.setStateValidityCheckingResolution(0.002)
        else:
            ss.setStateValidityChecker(ob.AllValidStateValidityChecker(si))
        start = self.space.allocState()
        start.setX(self.p["x"]), start.setY(self.p["y"])
        start.setYaw((self.p["theta"] + math.pi) % (2 * math.pi) - math.pi)  # SO(2) is [-pi, pi)
        ss.setStartState(start)
        gx, gy = self.tx + self.tvx * T, self.ty + self.tvy * T
        region = ob.DubinsStateSpace(self.r)  # the goal region: (gx, gy) +- tol, any heading
        gb = ob.RealVectorBounds(2)
        tol = GOAL_TOL * self.r
        gb.setLow(0, gx - tol), gb.setHigh(0, gx + tol), gb.setLow(1, gy - tol), gb.setHigh(1, gy + tol)
        region.setBounds(gb)
        goal = ob.GoalSpace(si)
        goal.setSpace(region)
        ss.setGoal(goal)
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(ob.Cost(self.v * T))  # stop as soon as T is shown reachable
        ss.setOptimizationObjective(objective)
        ss.setPlanner(og.RRTstar(si))
        solved = ss.solve(self.allowance)
        if not (solved and ss.haveExactSolutionPath()):
            return False
        self.last = ss  # keeps the solution path alive for inspection
        return ss.getSolutionPath().length() <= self.v * T

    def earliest(self, hi, steps):
        """Bisection on T in (0, hi]: hi is doubled until feasible (at most 3 times)."""
        self.setup(8 * hi)
        for _ in range(4):
            if self.feasible(hi):
                break
            hi *= 2
        else:
            return math.inf
        lo = 0.0
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            if self.feasible(mid):
                hi = mid
            else:
                lo = mid
        return hi


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="independent RRT* runs per case")
    ap.add_argument("--time", type=float, default=0.5, help="RRT* allowance per trial time, s")
    ap.add_argument("--steps", type=int, default=7, help="bisection steps")
    args = ap.parse_args(argv)
    try:
        from ompl import util as ou
    except ImportError:
        print("ompl is not installed (pip install -e '.[bench]'): skipping the OMPL comparison")
        return 0
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # RRT* warns that Dubins distance is asymmetric
    print(f"RRT* on OMPL's Dubins state space, {args.time} s per trial, {args.steps} bisection steps, "
          f"{args.runs} runs; times in the scenario's units")
    print("| case | gcs route | gcs T | gcs wall (ms) | OMPL T (median) | OMPL / gcs | OMPL wall (s) |")
    print("|---|---|---|---|---|---|---|")
    for name, scn in cases():
        t0 = time.perf_counter()
        plan = plan_scenario({**scn, "time_budget_s": 60})
        gcs_wall = time.perf_counter() - t0
        T = plan.intercept.time_s
        times, walls = [], []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            times.append(OmplIntercept(scn, args.time).earliest(1.5 * T, args.steps))
            walls.append(time.perf_counter() - t0)
        med = statistics.median(times)
        print(f"| {name} | {plan.route} | {T:.3f} | {1e3 * gcs_wall:.1f} | {med:.3f} | {med / T:.2f} "
              f"| {statistics.median(walls):.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
