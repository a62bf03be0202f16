"""Live interceptions: start one on a configured vehicle, post observations, watch it (state, SSE), abort.

Running sessions live in the process (`app.state.intercepts`); every one is also a row
of the service's index (api/store.py: state, plans, log path), saved whenever its phase,
re-plan count or error changes, so they are listed and read after a restart. A row
whose last phase was not final, that no session here is running and whose log no other
server process is writing was interrupted (the service stopped). Each session's MCAP log is DATA_DIR/intercepts/ID.mcap and replays
with `gcs replay`.
"""
from __future__ import annotations

import asyncio
import json
import threading
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Depends, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.errors import NotFoundError, TooManyRequestsError
from gcs.live.loop import LoopOptions
from gcs.live.observations import Observation
from gcs.live.session import LiveSession
from gcs.scenario import GeoZone, MAX_AIRSPACES
from gcs.session.log import being_written

from ..auth import require
from ..deps import SettingsDep, StoreDep
from ..store import Store

router = APIRouter(prefix="/v1/intercepts", tags=["intercepts"])
MAX_SESSIONS = 4
MAX_BATCH = 1000
FINAL = ("intercept", "timeout", "aborted", "failed")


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
    final_threshold_m: float | None = Field(None, gt=0, le=100000)
    min_interval_s: float = Field(8.0, gt=0, le=3600)
    timeout_s: float = Field(900.0, gt=0, le=86400)
    fence: bool = True
    wind: bool = Field(True, description="plan in the wind the vehicle reports (WIND), when it reports one")
    abort: Literal["loiter", "rtl"] = Field("loiter", description="what an abort leaves the vehicle doing: a loiter "
                                            "clear of every airspace, or RTL when the way home is clear")
    loiter_radius_m: float | None = Field(None, ge=1, le=10000, description="the abort loiter's radius "
                                          "(default min_turn_radius_m)")


class AbortRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    action: Literal["loiter", "rtl"] | None = Field(None, description="override the session's abort option")


class InterceptCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    vehicle: str = Field(min_length=1, max_length=64, description="name of a configured vehicle")
    target: TargetSpec
    airspaces: list[GeoZone] = Field(default_factory=list, max_length=MAX_AIRSPACES)
    mode: Literal["avoid", "tour"] = "avoid"
    options: InterceptOptions = Field(default_factory=InterceptOptions)


def _registry(request: Request) -> Intercepts:
    return request.app.state.intercepts


Registry = Annotated[Intercepts, Depends(_registry)]


def _session(registry: Intercepts, intercept_id: str) -> LiveSession:
    s = registry.sessions.get(intercept_id)
    if s is None:
        raise NotFoundError(f"no intercept {intercept_id!r} is running here")
    return s


def _log(s: LiveSession, data_dir) -> str | None:
    """The session's log path relative to the data dir."""
    return str(s.log.relative_to(data_dir)) if s.log else None


def _live(s: LiveSession, data_dir) -> dict[str, Any]:
    return {**s.state(), "created": s.created, "log": _log(s, data_dir)}


def _saver(store: Store, data_dir):
    def save(s: LiveSession) -> None:
        store.save_intercept(s.id, s.created, s.vehicle, s.state(), s.plans, _log(s, data_dir))
    return save


def _interrupted(row: dict, registry: Intercepts, data_dir) -> bool:
    """Left unfinished by a service that stopped: not final, not running here, and its log not being
    written by another server process sharing the data dir."""
    return row["phase"] not in FINAL and row["id"] not in registry.sessions and not (
        row.get("log") and being_written(data_dir / row["log"]))


def _stored(store: Store, registry: Intercepts, intercept_id: str, data_dir) -> tuple[dict, list]:
    state, plans = store.get_intercept(intercept_id)
    if _interrupted(state, registry, data_dir):
        state = {**state, "phase": "interrupted", "reason": f"the service stopped while it was {state['phase']}"}
    return state, plans


@router.post("", status_code=201, dependencies=[Depends(require("operator"))])
def create_intercept(body: InterceptCreate, registry: Registry, settings: SettingsDep,
                     store: StoreDep) -> dict[str, Any]:
    vehicle = settings.vehicle(body.vehicle)
    if vehicle is None:
        names = ", ".join(v.name for v in settings.vehicles) or "none is configured"
        raise RequestValidationError([{"loc": ("body", "vehicle"), "type": "value_error",
                                       "msg": f"no vehicle named {body.vehicle!r}; configured: {names}"}])
    o = body.options
    opts = LoopOptions(min_turn_radius_m=o.min_turn_radius_m, speed_mps=o.speed_mps, threshold_m=o.threshold_m,
                       final_threshold_m=o.final_threshold_m, min_interval_s=o.min_interval_s, timeout_s=o.timeout_s, fence=o.fence, mode=body.mode,
                       wind=o.wind, abort=o.abort, loiter_radius_m=o.loiter_radius_m,
                       **vehicle.airframe())  # the configured vehicle's, never the client's
    with registry.lock:
        if registry.running() >= MAX_SESSIONS:
            raise TooManyRequestsError(f"{MAX_SESSIONS} interceptions are running; abort one first")
        s = LiveSession(vehicle.connect, [a.model_dump(exclude_none=True) for a in body.airspaces], opts,
                        adsb_icao=int(body.target.adsb_icao, 16) if body.target.adsb_icao else None,
                        first=body.target.observation, vehicle=vehicle.name, label=f"vehicle {vehicle.name!r}",
                        upload_deadline_s=settings.upload_deadline_s, on_change=_saver(store, settings.data_dir))
        s.log = settings.data_dir / "intercepts" / f"{s.id}.mcap"
        s.on_change(s)  # the row exists before the 201
        registry.sessions[s.id] = s.start()
    return _live(s, settings.data_dir)


@router.get("", dependencies=[Depends(require("viewer"))])
def list_intercepts(store: StoreDep, registry: Registry, settings: SettingsDep,
                    offset: Annotated[int, Query(ge=0, le=2**62)] = 0,
                    limit: Annotated[int, Query(ge=1, le=100)] = 20) -> dict[str, Any]:
    """Every interception the index holds, oldest first (summaries: phase, re-plans, log path)."""
    total, items = store.list_intercepts(offset, limit)
    for it in items:
        if _interrupted(it, registry, settings.data_dir):
            it["phase"] = "interrupted"
    return {"items": items, "total": total, "offset": offset, "limit": limit}


@router.get("/{intercept_id}", dependencies=[Depends(require("viewer"))])
def get_intercept(intercept_id: str, registry: Registry, store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    s = registry.sessions.get(intercept_id)
    return _live(s, settings.data_dir) if s is not None else _stored(store, registry, intercept_id,
                                                                     settings.data_dir)[0]


@router.get("/{intercept_id}/plans", dependencies=[Depends(require("viewer"))])
def get_intercept_plans(intercept_id: str, registry: Registry, store: StoreDep) -> list[dict[str, Any]]:
    """Every mission's plan, in order: index, reason, loop-clock time it became active, the plan document."""
    s = registry.sessions.get(intercept_id)
    return list(s.plans) if s is not None else store.get_intercept(intercept_id)[1]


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
def abort_intercept(intercept_id: str, registry: Registry,
                    body: Annotated[AbortRequest | None, Body()] = None) -> dict[str, Any]:
    """Stop the loop and leave the vehicle loitering clear of every airspace, or in RTL (the session's
    `abort` option unless `action` says otherwise); the state says what was done once it ends."""
    s = _session(registry, intercept_id)
    s.abort(body.action if body is not None else None)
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
