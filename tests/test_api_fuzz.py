"""Property-based fuzzing of the HTTP API from its own OpenAPI document (schemathesis).

Every operation gets schema-valid (positive) and schema-violating (negative) requests;
plan-scoped routes draw their id from plans that exist as well as random ones, so they
reach the handlers and not only the 404. Every request carries an operator token, so the
fuzzing reaches the handlers behind authentication. No response may be a 5xx. More in bench/.
"""
from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from hypothesis import strategies as st

from api.auth import add_token
from api.config import Settings
from api.main import create_app

schemathesis = pytest.importorskip("schemathesis")
from schemathesis import GenerationMode  # noqa: E402

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
# Examples per operation and generation mode; POST /v1/plans (the planner) gets most.
PER_OP = int(os.environ.get("GCS_FUZZ_EXAMPLES", "40"))
PLAN_POSTS = int(os.environ.get("GCS_FUZZ_PLAN_EXAMPLES", "250"))
TRANSPORT_KEYS = ("method", "url", "params", "json", "headers", "content", "data")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    # A short budget keeps generated scenarios (up to 64 airspaces) cheap to plan.
    auth_file = tmp_path_factory.mktemp("auth") / "tokens.json"
    _, token = add_token(auth_file, "operator")
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("fuzz"), max_time_budget_s=0.5, max_track_s=0,
                              plan_executor="thread", auth_file=auth_file, allowed_hosts=["testserver"]))
    with TestClient(app, raise_server_exceptions=False, headers={"Authorization": f"Bearer {token}"}) as c:
        c.token = token
        yield c


@pytest.fixture(scope="module")
def plan_ids(client) -> list[str]:
    ids = []
    for name in ("ex1a", "ex2d", "bangladesh"):
        r = client.post("/v1/plans", json=json.loads((EXAMPLES / f"{name}.json").read_text()))
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    return ids


def _strategy(op, mode, plan_ids):
    base = op.as_strategy(generation_mode=mode)
    if "{plan_id}" not in op.path:
        return base
    known = [op.as_strategy(generation_mode=mode, path_parameters={"plan_id": i}) for i in plan_ids]
    return st.one_of(base, *known)


def test_no_request_generated_from_the_openapi_document_gets_a_5xx(client, plan_ids):
    schema = schemathesis.openapi.from_dict(client.get("/openapi.json").json())
    seen: Counter = Counter()
    failures: list[str] = []
    for result in schema.get_all_operations():
        op = result.ok()
        label = f"{op.method.upper()} {op.path}"
        n = PLAN_POSTS if label == "POST /v1/plans" else PER_OP
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):

            @settings(max_examples=n, deadline=None, database=None, derandomize=True,
                      suppress_health_check=list(HealthCheck))
            @given(case=_strategy(op, mode, plan_ids))
            def run(case):
                kwargs = case.as_transport_kwargs(base_url="http://testserver")
                # Generated security parameters (a random bearer token) would stop at the 401.
                headers = {k: v for k, v in (kwargs.get("headers") or {}).items() if k.lower() != "authorization"}
                kwargs["headers"] = {**headers, "Authorization": f"Bearer {client.token}"}
                r = client.request(**{k: v for k, v in kwargs.items() if k in TRANSPORT_KEYS})
                seen[(label, r.status_code)] += 1
                if r.status_code >= 500:
                    failures.append(f"{label} {r.status_code}: {r.text[:300]} <- {kwargs}")
                assert r.status_code < 500, failures[-1]

            try:
                run()
            except Unsatisfiable:
                # An operation with no inputs (GET /healthz) has no schema-violating request.
                assert mode is GenerationMode.NEGATIVE, label
    total = sum(seen.values())
    assert not failures, failures[:3]
    assert total >= 1000, seen
    # The fuzzing reached the planner and the plan-scoped handlers, not only validation.
    statuses = {s for (label, s) in seen}
    assert 200 in statuses and 422 in statuses and 404 in statuses and 401 not in statuses
    assert any(label.startswith("GET /v1/plans/") and s == 200 for (label, s) in seen), seen
