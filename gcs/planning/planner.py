"""Scenario -> verified plan document: the pipeline every interface calls.

scenario -> frame (projection) -> search (global structure and intercept time) ->
nlp (cross-check of the structure with IPOPT) -> verify (independent checker) ->
document (segments, lat/lon, GeoJSON).

For wgs84 scenarios one planar solve is not enough: the projection's scale factor
makes planar lengths differ from ground lengths (1.4e-4 at 150 km from the centre,
tens of metres over a long intercept) and the target's geodesic is not a straight
line in the plane. The planner therefore iterates on the ellipsoid: after each
planar solve it (1) replaces the target's planar line by the secant through the
projected geodesic position at the intercept time, and (2) sets the pursuer's
planar speed to V_P times the path's mean scale factor (planar length over geodesic
length of the same densified track). At the fixed point the planar intercept is the
true geodesic target position and the planar timing is the ground timing; the
residuals are reported. Airspaces are planned as a circle that encloses the
projected geodesic circle, so planar clearance implies geodesic clearance.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import shapely

from gcs import densify
from gcs.planning import document, nlp
from gcs.errors import InfeasibleError, PlanningTimeout, ScenarioError, SolverError, VerificationError
from gcs.frame import GEOD, Frame, target_position, wrap_lon
from gcs.planning.geometry import Arc, Line
from gcs.plan import GeodesicCheck, NlpCheck, Plan, Verification
from gcs.scenario import GeoScenario, LocalScenario, parse_scenario
from gcs.vehicle import VehicleLimits
from gcs.planning.graph import Graph, Obstacle, Problem
from gcs.planning.polygon import PolygonZone
from gcs.planning.turns import STEPS, corner_circles, more_circles, passing_circles
from gcs.planning.search import Solution, at_time, default_horizon, earliest_intercept, time_step
from gcs.planning.delay import absorb
from gcs.planning.exit_leg import ExitLeg, plan_exit
from gcs.planning.verify import verify, verify_geodesic
from gcs.planning.wind import Wind, path_cost, piece_cost, wind_of

MAX_GEO_ITERATIONS = 8
NLP_AGREEMENT = 1e-6
# Started from the exact geometric solution IPOPT sometimes stops with "search direction
# too small" or even "infeasible" at tolerances near machine precision while standing on
# the solution. What decides is the returned point: it must satisfy the model's
# constraints and agree with the geometric solution. The status is reported as is.
NLP_MAX_VIOLATION = 1e-6  # in turn radii, like the 1e-6 agreement
CIRCLE_SAMPLES = 2048  # azimuths per projected airspace circle (_circumscribed)
# Polygon zones keep at least this clearance (of the problem's scale) even with a zero
# margin, so that every clearance test on them is a distance test (polygon.py).
MIN_POLYGON_CLEARANCE = 1e-6
PRUNE_START, PRUNE_GROWTH, PRUNE_SAMPLES, PRUNE_SLACK = 1.1, 1.25, 256, 0.02  # zones a path can come near (_solve_near)
PRUNE_ABOVE = 16  # zones: up to this many, every zone is kept (the graph is small anyway)
TURN_GAIN = 1e-5  # a round of tangent circles that gains less (of T) is the last one
TURN_ROUNDS = 1  # tangent-circle rounds per step (_solve_turns)
EDGE_TOLERANCE_M = 1e-3  # geodesic polygon edges: largest chord sagitta left (_projected_polygon)
BISECT_HOLD = 6  # the later intercept to 1/64 of the grid spacing


@dataclass(frozen=True)
class Planned:
    """A solution in its frame, before the exit leg and the cross-check."""

    scenario: GeoScenario | LocalScenario
    mode: str
    frame: Frame
    prob: Problem
    graph: Graph
    sol: Solution
    names: list[str]
    timings: dict
    exit: ExitLeg | None = None  # the clear continuation after the intercept
    geo: dict | None = None  # the ellipsoid correction's residuals (wgs84 scenarios)
    zones: tuple = ()  # the scenario's airspaces planned around, in the order of `names`
    ignored: tuple = ()  # (name, reason) of the airspaces left out (Scenario.applicable)


class _Clock:
    def __init__(self, budget: float):
        self.t0 = time.perf_counter()
        self.budget = budget

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def check(self, stage: str):
        if self.elapsed() > self.budget:
            raise PlanningTimeout(f"planning exceeded its {self.budget:g} s budget during {stage}")


def plan_scenario(scenario, *, mode: str | None = None, time_budget_s: float | None = None,
                  limits: VehicleLimits | None = None) -> Plan:
    """Plan a scenario (a validated model or a dict). Raises GcsError subclasses.

    `limits` (from a vehicle profile, `Profile.limits`) are the aircraft's: a pursuer
    speed it would not hold as its airspeed is refused before planning, and the arcs
    around airspaces are planned on radii it flies as stored loiters (`_hug`).
    """
    scn = scenario if isinstance(scenario, (GeoScenario, LocalScenario)) else parse_scenario(scenario)
    mode = mode or scn.mode
    if mode not in ("avoid", "tour"):
        raise ScenarioError([("mode", f"must be 'avoid' or 'tour', not {mode!r}")])
    if limits is not None:
        _check_limits(scn, limits)
    clock = _Clock(time_budget_s or scn.time_budget_s)
    if isinstance(scn, LocalScenario):
        planned = _plan_local(scn, mode, clock, limits)
    else:
        planned = _plan_geo(scn, mode, clock, limits)
    clock.check("search")
    exit_leg = planned.exit
    nlp_check = _cross_check(planned)
    solved = document.Solved(scn, mode, planned.frame, planned.prob, planned.sol, planned.names, exit_leg,
                             nlp_check, {**planned.timings, "total_s": clock.elapsed()}, limits,
                             planned.zones, planned.ignored)
    parts = document.parts(solved)
    verification = _verify(parts, planned.geo)
    return document.build(solved, parts, verification)


def _verify(parts: document.Parts, geo: dict | None) -> Verification:
    """Run the independent checks on the document's parts; raise unless they all pass."""
    rep = verify(parts.segments, parts.pursuer, parts.target, parts.airspaces, parts.intercept.time_s,
                 loiter=parts.exit.loiter, unit="units" if geo is None else "m", wind=parts.wind)
    geodesic = None if geo is None else GeodesicCheck(**{**geo, **verify_geodesic(parts)})
    if not rep.ok:
        raise VerificationError("computed path failed verification: " + "; ".join(rep.failures))
    if geodesic is not None and not geodesic.ok:
        raise VerificationError("path is not consistent on the ellipsoid: " + "; ".join(geodesic.failures))
    return rep.model_copy(update={"geodesic": geodesic})


def _check_limits(scn: GeoScenario | LocalScenario, limits: VehicleLimits) -> None:
    if isinstance(scn, LocalScenario):
        field, speed_mps = "pursuer.speed", scn.pursuer.speed * scn.unit_m
    else:
        field, speed_mps = "pursuer.speed_mps", scn.pursuer.speed_mps
    # In still air the planned ground speed is the commanded airspeed (DO_CHANGE_SPEED type 0).
    issue = limits.airspeed_issue(speed_mps)
    if issue:
        raise ScenarioError([(field, f"{issue} ({limits.profile})")])


def _exit(prob: Problem, sol: Solution, distance: float) -> ExitLeg | None:
    """The exit leg after the solution's intercept; `distance` in plane units."""
    heading = prob.theta0
    for piece in sol.pieces:
        heading = piece.end_heading if isinstance(piece, Arc) else (
            piece.heading if piece.length > 1e-9 * prob.scale else heading)
    end = sol.pieces[-1].end if sol.pieces else (prob.x0, prob.y0)
    return plan_exit(prob, end, heading, distance)


# --- local scenarios --------------------------------------------------------------

def _hug(radius: float, metres_per_unit: float, limits: VehicleLimits | None) -> float:
    """The radius (plane units) of the arcs around an airspace whose clearance circle, or the
    turn radius if larger, is `radius`: with vehicle limits the next radius at or above it
    that the vehicle flies as a stored loiter (its radius scaling included); else itself."""
    if limits is None:
        return radius
    flown = limits.planned_radius(radius * metres_per_unit)
    return radius if flown is None else max(radius, flown / metres_per_unit)


def _zones(scn: GeoScenario | LocalScenario, mode: str | None = None) -> tuple[list, list, tuple]:
    """The circle and polygon airspaces planned around, and the ignored ones (name, reason)."""
    kept, ignored = scn.applicable()
    zones = [scn.airspaces[i] for i in kept]
    circles = [z for z in zones if not z.is_polygon]
    polygons = [z for z in zones if z.is_polygon]
    if polygons and (scn.mode if mode is None else mode) == "tour":
        raise ScenarioError([("mode", "tour mode wraps circle airspaces in order; polygon airspaces are planned "
                              "in avoid mode only")])
    return circles, polygons, tuple(ignored)


def _add_polygons(prob: Problem, polygons: list[tuple[str, np.ndarray]], margin: float, rho) -> None:
    """Polygon zones (name, planar vertices) with clearance `margin` into the problem, with
    the circles about their convex corners (radius rho(max(margin, R_min)))."""
    if not polygons:
        return
    m = max(margin, MIN_POLYGON_CLEARANCE * prob.scale)
    n = len(prob.obstacles)
    prob.polygons = [PolygonZone(name, xy, m, n + j) for j, (name, xy) in enumerate(polygons)]
    r = rho(max(m, prob.rmin))
    prob.turns = [c for j, z in enumerate(prob.polygons) for c in corner_circles(z, n + j, r)]


def _turn_radius(r_min: float, wind: Wind | None, metres_per_unit: float, limits: VehicleLimits | None) -> float:
    """The smallest ground circle planned: R_min in still air, R_min ((Va + W) / Va)^2 in wind
    (start circles, airspace arcs, holds, C C endings and exit turns all use it).

    In wind, with vehicle limits, the next radius the vehicle flies as a stored loiter: the
    enlarged radius (317.4 m for 150 m at 10 m/s) is rarely one, and circles flown as
    waypoints in wind arrive late (1.2-3.5 s downwind on ArduPlane SITL and on the mock).
    Still-air R_min stays as given (plans without wind are unchanged)."""
    return r_min if wind is None else _hug(r_min * wind.radius_factor(), metres_per_unit, limits)


def _plan_local(scn: LocalScenario, mode: str, clock: _Clock, limits: VehicleLimits | None = None) -> Planned:
    p, t = scn.pursuer, scn.target
    margin = scn.margin()
    circles, polygons, ignored = _zones(scn, mode)
    wind = scn.wind and wind_of(scn.wind.speed, scn.wind.from_theta + math.pi, p.speed)
    rmin = _turn_radius(p.min_turn_radius, wind, scn.unit_m, limits)
    obstacles = [Obstacle(a.x, a.y, _hug(max(a.radius + margin, rmin), scn.unit_m, limits),
                          a.radius + margin, a.name, a.radius) for a in circles]
    prob = Problem(p.x, p.y, p.theta, p.speed, rmin, t.x, t.y,
                   t.speed * math.cos(t.theta), t.speed * math.sin(t.theta), obstacles, mode, scn.horizon_s,
                   given_speeds=(p.speed, t.speed), speed_unit="units/s", wind=wind)
    _add_polygons(prob, [(a.name, np.array([(v.x, v.y) for v in a.polygon])) for a in polygons], margin,
                  lambda r: _hug(r, scn.unit_m, limits))
    _check_start(prob, [a.radius for a in circles])
    t0 = time.perf_counter()
    solved, graph, sol, exit_leg = _solve_near(prob, clock, scn.exit_distance(), bool(scn.allow_no_exit))
    prob = _carry(prob, solved)
    frame = Frame.local(scn.origin.lat, scn.origin.lon, scn.origin.alt_m, scn.unit_m)
    zones = circles + polygons
    return Planned(scn, mode, frame, prob, graph, sol, [a.name for a in zones],
                   {"search_s": time.perf_counter() - t0}, exit_leg, zones=tuple(zones), ignored=ignored)


def _solve(prob: Problem, graph: Graph, clock: "_Clock", exit_distance: float,
           allow_no_exit: bool) -> tuple[Graph, Solution, ExitLeg | None]:
    """The earliest intercept, delayed if need be, and the clear continuation after it.

    When nothing after the intercept is clear (the pursuer meets the target heading into
    an airspace the target has just left), the search runs again admitting only meeting
    points with a clear turn at R_min after them (Problem.exit_turn). If there is none,
    the plan is refused unless the scenario allows a plan without an exit.
    """
    sol = _earliest(prob, graph, clock)
    exit_leg = _exit(prob, sol, exit_distance)
    if exit_leg is None and not prob.exit_turn:
        first = sol
        prob.exit_turn = True  # kept for the ellipsoid iterations that follow
        try:  # the graph reads exit_turn from prob when it measures lengths: it is not rebuilt
            graph = graph if graph.prob is prob else Graph(prob)
            sol = _earliest(prob, graph, clock)
            exit_leg = _exit(prob, sol, exit_distance)
            shown = _apart(sol.time, first.time)
            if shown is None:  # the same time (a delay absorbed elsewhere), another path
                sol.notes.append(f"met at t = {sol.time:.6g} s, the earliest, on a second path: the first one "
                                 "found arrived with nothing clear of the airspaces after it")
            else:
                sol.notes.append(f"met at t = {shown[0]} s, not {shown[1]} s: nothing after the earlier "
                                 "meeting point is clear of the airspaces")
        except InfeasibleError as err:
            if not allow_no_exit:
                raise InfeasibleError(f"no continuation after the intercept is clear of the airspaces, and "
                                      f"no intercept with one was found ({err.reason})") from None
            prob.exit_turn = False
            sol = first
    if exit_leg is None and not allow_no_exit:
        raise InfeasibleError(f"no continuation after the intercept (t = {sol.time:.6g} s) is clear of the "
                              "airspaces; set allow_no_exit to plan without one")
    return graph, sol, exit_leg


def _apart(a: float, b: float) -> tuple[str, str] | None:
    """a and b with the fewest significant digits, 6 at least, that tell them apart; None if 12 do not."""
    for digits in range(6, 13):
        x, y = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if x != y:
            return x, y
    return None


def _solve_near(prob: Problem, clock: "_Clock", exit_distance: float,
                allow_no_exit: bool) -> tuple[Problem, Graph, Solution, ExitLeg | None]:
    """`_solve_turns` on the zones a path of at most T_g can come near, for growing T_g.

    A path flown in time T <= T_g to the target's position G(T), and its exit leg (length
    at most E), stay where |p - P0| + |p - G(T)| <= V T + 2E (V the fastest ground speed,
    V_P in still air), so a zone whose enclosing
    disc (centre c, radius rho) has |c - P0| + |c - G(T)| - 2 rho - 2E > V T for every
    T <= T_g cannot touch any of them: with the horizon cut to T_g, the problem without
    such zones has exactly the same admissible paths, and the same earliest intercept.
    T_g starts at 1.1 times the intercept time without zones and grows by a quarter until an
    intercept is found (or the whole horizon is searched with every zone).
    Returns the problem solved (with `zone` indices into the full problem's names).
    """
    horizon = prob.horizon or default_horizon(prob)
    if len(prob.obstacles) + len(prob.polygons) <= PRUNE_ABOVE:
        return _solve_turns(prob, clock, exit_distance, allow_no_exit)
    free = _free_time(prob)
    t_g = PRUNE_START * free if free is not None else horizon
    graph = None  # the last window's: a larger one keeps what it found blocked (Graph `grown`)
    while True:
        near = prob if t_g >= horizon else _near(prob, t_g, exit_distance)
        graph = Graph(near, grown=graph)
        try:
            found = _solve_turns(near, clock, exit_distance, allow_no_exit, graph)
        except InfeasibleError:
            if near is prob:
                raise
            t_g *= PRUNE_GROWTH
            continue
        if near is prob:
            return found
        kept, total = len(near.obstacles) + len(near.polygons), len(prob.obstacles) + len(prob.polygons)
        found[2].notes.append(f"planned around the {kept} of {total} airspaces a path of at most {t_g:.6g} s can "
                              "come near")
        return found


def _free_time(prob: Problem) -> float | None:
    """The earliest intercept without any zone (a lower bound on the real one)."""
    try:
        return earliest_intercept(replace(prob, obstacles=[], polygons=[], turns=[])).time
    except InfeasibleError:
        return None


def _near(prob: Problem, t_g: float, exit_distance: float) -> Problem:
    """The problem with only the zones a path of time <= t_g can come near (_solve_near)."""
    ts = np.linspace(0.0, t_g, PRUNE_SAMPLES + 1)
    gx, gy = prob.target_at(ts)
    discs = [(o.cx, o.cy, o.rc) for o in prob.obstacles] + \
        [(cx, cy, r + z.margin) for z in prob.polygons for cx, cy, r in [z.centre_radius()]]
    if not discs:
        return replace(prob, horizon=t_g)
    c = np.array(discs)
    e = exit_distance + (math.pi + 3) * prob.rmin
    vg = prob.vp * (1.0 + (prob.wind.ratio if prob.wind else 0.0))  # the fastest ground speed (V_P in still air)
    f = np.hypot(c[:, :1] - prob.x0, c[:, 1:2] - prob.y0) + np.hypot(c[:, :1] - gx, c[:, 1:2] - gy) - \
        2 * c[:, 2:] - 2 * e - vg * ts
    # between samples f falls at most (V + V_T) h / 2 below them; and a few per cent for the
    # ellipsoid correction's later changes of the speeds
    slack = (vg + prob.vt) * (t_g / PRUNE_SAMPLES) / 2 + PRUNE_SLACK * vg * t_g
    keep = f.min(axis=1) <= slack
    n = len(prob.obstacles)
    obstacles = [replace(o, zone=o.zone if o.zone >= 0 else i) for i, o in enumerate(prob.obstacles) if keep[i]]
    polygons = [z for j, z in enumerate(prob.polygons) if keep[n + j]]
    zones = {o.zone for o in obstacles} | {z.zone for z in polygons}
    return replace(prob, obstacles=obstacles, polygons=polygons, turns=[t for t in prob.turns if t.zone in zones],
                   horizon=t_g)


def _solve_turns(prob: Problem, clock: "_Clock", exit_distance: float, allow_no_exit: bool,
                 graph: Graph | None = None) -> tuple[Problem, Graph, Solution, ExitLeg | None]:
    """`_solve`, then again with minimum-radius circles tangent to the small clearance
    circles the path turns around (turns.py), kept while they make the intercept earlier.
    Returns the problem with the circles that were kept."""
    graph, sol, exit_leg = _solve(prob, graph or Graph(prob), clock, exit_distance, allow_no_exit)
    if prob.mode == "tour":
        return prob, graph, sol, exit_leg
    base, used = prob.turns, []  # the circles before, and the tangent circles the best path flies on
    for step in STEPS:
        improved = False
        for _ in range(TURN_ROUNDS):  # again while it helps: the new path may turn about other small circles
            extra = more_circles(prob, graph, sol.pieces, step)
            if step == STEPS[0]:  # and a first look at the small zones the path passes by
                extra += passing_circles(prob, graph, sol.pieces)
            if not extra:
                break
            clock.check("the tangent circles")
            present = {o.zone if o.zone >= 0 else i for i, o in enumerate(prob.obstacles)} | \
                {z.zone for z in prob.polygons}
            trial = replace(prob, turns=[t for t in base if t.zone in present] + used + extra)
            if len(trial.obstacles) + len(trial.polygons) > PRUNE_ABOVE:
                # only an earlier intercept is kept: the zones a path of at most T can come near
                # (with the slack the ellipsoid correction may need)
                trial = _near(trial, sol.time * (1 + PRUNE_SLACK), exit_distance)
            else:  # only an earlier intercept is kept: the search need not look past T
                trial = replace(trial, horizon=sol.time * (1 + PRUNE_SLACK))
            try:
                # trial's zones are prob's or fewer (those out of reach of any earlier intercept)
                found = _solve(trial, Graph(trial, reuse=graph), clock, exit_distance, allow_no_exit)
            except InfeasibleError:
                break
            if not (found[1].time < sol.time * (1 - 1e-12) and (found[2] is not None or exit_leg is None)):
                break
            gain = (sol.time - found[1].time) / sol.time
            prob, (graph, sol, exit_leg), improved = trial, found, True
            if gain < TURN_GAIN:
                break
            flown = {(p.circle.cx, p.circle.cy, p.circle.r) for p in sol.pieces if isinstance(p, Arc)}
            used = [t for t in used + extra if (t.cx, t.cy, t.rho) in flown]
        if not improved:
            break  # the finer step refines only where the coarser one helped
    return prob, graph, sol, exit_leg


def _carry(full: Problem, solved: Problem) -> Problem:
    """The full problem (every zone, for the document and the verifier) in the state the
    solved one ended in (speeds, target line, exit rule)."""
    return replace(full, vp=solved.vp, tvx=solved.tvx, tvy=solved.tvy, exit_turn=solved.exit_turn)


def _earliest(prob: Problem, graph: Graph, clock: "_Clock") -> Solution:
    sol = earliest_intercept(prob, graph, clock.check)
    if sol.slack > 1e-10 * max(prob.scale, prob.vp * sol.time):
        try:
            sol = absorb(prob, graph, sol, clock.check)
        except InfeasibleError:
            sol = _later_delay(prob, graph, sol, clock)
    return sol


def _later_delay(prob: Problem, graph: Graph, sol: Solution, clock: "_Clock") -> Solution:
    """The shortest path is early at its earliest time but no hold flies exactly V_P T
    (L jumps at a start circle, so the hold's total length skips V_P T): the intercept
    is the first later time a hold can be flown, stepped on the search grid
    and bisected on whether the hold exists."""
    step, horizon = time_step(prob), prob.horizon or default_horizon(prob)
    graphs = {}  # the graphs from poses on the start turn serve every trial time

    def held(t):
        at = at_time(prob, graph, t)
        if at is None or at.slack < 0:
            return None
        try:
            return absorb(prob, graph, at, clock.check, graphs)
        except InfeasibleError:
            return None

    lo, t = sol.time, sol.time + step
    while t <= horizon:
        found = held(t)
        if found is not None:
            for _ in range(BISECT_HOLD):
                mid = 0.5 * (lo + t)
                alt = held(mid)
                lo, t, found = (lo, mid, alt) if alt is not None else (mid, t, found)
            return replace(found, notes=found.notes + ["no hold fits at the first admissible time; met later"])
        lo, t = t, t + step
    raise InfeasibleError(f"the earliest intercept (t = {sol.time:.6g} s) needs a delay that cannot be flown "
                          "clear of the airspaces at any later time either")


def _check_start(prob: Problem, radii: list[float]):
    for o, r in zip(prob.obstacles, radii):
        d = math.hypot(prob.x0 - o.cx, prob.y0 - o.cy)
        if d < r:
            raise InfeasibleError(f"the pursuer starts inside airspace {o.name}")
        if d < o.rc:
            raise InfeasibleError(f"the pursuer starts within the safety margin of airspace {o.name}")
    for z in prob.polygons:
        start = shapely.Point(prob.x0, prob.y0)
        if z.shape.covers(start):
            raise InfeasibleError(f"the pursuer starts inside airspace {z.name}")
        if z.shape.distance(start) < z.margin:
            raise InfeasibleError(f"the pursuer starts within the safety margin of airspace {z.name}")


# --- geographic scenarios ---------------------------------------------------------

def _centre(scn: GeoScenario) -> tuple[float, float]:
    lon_ref = scn.pursuer.lon
    pts = [(a.lat, a.lon) for a in scn.airspaces if not a.is_polygon] + \
        [(v.lat, v.lon) for a in scn.airspaces if a.is_polygon for v in a.polygon]
    lats = [scn.pursuer.lat, scn.target.lat] + [la for la, _ in pts]
    lons = [lon_ref, wrap_lon(scn.target.lon, lon_ref)] + [wrap_lon(lo, lon_ref) for _, lo in pts]
    return 0.5 * (min(lats) + max(lats)), wrap_lon(0.5 * (min(lons) + max(lons)))


def _circumscribed(frame: Frame, lat, lon, radius_m) -> tuple[float, float, float]:
    """Projected centre and a planar radius enclosing the projected geodesic circle.

    The projected circle is sampled at CIRCLE_SAMPLES azimuths; between two samples the
    curve leaves its chord by at most the sagitta c^2 kappa / 8 of a chord c at curvature
    kappa (exact for a circle to first order, c kappa << 1). kappa is bounded by twice the
    largest curvature of the circles through three consecutive samples (the projected
    circle is round to r/R: a conformal map keeps its curvature within 1e-3 of 1/r), so
    the radius is the largest sampled distance plus that bound: 1.2e-6 r at 2,048
    samples, where the polygon's cos(pi/72) enlarged every circle by 9.5e-4.
    """
    cx, cy = frame.forward(lat, lon)
    az = np.linspace(0.0, 360.0, CIRCLE_SAMPLES, endpoint=False)
    lons, lats, _ = GEOD.fwd(np.full(az.size, lon), np.full(az.size, lat), az, np.full(az.size, radius_m))
    x, y = frame.forward(lats, lons)
    px, py = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ax, ay, bx, by = np.roll(px, 1), np.roll(py, 1), np.roll(px, -1), np.roll(py, -1)
    chord = np.hypot(bx - px, by - py)
    # curvature of the circle through (a, p, b): 2 |cross| / (|pa| |pb| |ab|)
    cross = (px - ax) * (by - ay) - (py - ay) * (bx - ax)
    kappa = 2 * np.abs(cross) / (np.hypot(px - ax, py - ay) * chord * np.hypot(bx - ax, by - ay))
    bulge = float(np.max(chord) ** 2 * 2 * np.max(kappa) / 8)
    r = float(np.max(np.hypot(px - cx, py - cy))) + bulge
    return float(cx), float(cy), r


def _projected_polygon(frame: Frame, vertices) -> tuple[np.ndarray, float]:
    """A polygon zone's geodesic edges in the plane, as chords, and a bound on how far the
    projected edges leave their chords.

    Each edge is sampled at 2^j + 1 points along its geodesic (j from 0 up) until the
    projected geodesic's points halfway between samples are within EDGE_TOLERANCE_M of the
    chords; the bound is twice the largest such distance (the projected geodesic is
    nearly a circular arc between samples, whose sagitta the midpoint measures)."""
    out, bound = [], 0.0
    n = len(vertices)
    for i in range(n):
        a, b = vertices[i], vertices[(i + 1) % n]
        for j in range(13):
            fine = 2 ** (j + 1)
            pts = GEOD.npts(a.lon, a.lat, b.lon, b.lat, fine - 1) if fine > 1 else []
            lon = np.array([a.lon] + [q[0] for q in pts] + [b.lon])
            lat = np.array([a.lat] + [q[1] for q in pts] + [b.lat])
            x, y = (np.asarray(v, dtype=float) for v in frame.forward(lat, lon))
            ex, ey, mx, my = x[0::2], y[0::2], x[1::2], y[1::2]
            vx, vy = ex[1:] - ex[:-1], ey[1:] - ey[:-1]
            dev = np.abs((mx - ex[:-1]) * vy - (my - ey[:-1]) * vx) / np.maximum(np.hypot(vx, vy), 1e-300)
            if float(dev.max()) <= EDGE_TOLERANCE_M or j == 12:
                break
        bound = max(bound, 2 * float(dev.max()))
        out += list(zip(ex[:-1], ey[:-1]))
    return np.array(out), bound


def _plan_geo(scn: GeoScenario, mode: str, clock: _Clock, limits: VehicleLimits | None = None) -> Planned:
    lat0, lon0 = _centre(scn)
    frame = Frame.stereographic(lat0, lon0, scn.pursuer.alt_m)
    p, t = scn.pursuer, scn.target
    margin = scn.margin()
    circles, polygons, ignored = _zones(scn, mode)
    x0, y0 = (float(v) for v in frame.forward(p.lat, p.lon))
    th0 = frame.plane_angle(p.lat, p.lon, p.heading_deg)
    tx, ty = (float(v) for v in frame.forward(t.lat, t.lon))
    k_t = frame.scale(t.lat, t.lon)
    tth = frame.plane_angle(t.lat, t.lon, t.heading_deg)
    obstacles, radii = [], []
    ks = [frame.scale(p.lat, p.lon), k_t]
    for a in circles:
        cx, cy, rc = _circumscribed(frame, a.lat, a.lon, a.radius_m + margin)
        _, _, r_true = _circumscribed(frame, a.lat, a.lon, a.radius_m)
        ks.append(frame.scale(a.lat, a.lon))
        obstacles.append([cx, cy, rc, a.name, r_true, ks[-1]])
        radii.append(r_true)
    rings = [_projected_polygon(frame, a.polygon) for a in polygons]
    if rings:  # the scale factor grows away from the projection's centre: its largest is at the farthest vertex
        far = max((xy for xy, _ in rings), key=lambda xy: float(np.max(np.hypot(xy[:, 0], xy[:, 1]))))
        i = int(np.argmax(np.hypot(far[:, 0], far[:, 1])))
        ks.append(frame.scale(*frame.latlon(far[i])))
    # the wind's direction where plane and ground agree (the centre); its speed scales with the
    # pursuer's, as a fraction of the airspeed
    wind = scn.wind and wind_of(scn.wind.speed_mps, frame.plane_angle(lat0, lon0, (scn.wind.from_deg + 180.0) % 360.0),
                                p.speed_mps)
    # planar radius never below R_min (enlarged for the wind) on the ground
    rmin = _turn_radius(p.min_turn_radius_m * max(ks), wind, 1.0 / max(ks), limits)
    # a planar length is k times the ground length at the airspace (k: its scale factor)
    obs = [Obstacle(cx, cy, _hug(max(rc, rmin), 1.0 / k, limits), rc, name, r)
           for cx, cy, rc, name, r, k in obstacles]
    vt_plane = t.speed_mps * k_t
    prob = Problem(x0, y0, th0, p.speed_mps * ks[0], rmin, tx, ty, vt_plane * math.cos(tth),
                   vt_plane * math.sin(tth), obs, mode, scn.horizon_s,
                   given_speeds=(p.speed_mps, t.speed_mps), speed_unit="m/s", wind=wind)
    # planar distance >= k_max times the ground distance's bound, plus what the chords leave of the edges
    poly_margin = margin * max(ks) + max([bound for _, bound in rings], default=0.0)
    _add_polygons(prob, [(a.name, xy) for a, (xy, _) in zip(polygons, rings)], poly_margin,
                  lambda r: _hug(r, 1.0 / max(ks), limits))
    _check_start(prob, radii)
    t_search = time.perf_counter()
    distance, allow = scn.exit_distance(), bool(scn.allow_no_exit)
    full = prob
    prob, graph, sol, exit_leg = _solve_near(prob, clock, distance, allow)
    history = []
    for it in range(MAX_GEO_ITERATIONS):
        clock.check("the ellipsoid correction")
        T = sol.time
        # (1) the target's true position at T, and the secant line through it
        glat, glon = (float(v) for v in target_position(t.lat, t.lon, t.heading_deg, t.speed_mps, T))
        gx, gy = (float(v) for v in frame.forward(glat, glon))
        # (2) the pursuer's planar speed from the path's mean scale factor
        kbar, true_len = _mean_scale(frame, sol, wind, scn.wind and (scn.wind.from_deg + 180.0) % 360.0)
        end = sol.pieces[-1].end if sol.pieces else (x0, y0)
        miss = _ground_distance(frame, end, (glat, glon))
        timing = true_len / p.speed_mps - T
        history.append({"time_s": T, "endpoint_miss_m": miss, "timing_residual_s": timing})
        if miss < 1e-3 and abs(timing) * p.speed_mps < 1e-3:
            break
        if T > 0:
            prob.tvx, prob.tvy = (gx - tx) / T, (gy - ty) / T
        prob.vp = p.speed_mps * kbar
        graph, sol, exit_leg = _solve(prob, Graph(prob), clock, distance, allow)
    prob = _carry(full, prob)
    geo = {"iterations": len(history), "history": history,
           "endpoint_miss_m": history[-1]["endpoint_miss_m"],
           "timing_residual_s": history[-1]["timing_residual_s"],
           **_projection_accuracy(frame, sol, margin)}
    zones = circles + polygons
    return Planned(scn, mode, frame, prob, graph, sol, [a.name for a in zones],
                   {"search_s": time.perf_counter() - t_search}, exit_leg, geo, tuple(zones), ignored)


def _projection_accuracy(frame: Frame, sol: Solution, margin: float) -> dict:
    """How far the plane is from the ground along this path.

    An autopilot flies a straight leg between two waypoints along (nearly) the
    geodesic, while the plan's leg is straight in the projection; the sagitta between
    the two grows with the leg's length and its distance from the projection centre.
    The safety margin has to cover it: a scenario whose legs deviate by more than half
    the margin (or 1 m) is refused as too large for the projection.
    """
    worst, scale_err = 0.0, 0.0
    for piece in sol.pieces:
        lat, lon = frame.latlon(piece.start)
        scale_err = max(scale_err, abs(frame.scale(lat, lon) - 1.0))
        if isinstance(piece, Arc) or piece.length == 0:
            continue
        (la1, lo1), (la2, lo2) = (lat, lon), frame.latlon(piece.end)
        mid = frame.latlon(((piece.start[0] + piece.end[0]) / 2, (piece.start[1] + piece.end[1]) / 2))
        az, _, dist = GEOD.inv(lo1, la1, lo2, la2)
        glon, glat, _ = GEOD.fwd(lo1, la1, az, dist / 2)
        _, _, dev = GEOD.inv(glon, glat, mid[1], mid[0])
        worst = max(worst, float(dev))
    limit = max(1.0, margin / 2)
    if worst > limit:
        raise InfeasibleError(
            f"the scenario spans too large an area for the local projection: straight legs deviate up to "
            f"{worst:.3g} m from the geodesic an autopilot flies (limit {limit:.3g} m, half the safety margin); "
            "split the mission or raise safety_margin_m")
    return {"max_line_deviation_m": worst, "max_scale_error": scale_err, "line_deviation_limit_m": limit}


def _mean_scale(frame: Frame, sol: Solution, wind: Wind | None = None,
                wind_to_deg: float | None = None) -> tuple[float, float]:
    """(planar / ground length ratio of the path, ground length of the path).

    In wind both are timed: (planar time / ground time at the same airspeed, V_P x the ground
    time). A planar chord is timed as the planner times it (its plane heading against the wind's
    plane direction), a geodesic chord at the ground speed on its azimuth against the wind's
    compass direction `wind_to_deg` (which turns against the plane's grid with meridian
    convergence), so scaling the planar speeds by the ratio makes the planar timing the ground
    timing."""
    plane_len = sum(p.length for p in sol.pieces)
    if plane_len == 0:
        return 1.0, 0.0
    step = max(plane_len / 2000, 1.0)
    pts = densify.join(densify.along(p.points, p.length, densify.count(p.length, step), p.end) for p in sol.pieces)
    lat, lon = frame.inverse(pts[:, 0], pts[:, 1])
    az, _, d = GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    chords = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    if wind is not None:
        g = wind.ground_factor(np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0])))
        # the same wind triangle on the ground: the compass angle between course and wind
        on_ground = Wind(wind.ratio, 0.0).ground_factor(np.radians(az - wind_to_deg))
        kbar = float(np.sum(chords / g) / np.sum(d / on_ground))
        return kbar, path_cost(wind, sol.pieces) / kbar
    kbar = float(chords.sum() / np.sum(d))
    return kbar, float(plane_len / kbar)


def _ground_distance(frame: Frame, p, latlon) -> float:
    lat, lon = frame.inverse(p[0], p[1])
    _, _, d = GEOD.inv(float(lon), float(lat), latlon[1], latlon[0])
    return float(d)


# --- NLP cross-check --------------------------------------------------------------

def _cross_check(pl: Planned) -> NlpCheck:
    sol, prob, graph = pl.sol, pl.prob, pl.graph
    if not sol.pieces:
        return NlpCheck(status="skipped", reason="zero-length path")
    circles = [graph.circles[k] for k in sol.route.circles]
    pieces = list(sol.pieces)
    hold = None
    h = sol.hold
    if h is not None and h.on_start and not h.merged:
        hold_arc = pieces.pop(0)
        hold = (hold_arc.length, h.next_direction)
    pieces, along = _without_extras(pieces, prob.wind)
    turn = pieces.pop(-2).length if sol.route.ending else None  # the C C ending's second arc
    arcs = [p.length for p in pieces[0::2]]
    lines = [p.length for p in pieces[1::2]]
    lt = prob.vt * sol.time
    res = nlp.solve((prob.x0, prob.y0, prob.theta0), prob.rmin, circles[0].d,
                    [(c.cx, c.cy, c.r, c.d) for c in circles[1:]],
                    (prob.tx, prob.ty), math.atan2(prob.tvy, prob.tvx), prob.vt / prob.vp,
                    (arcs, lines, lt), hold, turn, along,
                    None if prob.wind is None else (prob.wind.ratio, prob.wind.toward, h.full_turns if h else 0))
    extra = ([hold[0]] if hold else []) + ([turn] if turn is not None else [])
    geo_x = np.array(arcs + lines + [lt] + extra)
    nlp_x = np.array(res.arcs + res.lines + [res.target_length] + ([res.hold] if hold else [])
                     + ([res.turn] if turn is not None else []))
    scale = max(1.0, float(geo_x.sum()))
    diff = float(np.max(np.abs(nlp_x - geo_x)) / scale)
    if res.constraint_violation > NLP_MAX_VIOLATION or diff > NLP_AGREEMENT:
        raise SolverError(f"IPOPT ({res.status}) disagrees with the geometric solution by {diff:.3g} relative "
                          f"(constraint violation {res.constraint_violation:.3g})")
    notes = ["delayed intercept: C C S first pair (hold, then turn) with l_T fixed at the delay time"
             if hold else "", "C C ending: the last pair's second arc, its line fixed at zero"
             if turn is not None else "", f"a length of {along:.6g} flown as loops or whole turns along the path, "
             "in the timing constraint" + (" (V_P x its flight time in the wind)" if prob.wind else "") if along else ""]
    return NlpCheck(status=res.status, success=res.success, iterations=res.iterations, solve_s=res.solve_s,
                    max_relative_difference=diff, constraint_violation=res.constraint_violation,
                    f_nlp=float(nlp_x.sum()), f_geometric=float(geo_x.sum()),
                    note="; ".join(n for n in notes if n) or None)


def _without_extras(pieces: list, wind: Wind | None = None) -> tuple[list, float]:
    """The path without the loops and whole turns a delay added along it (hold arcs after
    the first piece), the straights a loop split joined again, and their total length
    (in wind: V_P x their flight time)."""
    out, extra = [], 0.0
    for i, p in enumerate(pieces):
        if i > 0 and p.role == "hold":
            extra += piece_cost(wind, p)
        elif out and isinstance(p, Line) and isinstance(out[-1], Line):
            out[-1] = Line(out[-1].start, p.end)
        else:
            out.append(p)
    return out, extra
