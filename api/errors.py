"""Errors to HTTP, in one place.

Every error body has the same shape: {"error": code, "detail": reason, "issues": [{loc, msg}]}.

| error                              | status |
|------------------------------------|--------|
| ScenarioError, request validation  | 422 (issues per field) |
| InfeasibleError, SolverError, VerificationError | 422 (the planner's reason) |
| PlanningTimeout (the scenario's own time_budget_s ran out) | 422 (raise the budget) |
| OverloadedError (no worker finished the job in budget + grace, queue or render slots full) | 503 with Retry-After |
| TooManyRequestsError (this client already has its plans in flight) | 429 with Retry-After |
| PlotError (the figure cannot be drawn)  | 422 |
| StorageError, sqlite3.DatabaseError (the index cannot be read) | 503 (no Retry-After) |
| NotFoundError                      | 404 |
| UploadBusyError, SessionBusyError  | 409 (an upload of this plan is running) |
| TransferError NACK                 | 502 (the MAV_MISSION_RESULT name in detail) |
| TransferError timeout, LinkError   | 504 |
| body larger than the limit         | 413 |
| body not received within the limit | 408 |
| anything unexpected                | 500, without a traceback |

Every answer, 500s included, leaves the keep-alive connection usable (`CatchAll`).
"""
from __future__ import annotations

import logging
import re
import sqlite3

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs.errors import (GcsError, InfeasibleError, LinkError, PlanningTimeout, ScenarioError,
                        SolverError, TransferError, VerificationError)
from gcs.outputs.plot import PlotError
from gcs.session.log import SessionBusyError

log = logging.getLogger("gcs.api")


class NotFoundError(GcsError):
    code = "not_found"


class UploadBusyError(GcsError):
    code = "busy"


class OverloadedError(GcsError):
    """The job waited for a planning worker past its budget: the service, not the input, is at fault."""

    code = "overloaded"


class TooManyRequestsError(GcsError):
    """This client already has as many jobs in flight as it may; others are served meanwhile."""

    code = "too_many_requests"


class StorageError(GcsError):
    """The data dir or its index cannot be used (corrupt, empty, unreadable)."""

    code = "storage_error"


STATUS = (  # most specific first
    (ScenarioError, 422),
    (InfeasibleError, 422),
    (SolverError, 422),
    (VerificationError, 422),
    (PlanningTimeout, 422),
    (OverloadedError, 503),
    (TooManyRequestsError, 429),
    (PlotError, 422),
    (StorageError, 503),
    (NotFoundError, 404),
    (UploadBusyError, 409),
    (SessionBusyError, 409),
    (LinkError, 504),
)


def is_nack(err: TransferError) -> bool:
    """The vehicle answered and refused (a MISSION_ACK error, a differing read-back),
    as opposed to going silent (timeout, unconfirmed), which is a gateway timeout."""
    m = re.search(r"failed \((\w+)\)", err.reason)
    if m:
        return m.group(1) not in ("timeout", "unconfirmed", "unfinished")
    return "timeout" not in err.reason.lower() and "timed out" not in err.reason.lower()


def status_of(err: GcsError) -> int:
    if isinstance(err, TransferError) and is_nack(err):
        return 502
    for cls, status in STATUS:
        if isinstance(err, cls):
            return status
    return 500


def body(code: str, detail: str, issues: list[dict] | None = None) -> dict:
    return {"error": code, "detail": detail, "issues": issues or []}


def _loc(loc: tuple) -> str:
    # FastAPI prefixes "body"/"query"/"path" and pydantic inserts union tags; what a client
    # wants is the path inside what it sent, e.g. "pursuer.lat" or "airspaces[2].radius_m".
    parts = [str(p) for p in loc]
    where = parts[0] if parts and parts[0] in ("body", "query", "path", "header") else ""
    out = ""
    for p in parts[1 if where else 0:]:
        if p in ("wgs84", "local"):
            continue
        out += f"[{p}]" if p.isdigit() else (("." if out else "") + p)
    return out if where in ("", "body") else f"{where}.{out}"


def _issue(e: dict) -> dict:
    if e.get("type") == "json_invalid":  # loc holds a character offset, not a field
        return {"loc": "", "msg": f"body is not valid JSON ({e.get('ctx', {}).get('error', 'decode error')})"}
    return {"loc": _loc(tuple(e.get("loc", ()))), "msg": e.get("msg", "invalid")}


def _gcs_error(_: Request, err: GcsError) -> JSONResponse:
    issues = [{"loc": loc, "msg": msg} for loc, msg in getattr(err, "issues", [])]
    status = status_of(err)
    headers = {"Retry-After": "1"} if isinstance(err, (OverloadedError, TooManyRequestsError)) else None
    return JSONResponse(body(err.code, err.reason, issues), status_code=status, headers=headers)


def _validation(_: Request, err: RequestValidationError) -> JSONResponse:
    issues = [_issue(e) for e in err.errors()]
    detail = "; ".join(f"{i['loc']}: {i['msg']}" if i["loc"] else i["msg"] for i in issues)
    return JSONResponse(body("invalid_request", detail, issues), status_code=422)


def _http(_: Request, err: StarletteHTTPException) -> JSONResponse:
    code = {404: "not_found", 405: "method_not_allowed", 413: "too_large"}.get(err.status_code, "http_error")
    return JSONResponse(body(code, str(err.detail)), status_code=err.status_code, headers=err.headers)


def _database(_: Request, err: sqlite3.DatabaseError) -> JSONResponse:
    log.error("plan index failed: %s", err)
    return JSONResponse(body(StorageError.code, f"the plan index cannot be used ({err}); the operator "
                                                "must check the data dir"), status_code=503)


def _unexpected(err: Exception) -> JSONResponse:
    log.error("unexpected error", exc_info=err)  # the traceback goes to the server log, never to the client
    return JSONResponse(body("internal", f"internal error ({type(err).__name__})"), status_code=500)


class CatchAll:
    """500 for anything no handler maps, answered here rather than by Starlette's
    ServerErrorMiddleware, which re-raises after answering and so makes uvicorn drop the
    keep-alive connection."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = False

        async def tracked(message):
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, tracked)
        except Exception as err:  # noqa: BLE001 - the one place that answers what nothing else did
            if started:
                raise
            await _unexpected(err)(scope, receive, send)


def install(app: FastAPI) -> None:
    app.add_exception_handler(GcsError, _gcs_error)
    app.add_exception_handler(RequestValidationError, _validation)
    app.add_exception_handler(StarletteHTTPException, _http)
    app.add_exception_handler(sqlite3.DatabaseError, _database)
    app.add_middleware(CatchAll)
