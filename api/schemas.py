"""Request (XCreate) and response (XPublic) bodies."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from gcs.errors import LinkError
from gcs.plan import Plan
from gcs.scenario import Scenario

# The body of POST /v1/plans is a scenario exactly as `gcs plan` reads it.
PlanCreate = Scenario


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


class UploadCreate(BaseModel):
    # strict: "start": "on" or "track_s": "7" is a 422, not true or 7 (a JSON int for a float is fine)
    model_config = ConfigDict(extra="forbid", strict=True)
    connect: str = Field(description="pymavlink connection string, e.g. udpout:127.0.0.1:14550",
                         examples=["udpout:127.0.0.1:14550"], max_length=200)
    arc_mode: Literal["loiter", "waypoints"] = "loiter"
    fence: bool = False
    start: bool = False
    verify: bool = True
    profile: Literal["ardupilot-plane", "generic"] = "ardupilot-plane"
    track_s: float = Field(0.0, ge=0, le=3600,
                           description="with start: record the flight this long (or until the last item)")

    @field_validator("connect")
    @classmethod
    def _connect(cls, v: str) -> str:
        # The link's own parser decides, so the API and `gcs upload` accept the same strings.
        from gcs.mavlink.link import parse_url
        try:
            parse_url(v)
        except LinkError as err:
            raise ValueError(err.reason) from None
        return v


class UploadPublic(BaseModel):
    model_config = ConfigDict(extra="allow")
    id: int
    plan_id: str
    created: float
    ok: bool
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
