"""What the ground-track family leaves out in wind: ground-track plans against air-relative Dubins
(trochoidal) intercepts, on obstacle-free cases.

gcs plans ground lines and ground circles (what ArduPlane's L1 controller tracks), timed through
the wind, with every circle enlarged to R_min ((Va + W) / Va)^2 so the bank stays within its
still-air limit downwind. An aircraft flying constant-bank turns in the air mass instead follows
a Dubins path in the air frame, whose ground track is a trochoid. Without airspaces that problem
is the still-air intercept in the air frame: the pursuer starts on the air heading whose wind
triangle gives its ground course, turns at R_min, and the target moves at its ground velocity
minus the wind. gcs's own planner solves both. Printed: intercept times and how much earlier the
air-relative (trochoidal) solution meets the target. No threshold: it is a measure of the family.

    python bench/wind_family.py
"""
from __future__ import annotations

import math

from gcs.planning.planner import plan_scenario

CASES = {  # local, metres and m/s: 22 m/s airspeed, 150 m minimum radius
    "crossing": {"x": 3000, "y": 1500, "theta": math.radians(200), "speed": 8},
    "ahead": {"x": 2500, "y": 0, "theta": 0.0, "speed": 10},
    "behind": {"x": -1500, "y": 600, "theta": math.radians(120), "speed": 6},
    "close": {"x": 900, "y": 700, "theta": math.radians(250), "speed": 5},
}
PURSUER = {"x": 0, "y": 0, "theta": 0.0, "speed": 22.0, "min_turn_radius": 150.0}


def ground_plan(target: dict, w: float, from_theta: float) -> float:
    scn = {"frame": "local", "pursuer": PURSUER, "target": target, "exit_leg": 0, "time_budget_s": 60,
           "wind": {"speed": w, "from_theta": from_theta}}
    return plan_scenario(scn).intercept.time_s


def air_plan(target: dict, w: float, from_theta: float) -> float:
    """The still-air intercept in the air mass: target velocity minus the wind, the pursuer's air
    heading crabbed into the wind so its ground course is the given one."""
    va, chi = PURSUER["speed"], PURSUER["theta"]
    toward = from_theta + math.pi
    wx, wy = w * math.cos(toward), w * math.sin(toward)
    heading = chi - math.asin(w * math.sin(toward - chi) / va)
    vx = target["speed"] * math.cos(target["theta"]) - wx
    vy = target["speed"] * math.sin(target["theta"]) - wy
    tgt = {"x": target["x"], "y": target["y"], "theta": math.atan2(vy, vx), "speed": math.hypot(vx, vy)}
    scn = {"frame": "local", "pursuer": {**PURSUER, "theta": heading}, "target": tgt, "exit_leg": 0,
           "time_budget_s": 60}
    return plan_scenario(scn).intercept.time_s


def main():
    print(f"{'case':10} {'wind m/s':>8} {'from deg':>8} {'ground-track s':>14} {'trochoidal s':>12} {'earlier %':>9}")
    for name, target in CASES.items():
        for w in (5.0, 10.0):
            for from_deg in (0, 90, 180, 270):  # maths angle of where it blows from
                th = math.radians(from_deg)
                tg, ta = ground_plan(target, w, th), air_plan(target, w, th)
                print(f"{name:10} {w:8.0f} {from_deg:8d} {tg:14.2f} {ta:12.2f} {100 * (tg - ta) / tg:9.2f}")


if __name__ == "__main__":
    main()
