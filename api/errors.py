"""Errors to HTTP, in one place: `STATUS` and `TRANSFER_STATUS` below.

Every error body has the same shape: {"error": code, "detail": reason, "issues": [{loc, msg}]};
a TransferError adds "failure" (gcs.errors.TransferFailure) and, for a NACK, "mission_result".
A detail never names a file on the server: errors about the service's own files
(`SERVER_SIDE`) reach the client as a fixed sentence, their reason goes to the server log.
Anything that is not a GcsError is a 500 without a traceback; sqlite3.DatabaseError (the
index cannot be read) is a 503 `storage_error`. Every answer, 500s included, leaves the
keep-alive connection usable (`CatchAll`).
"""
from __future__ import annotations

import logging
import sqlite3

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs.errors import (AuthFileError, ConfigError, DemoError, ExportError, ForbiddenError, GcsError,
                        InfeasibleError, InputError, LinkError, LogError, NotFoundError, OverloadedError,
                        PlanningTimeout, PlotError, ScenarioError, SessionBusyError, SessionDamagedError,
                        SolverError, StorageError, TooManyRequestsError, TransferError, TransferFailure,
                        UnauthorizedError, UploadBusyError, UsageError, VerificationError, lookup)

log = logging.getLogger("gcs.api")

STATUS: dict[type[GcsError], int] = {  # the most specific class along the error's MRO wins
    GcsError: 500,
    ScenarioError: 422,  # issues per field
    InputError: 422,
    UsageError: 422,  # raised by the CLI only; listed so that every class has a status
    InfeasibleError: 422,  # the planner's reason
    SolverError: 422,
    VerificationError: 422,
    PlanningTimeout: 422,  # the scenario's own time_budget_s ran out: raise the budget
    ExportError: 422,  # e.g. exporting a plan that is not ok
    PlotError: 422,
    UnauthorizedError: 401,  # with WWW-Authenticate: Bearer
    ForbiddenError: 403,  # the token's role is too weak
    NotFoundError: 404,
    UploadBusyError: 409,  # an upload of this plan is running
    SessionBusyError: 409,  # another process is writing the plan's session
    OverloadedError: 503,  # no worker, queue, upload or render slot free in time: with Retry-After
    TooManyRequestsError: 429,  # this client has its plans in flight already: with Retry-After
    StorageError: 503,  # the data dir or its index cannot be used: no Retry-After, it does not heal
    LinkError: 504,  # no heartbeat, socket error
    LogError: 500,  # the plan's session log on the server is damaged: not the client's doing
    DemoError: 500,  # the demo runs in the CLI only
    ConfigError: 500,  # raised before serving, by gcs serve
    SessionDamagedError: 409,  # the plan's session log is damaged: kept, the upload refused
    AuthFileError: 503,  # the auth file went bad while serving: nobody is let in until it is fixed
}
# A TransferError's status comes from how it failed: silence is a gateway timeout,
# a refusal (the MAV_MISSION_RESULT name in detail) a bad gateway.
TRANSFER_STATUS: dict[TransferFailure, int] = {
    TransferFailure.TIMEOUT: 504,
    TransferFailure.NO_HEARTBEAT: 504,
    TransferFailure.NACK: 502,
    TransferFailure.SEQUENCE: 502,
    TransferFailure.CANCELLED: 502,
}
# Errors about the service's own files: their reason names paths under the data dir.
SERVER_SIDE: dict[type[GcsError], str] = {
    SessionBusyError: "another process is writing this plan's session log; try again",
    LogError: "this plan's session log on the server cannot be read or written",
    StorageError: "the service's data dir cannot be used; the operator must check it",
    AuthFileError: "the service's auth file cannot be read; ask its operator",
}
RETRY = (OverloadedError, TooManyRequestsError)  # answered with Retry-After: waiting helps


def status_of(err: GcsError) -> int:
    if isinstance(err, TransferError):
        return TRANSFER_STATUS[err.failure]
    return lookup(STATUS, err, 500)


def detail_of(err: GcsError) -> str:
    """What the client is told: the reason, unless it is about the server's own files."""
    return lookup(SERVER_SIDE, err, err.reason)


def error_body(err: GcsError) -> dict:
    """The JSON body of `err` (also what the store records for a failed upload)."""
    issues = [{"loc": loc, "msg": msg} for loc, msg in getattr(err, "issues", [])]
    doc = body(err.code, detail_of(err), issues)
    if isinstance(err, TransferError):
        doc["failure"] = err.failure.value
        if err.mission_result:
            doc["mission_result"] = err.mission_result
    return doc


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


def _gcs_error(request: Request, err: GcsError) -> JSONResponse:
    status = status_of(err)
    if status == 500 or detail_of(err) != err.reason:
        log.warning("%s %s: %s: %s", request.method, request.url.path, err.code, err.reason)
    headers = {"Retry-After": "1"} if isinstance(err, RETRY) else None
    if isinstance(err, UnauthorizedError):
        headers = {"WWW-Authenticate": err.challenge}
    return JSONResponse(error_body(err), status_code=status, headers=headers)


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
