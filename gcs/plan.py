"""Plan document: the output contract every consumer (mission builder, API, plots, logs) reads.

Keep these names; add optional fields only. Local-frame geometry is in the plan's
own units (metres for wgs84 scenarios), angles in radians counter-clockwise from +x.
Geographic copies (`*_latlon`, degrees) are filled for every plan, since every plan
has a frame that places it on the Earth (see `frame`).
"""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Point = tuple[float, float]
LatLon = tuple[float, float]


class _Doc(BaseModel):
    model_config = ConfigDict(extra="allow")


class ArcSegment(_Doc):
    type: Literal["arc"] = "arc"
    start: Point
    end: Point
    center: Point
    radius: float
    turn: Literal["L", "R"]
    length: float
    start_heading: float
    end_heading: float
    t_start: float = Field(description="planned time at the segment start, s")
    t_end: float
    role: str = Field("path", description="'start-turn', 'airspace', 'path', 'hold' (a delay, at the start) or 'exit'")
    airspace: str | None = Field(None, description="name of the airspace this arc wraps")
    start_latlon: LatLon | None = None
    end_latlon: LatLon | None = None
    center_latlon: LatLon | None = None
    radius_m: float | None = Field(None, description="radius on the ground, metres")
    ell: int | None = Field(None, description="the paper's l-index of this arc; None after the intercept")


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


Segment = ArcSegment | LineSegment


class Intercept(_Doc):
    time_s: float
    x: float
    y: float
    lat: float
    lon: float


class FrameDoc(_Doc):
    kind: Literal["projected", "local"]
    proj: str = Field(description="PROJ definition of the plane the segments live in")
    origin: dict[str, float] = Field(description="lat, lon (degrees) and alt_m of the plane's origin")
    unit_m: float = Field(1.0, description="metres per plane unit")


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
    geojson: dict[str, Any] | None = None
    solver: dict[str, Any] | None = None
    verification: dict[str, Any] | None = None
    # Context a consumer needs without re-reading the scenario.
    pursuer: dict[str, Any] | None = Field(
        None, description="start pose and limits in plane units (x, y, theta, speed, min_turn_radius; for wgs84 "
        "plans speed is the ground speed times the path's mean scale factor) and as given (lat, lon, alt_m, "
        "heading_deg, speed_mps, min_turn_radius_m)")
    target: dict[str, Any] | None = Field(
        None, description="the target's planar straight-line model (x, y, theta, speed; for wgs84 plans the secant "
        "through its geodesic position at the intercept) and its input (lat, lon, heading_deg, speed_mps)")
    airspaces: list[dict[str, Any]] | None = Field(None, description="as planned: centre, radius, inflated radius")
    delay: dict[str, Any] | None = Field(None, description="present when the intercept needed a delay")
    exit: dict[str, Any] | None = Field(
        None, description="exit leg past the intercept: length, loiter {center, radius, turn, center_latlon, radius_m}")
    scenario: dict[str, Any] | None = Field(None, description="the validated scenario as received")

    @property
    def ok(self) -> bool:
        return self.status == "ok"
