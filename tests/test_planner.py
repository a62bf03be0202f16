"""Planner acceptance: every example plans and verifies; modes, NLP agreement, the ellipsoid."""
import json
import math
from pathlib import Path

import pytest

from gcs.errors import InfeasibleError
from gcs.plan import Plan
from gcs.planning.paper import check_lengths
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario, parse_scenario
from gcs.planning.verify import verify

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
CASES = sorted(p.stem for p in EXAMPLES.glob("*.json"))
PAPER = [c for c in CASES if c.startswith("ex")]


def raw(name):
    return json.loads((EXAMPLES / f"{name}.json").read_text())


@pytest.fixture(scope="module")
def plans():
    out = {}
    for name in CASES:
        scn = load_scenario(EXAMPLES / f"{name}.json")
        out[name] = {m: plan_scenario(scn, mode=m) for m in ("tour", "avoid")}
    return out


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("mode", ["tour", "avoid"])
def test_every_example_plans_and_verifies(plans, name, mode):
    plan = plans[name][mode]
    assert plan.status == "ok" and plan.mode == mode
    assert plan.verification.ok, plan.verification.failures
    # verify again from the serialised document, as a consumer would
    doc = Plan.model_validate_json(plan.model_dump_json())
    rep = verify(doc.segments, doc.pursuer, doc.target, doc.airspaces, doc.intercept.time_s)
    assert rep.ok, rep.failures
    assert len(plan.lengths) == 3 * (plan.route.count("+")) + 1
    assert plan.f == pytest.approx(sum(plan.lengths), rel=1e-12)


@pytest.mark.parametrize("name", CASES)
def test_nlp_agrees_with_the_geometric_solution(plans, name):
    for plan in plans[name].values():
        nlp = plan.solver.nlp
        assert nlp.status == "Solve_Succeeded" and nlp.constraint_violation < 1e-9
        assert nlp.max_relative_difference < 1e-6
        assert nlp.iterations >= 0


@pytest.mark.parametrize("name", CASES)
def test_avoid_is_never_slower_than_tour(plans, name):
    assert plans[name]["avoid"].intercept.time_s <= plans[name]["tour"].intercept.time_s * (1 + 1e-12)


@pytest.mark.parametrize("name", ["ex1a-fit", "ex2b", "ex2c", "ex2d"])
def test_avoid_is_strictly_faster_where_airspaces_are_not_in_the_way(plans, name):
    avoid, tour = plans[name]["avoid"], plans[name]["tour"]
    assert avoid.intercept.time_s < tour.intercept.time_s * (1 - 1e-3)
    assert avoid.route.count("+") < tour.route.count("+")  # wraps fewer airspaces


def test_tour_mode_visits_every_airspace_in_order(plans):
    for name in PAPER:
        plan = plans[name]["tour"]
        names = [s.airspace for s in plan.segments if s.type == "arc" and s.role == "airspace"]
        assert names == [a.name for a in plan.airspaces]


@pytest.mark.parametrize("name", PAPER)
def test_tour_is_no_worse_than_a_feasible_published_solution(plans, name):
    case = raw(name)
    scn = load_scenario(EXAMPLES / f"{name}.json")
    published = check_lengths(scn, case["paper_reported"]["lengths"])
    ours = check_lengths(scn, plans[name]["tour"].lengths, tol=1e-3)
    assert ours.feasible, ours.reasons  # the checker accepts a correct solution...
    if published.feasible:
        assert plans[name]["tour"].f <= case["paper_reported"]["f"] + 0.01
    else:  # ...and says why a published one is not
        assert published.reasons


def test_published_solutions_that_cut_airspaces_are_reported():
    infeasible = {}
    for name in PAPER:
        res = check_lengths(load_scenario(EXAMPLES / f"{name}.json"), raw(name)["paper_reported"]["lengths"])
        if not res.feasible:
            infeasible[name] = res
    # Entering the airspace circle at a non-tangent point makes the following arc cut in.
    assert {"ex1b", "ex1c", "ex2a", "ex2b", "ex2c", "ex2d"} <= set(infeasible)
    assert all(r.max_penetration > 0.5 for n, r in infeasible.items() if n != "ex1a")


def test_ex1a_fit_matches_the_published_route_and_objective(plans):
    # The published ex1a lengths fit an airspace centre of (4, 8); with the tangent
    # entry the same route is slightly shorter than published.
    plan = plans["ex1a-fit"]["tour"]
    assert plan.route == "LS+RS+S_T"
    assert plan.f == pytest.approx(30.47, abs=0.05)
    assert plan.f < 30.47


def test_bangladesh_is_consistent_on_the_ellipsoid(plans):
    plan = plans["bangladesh"]["tour"]
    geo = plan.verification.geodesic
    assert geo.ok
    assert geo.endpoint_miss_m < 5.0
    assert all(v >= 0 for v in geo.min_clearance_m.values())
    # a single planar solve (the first iteration) is measurably off on the ellipsoid
    first = geo.history[0]
    assert first.endpoint_miss_m > 5.0 or abs(first.timing_residual_s) * 222 > 5.0
    assert plan.route == "RS+RS+RS+S_T"
    assert 359e3 < plan.f < 362e3  # the published f is 360.55 km


def test_local_plan_geometry_scales_with_units():
    case = raw("ex2c")
    k = 100.0
    scaled = json.loads(json.dumps(case))
    for key in ("x", "y", "min_turn_radius"):
        scaled["pursuer"][key] *= k
    for key in ("x", "y"):
        scaled["target"][key] *= k
    for a in scaled["airspaces"]:
        a["x"], a["y"], a["radius"] = a["x"] * k, a["y"] * k, a["radius"] * k
    for who in ("pursuer", "target"):
        scaled[who]["speed"] *= 5
    a, b = plan_scenario(parse_scenario(case)), plan_scenario(parse_scenario(scaled))
    assert b.route == a.route
    assert b.f == pytest.approx(a.f * k, rel=1e-9)
    assert b.intercept.time_s == pytest.approx(a.intercept.time_s * k / 5, rel=1e-9)


def test_pursuer_inside_an_airspace_is_named():
    case = raw("ex2a")
    case["pursuer"]["x"], case["pursuer"]["y"] = 6.0, 7.0
    with pytest.raises(InfeasibleError, match="inside airspace airspace-1"):
        plan_scenario(parse_scenario(case))


def test_a_target_faster_than_the_pursuer_running_away_is_infeasible():
    case = raw("ex1b")
    case["target"]["speed"] = 7.0
    case["target"]["theta"] = math.atan2(15, 30)
    with pytest.raises(InfeasibleError, match="at least as fast"):
        plan_scenario(parse_scenario(case))


def test_a_slower_pursuer_catches_a_target_coming_towards_it():
    case = raw("ex1b")
    case["airspaces"] = []
    case["target"]["speed"] = 8.0
    case["target"]["theta"] = math.atan2(-15, -30)
    plan = plan_scenario(parse_scenario(case))
    assert plan.verification.ok
