"""Uploads of a plan's mission to a configured vehicle, recorded in the index and the plan's session log."""
from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends
from fastapi.exceptions import RequestValidationError

from gcs.errors import GcsError
from gcs.plan import Plan
from gcs.session.recorder import UploadOptions, record_upload

from ..auth import require
from ..config import Settings
from ..deps import PlanRowDep, SettingsDep, StoreDep, UploadsDep
from ..errors import body, error_body, status_of
from ..schemas import UploadCreate, UploadPublic
from ..store import PlanRow, Store

router = APIRouter(prefix="/v1/plans/{plan_id}/uploads", tags=["uploads"])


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
                         connect_timeout_s=settings.connect_timeout_s, deadline_s=settings.upload_deadline_s)


def _upload(store: Store, row: PlanRow, opts: UploadOptions) -> tuple[int, float, dict[str, Any]]:
    """On an upload thread: the write-ahead row, the recorded upload, its outcome (whatever it is).

    All three run here rather than in the request, so a client that disconnects does not
    leave the row "started" while the link carries on.
    """
    started = {"vehicle": opts.vehicle, "options": opts.model_dump(exclude={"connect"}, exclude_none=True)}
    upload_id, created = store.begin_upload(row.id, started)
    try:
        done = record_upload(store.session_path(row.id), Plan.model_validate(row.plan), opts)
    except GcsError as err:
        store.finish_upload(upload_id, False, {**error_body(err), "status": status_of(err)})
        raise
    except Exception as err:
        store.finish_upload(upload_id, False, {**body("internal", f"internal error ({type(err).__name__})"),
                                               "status": 500})
        raise
    doc = done.to_dict()
    doc.pop("id", None)
    store.finish_upload(upload_id, True, doc)
    return upload_id, created, doc


@router.post("", status_code=201, response_model=UploadPublic, dependencies=[Depends(require("operator"))])
async def create_upload(body_: UploadCreate, row: PlanRowDep, store: StoreDep, uploads: UploadsDep,
                        settings: SettingsDep) -> UploadPublic:
    opts = _options(body_, settings)
    store.claim_upload(row.id)
    try:
        # The link blocks on sockets with bounded timeouts and an overall deadline: an upload thread.
        upload_id, created, doc = await uploads.run(_upload, store, row, opts)
    finally:
        store.release_upload(row.id)
    return UploadPublic.model_validate({**doc, "id": upload_id, "plan_id": row.id, "created": created, "ok": True,
                                        "state": "done", "vehicle": opts.vehicle})


@router.get("", response_model=list[UploadPublic], dependencies=[Depends(require("viewer"))])
def list_uploads(row: PlanRowDep, store: StoreDep) -> list[UploadPublic]:
    return [UploadPublic.model_validate({"plan_id": row.id, **u}) for u in store.list_uploads(row.id)]
