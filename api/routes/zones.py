"""Zone files: what a GeoJSON or ED-269 document becomes as scenario airspaces, before planning."""
from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Body, Depends
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, Field

from gcs.zones import import_zones

from ..auth import require

router = APIRouter(prefix="/v1/zones", tags=["zones"])


class ZonesPublic(BaseModel):
    format: str = Field(description="geojson or ed269")
    airspaces: list[dict[str, Any]] = Field(description="scenario airspace entries, as POST /v1/plans takes them")
    notes: list[str] = Field(description="conservative readings and zones left out, each with its path in the file")


@router.post("", response_model=ZonesPublic, dependencies=[Depends(require("planner"))])
async def convert_zones(doc: Any = Body(description="a GeoJSON or ED-269 zone document (docs/zones.md)")
                        ) -> ZonesPublic:
    """The zones a document gives, without planning: the conversion `gcs plan --zones` and the `zones` member of
    POST /v1/plans make, with its notes (which those do not return). Within the request-body limit and the
    import's bounds (2,000 zones, 200,000 positions); a construct it cannot represent is a 422 at its path."""
    zones = await run_in_threadpool(import_zones, doc)
    return ZonesPublic(**zones.to_dict())
