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
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from gcs.errors import ScenarioError

MAX_AIRSPACES = 64
Mode = Literal["avoid", "tour"]


class _Model(BaseModel):
    # Unknown keys (names, notes, the paper's reported figures) are tolerated;
    # NaN and infinity never are. Strict: a number is a JSON number ("7" is refused, 7 for 7.0 is fine).
    model_config = ConfigDict(extra="ignore", allow_inf_nan=False, strict=True)


def _compass(v: float) -> float:
    """Normalise a compass heading into [0, 360)."""
    v = math.fmod(v, 360.0)
    return v + 360.0 if v < 0 else (0.0 if v == 360.0 else v)


class GeoPursuer(_Model):
    name: str | None = None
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
    name: str | None = None
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    heading_deg: float
    speed_mps: float = Field(ge=0, le=1000)

    @field_validator("heading_deg")
    @classmethod
    def _normalise(cls, v: float) -> float:
        return _compass(v)


class GeoAirspace(_Model):
    name: str | None = None
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    radius_m: float = Field(gt=0, le=500000)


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


class LocalAirspace(_Model):
    name: str | None = None
    x: float = Field(ge=-_BIG, le=_BIG)
    y: float = Field(ge=-_BIG, le=_BIG)
    radius: float = Field(gt=0, le=_BIG)


class GeoOrigin(_Model):
    """Where a local-frame scenario sits on the Earth (for missions and maps)."""

    lat: float = Field(0.0, ge=-80, le=80)
    lon: float = Field(0.0, ge=-180, le=180)
    alt_m: float = Field(100.0, ge=0, le=20000)


class _Common(_Model):
    name: str | None = None
    mode: Mode = "avoid"
    time_budget_s: float = Field(2.0, gt=0, le=60, description="planning time budget")
    horizon_s: float | None = Field(None, gt=0, description="latest intercept time considered")

    @model_validator(mode="after")
    def _names(self):
        for i, a in enumerate(self.airspaces):
            if not a.name:
                a.name = f"airspace-{i + 1}"
        return self


class GeoScenario(_Common):
    frame: Literal["wgs84"] = "wgs84"
    pursuer: GeoPursuer
    target: GeoTarget
    airspaces: list[GeoAirspace] = Field(default_factory=list, max_length=MAX_AIRSPACES)
    safety_margin_m: float | None = Field(
        None, ge=0, le=100000,
        description="extra clearance around every airspace; default max(10 m, R_min/15)")
    exit_leg_m: float | None = Field(
        None, ge=0, le=1000000, description="straight leg flown past the intercept; default max(1 km, 4 R_min)")

    def exit_distance(self) -> float:
        if self.exit_leg_m is not None:
            return self.exit_leg_m
        return max(1000.0, 4 * self.pursuer.min_turn_radius_m)

    def margin(self) -> float:
        if self.safety_margin_m is not None:
            return self.safety_margin_m
        return default_margin(self.pursuer.min_turn_radius_m)


class LocalScenario(_Common):
    frame: Literal["local"]
    pursuer: LocalPursuer
    target: LocalTarget
    airspaces: list[LocalAirspace] = Field(default_factory=list, max_length=MAX_AIRSPACES)
    safety_margin: float = Field(0.0, ge=0, description="extra clearance, local units")
    origin: GeoOrigin = Field(default_factory=GeoOrigin)
    unit_m: float = Field(1.0, gt=0, description="metres per local unit, for maps and missions")
    exit_leg: float | None = Field(None, ge=0, description="straight leg past the intercept; default 4 R_min")

    def exit_distance(self) -> float:
        return self.exit_leg if self.exit_leg is not None else 4 * self.pursuer.min_turn_radius

    def margin(self) -> float:
        return self.safety_margin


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
    parts = [str(p) for p in loc if p not in ("wgs84", "local")]
    out = ""
    for p in parts:
        out += f"[{p}]" if p.isdigit() else (("." if out else "") + p)
    return out


def issues_from(err: ValidationError) -> list[tuple[str, str]]:
    return [(_loc(e["loc"]), e["msg"]) for e in err.errors()]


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
