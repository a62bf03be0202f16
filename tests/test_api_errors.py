"""The one error handler: every gcs error reaches the client as a status and a JSON body,
from one table, and no detail names a file on the server."""
from __future__ import annotations

import importlib
import json
import pkgutil
import socket
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from test_mission_plans import scaled_example

import api
import gcs
from api.config import Settings
from api.deps import runner_dep
from api.errors import STATUS, TRANSFER_STATUS, status_of
from api.main import create_app
from upload_wait import finished
from gcs.errors import (EXIT_CODES, DemoError, ExportError, GcsError, InfeasibleError, InputError, LinkError,
                        LogError, NotFoundError, OverloadedError, PlanningTimeout, PlotError, ScenarioError,
                        SessionBusyError, SolverError, TransferError, TransferFailure, UploadBusyError,
                        VerificationError)

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _subclasses(cls: type) -> set[type]:
    out = set()
    for sub in cls.__subclasses__():
        out |= {sub} | _subclasses(sub)
    return out


def _all_error_classes() -> set[type]:
    for pkg in (gcs, api):  # import everything, so a class defined anywhere is seen
        for mod in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            importlib.import_module(mod.name)
    return {GcsError} | _subclasses(GcsError)


def test_every_error_class_is_in_gcs_errors_with_an_exit_code_and_a_status():
    classes = _all_error_classes()
    assert len(classes) >= 17
    assert {c.__qualname__ for c in classes if c.__module__ != "gcs.errors"} == set()
    assert {c.__name__ for c in classes if c not in EXIT_CODES} == set()
    # A TransferError's status depends on how it failed: every failure has one.
    assert {c.__name__ for c in classes if c not in STATUS and c is not TransferError} == set()
    assert set(TRANSFER_STATUS) == set(TransferFailure)


@pytest.mark.parametrize("err, status", [
    (ScenarioError([("pursuer.lat", "too big")]), 422),
    (InputError([("plan.json", "not JSON")]), 422),
    (InfeasibleError("the pursuer starts inside airspace A"), 422),
    (PlanningTimeout("budget of 0.1 s exhausted in search"), 422),
    (SolverError("NLP did not converge"), 422),
    (VerificationError("arc 2 enters airspace B"), 422),
    (ExportError("plan status is 'infeasible', not 'ok'"), 422),
    (PlotError("only an ok plan with segments can be drawn"), 422),
    (NotFoundError("no plan with id 'x'"), 404),
    (UploadBusyError("plan x already has an upload in progress"), 409),
    (SessionBusyError("x.mcap is being written by another process"), 409),
    (OverloadedError("queue full"), 503),
    (LinkError("no HEARTBEAT from udpout:127.0.0.1:9 within 1.0 s"), 504),
    (TransferError("mission upload failed (timeout): no MISSION_REQUEST", TransferFailure.TIMEOUT), 504),
    (TransferError("no HEARTBEAT during the upload", TransferFailure.NO_HEARTBEAT), 504),
    (TransferError("mission upload failed (denied)", TransferFailure.NACK, "MAV_MISSION_DENIED"), 502),
    (TransferError("mission read-back differs from the upload: item 3 x", TransferFailure.SEQUENCE), 502),
    (TransferError("mission upload failed (cancelled)", TransferFailure.CANCELLED), 502),
    (LogError("/srv/gcs-data/sessions/x.mcap is not a readable MCAP session log"), 500),
    (DemoError("speedup must be between 1 and 1000"), 500),
    (GcsError("something else"), 500),
])
def test_each_error_has_its_status(err, status):
    assert status_of(err) == status


def test_the_failure_decides_the_status_not_the_message():
    # The wording of a reason does not matter: "timed out" in a NACK's text is still a NACK.
    assert status_of(TransferError("the vehicle timed out and refused", TransferFailure.NACK)) == 502
    assert status_of(TransferError("refused", TransferFailure.TIMEOUT)) == 504
    assert TransferError("x", "no_heartbeat").failure is TransferFailure.NO_HEARTBEAT
    with pytest.raises(ValueError):
        TransferError("x", "lost")


class _Failing:
    def __init__(self, err: Exception):
        self.err = err

    async def plan(self, data, timeout_s, client=""):
        raise self.err


@pytest.fixture
def silent_port():
    """A bound UDP port nothing answers on."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    yield sock.getsockname()[1]
    sock.close()


@pytest.fixture
def app(tmp_path, silent_port):
    # A vehicle nothing answers: an upload that got as far as connecting would time out.
    return create_app(Settings(data_dir=tmp_path, plan_executor="thread", plan_workers=1, link_timeout_s=1,
                               vehicles=[{"name": "silent", "connect": f"udpout:127.0.0.1:{silent_port}"}]))


def _ex1a() -> dict:
    return json.loads((EXAMPLES / "ex1a.json").read_text())


@pytest.mark.parametrize("err, status, code", [
    (InfeasibleError("no intercept before the horizon"), 422, "infeasible"),
    (PlanningTimeout("budget exhausted"), 422, "timeout"),
    (OverloadedError("no worker"), 503, "overloaded"),
    (RuntimeError("a bug"), 500, "internal"),
])
def test_planning_errors_become_json_bodies_without_tracebacks(app, err, status, code):
    app.dependency_overrides[runner_dep] = lambda: _Failing(err)
    with TestClient(app, raise_server_exceptions=False) as client:
        r = client.post("/v1/plans", json=_ex1a())
    assert r.status_code == status
    doc = r.json()
    assert doc["error"] == code and doc["detail"] and "Traceback" not in r.text
    if status == 503:
        assert r.headers["retry-after"] == "1"


def test_transfer_error_bodies_carry_the_typed_failure(app):
    err = TransferError("mission upload failed (no_space): vehicle answered MAV_MISSION_NO_SPACE",
                        TransferFailure.NACK, "MAV_MISSION_NO_SPACE")
    app.dependency_overrides[runner_dep] = lambda: _Failing(err)
    with TestClient(app) as client:
        r = client.post("/v1/plans", json=_ex1a())
    assert r.status_code == 502
    assert r.json() == {"error": "transfer_failed", "detail": err.reason, "issues": [],
                        "failure": "nack", "mission_result": "MAV_MISSION_NO_SPACE"}


def test_scenario_error_issues_are_listed_field_by_field(app):
    app.dependency_overrides[runner_dep] = lambda: _Failing(
        ScenarioError([("airspaces[1].radius_m", "must be > 0"), ("", "frame mismatch")]))
    with TestClient(app) as client:
        r = client.post("/v1/plans", json=_ex1a())
    assert r.status_code == 422
    assert r.json()["issues"] == [{"loc": "airspaces[1].radius_m", "msg": "must be > 0"},
                                  {"loc": "", "msg": "frame mismatch"}]


def test_a_corrupt_session_log_is_a_clean_error_without_server_paths(app, tmp_path):
    with TestClient(app) as client:
        pid = client.post("/v1/plans", json=scaled_example("ex1a")).json()["id"]
        log = tmp_path / "sessions" / f"{pid}.mcap"
        good = log.read_bytes()
        log.write_bytes(good[: len(good) // 2])  # cut short, as by a full disk or a crash mid-copy

        def clean(r, status: int) -> dict:
            assert r.status_code == status, r.text
            for leak in (str(tmp_path), "sessions/", ".mcap", pid + "."):
                assert leak not in r.text
            return r.json()

        for fmt in ("svg", "png"):  # the flown track is read from the log
            doc = clean(client.get(f"/v1/plans/{pid}/plot.{fmt}"), 500)
            assert doc["error"] == "log_error" and "session log" in doc["detail"]
        assert client.get(f"/v1/plans/{pid}/plot.svg", params={"flown": False}).status_code == 200

        # The upload fails before the vehicle is contacted, and the damaged file is kept:
        # appending would rewrite it from its readable part.
        started = clean(client.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "silent"}), 202)
        doc = finished(lambda path: clean(client.get(path), 200), started["id"])
        assert doc["state"] == "failed" and doc["status"] == 409
        assert doc["error"] == "session_damaged" and "truncated or corrupt" in doc["detail"]
        assert log.read_bytes() == good[: len(good) // 2]
        assert not log.with_name(log.name + ".part").exists()
        failed = clean(client.get(f"/v1/plans/{pid}/uploads"), 200)
        assert [(u["ok"], u["state"], u["error"], u["status"]) for u in failed] == \
            [(False, "failed", "session_damaged", 409)]
