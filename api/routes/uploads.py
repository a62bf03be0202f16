"""Uploads of a plan's mission to a configured vehicle, recorded in the index and the plan's session log.

`POST /v1/plans/{id}/uploads` answers 202 with the upload (state "started") once it has a
slot and its write-ahead row; the upload goes on in the background. `GET /v1/uploads/{id}`
is its state and, when it has ended, its outcome; `GET /v1/uploads/{id}/events` streams
what it does as server-sent events.
"""
from __future__ import annotations

import asyncio
import json
import logging
import time
import weakref
from typing import Annotated, Any, AsyncIterator

from fastapi import APIRouter, Depends, Header, Path, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse

from gcs.errors import GcsError
from gcs.plan import Plan
from gcs.session.recorder import UploadOptions, record_upload

from ..auth import require
from ..config import Settings
from ..deps import PlanRowDep, SettingsDep, StoreDep, UploadsDep
from ..errors import body, error_body, status_of
from ..schemas import UploadCreate, UploadPublic
from ..store import Store
from ..uploading import Event, LiveUpload

log = logging.getLogger("gcs.api")
router = APIRouter(tags=["uploads"])
UploadId = Annotated[int, Path(ge=1, le=2**62, description="upload id")]
KEEPALIVE_S = 15.0  # a comment line this often keeps idle proxies from closing the stream


def _options(body_: UploadCreate, settings: Settings) -> UploadOptions:
    vehicle = settings.vehicle(body_.vehicle)
    if vehicle is None:
        names = ", ".join(v.name for v in settings.vehicles)
        msg = (f"no vehicle named {body_.vehicle!r}; configured: {names}" if names else
               f"no vehicle named {body_.vehicle!r}: none is configured (gcs serve --vehicle NAME=URL)")
        raise RequestValidationError([{"loc": ("body", "vehicle"), "msg": msg, "type": "value_error"}])
    return UploadOptions(connect=vehicle.connect, vehicle=vehicle.name, arc_mode=body_.arc_mode, fence=body_.fence,
                         start=body_.start, verify=body_.verify, profile=body_.profile,
                         track_s=min(body_.track_s, settings.max_track_s), timeout_s=settings.link_timeout_s,
                         connect_timeout_s=settings.connect_timeout_s, deadline_s=settings.upload_deadline_s,
                         **vehicle.airframe())


def _build(plan: Plan, opts: UploadOptions) -> tuple:
    from gcs.mavlink.session import VehicleSession  # pymavlink: only when uploading
    session = VehicleSession.for_plan(plan, arc_mode=opts.arc_mode, fence=opts.fence, profile=opts.profile,
                                      lim_bank_deg=opts.lim_bank_deg, home_amsl_m=opts.home_amsl_m,
                                      **opts.airframe())
    if session.mission.fallbacks and (plan.limits is None or plan.limits.profile != opts.profile):
        # An uploaded plan is kept as it was planned; say how to plan one whose arcs are all loiters.
        session.mission.report.append(
            f"the plan was not made for the {opts.profile} vehicle's limits: POST /v1/plans?profile={opts.profile} "
            "plans every arc on a radius it stores as a loiter")
    return session.mission, session.built_fence or session.fence  # a Fence keeps its report


@router.post("/v1/plans/{plan_id}/uploads", status_code=202, response_model=UploadPublic,
             dependencies=[Depends(require("operator"))])
async def create_upload(body_: UploadCreate, row: PlanRowDep, store: StoreDep, uploads: UploadsDep,
                        settings: SettingsDep, response: Response) -> UploadPublic:
    opts = _options(body_, settings)
    plan = Plan.model_validate(row.plan)
    # Built before the 202, so a mission the vehicle cannot hold is this request's 422.
    built = await run_in_threadpool(_build, plan, opts)
    store.claim_upload(row.id)  # 409 while this plan has one running
    try:
        uploads.reserve()  # 503 when every slot is taken
    except GcsError:
        store.release_upload(row.id)
        raise
    try:
        # The write-ahead row, committed before the 202 and before the vehicle is contacted.
        started = {"vehicle": opts.vehicle, "options": opts.model_dump(exclude={"connect"}, exclude_none=True)}
        upload_id, created = await run_in_threadpool(store.begin_upload, row.id, started)
    except BaseException:
        uploads.release()
        store.release_upload(row.id)
        raise
    uploads.start(upload_id, row.id, lambda live: _run(live, store, plan, opts, built))
    response.headers["Location"] = f"/v1/uploads/{upload_id}"
    return UploadPublic.model_validate({**started, "id": upload_id, "plan_id": row.id, "created": created,
                                        "ok": False, "state": "started"})


def _run(live: LiveUpload, store: Store, plan: Plan, opts: UploadOptions, built: tuple) -> None:
    """The upload, on its own thread: record it, store its outcome (whatever it is), then publish it."""
    result: dict[str, Any]
    try:
        # The link blocks on sockets with bounded timeouts and an overall deadline.
        done = record_upload(store.session_path(live.plan_id), plan, opts, live.progress, live.position, built)
    except GcsError as err:
        result, ok = {**error_body(err), "status": status_of(err)}, False
    except Exception as err:  # a bug: the client gets its class, the server log the traceback
        log.exception("upload %d of plan %s failed", live.id, live.plan_id)
        result, ok = {**body("internal", f"internal error ({type(err).__name__})"), "status": 500}, False
    else:
        result, ok = done.to_dict(), True
        result.pop("id", None)
    try:
        store.finish_upload(live.id, ok, result)
        public = store.get_upload(live.id)
    except Exception:  # the store closed under a running upload: the service is stopping
        log.exception("upload %d of plan %s: outcome not stored", live.id, live.plan_id)
        public = {**result, "id": live.id, "plan_id": live.plan_id, "ok": ok, "state": "done" if ok else "failed"}
    finally:
        store.release_upload(live.plan_id)
    public.pop("mission", None)  # the mission is at /v1/plans/{id}/mission; events stay small
    public.pop("fence_items", None)
    live.publish("done" if ok else "failed", public)


@router.get("/v1/plans/{plan_id}/uploads", response_model=list[UploadPublic],
            dependencies=[Depends(require("viewer"))])
def list_uploads(row: PlanRowDep, store: StoreDep) -> list[UploadPublic]:
    return [UploadPublic.model_validate(u) for u in store.list_uploads(row.id)]


@router.get("/v1/uploads/{upload_id}", response_model=UploadPublic, dependencies=[Depends(require("viewer"))])
def get_upload(upload_id: UploadId, store: StoreDep) -> UploadPublic:
    return UploadPublic.model_validate(store.get_upload(upload_id))


@router.get("/v1/uploads/{upload_id}/events", response_class=StreamingResponse,
            dependencies=[Depends(require("viewer"))],
            responses={200: {"content": {"text/event-stream": {}},
                             "description": "progress, position, then done or failed (see docs/api.md)"}})
async def upload_events(upload_id: UploadId, store: StoreDep, uploads: UploadsDep, settings: SettingsDep,
                        last_event_id: Annotated[int, Header(ge=0, le=2**62)] = 0) -> StreamingResponse:
    row = await run_in_threadpool(store.get_upload, upload_id)  # 404 first
    uploads.open_stream()  # 503 when too many are open
    live = uploads.live(upload_id)

    async def stream() -> AsyncIterator[str]:
        nonlocal row
        seq, deadline = last_event_id, time.monotonic() + settings.max_stream_s
        if live is None:  # ended long ago, or runs in another worker process: its outcome only
            quiet = time.monotonic()
            while row["state"] == "started":  # the index says when that worker is done
                if time.monotonic() > deadline:
                    yield _sse(Event(seq, "expired", {"after_s": settings.max_stream_s}))
                    return
                if time.monotonic() - quiet > KEEPALIVE_S:
                    quiet = time.monotonic()
                    yield ": keepalive\n\n"
                await asyncio.sleep(1.0)
                row = await run_in_threadpool(store.get_upload, upload_id)
            row.pop("mission", None)
            row.pop("fence_items", None)
            yield _sse(Event(seq + 1, "done" if row["state"] == "done" else "failed", row))
            return
        yield "retry: 2000\n\n"
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                yield _sse(Event(seq, "expired", {"after_s": settings.max_stream_s}))
                return
            events = await live.wait(seq, min(KEEPALIVE_S, left))
            for e in events:
                yield _sse(e)
                seq = e.seq
            if events and events[-1].kind in ("done", "failed"):
                return
            if not events:
                if live.finished:
                    return
                yield ": keepalive\n\n"

    chunks = stream()
    # The slot is given back when the generator goes, however the response ends (a client
    # that leaves before the first byte means the generator never runs its own finally).
    weakref.finalize(chunks, uploads.close_stream)
    return StreamingResponse(chunks, media_type="text/event-stream",
                             headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})


def _sse(e: Event) -> str:
    return f"id: {e.seq}\nevent: {e.kind}\ndata: {json.dumps(e.data, separators=(',', ':'))}\n\n"

