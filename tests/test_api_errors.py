"""The one error handler: every gcs error reaches the client as a status and a JSON body.

Transfer errors are made by driving the real upload state machine (gcs.mavlink.transfer) with
a stepped clock, so the messages are the ones the link raises.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.config import Settings
from api.deps import runner_dep
from api.errors import OverloadedError, status_of
from api.main import create_app
from gcs.mavlink import transfer as tr
from gcs.errors import (GcsError, InfeasibleError, LinkError, PlanningTimeout, ScenarioError, SolverError,
                        TransferError, VerificationError)
from gcs.mavlink.items import MissionItem

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _upload_error(*, ack: int | None = None) -> TransferError:
    now = [0.0]
    items = [MissionItem(seq=0, command=16, frame=0, param1=0, param2=0, param3=0, param4=0, x=0, y=0, z=0)]
    op = tr.Upload(items, lambda: now[0])
    op.start()
    if ack is not None:
        op.on_message(tr.Ack(ack))
    while not op.done:
        now[0] += 2.0
        op.tick()
    return op.error()


@pytest.mark.parametrize("err, status", [
    (ScenarioError([("pursuer.lat", "too big")]), 422),
    (InfeasibleError("the pursuer starts inside airspace A"), 422),
    (PlanningTimeout("budget of 0.1 s exhausted in search"), 422),
    (SolverError("NLP did not converge"), 422),
    (VerificationError("arc 2 enters airspace B"), 422),
    (OverloadedError("queue full"), 503),
    (LinkError("no HEARTBEAT from udpout:127.0.0.1:9 within 1.0 s"), 504),
    (_upload_error(), 504),                                   # silence: MISSION_COUNT never answered
    (_upload_error(ack=14), 502),                             # MAV_MISSION_DENIED
    (TransferError("mission read-back differs from the upload: item 3 x"), 502),
    (GcsError("something else"), 500),
])
def test_each_error_has_its_status(err, status):
    assert status_of(err) == status


class _Failing:
    def __init__(self, err: Exception):
        self.err = err

    async def plan(self, data, timeout_s):
        raise self.err


@pytest.fixture
def app(tmp_path):
    return create_app(Settings(data_dir=tmp_path, plan_executor="thread", plan_workers=1))


@pytest.mark.parametrize("err, status, code", [
    (InfeasibleError("no intercept before the horizon"), 422, "infeasible"),
    (PlanningTimeout("budget exhausted"), 422, "timeout"),
    (OverloadedError("no worker"), 503, "overloaded"),
    (RuntimeError("a bug"), 500, "internal"),
])
def test_planning_errors_become_json_bodies_without_tracebacks(app, err, status, code):
    app.dependency_overrides[runner_dep] = lambda: _Failing(err)
    body = json.loads((EXAMPLES / "ex1a.json").read_text())
    with TestClient(app, raise_server_exceptions=False) as client:
        r = client.post("/v1/plans", json=body)
    assert r.status_code == status
    doc = r.json()
    assert doc["error"] == code and doc["detail"] and "Traceback" not in r.text
    if status == 503:
        assert r.headers["retry-after"] == "1"


def test_scenario_error_issues_are_listed_field_by_field(app):
    app.dependency_overrides[runner_dep] = lambda: _Failing(
        ScenarioError([("airspaces[1].radius_m", "must be > 0"), ("", "frame mismatch")]))
    with TestClient(app) as client:
        r = client.post("/v1/plans", json=json.loads((EXAMPLES / "ex1a.json").read_text()))
    assert r.status_code == 422
    assert r.json()["issues"] == [{"loc": "airspaces[1].radius_m", "msg": "must be > 0"},
                                  {"loc": "", "msg": "frame mismatch"}]
