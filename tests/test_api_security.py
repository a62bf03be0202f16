"""Tokens and roles on every route, Host header checking and strict request types (in-process app)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.auth import ROLES, add_token, app_routes, require, revoke_token, route_role, undeclared_routes
from api.config import Settings
from api.main import create_app

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
BASE = "http://localhost"


def scenario(name: str) -> dict:
    return json.loads((EXAMPLES / f"{name}.json").read_text())


def _declared(app) -> list[tuple[str, str, str | None]]:
    # The static files' mount has no methods: it is public, and checked by undeclared_routes.
    return [(m, r.path, route_role(r)) for r in app_routes(app) for m in sorted((r.methods or set()) - {"HEAD"})]


# Built once at collection (no lifespan runs, nothing touches disk) to parametrize over.
ROUTES = [(m, p, role) for m, p, role in _declared(create_app(Settings(data_dir=Path("unused"))))
          if role is not None]


@pytest.fixture(scope="module")
def auth(tmp_path_factory):
    path = tmp_path_factory.mktemp("auth") / "tokens.json"
    return path, {role: add_token(path, role)[1] for role in ROLES}


@pytest.fixture(scope="module")
def client(auth, tmp_path_factory):
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("data"), auth_file=auth[0],
                              plan_executor="thread", allowed_hosts=["localhost"]))
    with TestClient(app, base_url=BASE, raise_server_exceptions=False) as c:
        yield c


def bearer(token: str) -> dict:
    return {"Authorization": f"Bearer {token}"}


@pytest.fixture(scope="module")
def plan_id(client, auth) -> str:
    r = client.post("/v1/plans", json=scenario("ex1a"), headers=bearer(auth[1]["planner"]))
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_every_route_declares_a_role_or_is_public():
    app = create_app(Settings(data_dir=Path("unused")))
    assert undeclared_routes(app) == []
    declared = _declared(app)
    public = {p for _, p, role in declared if role is None}
    assert public == {"/healthz", "/docs", "/docs/oauth2-redirect", "/redoc", "/openapi.json", "/"}
    for method, path, role in declared:
        if role is None:
            continue
        # Reading is for viewers; changing anything needs more; the vehicle needs the operator.
        assert (role == "viewer") == (method == "GET"), (method, path, role)
        if path.endswith("/uploads") and method == "POST":
            assert role == "operator"
    assert ("POST", "/v1/plans", "planner") in declared


def test_the_map_page_and_its_files_are_public_and_load_only_from_here(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    policy = dict(d.strip().split(" ", 1) for d in r.headers["content-security-policy"].split(";"))
    assert policy["default-src"] == "'none'" and policy["script-src"] == "'self'"
    assert policy["connect-src"] == "'self'" and policy["frame-ancestors"] == "'none'"
    for path in ("/static/map.js", "/static/vendor/leaflet/leaflet.js", "/static/vendor/leaflet/LICENSE",
                 "/static/vendor/natural-earth/land-110m.geojson"):
        assert client.get(path).status_code == 200, path
    assert client.get("/static/../auth.py").status_code == 404
    assert client.get("/v1/plans").status_code == 401  # the data still needs a token


def test_a_route_added_without_a_role_is_found_and_refused():
    app = create_app(Settings(data_dir=Path("unused")))
    app.add_api_route("/v1/secret", lambda: {"x": 1}, methods=["GET"])
    assert undeclared_routes(app) == ["GET /v1/secret"]


def _request(client, method, path, plan_id, headers):
    url = path.replace("{plan_id}", plan_id)
    params = {"format": "csv"} if path.endswith("/export") else None
    body = None
    if method == "POST":
        # A real scenario for the planner; an empty upload body stops at validation (no vehicle).
        body = scenario("ex1a") if path == "/v1/plans" else {}
    return client.request(method, url, params=params, json=body, headers=headers)


@pytest.mark.parametrize("method, path, role", ROUTES, ids=[f"{m} {p}" for m, p, _ in ROUTES])
def test_route_needs_a_token_of_its_role(client, auth, plan_id, method, path, role):
    r = _request(client, method, path, plan_id, {})
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", r.text
    assert r.json()["error"] == "unauthorized"
    r = _request(client, method, path, plan_id, bearer("gcs_" + "x" * 43))
    assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer"), r.text
    for held in ROLES:
        r = _request(client, method, path, plan_id, bearer(auth[1][held]))
        if ROLES.index(held) < ROLES.index(role):
            assert r.status_code == 403, (held, r.text)
            assert r.json()["error"] == "forbidden" and role in r.json()["detail"]
        else:
            assert r.status_code not in (401, 403) and r.status_code < 500, (held, r.status_code, r.text)


def test_public_routes_need_no_token(client):
    assert client.get("/healthz").status_code == 200
    assert client.get("/openapi.json").status_code == 200


def test_the_openapi_document_names_the_bearer_scheme_on_protected_routes(client):
    doc = client.get("/openapi.json").json()
    schemes = doc["components"]["securitySchemes"]
    assert list(schemes.values()) == [{"type": "http", "scheme": "bearer",
                                       "description": schemes["bearer"]["description"]}]
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            assert (op.get("security") == [{"bearer": []}]) == (path != "/healthz"), (method, path)


def test_added_and_revoked_tokens_take_effect_without_a_restart(client, auth):
    path = auth[0]
    record, token = add_token(path, "viewer", "late")
    assert client.get("/v1/plans", headers=bearer(token)).status_code == 200
    revoke_token(path, "late")
    r = client.get("/v1/plans", headers=bearer(token))
    assert r.status_code == 401 and 'error="invalid_token"' in r.headers["www-authenticate"]


def test_a_broken_auth_file_lets_nobody_in_until_fixed(client, auth):
    path, tokens = auth
    good = path.read_bytes()
    try:
        path.write_text("{not json")
        r = client.get("/v1/plans", headers=bearer(tokens["operator"]))
        assert r.status_code == 503 and r.json()["error"] == "auth_file"
        assert str(path) not in r.text  # no server path to clients
    finally:
        path.write_bytes(good)
    assert client.get("/v1/plans", headers=bearer(tokens["operator"])).status_code == 200


def test_require_is_one_dependency_per_role():
    assert require("planner") is require("planner") and require("planner").role == "planner"
    with pytest.raises(ValueError):
        require("admin")


# -- Host header (DNS rebinding) ------------------------------------------------------------

@pytest.mark.parametrize("host", ["evil.example", "localhost.evil.example", "127.0.0.2", "[::2]:8000", ""])
def test_other_host_names_get_400_before_any_route_runs(client, auth, host):
    for path in ("/healthz", "/v1/plans"):
        r = client.get(path, headers={"Host": host, **bearer(auth[1]["operator"])})
        assert r.status_code == 400, (host, r.text)
        doc = r.json()
        assert doc["error"] == "bad_host" and "--allowed-host" in doc["detail"]
        assert doc["issues"] == [{"loc": "header.host", "msg": "not an allowed host name"}]


@pytest.mark.parametrize("host", ["localhost", "localhost:8000", "LocalHost.", "LOCALHOST:1"])
def test_allowed_host_names_are_served_with_any_port(client, host):
    assert client.get("/healthz", headers={"Host": host}).status_code == 200


def test_default_allowed_hosts_are_the_loopback_names(tmp_path, monkeypatch):
    monkeypatch.delenv("GCS_ALLOWED_HOSTS", raising=False)
    assert Settings().allowed_hosts == ["localhost", "127.0.0.1", "::1"]
    with TestClient(create_app(Settings(data_dir=tmp_path)), base_url="http://[::1]:8000") as c:
        assert c.get("/healthz").status_code == 200
        assert c.get("/healthz", headers={"Host": "127.0.0.1:8000"}).status_code == 200
        assert c.get("/healthz", headers={"Host": "attacker.example:8000"}).status_code == 400


# -- strict request types -------------------------------------------------------------------

@pytest.fixture
def open_client(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path, plan_executor="thread")), base_url=BASE) as c:
        yield c


@pytest.mark.parametrize("field, value", [("start", "on"), ("start", 1), ("verify", "false"),
                                          ("fence", "true"), ("track_s", "7")])
def test_upload_fields_must_have_their_json_type(open_client, field, value):
    plan = open_client.post("/v1/plans", json=scenario("ex1a")).json()
    r = open_client.post(f"/v1/plans/{plan['id']}/uploads", json={field: value})
    assert r.status_code == 422
    assert any(i["loc"] == field for i in r.json()["issues"]), r.json()


@pytest.mark.parametrize("name, where, value", [
    ("bangladesh", ("pursuer", "speed_mps"), "7"),
    ("bangladesh", ("target", "heading_deg"), "90"),
    ("bangladesh", ("time_budget_s",), "1"),
    ("ex1a", ("pursuer", "speed"), "7"),
    ("ex1a", ("pursuer", "x"), True),
])
def test_scenario_numbers_must_be_json_numbers(open_client, name, where, value):
    body = scenario(name)
    node = body
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    r = open_client.post("/v1/plans", json=body)
    assert r.status_code == 422, r.text
    assert [i["loc"] for i in r.json()["issues"]] == [".".join(where)]


def test_integers_are_accepted_for_floats(open_client):
    body = scenario("bangladesh")
    body["pursuer"]["speed_mps"] = int(body["pursuer"]["speed_mps"])
    body["time_budget_s"] = 2
    assert open_client.post("/v1/plans", json=body).status_code == 201


def test_open_service_needs_no_token_and_ignores_one(open_client):
    assert open_client.get("/v1/plans").status_code == 200
    assert open_client.get("/v1/plans", headers=bearer("anything")).status_code == 200
    assert "GCS_AUTH_FILE" not in os.environ
