"""JSON Schemas of the documents the service returns."""
from __future__ import annotations

from fastapi import APIRouter, Depends

from gcs.plan import schema

from ..auth import require

router = APIRouter(prefix="/v1/schema", tags=["schema"])


@router.get("/plan", response_model=dict, dependencies=[Depends(require("viewer"))])
def plan_schema() -> dict:
    """The plan document (the body of GET /v1/plans/{id} without `id` and `created`); docs/plan-schema.json."""
    return schema()
