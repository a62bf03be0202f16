"""Live interceptions: start one on a configured vehicle, post observations, watch it (state, SSE), abort.

Sessions live in the process (`app.state.intercepts`); each one's MCAP log is
DATA_DIR/intercepts/ID.mcap and replays with `gcs replay`.
"""
from __future__ import annotations

import asyncio
import json
import threading
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Depends, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.errors import NotFoundError, TooManyRequestsError
from gcs.live.loop import LoopOptions
from gcs.live.observations import Observation
from gcs.live.session import LiveSession
from gcs.scenario import GeoAirspace, MAX_AIRSPACES

from ..auth import require
from ..deps import SettingsDep

router = APIRouter(prefix="/v1/intercepts", tags=["intercepts"])
MAX_SESSIONS = 4
MAX_BATCH = 1000


class Intercepts:
    """The service's live sessions; `close` aborts those still running (at shutdown)."""

    def __init__(self):
        self.sessions: dict[str, LiveSession] = {}
        self.lock = threading.Lock()

    def running(self) -> int:
        return sum(1 for s in self.sessions.values() if not s.done)

    def close(self) -> None:
        for s in list(self.sessions.values()):
            s.abort()
        for s in list(self.sessions.values()):
            if s.thread.ident is not None:
                s.thread.join(timeout=10)


class TargetSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    adsb_icao: str | None = Field(None, pattern=r"^[0-9A-Fa-f]{1,6}$", description="24-bit ICAO address, hex")
    observation: Observation | None = Field(None, description="a first fix; more by POST .../observations")

    @model_validator(mode="after")
    def _one(self):
        if (self.adsb_icao is None) == (self.observation is None):
            raise ValueError("give exactly one of adsb_icao and observation")
        return self


class InterceptOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    min_turn_radius_m: float = Field(100.0, ge=1, le=100000)
    speed_mps: float | None = Field(None, ge=0.1, le=1000)
    threshold_m: float | None = Field(None, gt=0, le=100000)
    min_interval_s: float = Field(8.0, gt=0, le=3600)
    timeout_s: float = Field(900.0, gt=0, le=86400)
    fence: bool = True


class InterceptCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    vehicle: str = Field(min_length=1, max_length=64, description="name of a configured vehicle")
    target: TargetSpec
    airspaces: list[GeoAirspace] = Field(default_factory=list, max_length=MAX_AIRSPACES)
    mode: Literal["avoid", "tour"] = "avoid"
    options: InterceptOptions = Field(default_factory=InterceptOptions)


def _registry(request: Request) -> Intercepts:
    return request.app.state.intercepts


Registry = Annotated[Intercepts, Depends(_registry)]


def _session(registry: Intercepts, intercept_id: str) -> LiveSession:
    s = registry.sessions.get(intercept_id)
    if s is None:
        raise NotFoundError(f"no intercept {intercept_id!r}")
    return s


@router.post("", status_code=201, dependencies=[Depends(require("operator"))])
def create_intercept(body: InterceptCreate, registry: Registry, settings: SettingsDep) -> dict[str, Any]:
    vehicle = settings.vehicle(body.vehicle)
    if vehicle is None:
        names = ", ".join(v.name for v in settings.vehicles) or "none is configured"
        raise RequestValidationError([{"loc": ("body", "vehicle"), "type": "value_error",
                                       "msg": f"no vehicle named {body.vehicle!r}; configured: {names}"}])
    o = body.options
    opts = LoopOptions(min_turn_radius_m=o.min_turn_radius_m, speed_mps=o.speed_mps, threshold_m=o.threshold_m,
                       min_interval_s=o.min_interval_s, timeout_s=o.timeout_s, fence=o.fence, mode=body.mode)
    with registry.lock:
        if registry.running() >= MAX_SESSIONS:
            raise TooManyRequestsError(f"{MAX_SESSIONS} interceptions are running; abort one first")
        s = LiveSession(vehicle.connect, [a.model_dump(exclude_none=True) for a in body.airspaces], opts,
                        adsb_icao=int(body.target.adsb_icao, 16) if body.target.adsb_icao else None,
                        first=body.target.observation, vehicle=vehicle.name, label=f"vehicle {vehicle.name!r}",
                        upload_deadline_s=settings.upload_deadline_s)
        s.log = settings.data_dir / "intercepts" / f"{s.id}.mcap"
        registry.sessions[s.id] = s.start()
    return s.state()


@router.get("/{intercept_id}", dependencies=[Depends(require("viewer"))])
def get_intercept(intercept_id: str, registry: Registry) -> dict[str, Any]:
    return _session(registry, intercept_id).state()


@router.post("/{intercept_id}/observations", status_code=202, dependencies=[Depends(require("operator"))])
def post_observations(intercept_id: str, body: Annotated[Observation | list[Observation], Body()],
                      registry: Registry) -> dict[str, int]:
    s = _session(registry, intercept_id)
    batch = body if isinstance(body, list) else [body]
    if len(batch) > MAX_BATCH:
        raise RequestValidationError([{"loc": ("body",), "type": "value_error",
                                       "msg": f"at most {MAX_BATCH} observations at a time, got {len(batch)}"}])
    return {"queued": s.observe(batch)}


@router.post("/{intercept_id}/abort", status_code=202, dependencies=[Depends(require("operator"))])
def abort_intercept(intercept_id: str, registry: Registry) -> dict[str, Any]:
    s = _session(registry, intercept_id)
    s.abort()
    return s.state()


@router.get("/{intercept_id}/events", dependencies=[Depends(require("viewer"))])
async def intercept_events(intercept_id: str, registry: Registry) -> StreamingResponse:
    """Server-sent events: `state` on every change, `position` (vehicle and target), `end`."""
    s = _session(registry, intercept_id)

    async def stream():
        seq = 0
        while True:
            for e in s.events_since(seq):
                seq = e["seq"]
                yield f"id: {seq}\nevent: {e['event']}\ndata: {json.dumps(e['data'], default=str)}\n\n"
                if e["event"] == "end":
                    return
            await asyncio.sleep(0.2)

    return StreamingResponse(stream(), media_type="text/event-stream")
