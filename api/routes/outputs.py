"""Operator outputs of a stored plan: its figure and its export files."""
from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from gcs.outputs.export import FORMATS, MEDIA_TYPE, SUFFIX, export_plan
from gcs.session.log import read_session
from gcs.outputs.plot import render_plan

from ..auth import require
from ..deps import PlanRowDep, StoreDep
from ..store import PlanRow, Store

# Figures and exports show what a plan holds: viewers may read them.
router = APIRouter(prefix="/v1/plans", tags=["outputs"], dependencies=[Depends(require("viewer"))])

Axes = Literal["auto", "lonlat", "local"]
Format = Literal[FORMATS]  # type: ignore[valid-type]


def _safe(name: str | None) -> str:
    """A scenario name fit for a Content-Disposition filename (no quotes, no paths)."""
    kept = "".join(c if c.isascii() and (c.isalnum() or c in "-_.") else "_" for c in (name or "plan"))
    return kept.strip("._")[:48] or "plan"


def _flown(store: Store, row: PlanRow) -> list[tuple[float, float]] | None:
    """The track flown in this plan's uploads, if its session log holds any positions."""
    # Only the fixes: the plan is the stored row's (the CLI's load_input would re-read it).
    path = store.session_path(row.id)
    if not path.exists():
        return None
    return [(m["latitude"], m["longitude"]) for m in read_session(path).all("/vehicle/fix")] or None


def _figure(row: PlanRow, store: Store, fmt: str, axes: str, flown: bool) -> bytes:
    track = _flown(store, row) if flown else None
    return render_plan(row.plan, fmt=fmt, flown=track, axes=axes)


@router.get("/{plan_id}/plot.svg", response_class=Response,
            responses={200: {"content": {"image/svg+xml": {}}}})
async def get_plot_svg(row: PlanRowDep, store: StoreDep,
                       axes: Annotated[Axes, Query(description="lonlat, local (km), or auto")] = "auto",
                       flown: Annotated[bool, Query(description="overlay the flown track from the log")] = True,
                       ) -> Response:
    # Rendering is CPU-bound matplotlib work: keep it off the event loop.
    svg = await run_in_threadpool(_figure, row, store, "svg", axes, flown)
    return Response(svg, media_type="image/svg+xml")


@router.get("/{plan_id}/plot.png", response_class=Response, responses={200: {"content": {"image/png": {}}}})
async def get_plot_png(row: PlanRowDep, store: StoreDep, axes: Annotated[Axes, Query()] = "auto",
                       flown: Annotated[bool, Query()] = True) -> Response:
    png = await run_in_threadpool(_figure, row, store, "png", axes, flown)
    return Response(png, media_type="image/png")


@router.get("/{plan_id}/export", response_class=Response,
            responses={200: {"content": {t: {} for t in MEDIA_TYPE.values()}}})
async def get_export(row: PlanRowDep,
                     format: Annotated[Format, Query(description="qgc, waypoints, geojson or csv")],
                     arc_mode: Annotated[Literal["loiter", "waypoints"], Query()] = "loiter",
                     profile: Annotated[Literal["ardupilot-plane", "generic"], Query()] = "ardupilot-plane",
                     ) -> Response:
    text = await run_in_threadpool(export_plan, row.plan, format,
                                   arc_mode=arc_mode, profile=profile)
    name = f"{_safe(row.plan.name)}-{row.id[:8]}{SUFFIX[format]}"
    return Response(text, media_type=MEDIA_TYPE[format],
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})
