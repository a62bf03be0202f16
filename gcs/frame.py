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
