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
from gcs.plan import AirspaceDoc, LineSegment, Loiter, PursuerDoc, Segment, TargetDoc, Verification, WindDoc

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


def _seg_seg(a, b, c, d) -> float:
    """Distance between segments ab and cd (0 when they cross)."""
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:  # a proper crossing; touching gives 0 below
        return 0.0
    return min(_point_line(c, a, b), _point_line(d, a, b), _point_line(a, c, d), _point_line(b, c, d))


def _point_line(p, a, b) -> float:
    vx, vy = b[0] - a[0], b[1] - a[1]
    vv = vx * vx + vy * vy
    t = 0.0 if vv == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * vx + (p[1] - a[1]) * vy) / vv))
    return math.hypot(p[0] - a[0] - t * vx, p[1] - a[1] - t * vy)


def _on_arc(seg, x, y) -> bool:
    """Is the direction of (x, y) from the arc's centre within the arc?"""
    cx, cy = seg.center
    d = 1.0 if seg.turn == "L" else -1.0
    phi0 = math.atan2(seg.start[1] - cy, seg.start[0] - cx)
    return (d * (math.atan2(y - cy, x - cx) - phi0)) % (2 * math.pi) <= seg.length / seg.radius


def _arc_edge(seg, a, b) -> float:
    """Distance between an arc segment and the edge ab: the smallest over the candidate
    closest pairs (an end of either against the other, the edge's crossings of the
    circle, and the edge's point nearest the centre against the circle)."""
    cx, cy = seg.center
    r = seg.radius
    best = min(_point_line(seg.start, a, b), _point_line(seg.end, a, b),
               _dist_segment(a[0], a[1], seg), _dist_segment(b[0], b[1], seg))
    vx, vy = b[0] - a[0], b[1] - a[1]
    vv = vx * vx + vy * vy
    if vv == 0:
        return best
    t = ((cx - a[0]) * vx + (cy - a[1]) * vy) / vv
    fx, fy = a[0] + t * vx, a[1] + t * vy
    h = math.hypot(fx - cx, fy - cy)
    if 0 <= t <= 1 and h >= r and _on_arc(seg, fx, fy):
        best = min(best, h - r)
    if h < r:  # the edge's line crosses the circle
        w = math.sqrt(r * r - h * h) / math.sqrt(vv)
        for tt in (t - w, t + w):
            if 0 <= tt <= 1 and _on_arc(seg, a[0] + tt * vx, a[1] + tt * vy):
                return 0.0
    return best


def _inside_polygon(x, y, poly) -> bool:
    inside = False
    for i in range(len(poly)):
        (ax, ay), (bx, by) = poly[i - 1], poly[i]
        if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
            inside = not inside
    return inside


def polygon_distance(seg, poly) -> float:
    """Distance from a segment (line or arc) to a polygon's region (0 when it enters)."""
    if _inside_polygon(seg.start[0], seg.start[1], poly):
        return 0.0
    edges = [(poly[i - 1], poly[i]) for i in range(len(poly))]
    if seg.type == "line":
        return min(_seg_seg(seg.start, seg.end, a, b) for a, b in edges)
    return min(_arc_edge(seg, a, b) for a, b in edges)


def enters_polygon(seg, poly) -> bool:
    """Does the segment reach strictly inside the polygon (not only touch it)? An end inside,
    a line crossing an edge, or an arc whose circle crosses an edge on both."""
    if _inside_polygon(*seg.start, poly) or _inside_polygon(*seg.end, poly):
        return True
    for i in range(len(poly)):
        a, b = poly[i - 1], poly[i]
        if seg.type == "line":
            if _seg_seg(seg.start, seg.end, a, b) == 0.0 and min(
                    _point_line(seg.start, a, b), _point_line(seg.end, a, b), _point_line(a, seg.start, seg.end),
                    _point_line(b, seg.start, seg.end)) > 0.0:
                return True
            continue
        (cx, cy), r = seg.center, seg.radius
        vx, vy = b[0] - a[0], b[1] - a[1]
        vv = vx * vx + vy * vy
        t = ((cx - a[0]) * vx + (cy - a[1]) * vy) / vv
        h = math.hypot(a[0] + t * vx - cx, a[1] + t * vy - cy)
        if h < r * (1 - 1e-12):
            w = math.sqrt(r * r - h * h) / math.sqrt(vv)
            if any(0 < tt < 1 and _on_arc(seg, a[0] + tt * vx, a[1] + tt * vy) for tt in (t - w, t + w)):
                return True
    return False


def _clearance(a: AirspaceDoc, s, apart: bool = False) -> float:
    """The segment's clearance from the airspace; `apart`: it is known not to touch the zone."""
    if a.polygon:
        margin = a.clearance_radius - a.radius
        if not apart and enters_polygon(s, a.polygon):
            return -margin - max(1.0, margin)  # inside the zone itself, whatever its margin: fails
        return polygon_distance(s, a.polygon) - margin
    return _dist_segment(a.x, a.y, s) - a.clearance_radius


def _zone_discs(airspaces) -> tuple[np.ndarray, np.ndarray]:
    """Each airspace's disc (x, y, radius: a polygon's from its centre to its farthest vertex, a
    circle's centre) and the margin its clearance subtracts from the distance to it."""
    discs, margins = np.empty((len(airspaces), 3)), np.empty(len(airspaces))
    for k, a in enumerate(airspaces):
        if a.polygon:
            rho = max(math.hypot(px - a.x, py - a.y) for px, py in a.polygon)
            discs[k], margins[k] = (a.x, a.y, rho), a.clearance_radius - a.radius
        else:
            discs[k], margins[k] = (a.x, a.y, 0.0), a.clearance_radius
    return discs, margins


def _disc_gaps(discs: np.ndarray, segments) -> np.ndarray:
    """Lower bounds (airspaces x segments) of the distance between a zone's disc and a segment
    (a line, or an arc's whole circle), less a slack for the rounding of either measure."""
    px, py = discs[:, 0:1], discs[:, 1:2]
    lines = [s.type == "line" for s in segments]
    a = np.array([s.start for s in segments]).reshape(-1, 2)
    b = np.array([s.end for s in segments]).reshape(-1, 2)
    c = np.array([s.center if s.type == "arc" else s.start for s in segments]).reshape(-1, 2)
    r = np.array([0.0 if s.type == "line" else s.radius for s in segments])
    v = b - a
    vv = np.einsum("ij,ij->i", v, v)
    t = np.clip(((px - a[:, 0]) * v[:, 0] + (py - a[:, 1]) * v[:, 1]) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
    to_line = np.hypot(px - a[:, 0] - t * v[:, 0], py - a[:, 1] - t * v[:, 1])
    to_circle = np.abs(np.hypot(px - c[:, 0], py - c[:, 1]) - r)
    gaps = np.where(np.array(lines), to_line, to_circle) - discs[:, 2:3]
    slack = 1e-9 * max(1.0, float(np.abs(discs).max(initial=0.0)), float(np.abs(np.r_[a, b, c]).max(initial=0.0)),
                       float(r.max(initial=0.0)))
    return gaps - slack


def _clearances(airspaces, segments) -> list[float]:
    """Each airspace's clearance: the least `_clearance` over the segments, exactly as if every
    segment were measured. A segment farther from a zone's disc than `gap` > 0 cannot enter it
    and has a clearance of at least gap less the margin; segments are measured nearest bound
    first until the next bound exceeds the least clearance found."""
    if not segments:
        return [math.inf] * len(airspaces)
    discs, margins = _zone_discs(airspaces)
    gaps = _disc_gaps(discs, segments)
    bounds = np.where(gaps > 0.0, gaps - margins[:, None], -np.inf)
    out = []
    for a, row, gap in zip(airspaces, bounds.tolist(), gaps.tolist()):
        best = math.inf
        for j in sorted(range(len(row)), key=row.__getitem__):
            if row[j] > best:
                break
            best = min(best, _clearance(a, segments[j], apart=gap[j] > 0.0))
        out.append(best)
    return out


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
    scale = max([rmin] + [a.clearance_radius for a in airspaces if not a.polygon] +
                [a.clearance_radius - a.radius for a in airspaces if a.polygon])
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

    for a, cl in zip(airspaces, _clearances(airspaces, segments)):
        rep["clearance"][a.name] = cl
        rep["min_clearance"] = cl if rep["min_clearance"] is None else min(rep["min_clearance"], cl)
        if cl < -tol:
            fail(f"path enters airspace {a.name} by {-cl:.3g} {unit}")

    if loiter:
        (lx, ly), lr = loiter.center, loiter.radius
        if lr < rmin * (1 - 1e-9):
            fail(f"exit loiter radius {lr:.6g} {unit} < minimum {rmin:.6g} {unit}")
        centre = LineSegment(start=(lx, ly), end=(lx, ly), length=0.0, heading=0.0, t_start=0.0, t_end=0.0)
        discs, margins = _zone_discs(airspaces)
        # a zone whose disc is farther than the ring's radius and its margin cannot fail it
        near = _disc_gaps(discs, [centre])[:, 0] - lr - margins <= 0.0
        for a in (a for a, keep in zip(airspaces, near) if keep):
            if a.polygon:
                cl = polygon_distance(centre, a.polygon) - lr - (a.clearance_radius - a.radius)
            else:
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


def _ring_polygon_clearance(geod, a: AirspaceDoc, lon: float, lat: float, r: float) -> float:
    """Geodesic clearance of a loiter ring (centre lon, lat; radius r metres) from a polygon zone.
    The ring is sampled at most `step` apart (the polygon's own sampling step): a point of the ring
    is within step / 2 + the sagitta of a sample, which is taken off the samples' clearance."""
    step = max(1.0, a.margin_m / 4)
    n = max(64, math.ceil(2 * math.pi * r / step))
    az = [360.0 * i / n for i in range(n)]
    lo, la, _ = geod.fwd([lon] * n, [lat] * n, az, [r] * n)
    pts = list(zip(lo, la))
    _, _, d = geod.inv([a.lon] * n, [a.lat] * n, list(lo), list(la))
    slack = step / 2 + r * (1 - math.cos(math.pi / n))
    cl = _polygon_clearance(geod, a, pts, d)
    return cl if cl < 0 else cl - slack


def _polygon_clearance(geod, a: AirspaceDoc, track: list, d_centre) -> float:
    """Geodesic clearance of track vertices (lon, lat) from a polygon zone given as lat/lon
    vertices with geodesic edges: negative when a vertex is inside. The edges are sampled
    every `step` metres along their geodesics; a vertex's distance to the boundary is at
    least its distance to the nearest sample minus step / 2. Inside-ness is the crossing
    number on those samples in longitude (unwrapped about the first vertex) and latitude."""
    ring = a.polygon_latlon
    step = max(1.0, a.margin_m / 4)
    lon0 = ring[0][1]
    pts = []
    for i in range(len(ring)):
        (la1, lo1), (la2, lo2) = ring[i], ring[(i + 1) % len(ring)]
        length = geod.inv(lo1, la1, lo2, la2)[2]
        mid = geod.npts(lo1, la1, lo2, la2, int(length // step)) if length > step else []
        pts += [(lo1, la1)] + list(mid)
    pts = [(lon0 + ((lo - lon0 + 180.0) % 360.0 - 180.0), la) for lo, la in pts]
    reach = a.radius_m + a.margin_m + step  # beyond it a vertex is farther than the margin from the zone
    near = [c for c, dc in zip(track, d_centre) if dc < reach]
    best = math.inf
    for lo, la in near:
        lo = lon0 + ((lo - lon0 + 180.0) % 360.0 - 180.0)
        if _inside_polygon(lo, la, pts):
            return -1.0
        _, _, dist = geod.inv([lo] * len(pts), [la] * len(pts), [p[0] for p in pts], [p[1] for p in pts])
        best = min(best, float(min(dist)) - step / 2)
    far = min((dc for dc in d_centre if dc >= reach), default=math.inf) - a.radius_m
    return min(best, far)


def _centre_distances(geod, airspaces, pts: list) -> list[float]:
    """Each airspace centre's least geodesic distance to the vertices `pts` (lon, lat). Only the
    vertices whose great-circle distance could make the least are measured on the ellipsoid: on
    a sphere of the mean radius it is within 0.6 % of the geodesic one, 2 % (+1 m) is allowed."""
    if not airspaces:
        return []
    lon, lat = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    clon, clat = np.array([[a.lon] for a in airspaces]), np.array([[a.lat] for a in airspaces])
    p1, p2 = np.radians(clat), np.radians(lat)
    hav = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(np.radians(lon - clon) / 2) ** 2
    arc = 2 * 6371008.8 * np.arcsin(np.sqrt(np.clip(hav, 0.0, 1.0)))
    zi, vi = np.nonzero(0.98 * arc - 1.0 <= (1.02 * arc + 1.0).min(axis=1, keepdims=True))
    _, _, d = geod.inv(clon[zi, 0], clat[zi, 0], lon[vi], lat[vi])
    least = np.full(len(airspaces), math.inf)
    np.minimum.at(least, zi, d)
    return least.tolist()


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
    nearest = _centre_distances(geod, doc.airspaces, both)
    if loiter is not None:
        (llon, llat), r = loiter["geometry"]["coordinates"], loiter["properties"]["radius_m"]
        k = len(doc.airspaces)
        to_loiter = geod.inv([a.lon for a in doc.airspaces], [a.lat for a in doc.airspaces], [llon] * k, [llat] * k)[2]
    for i, a in enumerate(doc.airspaces):
        cl = nearest[i] - a.radius_m
        if a.polygon_latlon and cl < 0:  # inside the enclosing circle: measure to the polygon itself
            n = len(both)
            _, _, d = geod.inv([a.lon] * n, [a.lat] * n, [c[0] for c in both], [c[1] for c in both])
            cl = _polygon_clearance(geod, a, both, d)
            if cl < 0:
                failures.append(f"track vertex inside airspace {a.name}")
        elif cl < 0:
            failures.append(f"track vertex {-cl:.3f} m inside airspace {a.name}")
        if loiter is not None:
            # every point of the loiter ring is at least (centre distance - its radius) from
            # the airspace's centre: the triangle inequality of geodesic distance
            ring = float(to_loiter[i]) - r - a.radius_m
            if a.polygon_latlon and ring < 0:  # the ring crosses the enclosing circle: measure to the polygon
                ring = _ring_polygon_clearance(geod, a, llon, llat, r)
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
