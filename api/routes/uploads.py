"""Uploads of a plan's mission to a vehicle, recorded in the plan's session log."""
from __future__ import annotations

from fastapi import APIRouter, Depends
from fastapi.concurrency import run_in_threadpool

from gcs.errors import GcsError
from gcs.plan import Plan
from gcs.session.recorder import UploadOptions, record_upload

from ..auth import require
from ..deps import PlanRowDep, SettingsDep, StoreDep, UploadsDep
from ..errors import error_body, status_of
from ..schemas import UploadCreate, UploadPublic

router = APIRouter(prefix="/v1/plans/{plan_id}/uploads", tags=["uploads"])


@router.post("", status_code=201, response_model=UploadPublic, dependencies=[Depends(require("operator"))])
async def create_upload(body: UploadCreate, row: PlanRowDep, store: StoreDep, uploads: UploadsDep,
                        settings: SettingsDep) -> UploadPublic:
    opts = UploadOptions(connect=body.connect, arc_mode=body.arc_mode, fence=body.fence, start=body.start,
                         verify=body.verify, profile=body.profile, track_s=min(body.track_s, settings.max_track_s),
                         timeout_s=settings.link_timeout_s)
    store.claim_upload(row.id)
    try:
        # The link blocks on sockets with bounded timeouts: run it on an upload thread.
        done = await uploads.run(record_upload, store.session_path(row.id), Plan.model_validate(row.plan), opts)
    except GcsError as err:
        await run_in_threadpool(store.add_upload, row.id, False,
                                {**error_body(err), "status": status_of(err)})
        raise
    finally:
        store.release_upload(row.id)
    doc = done.to_dict()
    doc.pop("id", None)
    upload_id, created = await run_in_threadpool(store.add_upload, row.id, True, doc)
    return UploadPublic.model_validate({**doc, "id": upload_id, "plan_id": row.id, "created": created, "ok": True})


@router.get("", response_model=list[UploadPublic], dependencies=[Depends(require("viewer"))])
def list_uploads(row: PlanRowDep, store: StoreDep) -> list[UploadPublic]:
    return [UploadPublic.model_validate({"plan_id": row.id, **u}) for u in store.list_uploads(row.id)]
