"""Property tests: over random scenarios every ok plan passes the verifier, and nothing
but a specific, expected error escapes."""
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.errors import InfeasibleError, PlanningTimeout
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from gcs.planning.verify import verify

coord = st.floats(-40, 40, allow_nan=False)
airspace = st.fixed_dictionaries({"x": coord, "y": coord, "radius": st.floats(0.3, 6)})
scenario = st.fixed_dictionaries({
    "frame": st.just("local"),
    "mode": st.sampled_from(["avoid", "tour"]),
    "pursuer": st.fixed_dictionaries({
        "x": st.just(0.0), "y": st.just(0.0), "theta": st.floats(0, 2 * math.pi),
        "speed": st.floats(3, 10), "min_turn_radius": st.floats(0.3, 3)}),
    "target": st.fixed_dictionaries({
        "x": coord, "y": coord, "theta": st.floats(0, 2 * math.pi), "speed": st.floats(0, 12)}),
    "airspaces": st.lists(airspace, max_size=4),
})


@settings(max_examples=300, deadline=None)  # a plan may take up to its time budget
@given(scenario)
def test_every_ok_plan_passes_the_verifier(data):
    scn = parse_scenario(data)
    try:
        plan = plan_scenario(scn)
    except (InfeasibleError, PlanningTimeout) as err:
        assert err.reason  # a specific reason, never a wrong path
        return
    rep = verify(plan.segments, plan.pursuer, plan.target, plan.airspaces, plan.intercept.time_s)
    assert rep.ok, rep.failures
    assert plan.verification.ok
    assert plan.solver.nlp.max_relative_difference < 1e-6 or plan.delay
