"""Scenario input contract: validation of what an operator or script sends.

Two frames share one planner. ``wgs84`` (the default) takes lat/lon, compass
headings in degrees and SI speeds; ``local`` takes the paper's plane form
(x, y, theta in radians counter-clockwise from +x). Field names are part of the
public contract: keep them.
"""
from __future__ import annotations

import json
import math
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

from pydantic_core import InitErrorDetails, PydanticCustomError

from gcs.errors import ScenarioError

# Zones by the hundred (docs/planner.md "Many zones"): planning time follows the zones within
# reach of the intercept, which the time budget bounds; these bound the input itself.
MAX_AIRSPACES = 1000
MAX_VERTICES = 1000  # per polygon zone
MAX_TOTAL_VERTICES = 20000  # over all polygon zones of a scenario
# A zone counts when its vertical limits meet the flight's band: the pursuer's altitude
# above home, plus or minus this margin (altimetry and the climb/descent of a turn).
VERTICAL_MARGIN_M = 30.0
MAX_NAME = 200  # characters in a name or note
# Bounds that keep every derived number meaningful (docs/api.md "Bounds"): a scenario is
# Earth-sized, turns are at least a millimetre, and speeds are an aircraft's.
MAX_EXTENT_M = 5.0e6
MIN_TURN_RADIUS_M = 1e-3
MIN_SPEED_MPS = 1e-3
MAX_SPEED_MPS = 1000.0
Mode = Literal["avoid", "tour"]


# Keys an example may carry at any level without being a field: a name, a note, the paper's
# reported figures, and anything starting with "_". Every other unknown key is refused at its
# path, so a typo ("wnd", "speed_mph") is never silently dropped.
ANNOTATIONS = frozenset({"name", "note", "paper_reported"})


def annotation(key: Any) -> bool:
    return isinstance(key, str) and (key in ANNOTATIONS or key.startswith("_"))


class _Model(BaseModel):
    # NaN and infinity are refused; strict: a number is a JSON number ("7" is refused, 7 for 7.0 is fine).
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    @model_validator(mode="before")
    @classmethod
    def _drop_annotations(cls, data: Any) -> Any:
        # Annotations that are not fields of this model are dropped before validation (they
        # are still checked for lone surrogates by _Common._text, which sees the raw input).
        if isinstance(data, dict) and any(annotation(k) and k not in cls.model_fields for k in data):
            return {k: v for k, v in data.items() if not (annotation(k) and k not in cls.model_fields)}
        return data


def _encodable(v: str) -> str:
    if any("\ud800" <= c <= "\udfff" for c in v):
        raise PydanticCustomError("surrogate", "contains a lone UTF-16 surrogate (not valid Unicode text)")
    return v


Name = Annotated[str, Field(max_length=MAX_NAME), AfterValidator(_encodable)]


def _error(loc: tuple, kind: str, msg: str, value: Any) -> InitErrorDetails:
    return InitErrorDetails(type=PydanticCustomError(kind, msg), loc=loc, input=value)


def _raise(title: str, errors: list[InitErrorDetails]) -> None:
    # A ValidationError raised inside a validator joins the outer one at these field paths.
    if errors:
        raise ValidationError.from_exception_data(title, errors)


def _text_issues(value: Any, loc: tuple = ()) -> list[InitErrorDetails]:
    """Lone surrogates anywhere in the input, also under keys the model ignores: they cannot be
    written as UTF-8 (session logs, the index), so they are refused at their path."""
    out: list[InitErrorDetails] = []
    if isinstance(value, str):
        try:
            _encodable(value)
        except PydanticCustomError as err:
            out.append(_error(loc, "surrogate", err.message(), value))
    elif isinstance(value, dict):
        for k, v in value.items():
            out += _text_issues(k, loc) + _text_issues(v, loc + (str(k),))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _text_issues(v, loc + (i,))
    return out


def _compass(v: float) -> float:
    """Normalise a compass heading into [0, 360)."""
    v = math.fmod(v, 360.0)
    return v + 360.0 if v < 0 else (0.0 if v == 360.0 else v)


class GeoPursuer(_Model):
    name: Name | None = None
    lat: float = Field(ge=-90, le=90, description="degrees north")
    lon: float = Field(ge=-180, le=180, description="degrees east")
    alt_m: float = Field(100.0, ge=0, le=20000, description="mission altitude above home, metres")
    heading_deg: float = Field(description="compass heading, degrees clockwise from true north")
    # a fixed-wing aircraft: at least 0.1 m/s and a 1 m turn (keeps the numbers meaningful)
    speed_mps: float = Field(ge=0.1, le=1000)
    min_turn_radius_m: float = Field(ge=1.0, le=100000)

    @field_validator("heading_deg")
    @classmethod
    def _normalise(cls, v: float) -> float:
        return _compass(v)


class GeoTarget(_Model):
    name: Name | None = None
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    heading_deg: float
    speed_mps: float = Field(ge=0, le=1000)

    @field_validator("heading_deg")
    @classmethod
    def _normalise(cls, v: float) -> float:
        return _compass(v)


def _in_utc(v: datetime) -> datetime:
    # Years 1 and 9999 with an offset fall off datetime's range once moved to UTC.
    try:
        return v.astimezone(timezone.utc)
    except OverflowError:
        raise PydanticCustomError("datetime_range", "date and time out of range once taken to UTC") from None


UtcTime = Annotated[AwareDatetime, Field(strict=False), AfterValidator(_in_utc)]


class Window(_Model):
    """A time the zone is active: [start, end), UTC (ISO 8601 with an offset)."""

    start: UtcTime
    end: UtcTime

    @model_validator(mode="after")
    def _ordered(self):
        if self.end <= self.start:
            raise PydanticCustomError("window", "end must be after start")
        return self


# Fields added to airspaces after documents were first recorded: left out while unset.
ZONE_OPTIONAL = ("lower_m", "upper_m", "reference", "active")


class _Zone(_Model):
    """What every airspace entry has: a name, vertical limits and when it is active.

    Limits are metres; `reference` "AGL" (the default) takes them relative to home (the
    planner has no terrain model), "AMSL" above mean sea level (the scenario's home_amsl_m
    converts them). No lower limit is the ground, no upper limit is unlimited; no `active`
    list is always active."""

    name: Name | None = None
    lower_m: float | None = Field(None, ge=-1000, le=100000, description="lower limit, metres")
    upper_m: float | None = Field(None, ge=-1000, le=100000, description="upper limit, metres")
    reference: Literal["AGL", "AMSL"] | None = Field(None, description="what the limits are measured from "
                                                     "(AGL: above home; default)")
    active: list[Window] | None = Field(None, max_length=100, description="when the zone is active, UTC")

    @model_validator(mode="after")
    def _band(self):
        if self.lower_m is not None and self.upper_m is not None and self.upper_m < self.lower_m:
            raise PydanticCustomError("limits", "upper_m must not be below lower_m")
        return self

    @model_serializer(mode="wrap")
    def _omit_unset(self, handler):
        return {k: v for k, v in handler(self).items() if not (k in ZONE_OPTIONAL and v is None)}

    @property
    def is_polygon(self) -> bool:
        return False


class GeoAirspace(_Zone):
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    radius_m: float = Field(gt=0, le=500000)


class LatLon(_Model):
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)


def simple_ring(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The ring without a repeated closing vertex; refused unless it is a simple polygon
    (at least 3 distinct vertices, no edge crossing another, a non-zero area)."""
    from shapely.geometry import LinearRing, Polygon

    if len(points) > 1 and points[0] == points[-1]:
        points = points[:-1]
    if len(points) < 3:
        raise PydanticCustomError("polygon", "a polygon needs at least 3 distinct vertices")
    if any(points[i] == points[i - 1] for i in range(len(points))):
        raise PydanticCustomError("polygon", "repeats a vertex (two consecutive vertices are equal)")
    if Polygon(points).convex_hull.area <= 0:
        raise PydanticCustomError("polygon", "has no area (its vertices are on one line)")
    if not LinearRing(points).is_simple:
        raise PydanticCustomError("polygon", "crosses itself (edges of a polygon zone may not intersect)")
    return points


class GeoPolygonAirspace(_Zone):
    """A polygon zone: vertices in order (either sense), edges are geodesics. One outer
    ring; holes are not taken (a zone with a hole is refused by the zone importers)."""

    polygon: list[LatLon] = Field(min_length=3, max_length=MAX_VERTICES + 1)

    @field_validator("polygon")
    @classmethod
    def _simple(cls, v: list[LatLon]) -> list[LatLon]:
        # crossing is judged with longitudes unwrapped around the first vertex (antimeridian)
        lon0 = v[0].lon
        pts = [(p.lat, lon0 + ((p.lon - lon0 + 180.0) % 360.0 - 180.0)) for p in v]
        ring = simple_ring(pts)
        return v[:len(ring)]

    @property
    def is_polygon(self) -> bool:
        return True


def _zone_kind(v: Any) -> str:
    if isinstance(v, dict):
        return "polygon" if "polygon" in v else "circle"
    return "polygon" if getattr(v, "is_polygon", False) else "circle"


GeoZone = Annotated[
    Union[Annotated[GeoAirspace, Tag("circle")], Annotated[GeoPolygonAirspace, Tag("polygon")]],
    Discriminator(_zone_kind),
]


# Local units are free, but not unbounded: beyond these the planner's floating point
# (squares of coordinates, ratios of radii) loses meaning.
_BIG = 1e9


class LocalPursuer(_Model):
    x: float = Field(ge=-_BIG, le=_BIG)
    y: float = Field(ge=-_BIG, le=_BIG)
    theta: float = Field(ge=-1e3, le=1e3, description="radians counter-clockwise from +x")
    speed: float = Field(ge=1 / _BIG, le=_BIG)
    min_turn_radius: float = Field(ge=1 / _BIG, le=_BIG)


class LocalTarget(_Model):
    x: float = Field(ge=-_BIG, le=_BIG)
    y: float = Field(ge=-_BIG, le=_BIG)
    theta: float = Field(ge=-1e3, le=1e3)
    speed: float = Field(ge=0, le=_BIG)


class LocalAirspace(_Zone):
    x: float = Field(ge=-_BIG, le=_BIG)
    y: float = Field(ge=-_BIG, le=_BIG)
    radius: float = Field(gt=0, le=_BIG)


class XY(_Model):
    x: float = Field(ge=-_BIG, le=_BIG)
    y: float = Field(ge=-_BIG, le=_BIG)


class LocalPolygonAirspace(_Zone):
    polygon: list[XY] = Field(min_length=3, max_length=MAX_VERTICES + 1)

    @field_validator("polygon")
    @classmethod
    def _simple(cls, v: list[XY]) -> list[XY]:
        return v[:len(simple_ring([(p.x, p.y) for p in v]))]

    @property
    def is_polygon(self) -> bool:
        return True


LocalZone = Annotated[
    Union[Annotated[LocalAirspace, Tag("circle")], Annotated[LocalPolygonAirspace, Tag("polygon")]],
    Discriminator(_zone_kind),
]


class GeoWind(_Model):
    """A steady wind, as ArduPilot's WIND message and SIM_WIND_DIR give it."""

    speed_mps: float = Field(ge=0, le=100, description="wind speed, m/s")
    from_deg: float = Field(description="compass direction the wind blows from, degrees clockwise from true north")

    @field_validator("from_deg")
    @classmethod
    def _normalise(cls, v: float) -> float:
        return _compass(v)


class LocalWind(_Model):
    speed: float = Field(ge=0, le=_BIG, description="wind speed, local units per second")
    from_theta: float = Field(ge=-1e3, le=1e3, description="where the wind blows from: radians counter-clockwise from +x")


class GeoOrigin(_Model):
    """Where a local-frame scenario sits on the Earth (for missions and maps)."""

    lat: float = Field(0.0, ge=-80, le=80)
    lon: float = Field(0.0, ge=-180, le=180)
    alt_m: float = Field(100.0, ge=0, le=20000)


OMITTED_WHEN_UNSET = frozenset({"allow_no_exit", "wind", "start_time", "home_amsl_m"})


class _Common(_Model):
    name: Name | None = None
    mode: Mode = "avoid"
    time_budget_s: float = Field(2.0, gt=0, le=60, description="planning time budget")
    horizon_s: float | None = Field(None, gt=0, le=1e7, description="latest intercept time considered")
    allow_no_exit: bool | None = Field(
        None, description="plan even when no continuation after the intercept is clear of the airspaces "
        "(the plan then says so); by default such a plan is refused")
    start_time: UtcTime | None = Field(
        None, description="UTC start of the flight (ISO 8601 with an offset): zones not active then are ignored")
    home_amsl_m: float | None = Field(
        None, ge=-500, le=9000, description="home elevation above mean sea level, metres (for AMSL zone limits)")

    @model_validator(mode="before")
    @classmethod
    def _text(cls, data: Any) -> Any:
        if isinstance(data, dict):
            errors = _text_issues(data)
            note = data.get("note")  # free text, not kept, but bounded like names
            if isinstance(note, str) and len(note) > MAX_NAME:
                errors.append(_error(("note",), "string_too_long",
                                     f"String should have at most {MAX_NAME} characters", note))
            _raise("Scenario", errors)
        return data

    @model_serializer(mode="wrap")
    def _omit_new_unset(self, handler):
        # Fields added after documents were first recorded are left out while unset, so
        # the scenario a plan echoes is unchanged for every scenario that does not use them.
        return {k: v for k, v in handler(self).items() if not (k in OMITTED_WHEN_UNSET and v is None)}

    @model_validator(mode="after")
    def _names(self):
        for i, a in enumerate(self.airspaces):
            if not a.name:
                a.name = f"airspace-{i + 1}"
        total = sum(len(a.polygon) for a in self.airspaces if a.is_polygon)
        if total > MAX_TOTAL_VERTICES:
            _raise("Scenario", [_error(("airspaces",), "vertices", f"{total} polygon vertices in all: at most "
                                       f"{MAX_TOTAL_VERTICES} per scenario", total)])
        if self.home_amsl_m is None:
            _raise("Scenario", [_error(("airspaces", i, "reference"), "amsl",
                                       "AMSL limits need the scenario's home_amsl_m (home elevation)", a.reference)
                                for i, a in enumerate(self.airspaces) if a.reference == "AMSL"])
        return self

    def applicable(self) -> tuple[list[int], list[tuple[str, str]]]:
        """The airspaces planned around (indices) and those ignored, as (name, reason).

        A zone is ignored when its vertical limits miss the flight's band (the mission
        altitude above home +- VERTICAL_MARGIN_M; AGL limits are relative to home) or when
        the scenario gives a start_time at which none of its active windows is open."""
        alt = self.altitude_m()
        lo_f, hi_f = alt - VERTICAL_MARGIN_M, alt + VERTICAL_MARGIN_M
        kept, ignored = [], []
        for i, a in enumerate(self.airspaces):
            shift = self.home_amsl_m if a.reference == "AMSL" else 0.0
            lower = -math.inf if a.lower_m is None else a.lower_m - shift
            upper = math.inf if a.upper_m is None else a.upper_m - shift
            band = f"the flight's band {lo_f:g} to {hi_f:g} m above home ({alt:g} m +- {VERTICAL_MARGIN_M:g} m)"
            if upper < lo_f:
                ignored.append((a.name, f"its upper limit ({upper:g} m above home) is below {band}"))
            elif lower > hi_f:
                ignored.append((a.name, f"its lower limit ({lower:g} m above home) is above {band}"))
            elif self.start_time is not None and a.active is not None and \
                    not any(w.start <= self.start_time < w.end for w in a.active):
                ignored.append((a.name, f"not active at the start time {self.start_time.isoformat()}"))
            else:
                kept.append(i)
        return kept, ignored


class GeoScenario(_Common):
    frame: Literal["wgs84"] = "wgs84"
    pursuer: GeoPursuer
    target: GeoTarget
    airspaces: list[GeoZone] = Field(default_factory=list, max_length=MAX_AIRSPACES)
    wind: GeoWind | None = Field(None, description="steady wind; pursuer speed is then true airspeed and heading its "
                                 "ground course")
    safety_margin_m: float | None = Field(
        None, ge=0, le=100000,
        description="extra clearance around every airspace; default max(10 m, R_min/15)")
    exit_leg_m: float | None = Field(
        None, ge=0, le=1000000, description="straight leg flown past the intercept; default max(1 km, 4 R_min)")

    @model_validator(mode="after")
    def _flyable_wind(self):
        _wind_below_airspeed(self.wind and self.wind.speed_mps, self.pursuer.speed_mps, "speed_mps")
        return self

    def exit_distance(self) -> float:
        if self.exit_leg_m is not None:
            return self.exit_leg_m
        return max(1000.0, 4 * self.pursuer.min_turn_radius_m)

    def altitude_m(self) -> float:
        """Mission altitude above home, metres (what a vehicle's limits depend on)."""
        return self.pursuer.alt_m

    def airspeed_mps(self) -> float:
        """The pursuer's speed in m/s: its true airspeed (in wind, speeds are airspeeds)."""
        return self.pursuer.speed_mps

    def margin(self) -> float:
        if self.safety_margin_m is not None:
            return self.safety_margin_m
        return default_margin(self.pursuer.min_turn_radius_m)


class LocalScenario(_Common):
    frame: Literal["local"]
    pursuer: LocalPursuer
    target: LocalTarget
    airspaces: list[LocalZone] = Field(default_factory=list, max_length=MAX_AIRSPACES)
    wind: LocalWind | None = Field(None, description="steady wind in local units")
    safety_margin: float = Field(0.0, ge=0, description="extra clearance, local units")
    origin: GeoOrigin = Field(default_factory=GeoOrigin)
    unit_m: float = Field(1.0, gt=0, description="metres per local unit, for maps and missions")
    exit_leg: float | None = Field(None, ge=0, description="straight leg past the intercept; default 4 R_min")

    @model_validator(mode="after")
    def _flyable_wind(self):
        _wind_below_airspeed(self.wind and self.wind.speed, self.pursuer.speed, "speed")
        return self

    def exit_distance(self) -> float:
        return self.exit_leg if self.exit_leg is not None else 4 * self.pursuer.min_turn_radius

    def margin(self) -> float:
        return self.safety_margin

    def altitude_m(self) -> float:
        """Mission altitude above home, metres (what a vehicle's limits depend on)."""
        return self.origin.alt_m

    def airspeed_mps(self) -> float:
        """The pursuer's speed in m/s: its true airspeed (in wind, speeds are airspeeds)."""
        return self.pursuer.speed * self.unit_m

    @model_validator(mode="after")
    def _earth_sized(self):
        """Local units times unit_m must stay an aircraft's numbers: without this, unit_m 1e300
        overflows in the mission builder and a 1e9 m turn radius densifies into millions of
        waypoints. Compared as value <= bound / unit_m, so nothing here overflows either."""
        u, errors = self.unit_m, []
        p, t = self.pursuer, self.target

        def at_most(loc: tuple, v: float, bound: float, what: str, unit: str = "m") -> None:
            if abs(v) > bound / u:
                errors.append(_error(loc, "extent", f"{abs(v):g} x unit_m {u:g} = {abs(v) * u:.3g} {unit}: {what}", v))

        far = f"the scenario must fit within {MAX_EXTENT_M / 1e3:,.0f} km of the origin"
        lengths = {("pursuer", "x"): p.x, ("pursuer", "y"): p.y, ("target", "x"): t.x, ("target", "y"): t.y,
                   ("pursuer", "min_turn_radius"): p.min_turn_radius, ("safety_margin",): self.safety_margin}
        if self.exit_leg is not None:
            lengths[("exit_leg",)] = self.exit_leg
        for i, a in enumerate(self.airspaces):
            if a.is_polygon:
                for j, v in enumerate(a.polygon):
                    lengths.update({("airspaces", i, "polygon", j, "x"): v.x, ("airspaces", i, "polygon", j, "y"): v.y})
                continue
            lengths.update({("airspaces", i, "x"): a.x, ("airspaces", i, "y"): a.y,
                            ("airspaces", i, "radius"): a.radius})
        for loc, v in lengths.items():
            at_most(loc, v, MAX_EXTENT_M, far)
        at_most(("pursuer", "speed"), p.speed, MAX_SPEED_MPS, f"faster than {MAX_SPEED_MPS:g} m/s", "m/s")
        at_most(("target", "speed"), t.speed, MAX_SPEED_MPS, f"faster than {MAX_SPEED_MPS:g} m/s", "m/s")
        if p.min_turn_radius * u < MIN_TURN_RADIUS_M:
            errors.append(_error(("pursuer", "min_turn_radius"), "extent", f"{p.min_turn_radius:g} x unit_m {u:g} = "
                                 f"{p.min_turn_radius * u:.3g} m: a turn radius is at least 1 mm", p.min_turn_radius))
        if p.speed * u < MIN_SPEED_MPS:
            errors.append(_error(("pursuer", "speed"), "extent", f"{p.speed:g} x unit_m {u:g} = "
                                 f"{p.speed * u:.3g} m/s: the pursuer flies at least {MIN_SPEED_MPS:g} m/s", p.speed))
        _raise("LocalScenario", errors)
        return self


def _wind_below_airspeed(wind: float | None, airspeed: float, field: str) -> None:
    # At W >= Va the aircraft cannot hold every ground course (it is blown backwards on some).
    if wind is not None and wind >= airspeed:
        _raise("Scenario", [_error(("wind", field), "wind_too_strong", f"a {wind:g} wind is at least the pursuer's "
                                   f"airspeed ({airspeed:g}): it could not fly every ground course", wind)])


def default_margin(min_turn_radius_m: float) -> float:
    """Default clearance: ArduPlane tracking at 150 m radius needed about 10 m."""
    return max(10.0, min_turn_radius_m / 15.0)


def _frame_of(v: Any) -> str:
    if isinstance(v, dict):
        return v.get("frame", "wgs84")
    return getattr(v, "frame", "wgs84")


Scenario = Annotated[
    Union[Annotated[GeoScenario, Tag("wgs84")], Annotated[LocalScenario, Tag("local")]],
    Discriminator(_frame_of, custom_error_type="frame",
                  custom_error_message="frame must be 'wgs84' or 'local'"),
]
_ADAPTER: TypeAdapter = TypeAdapter(Scenario)


def _loc(loc: tuple) -> str:
    # Drop the union tag pydantic inserts ("wgs84"/"local") so paths read as the input.
    # (and the zone union's tag, "circle" or "polygon", right after an airspace's index)
    parts = [str(p) for i, p in enumerate(loc) if p not in ("wgs84", "local") and
             not (p in ("circle", "polygon") and i > 0 and isinstance(loc[i - 1], int))]
    out = ""
    for p in parts:
        out += f"[{p}]" if p.isdigit() else (("." if out else "") + p)
    return out


UNKNOWN_FIELD = "unknown field (only name, note, paper_reported and keys starting with _ may be added)"


def issues_from(err: ValidationError) -> list[tuple[str, str]]:
    return [(_loc(e["loc"]), UNKNOWN_FIELD if e["type"] == "extra_forbidden" else e["msg"]) for e in err.errors()]


def parse_scenario(data: Any) -> GeoScenario | LocalScenario:
    """Validate a scenario dict; raise ScenarioError listing every bad field."""
    if not isinstance(data, dict):
        raise ScenarioError([("", "a scenario must be a JSON object")])
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as err:
        raise ScenarioError(issues_from(err)) from None


MAX_INPUT_BYTES = 16 * 1024 * 1024  # scenario and plan files; stdin too


def read_json(path: str | Path) -> Any:
    """A JSON file's content ("-" reads stdin); anything unreadable is a ScenarioError.

    At most MAX_INPUT_BYTES + 1 bytes are read, so /dev/zero or a huge file fails
    at once instead of filling memory.
    """
    name = "stdin" if str(path) == "-" else str(path)
    try:
        if name == "stdin":
            raw = sys.stdin.buffer.read(MAX_INPUT_BYTES + 1)
        else:
            with open(path, "rb") as fh:
                raw = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as err:
        raise ScenarioError([("", f"cannot read {name}: {err.strerror or err}")]) from None
    if len(raw) > MAX_INPUT_BYTES:
        raise ScenarioError([("", f"{name} is larger than {MAX_INPUT_BYTES // 2**20} MiB")])
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise ScenarioError([("", f"{name} is not UTF-8 text (byte {err.start})")]) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ScenarioError([("", f"{name} is not JSON: {err.msg} at line {err.lineno}")]) from None
    except RecursionError:
        raise ScenarioError([("", f"{name} is nested too deeply to be a scenario or plan")]) from None
    except ValueError as err:  # e.g. an integer longer than Python converts
        raise ScenarioError([("", f"{name} is not usable JSON: {err}")]) from None


def load_scenario(path: str | Path) -> GeoScenario | LocalScenario:
    return parse_scenario(read_json(path))


def default_scenario() -> GeoScenario:
    """The embedded Bangladesh case (the README's main job)."""
    text = (Path(__file__).parent / "data" / "bangladesh.json").read_text()
    return parse_scenario(json.loads(text))
