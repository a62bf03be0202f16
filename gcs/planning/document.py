"""Build the plan document (gcs.plan.Plan) from a planned solution.

The planner hands over a `Solved` (the solution, its frame, exit leg and cross-check);
`parts` turns it into the document's typed parts, which the verifier reads; `build`
assembles the document once, from the parts and the verification result.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs import densify
from gcs.frame import GEOD, Frame, compass_from_angle, split_antimeridian, target_position
from gcs.planning.exit_leg import ExitLeg as PlannedExit
from gcs.planning.geometry import Arc, Line
from gcs.planning.graph import Problem
from gcs.planning.search import Solution
from gcs.planning.wind import RULE, piece_cost
from gcs.plan import (AirspaceDoc, ArcSegment, Delay, ExitLeg, FeatureCollection, IgnoredAirspace, Intercept,
                      LineSegment, Loiter, NlpCheck, Plan, PursuerDoc, SearchStats, Segment, Solver, TargetDoc,
                      Verification, WindDoc)
from gcs.scenario import GeoScenario, LocalScenario
from gcs.vehicle import VehicleLimits

TRACK_STEP_DEG = 2.0  # densify arcs every 2 degrees for the GeoJSON track
LINE_PIECES = 16  # and lines into 16 pieces, so the track shows how a straight maps to the ground
POLYGON_VERTICES = 72


@dataclass(frozen=True)
class Solved:
    """The hand-off from planning to the document builder."""

    scenario: GeoScenario | LocalScenario
    mode: str
    frame: Frame
    prob: Problem
    sol: Solution
    names: list[str]
    exit: PlannedExit | None  # None when no clear exit exists
    nlp: NlpCheck
    timings: dict[str, float]
    limits: VehicleLimits | None = None  # the vehicle's, when planned for one
    zones: tuple = ()  # the scenario's airspaces planned around, in the order of `names`
    ignored: tuple = ()  # (name, reason) of the airspaces left out


@dataclass(frozen=True)
class Parts:
    """The document's parts the verifier reads, built once and assembled by `build`."""

    segments: list[Segment]
    intercept: Intercept
    pursuer: PursuerDoc
    target: TargetDoc
    airspaces: list[AirspaceDoc]
    exit: ExitLeg
    geojson: FeatureCollection
    wind: WindDoc | None = None


def pairs(pieces) -> list[tuple[list[Arc], Line]]:
    """Group a path into the paper's CS pairs: the arcs up to a line, and the line."""
    out, arcs = [], []
    for p in pieces:
        if isinstance(p, Arc):
            arcs.append(p)
        else:
            out.append((arcs, p))
            arcs = []
    return out


def route_string(pl) -> str:
    parts = ["".join("L" if a.circle.d > 0 else "R" for a in arcs) + "S" for arcs, _ in pairs(pl.sol.pieces)]
    return "+".join(parts + ["S_T"])


def lengths_vector(pl) -> list[float]:
    """The paper's l-vector: per CS pair [left arcs, right arcs, straight], then the target."""
    out = []
    for arcs, line in pairs(pl.sol.pieces):
        out += [sum(a.length for a in arcs if a.circle.d > 0), sum(a.length for a in arcs if a.circle.d < 0),
                line.length]
    return out + [pl.prob.vt * pl.sol.time]


def delay_doc(pl: Solved) -> Delay | None:
    h = pl.sol.hold
    if h is None:
        return None
    ways = (["start-turn extension"] if h.on_start else []) + [
        f"{e.turns} loop(s) on a straight" if e.kind == "loop" else
        f"{e.turns} whole turn(s) around airspace {pl.names[e.airspace]}" for e in h.elsewhere]
    kinds = [s for s in ("hold arc", "arc" if not h.merged else None) if s] if h.on_start else []
    return Delay(delay_s=h.delay_s, shortest_length=h.shortest_length, hold_length=h.hold_length,
                 absorbed_by=" and ".join(ways),
                 segment_kinds=kinds + [f"{e.kind} hold arc" for e in h.elsewhere],
                 full_turns=h.full_turns, extra_angle_rad=h.extra_angle, turn="L" if h.direction > 0 else "R")


def ell_indices(pieces) -> list[int]:
    """The paper's l-index (1-based) of each piece of the path, pair by pair."""
    out = []
    for j, (arcs, _) in enumerate(pairs(pieces), start=1):
        out += [3 * j - 2 if a.circle.d > 0 else 3 * j - 1 for a in arcs] + [3 * j]
    return out


def _segments(pl) -> list:
    frame, prob = pl.frame, pl.prob
    segs, s = [], 0.0
    heading = prob.theta0
    exit_pieces = pl.exit.pieces if pl.exit else []
    ells = ell_indices(pl.sol.pieces) + [None] * len(exit_pieces)
    for piece, ell in zip(list(pl.sol.pieces) + exit_pieces, ells):
        cost = piece_cost(prob.wind, piece)  # V_P x its flight time: its length in still air
        t0, t1 = s / prob.vp, (s + cost) / prob.vp
        s += cost
        start_ll, end_ll = frame.latlon(piece.start), frame.latlon(piece.end)
        if isinstance(piece, Arc):
            c = piece.circle
            centre_ll = frame.latlon((c.cx, c.cy))
            k = _scale(pl, centre_ll)
            segs.append(ArcSegment(
                start=piece.start, end=piece.end, center=(c.cx, c.cy), radius=c.r,
                turn="L" if c.d > 0 else "R", length=piece.length,
                start_heading=piece.start_heading, end_heading=piece.end_heading,
                t_start=t0, t_end=t1, role=piece.role,
                airspace=None if piece.airspace is None else pl.names[piece.airspace],
                start_latlon=start_ll, end_latlon=end_ll, center_latlon=centre_ll,
                radius_m=c.r * frame.unit_m / k, ell=ell,
                **_ground_speeds(pl, piece.start_heading, piece.end_heading)))
            heading = piece.end_heading
        else:
            # A zero-length tangent keeps the heading it was built with.
            h = piece.heading if piece.length > 1e-9 * prob.scale else heading
            segs.append(LineSegment(start=piece.start, end=piece.end, length=piece.length, heading=h,
                                    t_start=t0, t_end=t1, role=piece.role,
                                    start_latlon=start_ll, end_latlon=end_ll, ell=ell, **_ground_speeds(pl, h, h)))
            heading = h
    return segs


def _ground_speeds(pl, h0: float, h1: float) -> dict:
    """A segment's ground speeds (m/s) at its start and end courses; nothing in still air."""
    w = pl.prob.wind
    if w is None:
        return {}
    va = pl.scenario.airspeed_mps()
    return {"ground_speed_start_mps": va * w.ground_factor(h0), "ground_speed_end_mps": va * w.ground_factor(h1)}


def wind_doc(pl) -> WindDoc | None:
    w, scn, prob = pl.prob.wind, pl.scenario, pl.prob
    if w is None:
        return None
    va = pl.scenario.airspeed_mps()
    if pl.frame.kind == "local":
        from_deg = compass_from_angle(scn.wind.from_theta)
        turn_m = prob.rmin * pl.frame.unit_m
    else:
        from_deg = scn.wind.from_deg
        turn_m = scn.pursuer.min_turn_radius_m * w.radius_factor()
        if pl.limits is not None:  # planned on the next storable loiter radius (planner._turn_radius)
            turn_m = pl.limits.planned_radius(turn_m) or turn_m
    return WindDoc(speed=w.ratio * prob.vp, toward=w.toward, speed_mps=w.ratio * va, from_deg=from_deg,
                   airspeed_mps=va, ground_speed_min_mps=va * (1 - w.ratio), ground_speed_max_mps=va * (1 + w.ratio),
                   turn_radius=prob.rmin, turn_radius_m=turn_m,
                   radius_rule=f"{RULE}: the bank a ground circle needs at its highest ground speed, "
                               "tan(bank) = Vg^2 / (g r), stays within the still-air bank at R_min")


def _scale(pl, latlon) -> float:
    if pl.frame.kind == "local":
        return 1.0
    return pl.frame.scale(*latlon)


def _track(pieces) -> np.ndarray:
    """Planar points (x, y) along pieces: arcs every TRACK_STEP_DEG, lines in LINE_PIECES."""
    def n(p) -> int:
        if isinstance(p, Arc):
            return densify.count(math.degrees(p.sweep), TRACK_STEP_DEG)
        return LINE_PIECES if p.length > 0 else 1

    return densify.join(densify.along(p.points, p.length, n(p), p.end) for p in pieces)


def track_points(pl) -> np.ndarray:
    """Densified planar track (x, y) of the pursuer."""
    return _track(pl.sol.pieces) if pl.sol.pieces else np.array([(pl.prob.x0, pl.prob.y0)])


def _ring(pl, name_idx) -> list:
    a = pl.zones[name_idx]
    n_circles = len(pl.prob.obstacles)
    if name_idx >= n_circles:  # a polygon zone: its vertices as planned, counter-clockwise and closed
        xy = pl.prob.polygons[name_idx - n_circles].xy
        lat, lon = pl.frame.inverse(np.append(xy[:, 0], xy[0, 0]), np.append(xy[:, 1], xy[0, 1]))
    elif pl.frame.kind == "local":
        ring = densify.circle((a.x, a.y), a.radius, POLYGON_VERTICES)
        lat, lon = pl.frame.inverse(ring[:, 0], ring[:, 1])
    else:
        az = np.linspace(0, 360, POLYGON_VERTICES + 1)
        n = az.size
        lon, lat, _ = GEOD.fwd(np.full(n, a.lon), np.full(n, a.lat), az, np.full(n, a.radius_m))
        lon, lat = lon[::-1], lat[::-1]  # GeoJSON outer rings run counter-clockwise
    return [[float(x), float(y)] for x, y in zip(lon, lat)]


def target_track(pl, n: int = 64) -> np.ndarray:
    """Target positions (lat, lon) from the start to the intercept."""
    scn, T = pl.scenario, pl.sol.time
    if pl.frame.kind == "local":
        ts = np.linspace(0, T, n)
        x, y = pl.prob.target_at(ts)
        lat, lon = pl.frame.inverse(x, y)
        return np.column_stack([lat, lon])
    t = scn.target
    lat, lon = target_position(t.lat, t.lon, t.heading_deg, t.speed_mps, np.linspace(0, T, n))
    return np.column_stack([lat, lon])


def exit_doc(pl: Solved) -> ExitLeg:
    e = pl.exit
    if e is None:
        return ExitLeg(available=False, reason="no straight or turning exit leg with a loiter is clear of the airspaces")
    centre_ll = pl.frame.latlon(e.loiter_center)
    k = _scale(pl, centre_ll)
    return ExitLeg(available=True, length=e.length, turned_deg=e.turned_deg,
                   loiter=Loiter(center=e.loiter_center, radius=e.loiter_radius,
                                 turn="L" if e.loiter_turn > 0 else "R", center_latlon=centre_ll,
                                 radius_m=e.loiter_radius * pl.frame.unit_m / k))


def _exit_track(pl) -> list:
    if pl.exit is None:
        return []
    xy = _track(pl.exit.pieces)
    lat, lon = pl.frame.inverse(xy[:, 0], xy[:, 1])
    return [[float(a), float(b)] for a, b in zip(lon, lat)]


def geojson(pl: Solved, track_ll: np.ndarray, intercept: Intercept, exit_leg: ExitLeg) -> FeatureCollection:
    feats = [{
        "type": "Feature", "properties": {"role": "pursuer", "route": route_string(pl)},
        "geometry": {"type": "LineString", "coordinates": [[float(lo), float(la)] for la, lo in track_ll]},
    }]
    tt = target_track(pl)
    feats.append({"type": "Feature", "properties": {"role": "target"},
                  "geometry": {"type": "LineString", "coordinates": [[float(lo), float(la)] for la, lo in tt]}})
    for i, name in enumerate(pl.names):
        feats.append({"type": "Feature", "properties": {"role": "airspace", "name": name},
                      "geometry": {"type": "Polygon", "coordinates": [_ring(pl, i)]}})
    feats.append({"type": "Feature", "properties": {"role": "intercept", "time_s": intercept.time_s},
                  "geometry": {"type": "Point", "coordinates": [intercept.lon, intercept.lat]}})
    exit_track = _exit_track(pl)
    if exit_track:
        loiter = exit_leg.loiter
        feats.append({"type": "Feature", "properties": {"role": "exit"},
                      "geometry": {"type": "LineString", "coordinates": exit_track}})
        feats.append({"type": "Feature", "properties": {"role": "exit-loiter", "radius_m": loiter.radius_m,
                                                         "turn": loiter.turn},
                      "geometry": {"type": "Point", "coordinates": [loiter.center_latlon[1],
                                                                    loiter.center_latlon[0]]}})
    feats.append({"type": "Feature", "properties": {"role": "pursuer-start"},
                  "geometry": {"type": "Point", "coordinates": [float(track_ll[0][1]), float(track_ll[0][0])]}})
    return {"type": "FeatureCollection", "features": feats}


def context(pl: Solved) -> tuple[PursuerDoc, TargetDoc, list[AirspaceDoc]]:
    """Pursuer, target and airspaces as planned (plane units) plus their inputs."""
    prob, scn = pl.prob, pl.scenario
    # in wind the still-air minimum: the enlarged radius is the wind's (wind_doc)
    rmin = prob.rmin if prob.wind is None else prob.rmin / prob.wind.radius_factor()
    pursuer = {"x": prob.x0, "y": prob.y0, "theta": prob.theta0, "speed": prob.vp, "min_turn_radius": rmin}
    vt = prob.vt
    target = {"x": prob.tx, "y": prob.ty, "theta": math.atan2(prob.tvy, prob.tvx) if vt else 0.0, "speed": vt}
    lat, lon = pl.frame.latlon((prob.x0, prob.y0))
    if pl.frame.kind == "local":
        u = pl.frame.unit_m
        pursuer.update(lat=lat, lon=lon, alt_m=scn.origin.alt_m, heading_deg=compass_from_angle(prob.theta0),
                       speed_mps=prob.vp * u, min_turn_radius_m=rmin * u)
        tl = pl.frame.latlon((prob.tx, prob.ty))
        target.update(lat=tl[0], lon=tl[1], heading_deg=compass_from_angle(target["theta"]), speed_mps=vt * u)
    else:
        p, t = scn.pursuer, scn.target
        pursuer.update(lat=p.lat, lon=p.lon, alt_m=p.alt_m, heading_deg=p.heading_deg,
                       speed_mps=p.speed_mps, min_turn_radius_m=p.min_turn_radius_m)
        target.update(lat=t.lat, lon=t.lon, heading_deg=t.heading_deg, speed_mps=t.speed_mps)
    airspaces = []
    for o, a in zip(prob.obstacles, pl.zones):
        d = {"name": o.name, "x": o.cx, "y": o.cy, "clearance_radius": o.rc, "tour_radius": o.rho}
        if pl.frame.kind == "local":
            u = pl.frame.unit_m
            ll = pl.frame.latlon((a.x, a.y))
            d.update(radius=a.radius, lat=ll[0], lon=ll[1], radius_m=a.radius * u,
                     margin_m=(o.rc - a.radius) * u)
        else:
            d.update(radius=o.r, lat=a.lat, lon=a.lon, radius_m=a.radius_m, margin_m=scn.margin())
        airspaces.append(AirspaceDoc(**d))
    for z, a in zip(prob.polygons, pl.zones[len(prob.obstacles):]):
        cx, cy, r = z.centre_radius()
        lat, lon = pl.frame.latlon((cx, cy))
        k = _scale(pl, (lat, lon))
        given = [(v.x, v.y) for v in a.polygon] if pl.frame.kind == "local" else None
        airspaces.append(AirspaceDoc(
            name=z.name, x=cx, y=cy, clearance_radius=r + z.margin, tour_radius=r + z.margin, radius=r,
            lat=lat, lon=lon, radius_m=r * pl.frame.unit_m / k,
            margin_m=z.margin * pl.frame.unit_m if given else scn.margin(),
            polygon=[(float(x), float(y)) for x, y in z.xy],
            polygon_latlon=[pl.frame.latlon(v) for v in given] if given else [(v.lat, v.lon) for v in a.polygon]))
    return PursuerDoc(**pursuer), TargetDoc(**target), airspaces


def parts(pl: Solved) -> Parts:
    """The parts of the document the verifier checks."""
    segs = _segments(pl)
    end = pl.sol.pieces[-1].end if pl.sol.pieces else (pl.prob.x0, pl.prob.y0)
    lat, lon = pl.frame.latlon(end)
    intercept = Intercept(time_s=pl.sol.time, x=end[0], y=end[1], lat=lat, lon=lon)
    track = track_points(pl)
    tlat, tlon = pl.frame.inverse(track[:, 0], track[:, 1])
    exit_leg = exit_doc(pl)
    pursuer, target, airspaces = context(pl)
    return Parts(segs, intercept, pursuer, target, airspaces, exit_leg,
                 geojson(pl, np.column_stack([tlat, tlon]), intercept, exit_leg), wind_doc(pl))


def build(pl: Solved, p: Parts, verification: Verification) -> Plan:
    """The plan document, complete: built once, immutable afterwards."""
    pursuer_length = sum(s.length for s in p.segments if s.role != "exit")
    target_length = pl.prob.vt * pl.sol.time
    search = SearchStats(grid_points=pl.sol.grid_points, evaluations=pl.sol.evaluations, notes=pl.sol.notes)
    return Plan(
        status="ok", mode=pl.mode, route=route_string(pl), intercept=p.intercept,
        pursuer_length=pursuer_length, target_length=target_length, f=pursuer_length + target_length,
        lengths=lengths_vector(pl), segments=p.segments, frame=pl.frame.doc(),
        geojson=split_antimeridian(p.geojson),  # cut for maps only after the verifier read the whole track
        solver=Solver(nlp=pl.nlp, search=search, timings=pl.timings), verification=verification,
        pursuer=p.pursuer, target=p.target, airspaces=p.airspaces, delay=delay_doc(pl), exit=p.exit,
        scenario=pl.scenario.model_dump(mode="json"), limits=pl.limits, wind=p.wind,
        ignored_airspaces=[IgnoredAirspace(name=n, reason=r) for n, r in pl.ignored] or None,
    )
