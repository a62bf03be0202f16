"""Dependencies as Annotated aliases, so routes read as typed parameters and tests override them."""
from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Path, Request

from .config import Settings
from .planning import PlanRunner
from .store import PlanRow, Store
from .uploading import BackgroundUploads, UploadRunner


def settings_dep(request: Request) -> Settings:
    return request.app.state.settings


def store_dep(request: Request) -> Store:
    return request.app.state.store


def runner_dep(request: Request) -> PlanRunner:
    return request.app.state.runner


def uploads_dep(request: Request) -> BackgroundUploads:
    return request.app.state.uploads


def renders_dep(request: Request) -> UploadRunner:
    return request.app.state.renders


def client_dep(request: Request) -> str:
    """Who a request counts against for fairness: the caller the route's role check found
    (`api.auth.require` sets `request.state.client`: `token:NAME`, or `address:IP` when the
    service is open), else the peer address."""
    client = getattr(request.state, "client", None)
    if client is not None:
        return client.key
    return f"address:{request.client.host}" if request.client else "address:"


SettingsDep = Annotated[Settings, Depends(settings_dep)]
StoreDep = Annotated[Store, Depends(store_dep)]
RunnerDep = Annotated[PlanRunner, Depends(runner_dep)]
UploadsDep = Annotated[BackgroundUploads, Depends(uploads_dep)]
RendersDep = Annotated[UploadRunner, Depends(renders_dep)]
ClientDep = Annotated[str, Depends(client_dep)]
PlanId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="plan id (32 hex digits)")]


def plan_row_dep(plan_id: PlanId, store: StoreDep) -> PlanRow:
    return store.get_plan(plan_id)  # NotFoundError -> 404 in api.errors


PlanRowDep = Annotated[PlanRow, Depends(plan_row_dep)]
