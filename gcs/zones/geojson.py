"""GeoJSON (RFC 7946) zone files: Polygon, MultiPolygon, and Point with a radius_m property."""
from __future__ import annotations

from typing import Any

from gcs.zones.reader import GEOJSON_GEOMETRIES, Reader, numbered

ZONE_PROPERTIES = ("lower_m", "upper_m", "reference", "active")


def read_geojson(r: Reader, doc: dict, path: str) -> None:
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


def _feature(r: Reader, f: Any, path: str, i: int) -> None:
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


def _geometry(r: Reader, g: dict, path: str, props: dict, props_path: str, name: str) -> None:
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
                r.add({"name": numbered(name, k, len(polys)), "polygon": pts, **common},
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
