"""Planning in a steady wind: ground lines and circles timed in the air mass (docs/planner.md "Wind")."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import ellipe

from gcs.errors import InfeasibleError, ScenarioError
from gcs.frame import GEOD
from gcs.planning.planner import plan_scenario
from gcs.planning.verify import _flight_time, verify
from gcs.planning.wind import Wind, wind_of

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def example(name):
    return json.loads((EXAMPLES / f"{name}.json").read_text())


# --- the kinematics -----------------------------------------------------------------

def test_ground_speed_is_the_wind_triangle():
    va, w, toward = 22.0, 7.0, 0.4
    wind = Wind(w / va, toward)
    assert wind.ground_factor(toward) * va == pytest.approx(va + w, rel=1e-15)  # downwind
    assert wind.ground_factor(toward + math.pi) * va == pytest.approx(va - w, rel=1e-15)  # upwind
    assert wind.ground_factor(toward + math.pi / 2) * va == pytest.approx(math.sqrt(va**2 - w**2), rel=1e-15)
    for chi in np.linspace(-4, 4, 41):
        vg = wind.ground_factor(chi) * va
        # air velocity = ground velocity - wind velocity has the airspeed's magnitude
        air = vg * np.array([math.cos(chi), math.sin(chi)]) - w * np.array([math.cos(toward), math.sin(toward)])
        assert np.hypot(*air) == pytest.approx(va, rel=1e-13)


@pytest.mark.parametrize("ratio", [0.1, 0.45, 0.8])
def test_full_circle_time_is_the_complete_elliptic_integral(ratio):
    r, va = 150.0, 20.0
    wind = Wind(ratio, 1.1)
    expected = 4 * r * va * ellipe(ratio**2) / (va**2 - (ratio * va) ** 2)  # seconds
    for start in (0.0, 0.7, 3.0):
        for d in (1, -1):
            assert wind.arc_cost(r, start, d, 2 * math.pi) / va == pytest.approx(expected, rel=1e-13)


def test_arc_times_agree_with_the_verifiers_own_quadrature():
    """The planner's closed form against the verifier's Gauss-Legendre integration."""
    from gcs.plan import ArcSegment, WindDoc
    rng = np.random.default_rng(3)
    for _ in range(200):
        va, ratio, toward = 20.0, rng.uniform(0.01, 0.9), rng.uniform(-4, 4)
        r, h0, d, sweep = rng.uniform(1, 500), rng.uniform(-4, 4), int(rng.choice([1, -1])), rng.uniform(0, 20)
        seg = ArcSegment(start=(0, 0), end=(0, 0), center=(0, 0), radius=r, turn="L" if d > 0 else "R",
                         length=r * sweep, start_heading=h0, end_heading=h0 + d * sweep, t_start=0, t_end=0)
        doc = WindDoc(speed=ratio * va, toward=toward, speed_mps=0, from_deg=0, airspeed_mps=va,
                      ground_speed_min_mps=0, ground_speed_max_mps=0, turn_radius=r, turn_radius_m=r,
                      radius_rule="")
        assert Wind(ratio, toward).arc_cost(r, h0, d, sweep) / va == pytest.approx(
            _flight_time(seg, va, doc), rel=1e-11)


def test_no_wind_limit_is_length_over_airspeed():
    r, sweep = 3.0, 2.5
    assert Wind(0.0, 0.3).arc_cost(r, 1.0, -1, sweep) == pytest.approx(r * sweep, rel=1e-15)
    assert Wind(1e-9, 0.3).arc_cost(r, 1.0, 1, sweep) == pytest.approx(r * sweep, rel=1e-8)
    assert wind_of(0.0, 1.0, 20.0) is None


def test_radius_factor_is_the_bank_at_the_highest_ground_speed():
    va, w, r_min, g = 22.0, 8.0, 150.0, 9.80665
    r = r_min * Wind(w / va, 0).radius_factor()
    # the bank a ground circle r needs at Va + W equals the still-air bank at R_min
    assert math.atan((va + w) ** 2 / (g * r)) == pytest.approx(math.atan(va**2 / (g * r_min)), rel=1e-14)


# --- planning -------------------------------------------------------------------------

def straight(wind_from_theta, w=2.0, va=10.0, vt=3.0, x=400.0):
    return {"frame": "local", "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": va, "min_turn_radius": 1},
            "target": {"x": x, "y": 0, "theta": 0, "speed": vt}, "exit_leg": 10,
            "wind": {"speed": w, "from_theta": wind_from_theta}}


@pytest.mark.parametrize("from_theta, ground", [(math.pi, 12.0), (0.0, 8.0)], ids=["tailwind", "headwind"])
def test_straight_intercept_in_a_head_or_tail_wind_solved_by_hand(from_theta, ground):
    plan = plan_scenario(straight(from_theta))
    # straight down the x axis at Va +- W, closing on a target at 3 units/s from 400 ahead
    assert plan.intercept.time_s == pytest.approx(400.0 / (ground - 3.0), rel=1e-12)
    assert plan.intercept.x == pytest.approx(400.0 + 3.0 * plan.intercept.time_s, rel=1e-12)
    line = next(s for s in plan.segments if s.type == "line" and s.length > 1)
    assert line.ground_speed_start_mps == pytest.approx(ground, rel=1e-14)
    assert plan.wind.ground_speed_max_mps == 12.0 and plan.wind.ground_speed_min_mps == 8.0


def test_every_circle_has_the_enlarged_radius():
    scn = {**example("ex2b"), "wind": {"speed": 2.0, "from_theta": 1.0}}
    plan = plan_scenario(scn)
    va, r_min = scn["pursuer"]["speed"], scn["pursuer"]["min_turn_radius"]
    rule = r_min * ((va + 2.0) / va) ** 2
    assert plan.wind.turn_radius == pytest.approx(rule, rel=1e-15)
    assert plan.pursuer.min_turn_radius == pytest.approx(r_min, rel=1e-15)  # the still-air R_min, as given
    arcs = [s for s in plan.segments if s.type == "arc"]
    assert arcs and min(a.radius for a in arcs) >= rule * (1 - 1e-12)
    assert [a.radius for a in arcs if a.role == "start-turn"] == [pytest.approx(rule, rel=1e-15)]
    assert plan.exit.loiter.radius >= rule * (1 - 1e-12)
    assert "(Va + W) / Va" in plan.wind.radius_rule


def test_wind_as_fast_as_the_airspeed_is_refused():
    with pytest.raises(ScenarioError) as err:
        plan_scenario(straight(0.0, w=10.0))
    assert err.value.issues[0][0] == "wind.speed"


def test_a_headwind_as_fast_as_the_target_says_so():
    with pytest.raises(InfeasibleError, match="ground speed along the target's course"):
        plan_scenario(straight(0.0, w=7.5, va=10.0, vt=3.0))


def test_verifier_catches_a_path_timed_as_in_still_air():
    plan = plan_scenario({**example("ex2a"), "wind": {"speed": 1.5, "from_theta": 2.0}})
    args = (plan.segments, plan.pursuer, plan.target, plan.airspaces, plan.intercept.time_s)
    assert verify(*args, wind=plan.wind).ok
    still = verify(*args)  # the same path timed without the wind it was planned in
    assert not still.ok and any("arrives at" in f for f in still.failures)
    # one segment whose planned times are off by a tenth of a second
    segs = list(plan.segments)
    segs[1] = segs[1].model_copy(update={"t_end": segs[1].t_end + 0.1})
    bad = verify(segs, *args[1:], wind=plan.wind)
    assert not bad.ok and any("segment 1 ends" in f for f in bad.failures)
    # a start circle of the still-air radius is refused in wind
    small = plan.wind.model_copy(update={"speed": plan.wind.speed * 3})
    assert any("minimum" in f for f in verify(*args, wind=small).failures)


@pytest.mark.parametrize("name", ["ex1a", "ex1b", "ex1c", "ex2a", "ex2b", "ex2c", "ex2d"])
@pytest.mark.parametrize("from_theta", [0.0, 2.2, 4.4])
def test_nlp_agrees_on_wind_cases(name, from_theta):
    scn = example(name)
    w = 0.2 * scn["pursuer"]["speed"]
    try:
        plan = plan_scenario({**scn, "wind": {"speed": w, "from_theta": from_theta}})
    except InfeasibleError as err:  # a wind that stops the chase is refused with its reason, not planned
        assert "wind" in err.reason or "blocked" in err.reason
        return
    assert plan.verification.ok
    assert plan.solver.nlp.max_relative_difference < 1e-6
    assert plan.solver.nlp.constraint_violation < 1e-6


def test_zero_wind_plans_exactly_as_still_air():
    scn = example("ex2b")
    a = plan_scenario(scn).model_dump(mode="json")
    b = plan_scenario({**scn, "wind": {"speed": 0.0, "from_theta": 1.0}}).model_dump(mode="json")
    for doc in (a, b):
        doc.pop("scenario"), doc["solver"].pop("timings"), doc["solver"]["nlp"].pop("solve_s")
    assert a == b and "wind" not in a


def test_wind_makes_the_still_air_plan_late_or_early():
    """The still-air plan's path flown in wind arrives at another time: what the model fixes."""
    scn = example("ex2b")
    plan = plan_scenario(scn)
    doc = plan_scenario({**scn, "wind": {"speed": 1.5, "from_theta": 0.5}}).wind
    args = (plan.segments, plan.pursuer, plan.target, plan.airspaces, plan.intercept.time_s)
    assert not verify(*args, wind=doc).ok


# --- geographic plans -------------------------------------------------------------------

def geo_case(wind):
    lon, lat, _ = GEOD.fwd(90.4, 23.7, 60.0, 6000.0)
    return {"pursuer": {"lat": 23.7, "lon": 90.4, "heading_deg": 0, "speed_mps": 22, "min_turn_radius_m": 150},
            "target": {"lat": lat, "lon": lon, "heading_deg": 200, "speed_mps": 8},
            "airspaces": [{"name": "A", "lat": 23.725, "lon": 90.43, "radius_m": 700}], "wind": wind}


@pytest.mark.parametrize("from_deg", [270, 45, 160])
def test_geographic_wind_plan_times_the_ground_track(from_deg):
    wind = {"speed_mps": 6.0, "from_deg": from_deg}
    plan = plan_scenario(geo_case(wind))
    g = plan.verification.geodesic
    assert plan.verification.ok and g.ok and abs(g.timing_residual_s) < 1e-3
    # time the lat/lon track on the ellipsoid: each chord at the wind triangle's ground speed on its azimuth
    track = next(f for f in plan.geojson["features"] if f["properties"]["role"] == "pursuer")["geometry"]["coordinates"]
    lon, lat = np.array(track).T
    az, _, dist = GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    rel = np.radians(az - (from_deg + 180.0))
    vg = 6.0 * np.cos(rel) + np.sqrt(22.0**2 - (6.0 * np.sin(rel)) ** 2)
    # (the GeoJSON's 2-degree chords are a few 1e-6 shorter than the arcs)
    assert np.sum(dist / vg) == pytest.approx(plan.intercept.time_s, rel=1e-5)
    assert plan.wind.turn_radius_m == pytest.approx(150 * (28 / 22) ** 2, rel=1e-12)
    assert plan.wind.from_deg == from_deg and plan.wind.speed_mps == pytest.approx(6.0, rel=1e-14)


# --- delays -------------------------------------------------------------------------

DELAYED = json.loads((Path(__file__).resolve().parent / "data" / "delayed-sweep.json").read_text())


@pytest.mark.parametrize("pose, from_theta, turns", [((0.0, 0.0, 0.0), 3.2, 0), ((2500.0, 1400.0, -1.0), 1.0, 2)],
                         ids=["hold", "two-turns"])
def test_delayed_intercept_in_wind_holds_for_the_wind_timed_delay(pose, from_theta, turns):
    x, y, theta = pose
    scn = {**DELAYED, "time_budget_s": 60, "pursuer": {**DELAYED["pursuer"], "x": x, "y": y, "theta": theta},
           "wind": {"speed": 4.0, "from_theta": from_theta}}
    plan = plan_scenario(scn)
    assert plan.delay is not None and plan.delay.full_turns == turns
    assert plan.verification.ok and plan.solver.nlp.max_relative_difference < 1e-6
    hold = next(s for s in plan.segments if s.role == "hold")
    assert hold.radius == pytest.approx(150 * (26 / 22) ** 2, rel=1e-12)
    # the hold's own time, through the wind, is what its planned times say
    assert hold.t_end - hold.t_start == pytest.approx(
        Wind(4 / 22, from_theta + math.pi).arc_cost(hold.radius, hold.start_heading, 1 if hold.turn == "L" else -1,
                                             hold.length / hold.radius) / 22, rel=1e-12)


def test_scalar_piece_costs_match_the_vectorised_ones():
    from gcs.planning.geometry import Arc, Circle, Line
    from gcs.planning.wind import piece_cost
    wind = Wind(0.37, 2.1)
    for d in (1, -1):
        arc = Arc(Circle(3.0, -1.0, 2.5, d), 0.4, 4.0)
        assert piece_cost(wind, arc) == pytest.approx(wind.arc_cost(2.5, arc.start_heading, d, 4.0), rel=1e-14)
    line = Line((0.0, 0.0), (3.0, 4.0))
    assert piece_cost(wind, line) == pytest.approx(wind.line_cost(5.0, line.heading), rel=1e-15)


def test_graph_distances_are_the_direct_arc_and_line_costs():
    """Dijkstra's shortcut (course integrals at every exit, whole turns added) against each
    arc costed on its own."""
    from gcs.planning.geometry import TWO_PI
    from gcs.planning.graph import Graph, Obstacle, Problem
    wind = Wind(0.6, 2.0)
    obs = [Obstacle(6, 8, 4.5, 4.5, "a"), Obstacle(15, 15, 4.5, 4.5, "b"), Obstacle(-5, 9, 3, 3, "c")]
    prob = Problem(0, 0, 3.0, 7.0, 1.0 * wind.radius_factor(), 0, 25, 5, 0, obs, "avoid", wind=wind)
    g = Graph(prob)
    checked = 0
    for v, u in enumerate(g.pred):
        if u < 0:
            continue
        e = g.edges[v - 2]
        c = g.circles[e.a]
        sweep = c.sweep(g.node_phi[u], e.phi_exit)
        sweep = 0.0 if sweep > TWO_PI - 1e-9 else sweep
        direct = wind.arc_cost(c.r, c.heading_at(g.node_phi[u]), c.d, sweep) + e.cost
        assert g.dist[v] == pytest.approx(g.dist[u] + direct, rel=1e-12, abs=1e-12)
        checked += 1
    assert checked > 5


# --- random scenarios -------------------------------------------------------------------

def test_every_ok_wind_plan_passes_the_verifier_and_the_nlp():
    """Random local scenarios in random winds: an ok plan verifies with its wind and agrees with
    IPOPT; anything else is a specific refusal."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from gcs.errors import PlanningTimeout
    from gcs.scenario import parse_scenario

    coord = st.floats(-40, 40, allow_nan=False)
    scenario = st.fixed_dictionaries({
        "frame": st.just("local"), "mode": st.sampled_from(["avoid", "tour"]),
        "pursuer": st.fixed_dictionaries({
            "x": st.just(0.0), "y": st.just(0.0), "theta": st.floats(0, 2 * math.pi),
            "speed": st.just(8.0), "min_turn_radius": st.floats(0.3, 3)}),
        "target": st.fixed_dictionaries({
            "x": coord, "y": coord, "theta": st.floats(0, 2 * math.pi), "speed": st.floats(0, 6)}),
        "airspaces": st.lists(st.fixed_dictionaries({"x": coord, "y": coord, "radius": st.floats(0.3, 6)}),
                              max_size=3),
        "wind": st.fixed_dictionaries({"speed": st.floats(0.05, 5), "from_theta": st.floats(-4, 4)}),
    })

    @settings(max_examples=60, deadline=None)
    @given(scenario)
    def check(data):
        try:
            plan = plan_scenario(parse_scenario(data))
        except (InfeasibleError, PlanningTimeout) as err:
            assert err.reason
            return
        assert verify(plan.segments, plan.pursuer, plan.target, plan.airspaces, plan.intercept.time_s,
                      wind=plan.wind).ok
        assert plan.solver.nlp.max_relative_difference < 1e-6
        assert min(s.radius for s in plan.segments if s.type == "arc") >= plan.wind.turn_radius * (1 - 1e-12)

    check()


def test_enlarged_airspace_arcs_still_land_on_storable_radii():
    """The radius rule first, the vehicle's storable radii on top."""
    from gcs.mavlink.profiles import get_profile
    limits = get_profile().limits(100.0)
    # a 260 m airspace circle: in 8 m/s of wind the 150 m turn becomes 279 m, above it
    scn = {"frame": "local", "safety_margin": 10, "time_budget_s": 60,
           "origin": {"lat": -35.36, "lon": 149.16, "alt_m": 100.0},
           "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 22, "min_turn_radius": 150},
           "target": {"x": 1800, "y": -1200, "theta": math.pi / 2, "speed": 12},
           "airspaces": [{"name": "west", "x": 900, "y": -150, "radius": 250}],
           "wind": {"speed": 8.0, "from_theta": 2.0}}
    plan = plan_scenario(scn, limits=limits)
    arcs = [s for s in plan.segments if s.type == "arc" and s.role == "airspace"]
    assert arcs and plan.verification.ok
    for arc in arcs:
        assert arc.radius >= 150 * (30 / 22) ** 2
        assert limits.storable_radius(round(arc.radius_m / limits.loiter_radius_scale, 6))


@pytest.mark.parametrize("case", ["delayed", "tail-chase"])
def test_in_wind_the_vehicles_limits_put_every_circle_on_a_stored_loiter_radius(case):
    """The enlarged turn radius (317.4 m for 150 m in 10 m/s) is no storable radius: planned for
    the vehicle, it goes up to the next one, so the mission flies every arc as a loiter (as
    waypoints in wind the delayed case arrived 1.2-3.5 s late downwind)."""
    from gcs.mavlink.mission import build_mission
    from gcs.mavlink.profiles import get_profile
    from sitl.cases import CASES
    from sitl.mock import MOCK_START
    limits = get_profile().limits(100.0)
    scn = {**CASES[case](MOCK_START), "wind": {"speed_mps": 10.0, "from_deg": 270.0}}
    plan = plan_scenario(scn, limits=limits, time_budget_s=30.0)  # not a timing test
    assert plan.ok and plan.verification.ok
    rule = 150.0 * (32.0 / 22.0) ** 2
    commanded = round(plan.wind.turn_radius_m / limits.loiter_radius_scale, 6)
    assert plan.wind.turn_radius_m >= rule and limits.storable_radius(commanded)
    assert commanded == 320.0  # the next storable radius above 317.4 / 1.0097
    circles = [s.radius_m for s in plan.segments if s.type == "arc"] + [plan.exit.loiter.radius_m]
    assert min(circles) == pytest.approx(plan.wind.turn_radius_m, rel=1e-6)
    mission = build_mission(plan, "loiter")
    # (an arc shorter than 1/256 turn still flies as waypoints: that is its sweep, not its radius)
    bad = [line for line in mission.report if "encoded as waypoints" in line and "radius" in line]
    assert not bad and any("commanded as 320 m" in line for line in mission.report), mission.report
    # without limits the rule's own radius, as before; in still air R_min whatever the limits
    bare = plan_scenario(scn, time_budget_s=30.0)
    assert bare.wind.turn_radius_m == pytest.approx(rule, rel=1e-12)
    calm = {k: v for k, v in scn.items() if k != "wind"}
    calm_plan = plan_scenario(calm, limits=limits, time_budget_s=30.0)
    starts = [s.radius_m for s in calm_plan.segments if s.role == "start-turn"]
    assert starts and all(r == pytest.approx(150.0, rel=1e-6) for r in starts)


def test_a_long_geographic_case_is_timed_with_the_wind_on_the_ground():
    """300 km across (Bangladesh): the wind keeps its compass direction while the plane's grid
    turns with meridian convergence; the correction loop times the ground track against it."""
    scn = json.loads((Path(__file__).resolve().parent.parent / "gcs" / "data" / "bangladesh.json").read_text())
    va, w = scn["pursuer"]["speed_mps"], 40.0
    plan = plan_scenario({**scn, "wind": {"speed_mps": w, "from_deg": 0}})
    assert plan.verification.ok and plan.verification.geodesic.ok
    track = next(f for f in plan.geojson["features"] if f["properties"]["role"] == "pursuer")["geometry"]["coordinates"]
    lon, lat = np.array(track).T
    az, _, dist = GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    rel = np.radians(az - 180.0)
    vg = w * np.cos(rel) + np.sqrt(va**2 - (w * np.sin(rel)) ** 2)
    assert np.sum(dist / vg) == pytest.approx(plan.intercept.time_s, rel=2e-5)  # 3e-4 with one plane direction


def test_a_delay_flown_as_loops_on_a_straight_is_timed_through_the_wind():
    from test_delay_elsewhere import LOOPED
    w, from_theta = 1.5, 0.0
    plan = plan_scenario({**LOOPED, "wind": {"speed": w, "from_theta": from_theta}})
    assert "loop(s) on a straight" in plan.delay.absorbed_by and plan.verification.ok
    va = LOOPED["pursuer"]["speed"]
    loop = next(s for s in plan.segments if s.role == "hold")
    assert loop.radius >= LOOPED["pursuer"]["min_turn_radius"] * ((va + w) / va) ** 2
    turns = loop.length / (2 * math.pi * loop.radius)
    assert turns == pytest.approx(round(turns), abs=1e-9)
    # whole loops take the full-circle time through the wind, and that is the delay
    circle_s = 4 * loop.radius * va * ellipe((w / va) ** 2) / (va**2 - w**2)
    assert loop.t_end - loop.t_start == pytest.approx(round(turns) * circle_s, rel=1e-12)
    assert loop.t_end - loop.t_start == pytest.approx(plan.delay.delay_s, rel=1e-9)
    assert "flight time in the wind" in plan.solver.nlp.note


@pytest.mark.parametrize("from_theta", [3.1, 4.7])
def test_whole_turns_around_an_airspace_take_a_delay_timed_through_the_wind(monkeypatch, from_theta):
    from gcs.planning import delay
    from test_delay_elsewhere import BOXED_IN
    monkeypatch.setattr(delay, "_loops", lambda *args: None)  # as where no straight has room for a loop
    w = 0.4
    plan = plan_scenario({**BOXED_IN, "wind": {"speed": w, "from_theta": from_theta}})
    assert plan.delay.absorbed_by == "start-turn extension and 1 whole turn(s) around airspace airspace-1"
    assert plan.verification.ok and plan.solver.nlp.max_relative_difference < 1e-6
    assert plan.intercept.time_s == pytest.approx(3 / 0.7, rel=1e-12)
    va = BOXED_IN["pursuer"]["speed"]
    around = next(s for s in plan.segments if s.role == "hold" and s.airspace)
    circle_s = 4 * around.radius * va * ellipe((w / va) ** 2) / (va**2 - w**2)
    assert around.t_end - around.t_start == pytest.approx(circle_s, rel=1e-12)
