"""The path family is complete for close intercepts: C C endings and the brute force.

A meeting point near or inside the start turning circles is reached fastest on a C C
path (Bui et al. 1994: C S or C C with a second arc of at least pi); the planner must
meet such a target at the brute force's earliest time, and every plan must verify
and agree with the NLP (plan_scenario raises otherwise).
"""
import math
import random

import pytest

from gcs.planning.planner import plan_scenario

from bruteforce import earliest, resolution

V, R = 5.0, 1.0

# (target start, heading in degrees counter-clockwise from +x, speed): the table
CLOSE = [((0.3, 0.9), 90, 0.5), ((0.6, -0.5), 180, 0.8), ((-0.4, 1.3), 0, 1.0), ((0.2, -1.2), 143, 0.3)]


def scenario(x, y, heading_deg, speed, airspaces=()):
    return {"frame": "local", "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": V, "min_turn_radius": R},
            "target": {"x": x, "y": y, "theta": math.radians(heading_deg), "speed": speed},
            "airspaces": [{"x": a[0], "y": a[1], "radius": a[2]} for a in airspaces]}


def target(x, y, heading_deg, speed):
    h = math.radians(heading_deg)
    return x, y, speed * math.cos(h), speed * math.sin(h)


@pytest.mark.parametrize("start,heading,speed", CLOSE)
def test_close_targets_met_at_the_brute_force_time(start, heading, speed):
    plan = plan_scenario(scenario(*start, heading, speed))
    bf = earliest(0, 0, 0, V, R, target(*start, heading, speed))
    assert plan.verification.ok
    assert abs(plan.intercept.time_s - bf) <= resolution(V, speed, R)
    # the issue measured the C S plans at 1.27 to 1.54 s: these are two-arc plans
    assert plan.route in ("LRS+S_T", "RLS+S_T")
    path = [s for s in plan.segments if s.role != "exit"]
    assert path[-1].type == "line" and path[-1].length == 0
    arcs = [s for s in path if s.type == "arc"]
    assert arcs[-1].role == "end-turn" and arcs[-1].length >= math.pi * R * (1 - 1e-9)
    assert plan.solver.nlp.max_relative_difference < 1e-6


def random_close(rng, with_airspace):
    while True:
        x, y = rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5)
        speed, heading = rng.uniform(0.2, 2.0), rng.uniform(0, 360)
        air = ()
        if with_airspace:
            ax, ay, ar = rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5), rng.uniform(0.1, 0.6)
            if math.hypot(ax, ay) < ar + 0.05 or math.hypot(ax - x, ay - y) < ar + 0.05:
                continue
            air = ((ax, ay, ar),)
        return (x, y, heading, speed), air


@pytest.mark.parametrize("with_airspace", [False, True])
def test_random_close_targets_match_the_brute_force(with_airspace):
    rng = random.Random(17 + with_airspace)
    checked = 0
    for _ in range(12):
        tgt, air = random_close(rng, with_airspace)
        bf = earliest(0, 0, 0, V, R, target(*tgt), airspace=air[0] if air else None, n=700)
        if not math.isfinite(bf):
            continue  # no two-piece path within the brute force's horizon
        plan = plan_scenario({**scenario(*tgt, airspaces=air), "time_budget_s": 60})
        assert plan.verification.ok
        # the planner's family contains the brute force's; it may only be earlier where
        # it wraps the airspace (three pieces), never later than resolution
        assert plan.intercept.time_s <= bf + resolution(V, tgt[3], R, n=700), (tgt, air)
        if not air or plan.route.count("+") == 1:
            assert plan.intercept.time_s >= bf - resolution(V, tgt[3], R, n=700), (tgt, air)
        checked += 1
    assert checked >= 8


def test_close_target_on_the_ellipsoid_and_in_tour_mode():
    """The C C ending survives the ellipsoid loop (geodesic check), and tour mode finds it too."""
    # case 1 of the table at R_min 150 m, north-up: x east, y north; heading 0 = north
    scn = {"frame": "wgs84", "mode": "avoid",
           "pursuer": {"lat": 47.0, "lon": 8.0, "heading_deg": 90.0, "speed_mps": 20.0, "min_turn_radius_m": 150.0},
           "target": {"lat": 47.0 + 135 / 111_195, "lon": 8.0 + 45 / (111_195 * math.cos(math.radians(47))),
                      "heading_deg": 0.0, "speed_mps": 2.0},
           "airspaces": [{"lat": 47.05, "lon": 8.05, "radius_m": 300.0}]}
    plan = plan_scenario(scn)
    assert plan.verification.ok and plan.verification.geodesic.ok
    assert plan.route == "RLS+S_T"
    assert [s.role for s in plan.segments if s.type == "arc"][1] == "end-turn"
    # the table's first case scaled by 150 m / 4 m/s: 1.0067 s -> 37.75 s (C S only: 57.7 s)
    assert plan.intercept.time_s == pytest.approx(1.00665 * 150 / 4, rel=1e-3)
    tour = plan_scenario({**scenario(0.3, 0.9, 90, 0.5), "mode": "tour"})
    assert tour.route == "RLS+S_T" and tour.intercept.time_s == pytest.approx(1.00665, abs=1e-5)


def test_touching_direction_matches_a_brute_force_over_the_whole_circle():
    """A small airspace in the way, at random: the planner's minimum-radius turn touching it
    is no worse than the best single tangent circle over every touching direction (a 1-degree
    scan of the whole circle, then golden section about its best)."""
    from gcs.planning.graph import Obstacle, Problem
    from gcs.planning.search import earliest_intercept
    from touching import best_touching

    rng = random.Random(27)
    for _ in range(2):
        ax, ay, ar = rng.uniform(2.5, 3.5), rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.4)
        tx, ty, heading, speed = rng.uniform(5, 7), rng.uniform(-0.6, 0.6), rng.uniform(0, 360), rng.uniform(0.2, 1.0)
        plan = plan_scenario({**scenario(tx, ty, heading, speed, [(ax, ay, ar)]), "safety_margin": 0})
        assert plan.verification.ok
        prob = Problem(0, 0, 0, V, R, tx, ty, *target(tx, ty, heading, speed)[2:], [Obstacle(ax, ay, R, ar, "a", ar)])
        brute = min(best_touching(prob, (ax, ay, ar, None), R, "a"), earliest_intercept(prob).time)
        assert plan.intercept.time_s <= brute * (1 + 1e-6), (plan.intercept.time_s, brute)


def test_small_airspace_against_the_brute_force_over_the_whole_family():
    """One small airspace in the way of a close target: the planner against the brute force
    over two-piece paths and three-piece paths turning on a minimum-radius circle that
    touches the airspace (every touching direction): never later than the best of them by
    more than their resolutions, and equal to it where the plan is of those kinds."""
    from bruteforce import earliest_touching

    rng = random.Random(7)
    checked = 0
    for _ in range(12):
        ax, ay, ar = rng.uniform(0.8, 2.0), rng.uniform(-0.5, 0.5), rng.uniform(0.1, 0.4)
        tx, ty = rng.uniform(ax + ar + 0.3, 4.0), rng.uniform(-1.0, 1.0)
        heading, speed = rng.uniform(0, 360), rng.uniform(0.2, 1.5)
        tgt = target(tx, ty, heading, speed)
        two = earliest(0, 0, 0, V, R, tgt, airspace=(ax, ay, ar), n=700)
        three, res3 = earliest_touching(0, 0, 0, V, R, tgt, (ax, ay, ar), n=1800)
        brute = min(two, three)
        if not math.isfinite(brute):
            continue
        res = max(resolution(V, speed, R, n=700), res3)
        plan = plan_scenario({**scenario(tx, ty, heading, speed, [(ax, ay, ar)]), "safety_margin": 0,
                              "time_budget_s": 60, "allow_no_exit": True})
        assert plan.verification.ok
        assert plan.intercept.time_s <= brute + res, (tx, ty, heading, speed, (ax, ay, ar))
        path = [s for s in plan.segments if s.role != "exit"]
        arcs = [s for s in path if s.type == "arc" and s.role == "airspace"]
        covered = len(arcs) <= 1 and not any(s.role == "end-turn" for s in path[2:-2]) and all(
            abs(math.dist(s.center, (ax, ay)) - (R - ar)) < 1e-9 for s in arcs)
        if covered:
            assert plan.intercept.time_s >= brute - res, (tx, ty, heading, speed, (ax, ay, ar))
        checked += covered
    assert checked >= 6
