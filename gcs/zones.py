"""Zone files -> scenario airspace entries: GeoJSON (RFC 7946) and EUROCAE ED-269 JSON.

`import_zones(doc)` reads either format (told apart by GeoJSON's `type` member) into the
scenario's `airspaces` entries: circles `{name, lat, lon, radius_m, ...}` and polygons
`{name, polygon: [{lat, lon}, ...], ...}`, with `lower_m`, `upper_m`, `reference` ("AGL" or
"AMSL") and `active` ([{start, end}] in UTC) when the file gives them. Everything the import
cannot represent is a ScenarioError issue at its JSON path inside the zone document
("zones.features[3].geometry.type"), all of them at once; what it converts with a
conservative rule is a line in `ZoneImport.notes`. `with_zones(data, zones)` validates a
scenario dict with the zones appended and reports a bad zone at its path in the zone file.
docs/zones.md states the rules and the ED-269 version followed.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

from gcs.errors import ScenarioError
from gcs.scenario import parse_scenario, read_json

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


class _Reader:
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
        if not (isinstance(p, list) and len(p) >= 2 and all(_number(v) for v in p)):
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


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbered(name: str, k: int, n: int) -> str:
    return name if n == 1 else f"{name} ({k + 1})"


# --- GeoJSON -------------------------------------------------------------------------------

ZONE_PROPERTIES = ("lower_m", "upper_m", "reference", "active")


def _geojson(r: _Reader, doc: dict, path: str) -> None:
    kind = doc.get("type")
    if "crs" in doc:
        r.issue(f"{path}.crs", "a crs member is not supported: RFC 7946 coordinates are WGS 84 longitude, latitude")
    if kind == "FeatureCollection":
        feats = doc.get("features")
        if not isinstance(feats, list):
            r.issue(f"{path}.features", "a FeatureCollection's features are a list")
            return
        for i, f in enumerate(feats):
            _feature(r, f, f"{path}.features[{i}]", i)
    elif kind == "Feature":
        _feature(r, doc, path, 0)
    elif kind in GEOJSON_GEOMETRIES:
        _geometry(r, doc, path, {}, f"{path}", "zone-1")
    else:
        r.issue(f"{path}.type", f"GeoJSON type {kind!r} is not supported: give a FeatureCollection, a Feature, "
                                "a Polygon, a MultiPolygon or a Point")


def _feature(r: _Reader, f: Any, path: str, i: int) -> None:
    if not (isinstance(f, dict) and f.get("type") == "Feature"):
        r.issue(f"{path}.type", "each member of features is a GeoJSON Feature")
        return
    props = f.get("properties") or {}
    if not isinstance(props, dict):
        r.issue(f"{path}.properties", "a Feature's properties are an object or null")
        return
    geom = f.get("geometry")
    if not isinstance(geom, dict):
        r.issue(f"{path}.geometry", "the feature has no geometry: a zone needs a Polygon, MultiPolygon or Point")
        return
    name = props.get("name", f.get("id"))
    name = str(name) if isinstance(name, (str, int)) and not isinstance(name, bool) else f"zone-{i + 1}"
    _geometry(r, geom, f"{path}.geometry", props, f"{path}.properties", name)


def _geometry(r: _Reader, g: dict, path: str, props: dict, props_path: str, name: str) -> None:
    kind = g.get("type")
    common = {k: props[k] for k in ZONE_PROPERTIES if k in props}
    where = {k: f"{props_path}.{k}" for k in common} | {"name": f"{props_path}.name" if "name" in props else path}
    if kind == "Polygon":
        pts = r.polygon(g.get("coordinates"), f"{path}.coordinates")
        if pts is not None:
            r.add({"name": name, "polygon": pts, **common}, where | {"polygon": f"{path}.coordinates[0]"})
    elif kind == "MultiPolygon":
        polys = g.get("coordinates")
        if not isinstance(polys, list) or not polys:
            r.issue(f"{path}.coordinates", "a MultiPolygon's coordinates are a non-empty list of polygons")
            return
        for k, rings in enumerate(polys):
            pts = r.polygon(rings, f"{path}.coordinates[{k}]")
            if pts is not None:
                r.add({"name": _numbered(name, k, len(polys)), "polygon": pts, **common},
                      where | {"polygon": f"{path}.coordinates[{k}][0]"})
    elif kind == "Point":
        p = r.position(g.get("coordinates"), f"{path}.coordinates")
        radius = props.get("radius_m")
        if radius is None:
            r.issue(f"{props_path}.radius_m", "a Point zone needs a radius_m property (metres)")
        if p is not None and radius is not None:
            r.add({"name": name, "lat": p[0], "lon": p[1], "radius_m": radius, **common},
                  where | {"lat": f"{path}.coordinates", "lon": f"{path}.coordinates",
                           "radius_m": f"{props_path}.radius_m"})
    else:
        r.issue(f"{path}.type", f"geometry {kind!r} is not a zone: zones are Polygon, MultiPolygon, or Point "
                                "with a radius_m property")


# --- ED-269 --------------------------------------------------------------------------------

def _ed269(r: _Reader, doc: dict, path: str) -> None:
    key = "features" if "features" in doc else "UASZoneList"
    zones = doc.get(key)
    if not isinstance(zones, list):
        r.issue(f"{path}.{key}", "an ED-269 document's features are a list of UAS zones")
        return
    for i, z in enumerate(zones):
        p = f"{path}.{key}[{i}]"
        if not isinstance(z, dict):
            r.issue(p, "a UAS zone is a JSON object")
            continue
        _ed269_zone(r, z, p, i)


def _ed269_zone(r: _Reader, z: dict, p: str, i: int) -> None:
    ident, label = z.get("identifier"), z.get("name")
    parts = [str(v) for v in (ident, label) if isinstance(v, str) and v]
    name = " ".join(dict.fromkeys(parts)) or f"zone-{i + 1}"
    restriction = z.get("restriction")
    if restriction is not None and restriction not in ED269_RESTRICTIONS:
        r.issue(f"{p}.restriction", f"restriction {restriction!r} is not one of {', '.join(ED269_RESTRICTIONS)}")
        return
    if restriction == "NO_RESTRICTION":
        r.out.notes.append(f"{p} ({name}): restriction NO_RESTRICTION, not an airspace to avoid: left out")
        return
    active = _applicability(r, z.get("applicability"), f"{p}.applicability", name)
    if active == []:
        r.out.notes.append(f"{p} ({name}): never active within its applicability: left out")
        return
    geoms = z.get("geometry")
    if not isinstance(geoms, list) or not geoms:
        r.issue(f"{p}.geometry", "a UAS zone's geometry is a non-empty list of volumes")
        return
    for j, g in enumerate(geoms):
        gp = f"{p}.geometry[{j}]"
        if not isinstance(g, dict):
            r.issue(gp, "a zone volume is a JSON object")
            continue
        vertical = _limits(r, g, gp, name)
        if vertical is None:
            continue
        entry: dict[str, Any] = {"name": _numbered(name, j, len(geoms))}
        where = {"name": f"{p}.name"} | {k: f"{gp}.{src}" for k, src in
                                         (("lower_m", "lowerLimit"), ("upper_m", "upperLimit"),
                                          ("reference", "upperVerticalReference"))}
        if active is not None:
            entry["active"] = active
            where["active"] = f"{p}.applicability"
        shape = _projection(r, g.get("horizontalProjection"), f"{gp}.horizontalProjection", vertical[1])
        if shape is not None:
            entry.update(shape[0])
            r.add(entry | vertical[0], where | shape[1])


def _unit(r: _Reader, g: dict, gp: str) -> float | None:
    uom = g.get("uomDimensions", "M")
    scale = {"M": 1.0, "FT": FT}.get(uom.upper() if isinstance(uom, str) else uom)
    if scale is None:
        r.issue(f"{gp}.uomDimensions", f"unit {uom!r} is not M or FT")
    return scale


def _limits(r: _Reader, g: dict, gp: str, name: str) -> tuple[dict[str, Any], float] | None:
    """lowerLimit/upperLimit with their references and uom -> ({lower_m, upper_m, reference}, metres per unit)."""
    scale = _unit(r, g, gp)
    if scale is None:
        return None
    out: dict[str, Any] = {}
    refs: dict[str, str] = {}
    ok = True
    for key, field_name, ref_key in (("lower_m", "lowerLimit", "lowerVerticalReference"),
                                     ("upper_m", "upperLimit", "upperVerticalReference")):
        v = g.get(field_name)
        if v is None or (field_name == "upperLimit" and v == "UNL"):
            continue  # no limit on that side
        if not _number(v):
            r.issue(f"{gp}.{field_name}", f"{v!r} is not a number of {g.get('uomDimensions', 'M')}"
                                          + (" (or \"UNL\")" if field_name == "upperLimit" else ""))
            ok = False
            continue
        ref = g.get(ref_key)
        if ref not in REFERENCES:
            why = ("WGS84 (ellipsoid) heights need a geoid model and are not supported"
                   if ref == "WGS84" else f"{ref!r} is not AGL or AMSL")
            r.issue(f"{gp}.{ref_key}", why)
            ok = False
            continue
        out[key] = round(float(v) * scale, 3)
        refs[key] = ref
    if not ok:
        return None
    if len(set(refs.values())) > 1:
        if out.get("lower_m") == 0:
            # From the surface up: the lower limit is the ground in either reference.
            del out["lower_m"]
            r.out.notes.append(f"{gp} ({name}): lower limit 0 {refs['lower_m']} with an upper limit in "
                               f"{refs['upper_m']}: taken as from the ground")
            del refs["lower_m"]
        else:
            r.issue(f"{gp}.lowerVerticalReference", f"lower limit in {refs['lower_m']} and upper limit in "
                                                    f"{refs['upper_m']}: a zone's limits share one reference here")
            return None
    if refs:
        out["reference"] = next(iter(refs.values()))
    return out, scale


def _projection(r: _Reader, hp: Any, path: str, scale: float) -> tuple[dict[str, Any], dict[str, str]] | None:
    if not isinstance(hp, dict):
        r.issue(path, "a zone volume needs a horizontalProjection (Polygon or Circle)")
        return None
    kind = hp.get("type")
    if kind == "Polygon":
        pts = r.polygon(hp.get("coordinates"), f"{path}.coordinates")
        return None if pts is None else ({"polygon": pts}, {"polygon": f"{path}.coordinates[0]"})
    if kind == "Circle":
        c = r.position(hp.get("center"), f"{path}.center")
        radius = hp.get("radius")
        if not (_number(radius) and radius > 0):
            r.issue(f"{path}.radius", "a Circle's radius is a positive number (in uomDimensions)")
            return None
        if c is None:
            return None
        return ({"lat": c[0], "lon": c[1], "radius_m": round(float(radius) * scale, 3)},
                {"lat": f"{path}.center", "lon": f"{path}.center", "radius_m": f"{path}.radius"})
    r.issue(f"{path}.type", f"horizontal projection {kind!r} is not supported: ED-269 gives Polygon or Circle")
    return None


def _applicability(r: _Reader, app: Any, path: str, name: str) -> list[dict[str, str]] | None:
    """None (always active) or the UTC intervals the zone is active in (daily `schedule` times expanded)."""
    if not app:
        return None
    if isinstance(app, dict):  # some publishers give one object, not a list
        app = [app]
    if not isinstance(app, list):
        r.issue(path, "applicability is a list of time periods")
        return None
    out = []
    for k, a in enumerate(app):
        ap = f"{path}[{k}]"
        if not isinstance(a, dict):
            r.issue(ap, "a time period is a JSON object")
            continue
        if a.get("permanent") == "YES":
            return None
        start, end = (_utc(r, a.get(key), f"{ap}.{key}") for key in ("startDateTime", "endDateTime"))
        if "startDateTime" not in a or "endDateTime" not in a:
            r.issue(ap, "a period that is not permanent needs startDateTime and endDateTime")
            continue
        if start is None or end is None:
            continue
        if end <= start:
            r.issue(f"{ap}.endDateTime", "ends before it starts")
            continue
        windows = [(start, end)]
        if a.get("schedule"):
            windows = _schedule(r, a["schedule"], f"{ap}.schedule", start, end, name)
        out += [{"start": _iso(s), "end": _iso(e)} for s, e in windows]
    if len(out) > MAX_WINDOWS:
        r.out.notes.append(f"{path} ({name}): {len(out)} active periods, more than the {MAX_WINDOWS} a zone "
                           "holds: taken as active from the first start to the last end (conservative)")
        out = [{"start": min(w["start"] for w in out), "end": max(w["end"] for w in out)}]
    return out  # [] when its daily times never fall within its periods


DAYS = ("MON", "TUE", "WED", "THU", "FRI", "SAT", "SUN")
MAX_WINDOWS = 100  # active periods of one zone (the scenario's bound)
_CLOCK = re.compile(r"^(\d{2}):(\d{2})(?::(\d{2}))?Z?$")


def _schedule(r: _Reader, schedule: Any, path: str, start: datetime, end: datetime,
              name: str) -> list[tuple[datetime, datetime]]:
    """ED-269 daily times ({day: [MON..SUN] or ANY, startTime, endTime}, UTC) within start..end -> periods.
    Anything unreadable, or more than MAX_WINDOWS periods, falls back to the whole start..end."""
    whole = [(start, end)]
    rules = schedule if isinstance(schedule, list) else [schedule]
    days_total = (end.date() - start.date()).days + 1
    out: list[tuple[datetime, datetime]] = []
    for k, rule in enumerate(rules):
        if not isinstance(rule, dict):
            r.issue(f"{path}[{k}]", "a schedule entry is an object {day, startTime, endTime}")
            return whole
        days = rule.get("day", "ANY")
        days = [days] if isinstance(days, str) else days
        t0, t1 = (_CLOCK.match(str(rule.get(key, ""))) for key in ("startTime", "endTime"))
        if not (isinstance(days, list) and all(d in DAYS + ("ANY",) for d in days) and t0 and t1):
            r.issue(f"{path}[{k}]", "a schedule entry is {day: MON..SUN or ANY (or a list), startTime, endTime: "
                                    "HH:MM[:SS] UTC}")
            return whole
        on = set(range(7)) if "ANY" in days else {DAYS.index(d) for d in days}
        clock = [int(m.group(1)) * 3600 + int(m.group(2)) * 60 + int(m.group(3) or 0) for m in (t0, t1)]
        if days_total * len(on) > 7 * MAX_WINDOWS:
            break  # far more periods than a zone holds: the whole period below
        for n in range(days_total):
            day = datetime.combine(start.date(), datetime.min.time(), timezone.utc) + timedelta(days=n)
            if day.weekday() not in on:
                continue
            a = day + timedelta(seconds=clock[0])
            b = day + timedelta(seconds=clock[1] if clock[1] > clock[0] else clock[1] + 86400)  # past midnight
            a, b = max(a, start), min(b, end)
            if a < b:
                out.append((a, b))
    else:
        if len(out) <= MAX_WINDOWS:
            return sorted(out)
    r.out.notes.append(f"{path} ({name}): the daily times give more than {MAX_WINDOWS} periods: the zone is "
                       "taken as active from startDateTime to endDateTime (conservative)")
    return whole


_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}(:\d{2}(\.\d+)?)?(Z|[+-]\d{2}:\d{2})$")


def _utc(r: _Reader, v: Any, path: str) -> datetime | None:
    if v is None:
        return None
    if not (isinstance(v, str) and _ISO.match(v)):
        r.issue(path, f"{v!r} is not an ISO 8601 date and time with its zone (e.g. 2026-10-01T08:00:00Z)")
        return None
    try:
        return datetime.fromisoformat(v.replace("Z", "+00:00")).astimezone(timezone.utc)
    except ValueError as err:
        r.issue(path, f"{v!r} is not a valid date and time ({err})")
        return None


def _iso(t: datetime) -> str:
    return t.strftime("%Y-%m-%dT%H:%M:%S") + (f".{t.microsecond:06d}" if t.microsecond else "") + "Z"


# --- entry points -------------------------------------------------------------------------

def import_zones(doc: Any, root: str = ROOT) -> ZoneImport:
    """A GeoJSON or ED-269 document -> ZoneImport; ScenarioError lists every unsupported construct."""
    if not isinstance(doc, dict):
        raise ScenarioError([(root, "a zone file is a JSON object (GeoJSON or ED-269)")])
    if "type" in doc:
        r = _Reader("geojson")
        _geojson(r, doc, root)
    elif "features" in doc or "UASZoneList" in doc:
        r = _Reader("ed269")
        _ed269(r, doc, root)
    else:
        raise ScenarioError([(root, "neither GeoJSON (no \"type\" member) nor ED-269 (no \"features\" list)")])
    return r.done()


def load_zones(path: str | Path) -> ZoneImport:
    return import_zones(read_json(path))


def merge(data: dict[str, Any], zones: ZoneImport) -> dict[str, Any]:
    """The scenario dict with the zones appended to its airspaces."""
    if data.get("frame", "wgs84") != "wgs84":
        raise ScenarioError([("frame", "zone files are geographic: only wgs84 scenarios take them")])
    have = data.get("airspaces") or []
    if not isinstance(have, list):
        raise ScenarioError([("airspaces", "must be a list")])
    return {**data, "airspaces": list(have) + list(zones.airspaces)}


_AIRSPACE = re.compile(r"^airspaces\[(\d+)\]\.?([A-Za-z_]*)(.*)$")


def with_zones(data: dict[str, Any], zones: ZoneImport | None):
    """Validate the scenario with the zones merged in; a bad zone is reported at its zone-file path."""
    if zones is None or not zones.airspaces or not isinstance(data, dict):
        return parse_scenario(data)
    merged = merge(data, zones)
    own = len(merged["airspaces"]) - len(zones.airspaces)
    try:
        return parse_scenario(merged)
    except ScenarioError as err:
        raise ScenarioError([_source(loc, msg, own, zones) for loc, msg in err.issues]) from None


def _source(loc: str, msg: str, own: int, zones: ZoneImport) -> tuple[str, str]:
    m = _AIRSPACE.match(loc)
    if m is None:
        if loc == "airspaces":
            msg += f" ({own} in the scenario, {len(zones.airspaces)} from the zone file)"
        return loc, msg
    k = int(m.group(1)) - own
    if k < 0:
        return loc, msg
    where = zones.sources[k]
    path = where.get(m.group(2)) or where["name"]
    return path, f"{zones.airspaces[k]['name']}: {m.group(2)}{m.group(3)}: {msg}" if m.group(2) else msg


def load_scenario(path: str | Path | None, zones_path: str | Path | None) -> tuple[Any, list[str]]:
    """A scenario file (None: the embedded Bangladesh case) with a zone file's zones merged in;
    returns the scenario and the import's notes."""
    if path is None:
        data = read_json(Path(__file__).parent / "data" / "bangladesh.json")
    else:
        data = read_json(path)
    zones = None if zones_path is None else load_zones(zones_path)
    return with_zones(data, zones), ([] if zones is None else zones.notes)
