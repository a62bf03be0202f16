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

from gcs import densify
from gcs.planning import document, nlp
from gcs.errors import InfeasibleError, PlanningTimeout, ScenarioError, SolverError, VerificationError
from gcs.frame import GEOD, Frame, target_position, wrap_lon
from gcs.planning.geometry import Arc
from gcs.plan import GeodesicCheck, NlpCheck, Plan, Verification
from gcs.scenario import GeoScenario, LocalScenario, parse_scenario
from gcs.vehicle import VehicleLimits
from gcs.planning.graph import Graph, Obstacle, Problem
from gcs.planning.search import Solution, at_time, default_horizon, earliest_intercept, time_step
from gcs.planning.delay import absorb
from gcs.planning.exit_leg import ExitLeg, plan_exit
from gcs.planning.verify import verify, verify_geodesic
from gcs.planning.wind import Wind, path_cost, wind_of

MAX_GEO_ITERATIONS = 8
NLP_AGREEMENT = 1e-6
# Started from the exact geometric solution IPOPT sometimes stops with "search direction
# too small" or even "infeasible" at tolerances near machine precision while standing on
# the solution. What decides is the returned point: it must satisfy the model's
# constraints and agree with the geometric solution. The status is reported as is.
NLP_MAX_VIOLATION = 1e-6  # in turn radii, like the 1e-6 agreement
CIRCLE_SAMPLES = 2048  # azimuths per projected airspace circle (_circumscribed)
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
                             nlp_check, {**planned.timings, "total_s": clock.elapsed()}, limits)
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


def _turn_radius(r_min: float, wind: Wind | None) -> float:
    """The smallest ground circle planned: R_min in still air, R_min ((Va + W) / Va)^2 in wind
    (start circles, airspace arcs, holds, C C endings and exit turns all use it)."""
    return r_min if wind is None else r_min * wind.radius_factor()


def _plan_local(scn: LocalScenario, mode: str, clock: _Clock, limits: VehicleLimits | None = None) -> Planned:
    p, t = scn.pursuer, scn.target
    margin = scn.margin()
    wind = scn.wind and wind_of(scn.wind.speed, scn.wind.from_theta + math.pi, p.speed)
    rmin = _turn_radius(p.min_turn_radius, wind)
    obstacles = [Obstacle(a.x, a.y, _hug(max(a.radius + margin, rmin), scn.unit_m, limits),
                          a.radius + margin, a.name, a.radius) for a in scn.airspaces]
    prob = Problem(p.x, p.y, p.theta, p.speed, rmin, t.x, t.y,
                   t.speed * math.cos(t.theta), t.speed * math.sin(t.theta), obstacles, mode, scn.horizon_s,
                   given_speeds=(p.speed, t.speed), speed_unit="units/s", wind=wind)
    _check_start(prob, [a.radius for a in scn.airspaces])
    t0 = time.perf_counter()
    graph, sol, exit_leg = _solve(prob, Graph(prob), clock, scn.exit_distance(), bool(scn.allow_no_exit))
    frame = Frame.local(scn.origin.lat, scn.origin.lon, scn.origin.alt_m, scn.unit_m)
    return Planned(scn, mode, frame, prob, graph, sol, [a.name for a in scn.airspaces],
                   {"search_s": time.perf_counter() - t0}, exit_leg)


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
        try:
            graph = Graph(prob)
            sol = _earliest(prob, graph, clock)
            exit_leg = _exit(prob, sol, exit_distance)
            sol.notes.append(f"met at t = {sol.time:.6g} s, not {first.time:.6g} s: nothing after the earlier "
                             "meeting point is clear of the airspaces")
        except InfeasibleError as err:
            if not allow_no_exit:
                raise InfeasibleError(f"no continuation after the intercept is clear of the airspaces, and "
                                      f"no intercept with one was found ({err.reason})") from None
            prob.exit_turn = False
            graph, sol = Graph(prob), first
    if exit_leg is None and not allow_no_exit:
        raise InfeasibleError(f"no continuation after the intercept (t = {sol.time:.6g} s) is clear of the "
                              "airspaces; set allow_no_exit to plan without one")
    return graph, sol, exit_leg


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

    def held(t):
        at = at_time(prob, graph, t)
        if at is None or at.slack < 0:
            return None
        try:
            return absorb(prob, graph, at, clock.check)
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


# --- geographic scenarios ---------------------------------------------------------

def _centre(scn: GeoScenario) -> tuple[float, float]:
    lon_ref = scn.pursuer.lon
    lats = [scn.pursuer.lat, scn.target.lat] + [a.lat for a in scn.airspaces]
    lons = [lon_ref, wrap_lon(scn.target.lon, lon_ref)] + [wrap_lon(a.lon, lon_ref) for a in scn.airspaces]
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


def _plan_geo(scn: GeoScenario, mode: str, clock: _Clock, limits: VehicleLimits | None = None) -> Planned:
    lat0, lon0 = _centre(scn)
    frame = Frame.stereographic(lat0, lon0, scn.pursuer.alt_m)
    p, t = scn.pursuer, scn.target
    margin = scn.margin()
    x0, y0 = (float(v) for v in frame.forward(p.lat, p.lon))
    th0 = frame.plane_angle(p.lat, p.lon, p.heading_deg)
    tx, ty = (float(v) for v in frame.forward(t.lat, t.lon))
    k_t = frame.scale(t.lat, t.lon)
    tth = frame.plane_angle(t.lat, t.lon, t.heading_deg)
    obstacles, radii = [], []
    ks = [frame.scale(p.lat, p.lon), k_t]
    for a in scn.airspaces:
        cx, cy, rc = _circumscribed(frame, a.lat, a.lon, a.radius_m + margin)
        _, _, r_true = _circumscribed(frame, a.lat, a.lon, a.radius_m)
        ks.append(frame.scale(a.lat, a.lon))
        obstacles.append([cx, cy, rc, a.name, r_true, ks[-1]])
        radii.append(r_true)
    # the wind's direction where plane and ground agree (the centre); its speed scales with the
    # pursuer's, as a fraction of the airspeed
    wind = scn.wind and wind_of(scn.wind.speed_mps, frame.plane_angle(lat0, lon0, (scn.wind.from_deg + 180.0) % 360.0),
                                p.speed_mps)
    # planar radius never below R_min (enlarged for the wind) on the ground
    rmin = _turn_radius(p.min_turn_radius_m * max(ks), wind)
    # a planar length is k times the ground length at the airspace (k: its scale factor)
    obs = [Obstacle(cx, cy, _hug(max(rc, rmin), 1.0 / k, limits), rc, name, r)
           for cx, cy, rc, name, r, k in obstacles]
    vt_plane = t.speed_mps * k_t
    prob = Problem(x0, y0, th0, p.speed_mps * ks[0], rmin, tx, ty, vt_plane * math.cos(tth),
                   vt_plane * math.sin(tth), obs, mode, scn.horizon_s,
                   given_speeds=(p.speed_mps, t.speed_mps), speed_unit="m/s", wind=wind)
    _check_start(prob, radii)
    t_search = time.perf_counter()
    distance, allow = scn.exit_distance(), bool(scn.allow_no_exit)
    graph, sol, exit_leg = _solve(prob, Graph(prob), clock, distance, allow)
    history = []
    for it in range(MAX_GEO_ITERATIONS):
        clock.check("the ellipsoid correction")
        T = sol.time
        # (1) the target's true position at T, and the secant line through it
        glat, glon = (float(v) for v in target_position(t.lat, t.lon, t.heading_deg, t.speed_mps, T))
        gx, gy = (float(v) for v in frame.forward(glat, glon))
        # (2) the pursuer's planar speed from the path's mean scale factor
        kbar, true_len = _mean_scale(frame, sol, wind)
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
    geo = {"iterations": len(history), "history": history,
           "endpoint_miss_m": history[-1]["endpoint_miss_m"],
           "timing_residual_s": history[-1]["timing_residual_s"],
           **_projection_accuracy(frame, sol, margin)}
    return Planned(scn, mode, frame, prob, graph, sol, [a.name for a in scn.airspaces],
                   {"search_s": time.perf_counter() - t_search}, exit_leg, geo)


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


def _mean_scale(frame: Frame, sol: Solution, wind: Wind | None = None) -> tuple[float, float]:
    """(planar / ground length ratio of the path, ground length of the path).

    In wind both are timed: (planar time / ground time at the same airspeed, V_P x the ground
    time), each chord at the ground speed on its course, so scaling the planar speeds by the
    ratio makes the planar timing the ground timing."""
    plane_len = sum(p.length for p in sol.pieces)
    if plane_len == 0:
        return 1.0, 0.0
    step = max(plane_len / 2000, 1.0)
    pts = densify.join(densify.along(p.at, p.length, densify.count(p.length, step), p.end) for p in sol.pieces)
    lat, lon = frame.inverse(pts[:, 0], pts[:, 1])
    _, _, d = GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    chords = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    if wind is not None:
        g = wind.ground_factor(np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0])))
        kbar = float(np.sum(chords / g) / np.sum(d / g))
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
    if h is not None and not h.merged:
        hold_arc = pieces.pop(0)
        hold = (hold_arc.length, h.next_direction)
    turn = pieces.pop(-2).length if sol.route.ending else None  # the C C ending's second arc
    arcs = [p.length for p in pieces[0::2]]
    lines = [p.length for p in pieces[1::2]]
    lt = prob.vt * sol.time
    res = nlp.solve((prob.x0, prob.y0, prob.theta0), prob.rmin, circles[0].d,
                    [(c.cx, c.cy, c.r, c.d) for c in circles[1:]],
                    (prob.tx, prob.ty), math.atan2(prob.tvy, prob.tvx), prob.vt / prob.vp,
                    (arcs, lines, lt), hold, turn,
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
    return NlpCheck(status=res.status, success=res.success, iterations=res.iterations, solve_s=res.solve_s,
                    max_relative_difference=diff, constraint_violation=res.constraint_violation,
                    f_nlp=float(nlp_x.sum()), f_geometric=float(geo_x.sum()),
                    note="; ".join(n for n in (
                        "delayed intercept: C C S first pair (hold, then turn) with l_T fixed at the delay time"
                        if hold else "", "C C ending: the last pair's second arc, its line fixed at zero"
                        if turn is not None else "") if n) or None)
