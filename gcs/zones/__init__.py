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

import re
from pathlib import Path
from typing import Any

from gcs.errors import ScenarioError
from gcs.scenario import parse_scenario, read_json
from gcs.zones.ed269 import read_ed269
from gcs.zones.geojson import read_geojson
from gcs.zones.reader import MAX_RING_VERTICES, MAX_VERTICES, MAX_ZONES, ROOT, Reader, ZoneImport, text_issues

__all__ = ["MAX_RING_VERTICES", "MAX_VERTICES", "MAX_ZONES", "ZoneImport", "import_zones", "load_scenario",
           "load_zones", "merge", "with_zones"]


def import_zones(doc: Any, root: str = ROOT) -> ZoneImport:
    """A GeoJSON or ED-269 document -> ZoneImport; ScenarioError lists every unsupported construct."""
    if not isinstance(doc, dict):
        raise ScenarioError([(root, "a zone file is a JSON object (GeoJSON or ED-269)")])
    bad_text = text_issues(doc, root)
    if bad_text:
        raise ScenarioError(bad_text)
    if "type" in doc:
        r = Reader("geojson")
        read_geojson(r, doc, root)
    elif "features" in doc or "UASZoneList" in doc:
        r = Reader("ed269")
        read_ed269(r, doc, root)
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
        data = read_json(Path(__file__).parent.parent / "data" / "bangladesh.json")
    else:
        data = read_json(path)
    zones = None if zones_path is None else load_zones(zones_path)
    return with_zones(data, zones), ([] if zones is None else zones.notes)
