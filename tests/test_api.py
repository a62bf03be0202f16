"""HTTP API in-process (FastAPI TestClient) with the real planner, store and session files."""
from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from test_mission_plans import scaled_example
from mcap.reader import make_reader

from api.config import Settings
from api.main import create_app

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def scenario(name: str) -> dict:
    return json.loads((EXAMPLES / f"{name}.json").read_text())


@pytest.fixture
def data_dir(tmp_path) -> Path:
    return tmp_path / "data"


@pytest.fixture
def client(data_dir):
    with TestClient(create_app(Settings(data_dir=data_dir, max_body_bytes=64 * 1024, plan_executor="thread"))) as c:
        yield c


def test_created_plan_is_returned_listed_and_logged(client, data_dir):
    r = client.post("/v1/plans", json=scenario("bangladesh"))
    assert r.status_code == 201, r.text
    plan = r.json()
    assert plan["status"] == "ok" and plan["verification"]["ok"] is True
    assert len(plan["id"]) == 32 and r.headers["location"] == f"/v1/plans/{plan['id']}"
    got = client.get(f"/v1/plans/{plan['id']}").json()
    assert got["route"] == plan["route"] and got["f"] == plan["f"]
    listing = client.get("/v1/plans").json()
    assert listing["total"] == 1 and listing["items"][0]["id"] == plan["id"]
    assert listing["items"][0]["intercept_time_s"] == pytest.approx(plan["intercept"]["time_s"])

    geo = client.get(f"/v1/plans/{plan['id']}/geojson")
    assert geo.headers["content-type"].startswith("application/geo+json")
    assert geo.json() == plan["geojson"]

    log = client.get(f"/v1/plans/{plan['id']}/log.mcap")
    assert log.status_code == 200
    path = data_dir / "sessions" / "log.mcap"
    path.write_bytes(log.content)
    with open(path, "rb") as f:
        msgs = {c.topic: json.loads(m.data) for _, c, m in make_reader(f).iter_messages()}
    assert msgs["/scenario"]["name"] == "bangladesh"
    assert msgs["/plan"]["route"] == plan["route"]
    assert json.loads(msgs["/plan/geojson"]["geojson"]) == plan["geojson"]


def test_mission_endpoint_builds_items_for_each_arc_mode(client):
    pid = client.post("/v1/plans", json=scaled_example("ex2d")).json()["id"]
    loiter = client.get(f"/v1/plans/{pid}/mission").json()
    wps = client.get(f"/v1/plans/{pid}/mission", params={"arc_mode": "waypoints", "profile": "generic"}).json()
    assert loiter["arc_mode"] == "loiter" and wps["arc_mode"] == "waypoints" and wps["profile"] == "generic"
    assert loiter["items"][0]["seq"] == 0
    assert len(wps["items"]) > len(loiter["items"])  # arcs densified into waypoints
    bad = client.get(f"/v1/plans/{pid}/mission", params={"arc_mode": "spiral"})
    assert bad.status_code == 422 and bad.json()["issues"][0]["loc"] == "query.arc_mode"


def test_invalid_scenario_gets_field_level_reasons(client):
    bad = scenario("bangladesh")
    bad["pursuer"]["lat"] = 123
    del bad["target"]["speed_mps"]
    r = client.post("/v1/plans", json=bad)
    assert r.status_code == 422
    locs = {i["loc"] for i in r.json()["issues"]}
    assert locs == {"pursuer.lat", "target.speed_mps"}


@pytest.mark.parametrize("body", [b"{not json", b"[]", b'{"frame": "mars"}'])
def test_malformed_bodies_are_422_not_500(client, body):
    r = client.post("/v1/plans", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["detail"]


def test_infeasible_scenario_is_422_with_the_planners_reason(client):
    sc = scenario("ex1a")
    sc["airspaces"].append({"x": 0, "y": 0, "radius": 3})
    r = client.post("/v1/plans", json=sc)
    assert r.status_code == 422
    assert r.json()["error"] == "infeasible" and "inside airspace" in r.json()["detail"]


def test_query_options_override_mode_and_budget(client):
    r = client.post("/v1/plans", json=scenario("ex1a"), params={"mode": "avoid", "time_budget_s": 3})
    assert r.status_code == 201
    assert r.json()["mode"] == "avoid" and r.json()["scenario"]["time_budget_s"] == 3
    too_long = client.post("/v1/plans", json=scenario("ex1a"), params={"time_budget_s": 59})
    assert too_long.status_code == 422 and too_long.json()["issues"][0]["loc"] == "time_budget_s"


def test_body_over_the_limit_is_413_with_a_clear_body(client):
    sc = scenario("ex1a")
    sc["padding"] = "x" * (70 * 1024)
    r = client.post("/v1/plans", json=sc)
    assert r.status_code == 413 and r.json()["error"] == "too_large"


def test_more_airspaces_than_the_model_allows_is_422(client):
    sc = scenario("ex1a")
    from gcs.scenario import MAX_AIRSPACES
    sc["airspaces"] = [{"x": 100 + 5 * i, "y": 100, "radius": 1} for i in range(MAX_AIRSPACES + 1)]
    r = client.post("/v1/plans", json=sc)
    assert r.status_code == 422 and r.json()["issues"][0]["loc"] == "airspaces"


def test_unknown_and_malformed_ids(client):
    assert client.get("/v1/plans/" + "0" * 32).status_code == 404
    assert client.get("/v1/plans/" + "0" * 32 + "/log.mcap").status_code == 404
    assert client.get("/v1/plans/..%2Fetc").status_code in (404, 422)
    assert client.get("/v1/plans/ABC").status_code == 422
    assert client.get("/nowhere").json()["error"] == "not_found"


def test_pagination_and_persistence_across_restarts(data_dir):
    ids = []
    with TestClient(create_app(Settings(data_dir=data_dir, plan_executor="thread"))) as c:
        for name in ("ex1a", "ex1b", "ex1c"):
            ids.append(c.post("/v1/plans", json=scenario(name)).json()["id"])
    with TestClient(create_app(Settings(data_dir=data_dir, plan_executor="thread"))) as c:
        page = c.get("/v1/plans", params={"offset": 1, "limit": 1}).json()
        assert page["total"] == 3 and [i["id"] for i in page["items"]] == ids[1:2]
        assert [c.get(f"/v1/plans/{i}").status_code for i in ids] == [200] * 3
        assert c.get("/healthz").json() == {"status": "ok", "version": c.app.version, "plans": 3}


def test_process_pool_plans_the_same_as_threads(data_dir, tmp_path):
    sc = scenario("ex2b")
    with TestClient(create_app(Settings(data_dir=data_dir, plan_executor="process", plan_workers=1))) as c:
        by_process = c.post("/v1/plans", json=sc).json()
        bad = copy.deepcopy(sc)
        bad["pursuer"]["speed"] = -1
        assert c.post("/v1/plans", json=bad).status_code == 422
    with TestClient(create_app(Settings(data_dir=tmp_path / "other", plan_executor="thread"))) as c:
        by_thread = c.post("/v1/plans", json=sc).json()
    assert by_process["lengths"] == by_thread["lengths"] and by_process["route"] == by_thread["route"]


def test_openapi_document_lists_every_route(client):
    paths = client.get("/openapi.json").json()["paths"]
    for p in ("/v1/plans", "/v1/plans/{plan_id}", "/v1/plans/{plan_id}/geojson", "/v1/plans/{plan_id}/mission",
              "/v1/plans/{plan_id}/log.mcap", "/v1/plans/{plan_id}/uploads", "/healthz"):
        assert p in paths
    assert client.get("/docs").status_code == 200


def test_chunked_body_over_the_limit_is_413_too(client):
    def chunks():
        yield b'{"frame": "local", "pad": "'
        for _ in range(80):
            yield b"x" * 1024
        yield b'"}'

    r = client.post("/v1/plans", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413 and "exceeds" in r.json()["detail"]


def test_one_upload_per_plan_at_a_time(data_dir):
    from gcs.errors import UploadBusyError
    from api.store import Store
    store = Store(data_dir)
    store.claim_upload("a" * 32)
    with pytest.raises(UploadBusyError, match="already has an upload"):
        store.claim_upload("a" * 32)
    store.claim_upload("b" * 32)  # other plans are not blocked
    store.release_upload("a" * 32)
    store.claim_upload("a" * 32)
    store.close()


def test_leftover_part_files_are_removed_on_start(data_dir):
    sessions = data_dir / "sessions"
    sessions.mkdir(parents=True)
    stale = sessions / ("c" * 32 + ".mcap.part")
    stale.write_bytes(b"\x89MCAP0\r\n half a session")
    os.utime(stale, (time.time() - 60, time.time() - 60))
    with TestClient(create_app(Settings(data_dir=data_dir, plan_executor="thread"))) as c:
        assert c.get("/healthz").status_code == 200
    assert list(sessions.iterdir()) == []


def test_concurrent_plans_on_threads_match_sequential_ones(data_dir):
    import asyncio
    import random

    import httpx

    rng = random.Random(11)
    names = ["ex1a", "ex1b", "ex2b", "ex2d"]
    bodies = []
    for i in range(24):
        sc = scenario(names[i % 4])
        sc["target"]["x"] += rng.uniform(-0.2, 0.2)
        bodies.append(sc)
    # One client sending all 24 at once: raise its in-flight cap (fairness is tested elsewhere).
    app = create_app(Settings(data_dir=data_dir, plan_executor="thread", plan_workers=4,
                              client_plans=24, max_plans_queued=32))

    async def go():
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=transport, base_url="http://localhost") as c:
                together = await asyncio.gather(*(c.post("/v1/plans", json=b) for b in bodies))
                one_by_one = [await c.post("/v1/plans", json=b) for b in bodies]
        return together, one_by_one

    together, one_by_one = asyncio.run(go())
    assert [r.status_code for r in together] == [201] * 24
    assert [r.json()["lengths"] for r in together] == [r.json()["lengths"] for r in one_by_one]
