"""Plan document: the output contract every consumer (mission builder, API, plots, logs) reads.

Keep these names; add optional fields only. Local-frame geometry is in the plan's
own units (metres for wgs84 scenarios), angles in radians counter-clockwise from +x.
Geographic copies (`*_latlon`, degrees) are filled for every plan, since every plan
has a frame that places it on the Earth (see `frame`).

Every part is a frozen pydantic model. Optional fields that are unset are omitted when
a document is serialised (`_Doc`'s serializer, so `model_dump`, `model_dump_json` and
FastAPI responses all agree), so adding a field does not change older plans; an older
plan that carries explicit nulls still parses. `python -m gcs.plan` prints the JSON
Schema (kept in docs/plan-schema.json).
"""
from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_serializer
from typing_extensions import TypedDict

from gcs.vehicle import VehicleLimits

Point = tuple[float, float]
LatLon = tuple[float, float]
Turn = Literal["L", "R"]


class _Doc(BaseModel):
    # extra="allow": a document written by a newer gcs keeps its new fields when read here.
    model_config = ConfigDict(extra="allow", frozen=True)

    @model_serializer(mode="wrap")
    def _omit_unset(self, handler):
        return {k: v for k, v in handler(self).items() if v is not None}


class ArcSegment(_Doc):
    type: Literal["arc"] = "arc"
    start: Point
    end: Point
    center: Point
    radius: float
    turn: Turn
    length: float
    start_heading: float
    end_heading: float
    t_start: float = Field(description="planned time at the segment start, s")
    t_end: float
    role: str = Field("path", description="'start-turn', 'airspace', 'path', 'end-turn' (the second arc of a C C ending), 'hold' (a delay, at the start) or 'exit'")
    airspace: str | None = Field(None, description="name of the airspace this arc wraps")
    start_latlon: LatLon | None = None
    end_latlon: LatLon | None = None
    center_latlon: LatLon | None = None
    radius_m: float | None = Field(None, description="radius on the ground, metres")
    ell: int | None = Field(None, description="the paper's l-index of this arc; None after the intercept")
    ground_speed_start_mps: float | None = Field(None, description="in wind: ground speed at the start, m/s")
    ground_speed_end_mps: float | None = Field(None, description="in wind: ground speed at the end, m/s")


class LineSegment(_Doc):
    type: Literal["line"] = "line"
    start: Point
    end: Point
    length: float
    heading: float
    t_start: float
    t_end: float
    role: str = "path"
    start_latlon: LatLon | None = None
    end_latlon: LatLon | None = None
    ell: int | None = Field(None, description="the paper's l-index of this straight; None after the intercept")
    ground_speed_start_mps: float | None = Field(None, description="in wind: ground speed along the line, m/s")
    ground_speed_end_mps: float | None = None


Segment = ArcSegment | LineSegment


class Intercept(_Doc):
    time_s: float
    x: float
    y: float
    lat: float
    lon: float


class Origin(_Doc):
    lat: float
    lon: float
    alt_m: float = 0.0


class FrameDoc(_Doc):
    kind: Literal["projected", "local"]
    proj: str = Field(description="PROJ definition of the plane the segments live in")
    origin: Origin = Field(description="lat, lon (degrees) and alt_m of the plane's origin")
    unit_m: float = Field(1.0, description="metres per plane unit")


# --- context: the pursuer, target and airspaces as planned -----------------------

class PursuerDoc(_Doc):
    """Start pose and limits in plane units and as given. For wgs84 plans `speed` is the
    ground speed times the path's mean scale factor."""

    x: float
    y: float
    theta: float
    speed: float
    min_turn_radius: float
    lat: float
    lon: float
    alt_m: float
    heading_deg: float
    speed_mps: float
    min_turn_radius_m: float


class TargetDoc(_Doc):
    """The target's planar straight-line model (for wgs84 plans the secant through its
    geodesic position at the intercept) and its input."""

    x: float
    y: float
    theta: float
    speed: float
    lat: float
    lon: float
    heading_deg: float
    speed_mps: float


class WindDoc(_Doc):
    """The steady wind a plan was made for (docs/planner.md "Wind"); absent in still air.

    Paths are ground lines and circles timed at the ground speed the wind triangle gives on
    each course; every ground circle has at least `turn_radius` (the enlarged radius)."""

    speed: float = Field(description="wind speed as planned, plane units/s (scaled like the pursuer's speed)")
    toward: float = Field(description="where it blows to, radians counter-clockwise from +x in the plane")
    speed_mps: float
    from_deg: float = Field(description="compass direction it blows from, degrees")
    airspeed_mps: float = Field(description="the pursuer's true airspeed")
    ground_speed_min_mps: float = Field(description="airspeed - wind: flying straight upwind")
    ground_speed_max_mps: float = Field(description="airspeed + wind: flying straight downwind")
    turn_radius: float = Field(description="smallest ground circle planned, plane units")
    turn_radius_m: float
    radius_rule: str = Field(description="how turn_radius follows from the still-air minimum")


class AirspaceDoc(_Doc):
    name: str
    x: float
    y: float
    clearance_radius: float = Field(description="radius the path keeps clear of (radius plus margin)")
    tour_radius: float = Field(description="radius of the circle a tour path wraps")
    radius: float = Field(description="the airspace's own radius, plane units")
    lat: float
    lon: float
    radius_m: float
    margin_m: float


# --- what the planner did ---------------------------------------------------------

class Delay(_Doc):
    needed: bool = True
    delay_s: float
    shortest_length: float
    hold_length: float
    absorbed_by: str
    segment_kinds: list[str]
    full_turns: int
    extra_angle_rad: float
    turn: Turn


class Loiter(_Doc):
    center: Point
    radius: float
    turn: Turn
    center_latlon: LatLon
    radius_m: float


class ExitLeg(_Doc):
    available: bool
    length: float | None = None
    turned_deg: float | None = None
    loiter: Loiter | None = None
    reason: str | None = Field(None, description="why no exit leg is available")


class NlpCheck(_Doc):
    """IPOPT cross-check of the geometric solution (`status` "skipped" with `reason` for a zero-length path)."""

    status: str
    reason: str | None = None
    success: bool | None = None
    iterations: int | None = None
    solve_s: float | None = None
    max_relative_difference: float | None = None
    constraint_violation: float | None = None
    f_nlp: float | None = None
    f_geometric: float | None = None
    note: str | None = None


class SearchStats(_Doc):
    grid_points: int
    evaluations: int
    notes: list[str] = Field(default_factory=list)


class Solver(_Doc):
    nlp: NlpCheck
    search: SearchStats
    timings: dict[str, float] = Field(default_factory=dict, description="wall-clock seconds per stage")


class GeoIteration(_Doc):
    time_s: float
    endpoint_miss_m: float
    timing_residual_s: float


class GeodesicCheck(_Doc):
    """The ellipsoid correction's residuals and the check of the lat/lon track (wgs84 plans)."""

    iterations: int
    history: list[GeoIteration]
    endpoint_miss_m: float
    timing_residual_s: float
    max_line_deviation_m: float
    max_scale_error: float
    line_deviation_limit_m: float
    ok: bool
    failures: list[str] = Field(default_factory=list)
    min_clearance_m: dict[str, float] = Field(default_factory=dict)
    vertices: int


class Verification(_Doc):
    """The independent verifier's report (gcs.planning.verify)."""

    ok: bool
    failures: list[str] = Field(default_factory=list)
    start_position_error: float = 0.0
    start_heading_error: float = 0.0
    max_position_gap: float = 0.0
    max_heading_gap: float = 0.0
    max_integration_error: float = 0.0
    min_turn_radius: float | None = None
    min_clearance: float | None = None
    clearance: dict[str, float] = Field(default_factory=dict)
    intercept_miss: float = 0.0
    timing_error_s: float = 0.0
    pursuer_length: float = 0.0
    tolerance: float = 0.0
    geodesic: GeodesicCheck | None = None


class Geometry(TypedDict):
    type: Literal["Point", "LineString", "Polygon", "MultiLineString", "MultiPolygon"]
    coordinates: list[Any]


class Feature(TypedDict):
    type: Literal["Feature"]
    properties: dict[str, Any]
    geometry: Geometry


class FeatureCollection(TypedDict):
    """GeoJSON (RFC 7946): pursuer, target, airspace, intercept, exit and start features by `properties.role`.

    Lines and polygons that cross the antimeridian are cut there (MultiLineString, MultiPolygon)."""

    type: Literal["FeatureCollection"]
    features: list[Feature]


class Plan(_Doc):
    status: str = Field(description="'ok', or an error code with `reason`")
    reason: str | None = None
    mode: Literal["avoid", "tour"] | None = None
    route: str | None = Field(None, description="paper-style route, e.g. 'RS+RS+LS+S_T'")
    intercept: Intercept | None = None
    pursuer_length: float | None = None
    target_length: float | None = None
    f: float | None = Field(None, description="pursuer_length + target_length (the paper's objective)")
    lengths: list[float] | None = Field(None, description="the paper's l-vector, 3n+4 entries")
    segments: list[Segment] = Field(default_factory=list)
    frame: FrameDoc | None = None
    geojson: FeatureCollection | None = None
    solver: Solver | None = None
    verification: Verification | None = None
    # Context a consumer needs without re-reading the scenario.
    pursuer: PursuerDoc | None = None
    target: TargetDoc | None = None
    airspaces: list[AirspaceDoc] | None = Field(None, description="as planned: centre, radius, inflated radius")
    delay: Delay | None = Field(None, description="present when the intercept needed a delay")
    exit: ExitLeg | None = Field(None, description="exit leg past the intercept and the loiter it ends on")
    scenario: dict[str, Any] | None = Field(None, description="the validated scenario as received")
    limits: VehicleLimits | None = Field(
        None, description="the vehicle limits the plan was made for (airspace arcs on storable loiter radii)")
    wind: WindDoc | None = Field(None, description="the steady wind planned for; absent in still air")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def name(self) -> str | None:
        """The scenario's name, if it has one."""
        return (self.scenario or {}).get("name")


def schema() -> dict:
    """JSON Schema of the plan document (what a plan may contain when read)."""
    return Plan.model_json_schema()


def schema_text() -> str:
    return json.dumps(schema(), indent=1, sort_keys=True) + "\n"


if __name__ == "__main__":  # python -m gcs.plan > docs/plan-schema.json
    import sys
    sys.stdout.write(schema_text())
