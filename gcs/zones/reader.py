"""What both zone-file readers share: the result, the issue list with JSON paths, positions and rings."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from gcs.errors import ScenarioError

FT = 0.3048
# Bounds on one zone document (docs/zones.md): entries it may give, positions in one ring and
# in all rings together. The scenario's own airspace bound applies to the merged scenario too.
MAX_ZONES = 2000
MAX_RING_VERTICES = 5000
MAX_VERTICES = 200_000
MAX_ISSUES = 100  # reported; the rest are counted
ROOT = "zones"
GEOJSON_GEOMETRIES = ("Point", "MultiPoint", "LineString", "MultiLineString", "Polygon", "MultiPolygon",
                      "GeometryCollection")
ED269_RESTRICTIONS = ("PROHIBITED", "REQ_AUTHORISATION", "CONDITIONAL", "NO_RESTRICTION")
REFERENCES = ("AGL", "AMSL")


@dataclass
class ZoneImport:
    format: str  # "geojson" or "ed269"
    airspaces: list[dict[str, Any]] = field(default_factory=list)
    sources: list[dict[str, str]] = field(default_factory=list)  # per entry: its field -> JSON path in the file
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"format": self.format, "airspaces": self.airspaces, "notes": self.notes}


class Reader:
    def __init__(self, fmt: str):
        self.out = ZoneImport(fmt)
        self.issues: list[tuple[str, str]] = []
        self.vertices = 0

    def issue(self, path: str, msg: str) -> None:
        self.issues.append((path, msg))

    def add(self, entry: dict[str, Any], sources: dict[str, str]) -> None:
        if len(self.out.airspaces) == MAX_ZONES:
            self.issue(sources["name"], f"more than {MAX_ZONES} zones in one file")
        if len(self.out.airspaces) < MAX_ZONES:
            self.out.airspaces.append(entry)
            self.out.sources.append(sources)

    def done(self) -> ZoneImport:
        if self.issues:
            extra = len(self.issues) - MAX_ISSUES
            shown = self.issues[:MAX_ISSUES] + ([("", f"... and {extra} more issues")] if extra > 0 else [])
            raise ScenarioError(shown)
        return self.out

    # --- shared geometry --------------------------------------------------------------
    def position(self, p: Any, path: str) -> tuple[float, float] | None:
        """[lon, lat] (RFC 7946 order; an altitude after them is ignored) -> (lat, lon)."""
        if not (isinstance(p, list) and len(p) >= 2 and all(is_number(v) for v in p)):
            self.issue(path, "a position is [longitude, latitude] in degrees (numbers)")
            return None
        lon, lat = float(p[0]), float(p[1])
        if not (-180 <= lon <= 180 and -90 <= lat <= 90):
            self.issue(path, f"[{lon:g}, {lat:g}] is not [longitude, latitude]: longitude is within -180..180 "
                             "and latitude within -90..90 (RFC 7946 puts longitude first)")
            return None
        return lat, lon

    def polygon(self, rings: Any, path: str) -> list[dict[str, float]] | None:
        """A GeoJSON Polygon's coordinates -> its outer ring's vertices (closing position dropped)."""
        if not (isinstance(rings, list) and rings and isinstance(rings[0], list)):
            self.issue(path, "a Polygon's coordinates are a list of linear rings")
            return None
        if len(rings) > 1:
            self.issue(f"{path}[1]", f"the polygon has {len(rings) - 1} hole(s); zones with holes are not "
                                     "supported (without its inner rings it is planned around whole, conservatively)")
            return None
        ring = rings[0]
        if len(ring) > MAX_RING_VERTICES:
            self.issue(path + "[0]", f"{len(ring)} positions; at most {MAX_RING_VERTICES} in one ring")
            return None
        self.vertices += len(ring)
        if self.vertices > MAX_VERTICES:
            if self.vertices - len(ring) <= MAX_VERTICES:
                self.issue(path + "[0]", f"the file holds more than {MAX_VERTICES} positions in all")
            return None
        pts = [self.position(p, f"{path}[0][{k}]") for k, p in enumerate(ring)]
        if any(p is None for p in pts):
            return None
        if len(pts) < 4 or pts[0] != pts[-1]:
            self.issue(path + "[0]", "a linear ring has at least 4 positions and ends where it starts "
                                     "(RFC 7946 3.1.6)")
            return None
        out: list[tuple[float, float]] = []
        for p in pts[:-1]:
            if not out or p != out[-1]:  # repeated positions carry no edge
                out.append(p)
        if len(out) > 1 and out[0] == out[-1]:
            out.pop()
        if len(out) < 3:
            self.issue(path + "[0]", "the ring has fewer than 3 distinct positions: it encloses no area")
            return None
        return [{"lat": lat, "lon": lon} for lat, lon in out]


def text_issues(doc: Any, root: str) -> list[tuple[str, str]]:
    """Lone UTF-16 surrogates anywhere in the document, at their paths: such text cannot be written as
    UTF-8 (plans, logs, responses). Walked without recursion, so any nesting depth is fine."""
    out, stack = [], [(doc, root)]
    while stack and len(out) < MAX_ISSUES:
        v, path = stack.pop()
        if isinstance(v, str):
            if any("\ud800" <= c <= "\udfff" for c in v):
                out.append((path, "contains a lone UTF-16 surrogate (not valid Unicode text)"))
        elif isinstance(v, dict):
            stack += [(k, path) for k in v if isinstance(k, str)] + [(x, f"{path}.{k}") for k, x in v.items()]
        elif isinstance(v, list):
            stack += [(x, f"{path}[{i}]") for i, x in enumerate(v)]
    return out


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def numbered(name: str, k: int, n: int) -> str:
    return name if n == 1 else f"{name} ({k + 1})"
