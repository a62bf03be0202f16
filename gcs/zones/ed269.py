"""EUROCAE ED-269 (June 2020) UAS geographical zone files: geometry, vertical limits, applicability."""
from __future__ import annotations

import re
from datetime import datetime, timedelta, timezone
from typing import Any

from gcs.zones.reader import ED269_RESTRICTIONS, FT, REFERENCES, Reader, is_number, numbered


def read_ed269(r: Reader, doc: dict, path: str) -> None:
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


def _ed269_zone(r: Reader, z: dict, p: str, i: int) -> None:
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
        entry: dict[str, Any] = {"name": numbered(name, j, len(geoms))}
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


def _unit(r: Reader, g: dict, gp: str) -> float | None:
    uom = g.get("uomDimensions", "M")
    scale = {"M": 1.0, "FT": FT}.get(uom.upper()) if isinstance(uom, str) else None
    if scale is None:
        r.issue(f"{gp}.uomDimensions", f"unit {uom!r} is not M or FT")
    return scale


def _limits(r: Reader, g: dict, gp: str, name: str) -> tuple[dict[str, Any], float] | None:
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
        if not is_number(v):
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


def _projection(r: Reader, hp: Any, path: str, scale: float) -> tuple[dict[str, Any], dict[str, str]] | None:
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
        if not (is_number(radius) and radius > 0):
            r.issue(f"{path}.radius", "a Circle's radius is a positive number (in uomDimensions)")
            return None
        if c is None:
            return None
        return ({"lat": c[0], "lon": c[1], "radius_m": round(float(radius) * scale, 3)},
                {"lat": f"{path}.center", "lon": f"{path}.center", "radius_m": f"{path}.radius"})
    r.issue(f"{path}.type", f"horizontal projection {kind!r} is not supported: ED-269 gives Polygon or Circle")
    return None


def _applicability(r: Reader, app: Any, path: str, name: str) -> list[dict[str, str]] | None:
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


def _schedule(r: Reader, schedule: Any, path: str, start: datetime, end: datetime,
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


def _utc(r: Reader, v: Any, path: str) -> datetime | None:
    if v is None:
        return None
    if not (isinstance(v, str) and _ISO.match(v)):
        r.issue(path, f"{v!r} is not an ISO 8601 date and time with its zone (e.g. 2026-10-01T08:00:00Z)")
        return None
    try:
        return datetime.fromisoformat(v.replace("Z", "+00:00")).astimezone(timezone.utc)
    except (ValueError, OverflowError) as err:  # OverflowError: year 1 or 9999 taken to UTC
        r.issue(path, f"{v!r} is not a valid date and time ({err})")
        return None


def _iso(t: datetime) -> str:
    return t.strftime("%Y-%m-%dT%H:%M:%S") + (f".{t.microsecond:06d}" if t.microsecond else "") + "Z"
