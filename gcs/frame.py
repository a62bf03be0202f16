"""The local plane: projection to and from lat/lon. The only module that speaks degrees.

wgs84 scenarios are planned on an oblique stereographic projection of the WGS84
ellipsoid centred on the scenario. It is conformal, so headings and small circles
keep their shape, and its scale error grows radially as r^2/(4 R^2) from the centre
(0.014 % at 150 km) - half that of a transverse Mercator over the same area. What is
left of that error is removed by the planner's correction loop (see planner.py).

Local scenarios are placed on the Earth for maps and missions only: their plane is an
azimuthal equidistant projection about `origin`, `unit_m` metres to a unit.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from pyproj import Geod, Transformer

from gcs.plan import FrameDoc, Origin

GEOD = Geod(ellps="WGS84")


def wrap_lon(lon, around: float = 0.0):
    """Longitude (degrees; a float or an array) shifted by whole turns into [around - 180, around + 180).

    The one longitude wrapper of gcs (sitl_mock keeps its own: it imports nothing from gcs).
    """
    w = (np.asarray(lon, dtype=float) - around + 180.0) % 360.0 - 180.0 + around
    return float(w) if w.ndim == 0 else w


_LOCAL = threading.local()


def _transformers(proj: str):
    """(forward, inverse) transformers for a PROJ string, cached per thread.

    Building a Transformer costs milliseconds (more than a whole paper-case plan), and
    pyproj objects should not be shared between threads, so each thread keeps its own.
    """
    cache = _LOCAL.__dict__.setdefault("cache", {})
    tf = cache.get(proj)
    if tf is None:
        if len(cache) > 256:
            cache.clear()
        tf = (Transformer.from_crs("EPSG:4326", proj, always_xy=True),
              Transformer.from_crs(proj, "EPSG:4326", always_xy=True))
        cache[proj] = tf
    return tf


@dataclass(frozen=True)
class Frame:
    kind: str  # "projected" (wgs84 scenarios) or "local"
    proj: str
    lat0: float
    lon0: float
    alt_m: float
    unit_m: float = 1.0

    @classmethod
    def stereographic(cls, lat0: float, lon0: float, alt_m: float) -> "Frame":
        proj = (f"+proj=sterea +lat_0={lat0:.10f} +lon_0={lon0:.10f} +k=1 "
                "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs")
        return cls("projected", proj, lat0, lon0, alt_m)

    @classmethod
    def local(cls, lat0: float, lon0: float, alt_m: float, unit_m: float) -> "Frame":
        proj = (f"+proj=aeqd +lat_0={lat0:.10f} +lon_0={lon0:.10f} "
                "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs")
        return cls("local", proj, lat0, lon0, alt_m, unit_m)

    @classmethod
    def from_doc(cls, doc: FrameDoc) -> "Frame":
        o = doc.origin
        return cls(doc.kind, doc.proj, o.lat, o.lon, o.alt_m, doc.unit_m)

    def doc(self) -> FrameDoc:
        return FrameDoc(kind=self.kind, proj=self.proj, unit_m=self.unit_m,
                        origin=Origin(lat=self.lat0, lon=self.lon0, alt_m=self.alt_m))

    def _tf(self):
        return _transformers(self.proj)

    def forward(self, lat, lon):
        """lat/lon (degrees) -> plane x, y (plane units)."""
        x, y = self._tf()[0].transform(np.asarray(wrap_lon(lon, self.lon0)), np.asarray(lat, dtype=float))
        return np.asarray(x) / self.unit_m, np.asarray(y) / self.unit_m

    def inverse(self, x, y):
        """plane x, y -> lat, lon (degrees, lon normalised to [-180, 180))."""
        x = np.asarray(x, dtype=float) * self.unit_m
        y = np.asarray(y, dtype=float) * self.unit_m
        lon, lat = self._tf()[1].transform(x, y)
        return np.asarray(lat), np.asarray(wrap_lon(lon))

    def latlon(self, p) -> tuple[float, float]:
        lat, lon = self.inverse(p[0], p[1])
        return float(lat), float(lon)

    def scale(self, lat: float, lon: float, step_m: float = 50.0) -> float:
        """Point scale factor k (plane metres per ground metre), measured numerically."""
        lon2, lat2, _ = GEOD.fwd(lon, lat, 45.0, step_m)
        x1, y1 = self.forward(lat, lon)
        x2, y2 = self.forward(lat2, lon2)
        return float(math.hypot(x2 - x1, y2 - y1)) * self.unit_m / step_m

    def plane_angle(self, lat: float, lon: float, compass_deg: float, step_m: float = 1.0) -> float:
        """Compass heading at a point -> plane angle (radians CCW from +x).

        Measured by stepping along the geodesic, so meridian convergence is included
        without relying on a sign convention.
        """
        lon2, lat2, _ = GEOD.fwd(lon, lat, compass_deg, step_m)
        x1, y1 = self.forward(lat, lon)
        x2, y2 = self.forward(lat2, lon2)
        return math.atan2(float(y2 - y1), float(x2 - x1)) % (2 * math.pi)


def target_position(lat: float, lon: float, heading_deg: float, speed_mps: float, t_s):
    """(lat, lon) of a target t_s seconds along the geodesic from its start and course."""
    t = np.asarray(t_s, dtype=float)
    lon2, lat2, _ = GEOD.fwd(np.full_like(t, lon), np.full_like(t, lat), np.full_like(t, heading_deg),
                             speed_mps * t)
    return np.asarray(lat2), np.asarray(lon2)


def compass_from_angle(theta: float) -> float:
    """Plane angle (CCW from +x = east) -> compass degrees, ignoring convergence."""
    return (90.0 - math.degrees(theta)) % 360.0


# --- GeoJSON across the antimeridian (RFC 7946 section 3.1.9) -------------------------------

def split_antimeridian(fc: dict) -> dict:
    """A FeatureCollection whose LineStrings and Polygons are cut at +-180 degrees.

    A line from 179.9 to -179.9 is drawn by a map the long way round the world, so each
    crossing becomes the end of one part at +-180 and the start of the next at -+180, at
    the same latitude (linear in lon/lat between the two vertices, as GeoJSON draws it);
    a LineString with parts becomes a MultiLineString, a Polygon a MultiPolygon. Geometries
    that do not cross are returned as they were, so calling this twice changes nothing.
    Polygons around a pole are not handled (no airspace is that large).
    """
    return {**fc, "features": [{**f, "geometry": _split_geometry(f["geometry"])} for f in fc["features"]]}


def line_vertices(g: dict) -> list:
    """The vertices of a LineString, or of a MultiLineString's parts in order."""
    return list(g["coordinates"]) if g["type"] == "LineString" else [c for part in g["coordinates"] for c in part]


def _split_geometry(g: dict) -> dict:
    kind, coords = g["type"], g["coordinates"]
    if kind == "LineString":
        parts = _split_line(coords)
        return g if len(parts) == 1 else {"type": "MultiLineString", "coordinates": parts}
    if kind == "Polygon":
        parts = _split_polygon(coords)
        return g if len(parts) == 1 else {"type": "MultiPolygon", "coordinates": parts}
    return g


def _split_line(coords: list) -> list[list]:
    parts, part = [], [list(coords[0])]
    for (lon1, lat1, *_), (lon2, lat2, *rest) in zip(coords, coords[1:]):
        if abs(lon2 - lon1) > 180.0:
            edge = math.copysign(180.0, lon1)
            lon2_unwrapped = lon2 + math.copysign(360.0, lon1)
            lat = lat1 + (lat2 - lat1) * (edge - lon1) / (lon2_unwrapped - lon1)
            if part[-1][:2] != [edge, lat]:  # a vertex already on the edge (-180 is written for 180)
                part.append([edge, lat])
            parts.append(part)
            part = [[-edge, lat]]
        part.append([lon2, lat2, *rest])
    parts.append(part)
    return parts


def _split_polygon(rings: list) -> list[list]:
    """[polygon] if no ring crosses, else the outer ring clipped to each side (holes dropped:
    the plan's polygons have none)."""
    outer = [list(p) for p in rings[0]]
    if all(abs(b[0] - a[0]) <= 180.0 for a, b in zip(outer, outer[1:])):
        return [rings]
    unwrapped = [outer[0][:2]]
    for lon, lat, *_ in outer[1:]:
        unwrapped.append([wrap_lon(lon, unwrapped[-1][0]), lat])
    edge = 180.0 if max(p[0] for p in unwrapped) > 180.0 else -180.0
    near = _clip(unwrapped, edge, keep_below=edge > 0)
    far = [[lon - math.copysign(360.0, edge), lat] for lon, lat in _clip(unwrapped, edge, keep_below=edge < 0)]
    return [[ring] for ring in (near, far) if len(ring) >= 4]


def _clip(ring: list, edge: float, keep_below: bool) -> list:
    """Sutherland-Hodgman: the closed ring cut to lon <= edge (or >= edge), closed again."""
    inside = (lambda p: p[0] <= edge) if keep_below else (lambda p: p[0] >= edge)
    out = []
    for a, b in zip(ring, ring[1:]):
        if inside(a):
            out.append(a)
        if inside(a) != inside(b):
            out.append([edge, a[1] + (b[1] - a[1]) * (edge - a[0]) / (b[0] - a[0])])
    if out and out[0] != out[-1]:
        out.append(list(out[0]))
    return out
