"""Request (XCreate) and response (XPublic) bodies."""
from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator
from pydantic_core import PydanticCustomError

from gcs.plan import Plan
from gcs.scenario import GeoScenario, LocalScenario

_ZONES = Field(None, description="a zone file (GeoJSON or ED-269 JSON, as `gcs plan --zones` reads it) whose "
               "zones join the airspaces; not part of the scenario the plan echoes")


class GeoPlanCreate(GeoScenario):
    zones: Any = _ZONES


class LocalPlanCreate(LocalScenario):
    zones: Any = _ZONES


def _frame_of(v: Any) -> str:
    return v.get("frame", "wgs84") if isinstance(v, dict) else getattr(v, "frame", "wgs84")


# The body of POST /v1/plans is a scenario exactly as `gcs plan` reads it, and optionally the
# `zones` member `gcs plan --zones FILE` takes from a file (api/routes/plans.py imports it).
PlanCreate = Annotated[
    Union[Annotated[GeoPlanCreate, Tag("wgs84")], Annotated[LocalPlanCreate, Tag("local")]],
    Discriminator(_frame_of, custom_error_type="frame", custom_error_message="frame must be 'wgs84' or 'local'"),
]


class PlanPublic(Plan):
    id: str
    created: float = Field(description="Unix time the plan was stored")


class PlanSummary(BaseModel):
    id: str
    created: float
    name: str | None
    status: str
    route: str | None
    intercept_time_s: float | None


class PlanList(BaseModel):
    items: list[PlanSummary]
    total: int
    offset: int
    limit: int


class MissionPublic(BaseModel):
    model_config = ConfigDict(extra="allow")
    arc_mode: str
    profile: str
    items: list[dict[str, Any]]
    report: list[str]


CONNECT_REFUSED = ("connection strings are not accepted over HTTP: name a configured vehicle "
                   '("vehicle": "NAME", see GET /v1/vehicles); the operator configures one with '
                   "gcs serve --vehicle NAME=URL")


class UploadCreate(BaseModel):
    # strict: "start": "on" or "track_s": "7" is a 422, not true or 7 (a JSON int for a float is fine)
    model_config = ConfigDict(extra="forbid", strict=True)
    vehicle: str = Field(description="name of a configured vehicle (GET /v1/vehicles)", examples=["plane1"],
                         min_length=1, max_length=64)
    arc_mode: Literal["loiter", "waypoints"] = "loiter"
    fence: bool = False
    start: bool = False
    verify: bool = True
    profile: Literal["ardupilot-plane", "generic"] = "ardupilot-plane"
    track_s: float = Field(0.0, ge=0, le=3600,
                           description="with start: record the flight this long (or until the last item)")

    @model_validator(mode="before")
    @classmethod
    def _no_connect(cls, data: Any) -> Any:
        if isinstance(data, dict) and "connect" in data:
            raise PydanticCustomError("connect_refused", CONNECT_REFUSED)
        return data


class VehiclePublic(BaseModel):
    name: str
    description: str = ""


class UploadPublic(BaseModel):
    model_config = ConfigDict(extra="allow")
    id: int
    plan_id: str
    created: float
    ok: bool
    state: Literal["started", "interrupted", "done", "failed"] = Field(
        description="started: in progress (ok is false until it ends); interrupted: the service stopped "
                    "before it ended (the vehicle may hold the mission, or be flying it)")
    vehicle: str | None = None
    items_acked: int | None = None
    retries: int | None = None
    duration_s: float | None = None
    verified: bool | None = None
    started: bool | None = None
    report: list[str] = Field(default_factory=list)
    track: dict[str, Any] | None = None


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    plans: int
