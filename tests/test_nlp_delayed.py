"""The NLP cross-check of delayed plans, whose meeting point lies on the circle the target leaves.

There the final line is zero and the end point moves along the track only to second order in
it, so the model with that line free is singular: IPOPT crept to the bound in ten-odd iterations
and stopped 1e-7 away. With the line fixed at zero and l_T freed (gcs/planning/nlp.py) it takes
as many iterations as an undelayed plan and lands on the geometric solution.
"""
import json
from pathlib import Path

import pytest

from gcs.planning import nlp
from gcs.planning.planner import plan_scenario

DATA = Path(__file__).resolve().parent / "data"


def scenario(name, wind=None):
    scn = {**json.loads((DATA / name).read_text()), "time_budget_s": 60}
    if wind is not None:
        scn["wind"] = {"speed": 0.1 * scn["pursuer"]["speed"], "from_theta": wind}
    return scn


@pytest.mark.parametrize("name, wind, absorbed", [
    ("delayed-loops.json", None, "loop(s) on a straight"), ("delayed-sweep.json", None, "start-turn extension"),
    ("delayed-loops.json", 1.0, "loop(s) on a straight"), ("delayed-sweep.json", 2.0, "start-turn extension")])
def test_a_delayed_plans_nlp_lands_on_the_geometric_solution_in_one_iteration(name, wind, absorbed):
    plan = plan_scenario(scenario(name, wind))
    check = plan.solver.nlp
    assert plan.delay is not None and plan.delay.absorbed_by.endswith(absorbed)
    assert check.status == "Solve_Succeeded" and check.iterations == 1
    assert check.max_relative_difference < 1e-12 and check.constraint_violation < 1e-12


def test_the_singular_model_stops_short_of_the_solution(monkeypatch):
    """Why: with the final line free (the first model only), more iterations and a worse answer."""
    scn = scenario("delayed-sweep.json")
    regular = plan_scenario(scn).solver.nlp
    monkeypatch.setattr(nlp, "ON_CIRCLE", -1.0)  # never on the circle: the first model only
    singular = plan_scenario(scn).solver.nlp
    assert singular.iterations > 5 * regular.iterations
    assert singular.max_relative_difference > 1e3 * max(regular.max_relative_difference, 1e-16)
    assert singular.max_relative_difference < 1e-6  # still within the planner's agreement
