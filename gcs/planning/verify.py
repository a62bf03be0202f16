"""Independent path verifier: no plan is returned as ok unless it passes.

It reads only the plan document (segments, pursuer, target, airspaces) and shares no
code with the search: it integrates the unicycle model from the start pose using each
segment's kind, turn and length, and compares with the declared geometry; checks
heading continuity, turn radius, clearance from every airspace (exact distances to
lines and arcs), the intercept miss and the timing. In wind it times every segment with
its own integration of the wind triangle (Gauss-Legendre over each arc's course, not the
planner's elliptic integrals) and checks the enlarged turn radius from the wind itself.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.frame import line_vertices
from gcs.plan import AirspaceDoc, Loiter, PursuerDoc, Segment, TargetDoc, Verification, WindDoc

STEPS_PER_SEGMENT = 64
GAUSS_NODES, GAUSS_PANEL = np.polynomial.legendre.leggauss(24), math.pi / 4  # per 45 degrees of course


def _ang(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _integrate(x, y, th, seg) -> tuple[float, float, float]:
    """Advance a pose along one segment using only its kind, turn, radius and length."""
    length = seg.length
    if seg.type == "line":
        return x + length * math.cos(th), y + length * math.sin(th), th
    k = (1.0 if seg.turn == "L" else -1.0) / seg.radius
    h = length / STEPS_PER_SEGMENT
    for _ in range(STEPS_PER_SEGMENT):
        th2 = th + k * h
        # exact for constant curvature over the step
        x += (math.sin(th2) - math.sin(th)) / k
        y -= (math.cos(th2) - math.cos(th)) / k
        th = th2
    return x, y, th


def _flight_time(seg, va: float, wind: WindDoc | None) -> float:
    """Seconds to fly a segment at true airspeed va through the wind (plane units)."""
    if wind is None:
        return seg.length / va
    w, toward = wind.speed, wind.toward

    def ground_speed(course):
        a = course - toward
        return w * np.cos(a) + np.sqrt(va * va - (w * np.sin(a)) ** 2)

    if seg.type == "line":
        return seg.length / float(ground_speed(seg.heading)) if seg.length > 0 else 0.0
    d = 1.0 if seg.turn == "L" else -1.0
    sweep = seg.length / seg.radius
    panels = max(1, math.ceil(sweep / GAUSS_PANEL))
    x, wts = GAUSS_NODES
    edges = np.linspace(0.0, sweep, panels + 1)
    half = 0.5 * np.diff(edges)
    s = (edges[:-1, None] + half[:, None] * (x[None, :] + 1.0))  # turned angle at each node
    return float(seg.radius * np.sum(half[:, None] * wts[None, :] / ground_speed(seg.start_heading + d * s)))


def _dist_segment(px, py, seg) -> float:
    (ax, ay), (bx, by) = seg.start, seg.end
    if seg.type == "line":
        vx, vy = bx - ax, by - ay
        vv = vx * vx + vy * vy
        t = 0.0 if vv == 0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / vv))
        return math.hypot(px - ax - t * vx, py - ay - t * vy)
    cx, cy = seg.center
    r = seg.radius
    d = 1.0 if seg.turn == "L" else -1.0
    sweep = seg.length / r
    phi0 = math.atan2(ay - cy, ax - cx)
    phi = math.atan2(py - cy, px - cx)
    rel = (d * (phi - phi0)) % (2 * math.pi)
    if rel <= sweep:
        return abs(math.hypot(px - cx, py - cy) - r)
    return min(math.hypot(px - ax, py - ay), math.hypot(px - bx, py - by))


def verify(segments: list[Segment], pursuer: PursuerDoc, target: TargetDoc, airspaces: list[AirspaceDoc],
           intercept_time: float, *, loiter: Loiter | None = None, tol: float | None = None,
           unit: str = "units", wind: WindDoc | None = None) -> Verification:
    """Check a path. Plane units throughout (`unit` names them in failures: "m" for wgs84
    plans); airspaces carry `clearance_radius`.

    Segments with role "exit" (after the intercept) are checked for continuity, turn
    radius, clearance and their own timing but not the intercept's; `loiter` ({center,
    radius}) is the circle the mission ends on, which must be clear too. With `wind`
    (plane units) pursuer.speed is the true airspeed, every segment is timed through the
    wind, and every circle must have at least R_min ((Va + W) / Va)^2.
    """
    x0, y0, th0 = pursuer.x, pursuer.y, pursuer.theta
    vp, rmin = pursuer.speed, pursuer.min_turn_radius
    if wind is not None:
        rmin *= ((vp + wind.speed) / vp) ** 2
    scale = max([rmin] + [a.clearance_radius for a in airspaces])
    tol = tol if tol is not None else 1e-6 * scale
    ang_tol = 1e-6
    # the report's figures, accumulated as the path is walked
    rep = {"start_position_error": 0.0, "start_heading_error": 0.0, "max_position_gap": 0.0,
           "max_heading_gap": 0.0, "max_integration_error": 0.0, "min_turn_radius": None,
           "min_clearance": None, "clearance": {}}
    failures: list[str] = []
    fail = failures.append
    path = [s for s in segments if s.role != "exit"]

    x, y, th = x0, y0, th0
    prev_end, prev_heading = (x0, y0), th0
    clock = 0.0  # the verifier's own time along the path
    for i, s in enumerate(segments):
        dt = _flight_time(s, vp, wind)
        for name, planned, own in (("starts", s.t_start, clock), ("ends", s.t_end, clock + dt)):
            if abs(planned - own) * vp > tol:
                fail(f"segment {i} {name} at {planned:.9g} s, flying it takes it there at {own:.9g} s")
        clock += dt
        start, end = s.start, s.end
        if s.type == "line":
            # a vanishing line has no heading of its own: it keeps the one it joins
            h0 = h1 = s.heading if s.length > tol else prev_heading
        else:
            h0, h1 = s.start_heading, s.end_heading
        gap = math.hypot(start[0] - prev_end[0], start[1] - prev_end[1])
        hgap = abs(_ang(h0 - prev_heading))
        if i == 0:
            rep["start_position_error"], rep["start_heading_error"] = gap, hgap
        rep["max_position_gap"] = max(rep["max_position_gap"], gap)
        rep["max_heading_gap"] = max(rep["max_heading_gap"], hgap)
        if gap > tol:
            fail(f"segment {i} starts {gap:.3g} {unit} away from where the previous one ended")
        if hgap > ang_tol:
            fail(f"segment {i} starts with a heading jump of {hgap:.3g} rad")
        if s.type == "arc":
            r = s.radius
            rep["min_turn_radius"] = r if rep["min_turn_radius"] is None else min(rep["min_turn_radius"], r)
            if r < rmin * (1 - 1e-9):
                fail(f"segment {i} turns with radius {r:.6g} {unit} < minimum {rmin:.6g} {unit}")
            c = s.center
            for name, p in (("start", start), ("end", end)):
                off = abs(math.hypot(p[0] - c[0], p[1] - c[1]) - r)
                if off > tol:
                    fail(f"segment {i} {name} is {off:.3g} {unit} off its circle")
        # integrate from our own pose, not the declared start
        x, y, th = _integrate(x, y, th, s)
        if s.type == "line" and s.length <= tol:
            th = prev_heading
        err = math.hypot(x - end[0], y - end[1])
        rep["max_integration_error"] = max(rep["max_integration_error"], err)
        if err > tol or abs(_ang(th - h1)) > ang_tol:
            fail(f"segment {i}: integrating its kind and length ends {err:.3g} {unit} from its declared end")
        prev_end, prev_heading = end, h1

    for a in airspaces:
        cl = min((_dist_segment(a.x, a.y, s) for s in segments), default=math.inf) - a.clearance_radius
        rep["clearance"][a.name] = cl
        rep["min_clearance"] = cl if rep["min_clearance"] is None else min(rep["min_clearance"], cl)
        if cl < -tol:
            fail(f"path enters airspace {a.name} by {-cl:.3g} {unit}")

    if loiter:
        (lx, ly), lr = loiter.center, loiter.radius
        if lr < rmin * (1 - 1e-9):
            fail(f"exit loiter radius {lr:.6g} {unit} < minimum {rmin:.6g} {unit}")
        for a in airspaces:
            cl = math.hypot(lx - a.x, ly - a.y) - lr - a.clearance_radius
            if cl < -tol:
                fail(f"exit loiter enters airspace {a.name} by {-cl:.3g} {unit}")
    rep["pursuer_length"] = sum(s.length for s in path)
    t_arrive = rep["pursuer_length"] / vp if wind is None else sum(_flight_time(s, vp, wind) for s in path)
    rep["timing_error_s"] = abs(t_arrive - intercept_time)
    if rep["timing_error_s"] * vp > tol:
        fail(f"pursuer arrives at {t_arrive:.9g} s, plan says {intercept_time:.9g} s")
    end = path[-1].end if path else (x0, y0)
    tx = target.x + target.speed * math.cos(target.theta) * intercept_time
    ty = target.y + target.speed * math.sin(target.theta) * intercept_time
    miss = rep["intercept_miss"] = math.hypot(end[0] - tx, end[1] - ty)
    if miss > tol:
        fail(f"path ends {miss:.3g} {unit} from the target at the intercept time")
    return Verification(ok=not failures, failures=failures, tolerance=tol, **rep)


def verify_geodesic(doc, *, max_miss_m: float = 5.0) -> dict:
    """Check a wgs84 plan on the ellipsoid, from its lat/lon track alone.

    `doc` is the plan document, or its parts before it is assembled (geojson,
    airspaces, target, intercept). Every vertex of the pursuer's GeoJSON track (exit leg
    included) must be at geodesic distance >= the airspace radius from its centre, the
    whole exit loiter ring outside every airspace, and the track's end
    within `max_miss_m` of the target's geodesic position at the intercept time.
    Returns the fields of `GeodesicCheck` this check owns (its `endpoint_miss_m`, measured
    on the track, replaces the correction loop's).
    """
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    feats = doc.geojson["features"]
    track = line_vertices(next(f for f in feats if f["properties"].get("role") == "pursuer")["geometry"])
    lon = [c[0] for c in track]
    lat = [c[1] for c in track]
    # the exit leg must stay clear too
    both = track + [c for f in feats if f["properties"].get("role") == "exit" for c in line_vertices(f["geometry"])]
    loiter = next((f for f in feats if f["properties"].get("role") == "exit-loiter"), None)
    failures, clearance = [], {}
    for a in doc.airspaces:
        n = len(both)
        _, _, d = geod.inv([a.lon] * n, [a.lat] * n, [c[0] for c in both], [c[1] for c in both])
        cl = float(min(d)) - a.radius_m
        if cl < 0:
            failures.append(f"track vertex {-cl:.3f} m inside airspace {a.name}")
        if loiter is not None:
            # every point of the loiter ring is at least (centre distance - its radius) from
            # the airspace's centre: the triangle inequality of geodesic distance
            (llon, llat), r = loiter["geometry"]["coordinates"], loiter["properties"]["radius_m"]
            ring = float(geod.inv(a.lon, a.lat, llon, llat)[2]) - r - a.radius_m
            if ring < 0:
                failures.append(f"exit loiter {-ring:.3f} m inside airspace {a.name}")
            cl = min(cl, ring)
        clearance[a.name] = cl
    t = doc.target
    tlon, tlat, _ = geod.fwd(t.lon, t.lat, t.heading_deg, t.speed_mps * doc.intercept.time_s)
    _, _, miss = geod.inv(tlon, tlat, lon[-1], lat[-1])
    if miss > max_miss_m:
        failures.append(f"track ends {miss:.3f} m from the target's geodesic position")
    return {"ok": not failures, "failures": failures, "endpoint_miss_m": float(miss),
            "min_clearance_m": clearance, "vertices": len(both)}
