from __future__ import annotations

from fastapi import APIRouter

from gcs import __version__

from ..deps import StoreDep
from ..schemas import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health)
def healthz(store: StoreDep) -> Health:
    total, _ = store.list_plans(0, 0)
    return Health(status="ok", version=__version__, plans=total)
