"""Plans: create (plan a scenario), read, list, and what derives from a plan."""
from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Depends, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse

from gcs.errors import NotFoundError, ScenarioError
from gcs.session.recorder import record_plan
from gcs.zones import import_zones, with_zones

from ..auth import require
from ..deps import ClientDep, PlanRowDep, RunnerDep, SettingsDep, StoreDep
from ..schemas import MissionPublic, PlanCreate, PlanList, PlanPublic
from ..store import PlanRow

router = APIRouter(prefix="/v1/plans", tags=["plans"])


def _public(row: PlanRow) -> PlanPublic:
    return PlanPublic.model_validate({**row.plan.model_dump(mode="json"), "id": row.id, "created": row.created})


ZONES_DOC = ("A `zones` member beside the scenario's fields may hold a zone file (GeoJSON or ED-269 JSON, "
             "as `gcs plan --zones` reads it): its zones join the scenario's airspaces, and a bad zone is a 422 "
             "at its path inside `zones`. The whole body stays within the service's request-body limit.")


async def _zones(request: Request):
    """The `zones` member of the body (FastAPI has read and cached the body already), imported."""
    body = await request.json()
    doc = body.get("zones") if isinstance(body, dict) else None
    return None if doc is None else await run_in_threadpool(import_zones, doc)


@router.post("", status_code=201, response_model=PlanPublic, dependencies=[Depends(require("planner"))],
             description=ZONES_DOC)
async def create_plan(
    scenario: Annotated[PlanCreate, Body(description="a scenario, as `gcs plan` reads it")],
    store: StoreDep, runner: RunnerDep, settings: SettingsDep, response: Response, client: ClientDep,
    request: Request,
    mode: Annotated[Literal["avoid", "tour"] | None, Query(description="override the scenario's mode")] = None,
    time_budget_s: Annotated[float | None, Query(gt=0, le=60, description="override the time budget")] = None,
    profile: Annotated[Literal["ardupilot-plane", "generic"] | None, Query(
        description="plan for this vehicle: arcs around airspaces on radii it stores as loiters")] = None,
    lim_bank_deg: Annotated[float, Query(ge=0, le=89, description="the vehicle's NAVL1_LIM_BANK")] = 0.0,
    home_amsl_m: Annotated[float, Query(ge=-500, le=9000, description="home elevation, for the loiter "
                                        "radius scaling")] = 0.0,
    turn_gain: Annotated[float | None, Query(ge=0.3, le=1, description="with profile: the airframe's turn gain "
                                             "(docs/mavlink.md \"Turn deficit\"); circles on the radii its "
                                             "loiters settle at")] = None,
    l1_period_s: Annotated[float | None, Query(ge=1, le=60, description="with turn_gain: the vehicle's "
                                               "NAVL1_PERIOD")] = None,
) -> PlanPublic:
    data: dict[str, Any] = scenario.model_dump(mode="json")
    data.pop("zones", None)  # imported from the raw body below, with its paths in the zone file
    zones = await _zones(request)
    if zones is not None:
        data = (await run_in_threadpool(with_zones, data, zones)).model_dump(mode="json")
    if mode is not None:
        data["mode"] = mode
    if time_budget_s is not None:
        data["time_budget_s"] = time_budget_s
    if time_budget_s is None and "time_budget_s" not in scenario.model_fields_set:
        data["time_budget_s"] = min(data["time_budget_s"], settings.max_time_budget_s)  # the default
    if data["time_budget_s"] > settings.max_time_budget_s:
        raise ScenarioError([("time_budget_s", f"at most {settings.max_time_budget_s:g} s on this service")])
    if profile is None and (turn_gain is not None or l1_period_s is not None):
        raise ScenarioError([("turn_gain" if turn_gain is not None else "l1_period_s",
                              "the airframe describes the vehicle a plan is made for: add profile=ardupilot-plane")])
    airframe = {k: v for k, v in (("turn_gain", turn_gain), ("l1_period_s", l1_period_s)) if v is not None}
    vehicle = {} if profile is None else {"vehicle": {"profile": profile, "lim_bank_deg": lim_bank_deg,
                                                      "home_amsl_m": home_amsl_m, **airframe}}
    plan = await runner.plan(data, data["time_budget_s"] + settings.plan_grace_s, client=client, **vehicle)
    plan_id = store.new_id()
    # Session file first, then the index row: a plan is listed only once its log exists,
    # and both are on disk before the 201 goes out.
    await run_in_threadpool(record_plan, store.session_path(plan_id), plan)
    row = await run_in_threadpool(store.add_plan, plan_id, plan)
    response.headers["Location"] = f"/v1/plans/{plan_id}"
    return _public(row)


@router.get("", response_model=PlanList, dependencies=[Depends(require("viewer"))])
def list_plans(store: StoreDep, offset: Annotated[int, Query(ge=0, le=2**62)] = 0,
               limit: Annotated[int, Query(ge=1, le=100)] = 20) -> PlanList:
    total, items = store.list_plans(offset, limit)
    return PlanList(items=items, total=total, offset=offset, limit=limit)


@router.get("/{plan_id}", response_model=PlanPublic, dependencies=[Depends(require("viewer"))])
def get_plan(row: PlanRowDep) -> PlanPublic:
    return _public(row)


@router.get("/{plan_id}/geojson", response_class=JSONResponse, dependencies=[Depends(require("viewer"))],
            responses={200: {"content": {"application/geo+json": {}}}})
def get_geojson(row: PlanRowDep) -> JSONResponse:
    if row.plan.geojson is None:
        raise NotFoundError(f"plan {row.id} has no GeoJSON")
    return JSONResponse(row.plan.geojson, media_type="application/geo+json")


@router.get("/{plan_id}/mission", response_model=MissionPublic, dependencies=[Depends(require("viewer"))])
def get_mission(row: PlanRowDep, settings: SettingsDep,
                arc_mode: Annotated[Literal["loiter", "waypoints"], Query()] = "loiter",
                profile: Annotated[Literal["ardupilot-plane", "generic"], Query()] = "ardupilot-plane",
                ) -> MissionPublic:
    from gcs.mavlink.mission import build_mission
    mission = build_mission(row.plan, arc_mode=arc_mode, profile=profile, max_items=settings.max_mission_items)
    return MissionPublic.model_validate(mission.to_dict())


@router.get("/{plan_id}/log.mcap", response_class=FileResponse, dependencies=[Depends(require("viewer"))],
            responses={200: {"content": {"application/octet-stream": {}}}})
def get_log(row: PlanRowDep, store: StoreDep) -> FileResponse:
    path = store.session_path(row.id)
    if not path.exists():
        raise NotFoundError(f"plan {row.id} has no session log")
    return FileResponse(path, media_type="application/octet-stream", filename=f"{row.id}.mcap")
