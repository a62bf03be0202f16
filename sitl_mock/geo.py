"""The flat plane the mock flies in: azimuthal equidistant about home, metres east/north.

Distances from home are exact on the WGS84 ellipsoid and other distortions stay
below 0.01 % within 150 km, far less than any guidance error, so the flight model
can use plain vector maths. Headings are compass degrees only at the MAVLink edge.
"""
from __future__ import annotations

import math

from pyproj import Transformer


class LocalPlane:
    def __init__(self, lat0: float, lon0: float):
        proj = (f"+proj=aeqd +lat_0={lat0:.10f} +lon_0={lon0:.10f} +x_0=0 +y_0=0 "
                "+ellps=WGS84 +units=m +no_defs")
        self._fwd = Transformer.from_crs("EPSG:4326", proj, always_xy=True)
        self._inv = Transformer.from_crs(proj, "EPSG:4326", always_xy=True)

    def to_en(self, lat: float, lon: float) -> tuple[float, float]:
        e, n = self._fwd.transform(lon, lat)
        return float(e), float(n)

    def to_latlon(self, e: float, n: float) -> tuple[float, float]:
        lon, lat = self._inv.transform(e, n)
        return float(lat), float(lon)


def compass_deg(angle_rad: float) -> float:
    """Maths angle (CCW from east) -> compass heading in [0, 360)."""
    return (90.0 - math.degrees(angle_rad)) % 360.0


def maths_rad(compass: float) -> float:
    """Compass heading (degrees clockwise from north) -> maths angle in radians."""
    return math.radians(90.0 - compass)


def bearing_cd(src, dst) -> float:
    """Compass bearing from src to dst (east, north) in centidegrees, as ArduPilot's get_bearing_to."""
    return math.degrees(math.atan2(dst[0] - src[0], dst[1] - src[1])) * 100.0 % 36000.0


def wrap_180_cd(a: float) -> float:
    return (a + 18000.0) % 36000.0 - 18000.0


def dist(a, b) -> float:
    return math.hypot(b[0] - a[0], b[1] - a[1])
