"""Every cost bounded, every failure mapped: the reproductions of docs/api.md "Bounds" as tests.

Timing is never asserted: slow clients are a real socket against a short configured timeout,
concurrency is jobs that block until the test releases them.
"""
from __future__ import annotations

import asyncio
import json
import re
import socket
import sqlite3
import threading
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest
import uvicorn
from fastapi.testclient import TestClient

from api.config import Settings
from api.main import create_app
from api.planning import PlanRunner, plan_job
from api.store import Store
from gcs.cli import main as cli_main
from gcs.errors import OverloadedError, StorageError, TooManyRequestsError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def scenario(example: str = "ex1a", **changes) -> dict:
    return {**json.loads((EXAMPLES / f"{example}.json").read_text()), **changes}


def huge_arcs() -> dict:
    """Plans fine, but its 1,000 km turns densify past what ArduPlane stores (655 items)."""
    d = scenario(unit_m=1e5)
    d["pursuer"] = {**d["pursuer"], "speed": 300 / 1e5, "min_turn_radius": 10}
    d["target"] = {**d["target"], "speed": 50 / 1e5}
    return d


def settings(tmp_path: Path, **kw) -> Settings:
    return Settings(data_dir=tmp_path / "data", plan_executor="thread", plan_workers=2, **kw)


@pytest.fixture
def client(tmp_path):
    # One configured vehicle on the discard port: nothing there answers, and nothing may be sent.
    vehicles = [{"name": "discard", "connect": "udpout:127.0.0.1:9"}]
    with TestClient(create_app(settings(tmp_path, vehicles=vehicles))) as c:
        yield c


@pytest.fixture
def serve_env(monkeypatch):
    """`gcs serve` run in-process puts its flags into the environment: restore it afterwards."""
    import os
    for key in ("GCS_ALLOWED_HOSTS", "GCS_DATA_DIR", "GCS_AUTH_FILE", "GCS_PLAN_EXECUTOR"):
        if key in os.environ:
            monkeypatch.setenv(key, os.environ[key])
        else:
            monkeypatch.delenv(key, raising=False)


def _sessions(tmp_path: Path) -> list[Path]:
    return sorted((tmp_path / "data" / "sessions").iterdir())


# --- bounds at planning ---------------------------------------------------------------------

@pytest.mark.parametrize("changes, loc, words", [
    ({"unit_m": 1e300}, "pursuer.min_turn_radius", "5,000 km"),
    ({"unit_m": 10, "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1e9}},
     "pursuer.min_turn_radius", "1e+10 m"),
    ({"unit_m": 1e-6}, "pursuer.min_turn_radius", "at least 1 mm"),
    ({"name": "\ud800"}, "name", "surrogate"),
    ({"airspaces": [{"x": 4, "y": 0, "radius": 2, "name": "a\udfff"}]}, "airspaces[0].name", "surrogate"),
    ({"name": "n" * 201}, "name", "at most 200 characters"),
    ({"note": "n" * 201}, "note", "at most 200 characters"),
])
def test_scenarios_out_of_bounds_are_422_at_their_path_and_leave_nothing_behind(client, tmp_path, changes,
                                                                                  loc, words):
    # Sent as bytes: the JSON escape "\ud800" is valid JSON, but not encodable as UTF-8 text.
    r = client.post("/v1/plans", content=json.dumps(scenario(**changes)).encode(),
                    headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    issue = next(i for i in r.json()["issues"] if i["loc"] == loc)
    assert words in issue["msg"]
    assert _sessions(tmp_path) == [] and client.get("/v1/plans").json()["total"] == 0


def test_the_cli_refuses_the_same_scenario_with_exit_2_and_the_path(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scenario(unit_m=1e300)))
    assert cli_main(["plan", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pursuer.min_turn_radius: 1 x unit_m 1e+300" in err[0]


# --- mission size ---------------------------------------------------------------------------

def test_a_mission_past_the_profile_capacity_is_refused_before_it_is_built(client):
    r = client.post("/v1/plans", json=huge_arcs())
    assert r.status_code == 201, r.text
    pid = r.json()["id"]
    for url in (f"/v1/plans/{pid}/mission?arc_mode=waypoints", f"/v1/plans/{pid}/export?format=qgc"):
        r = client.get(url)
        assert r.status_code == 422, r.text
        assert r.json()["issues"][0]["loc"] == "mission"
        assert "past 655 items, the most the ardupilot-plane profile stores" in r.json()["detail"]
    # A vehicle that stores any loiter radius takes the arcs as a few loiters; densified, the
    # same arcs are past what the service returns (GCS_MAX_MISSION_ITEMS, 2000).
    r = client.get(f"/v1/plans/{pid}/mission", params={"profile": "generic"})
    assert r.status_code == 200 and len(r.json()["items"]) < 20
    r = client.get(f"/v1/plans/{pid}/mission", params={"profile": "generic", "arc_mode": "waypoints"})
    assert r.status_code == 422 and "past 2000 items, the most this service returns" in r.json()["detail"]
    # The upload is refused before any socket opens (nothing listens on the discard port).
    r = client.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "discard"})
    assert r.status_code == 422 and "past 655 items" in r.json()["detail"]


def test_the_service_cap_bounds_generic_missions_too(tmp_path):
    with TestClient(create_app(settings(tmp_path, max_mission_items=100))) as c:
        pid = c.post("/v1/plans", json=huge_arcs()).json()["id"]
        r = c.get(f"/v1/plans/{pid}/mission", params={"profile": "generic", "arc_mode": "waypoints"})
        assert r.status_code == 422 and "past 100 items, the most this service returns" in r.json()["detail"]


def test_export_cli_refuses_an_oversized_mission_with_exit_2(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(huge_arcs()))
    assert cli_main(["export", str(path), "--format", "waypoints", "--out", str(tmp_path / "m.txt")]) == 2
    assert "past 655 items" in capsys.readouterr().err
    assert not (tmp_path / "m.txt").exists()


# --- renders and plots ----------------------------------------------------------------------

def test_renders_beyond_the_cap_get_503_while_other_routes_answer(tmp_path, monkeypatch):
    from api.routes import outputs
    release, entered = threading.Event(), threading.Event()
    real = outputs._figure

    def slow(*args):
        entered.set()
        release.wait(30)
        return real(*args)
    monkeypatch.setattr(outputs, "_figure", slow)
    app = create_app(settings(tmp_path, max_renders=1, render_workers=1))

    async def go():
        async with app.router.lifespan_context(app):
            async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://testserver") as c:
                pid = (await c.post("/v1/plans", json=scenario())).json()["id"]
                first = asyncio.create_task(c.get(f"/v1/plans/{pid}/plot.svg"))
                await asyncio.to_thread(entered.wait, 30)
                second = await c.get(f"/v1/plans/{pid}/plot.png")
                health = await c.get("/healthz")
                release.set()
                return await first, second, health

    first, second, health = asyncio.run(go())
    assert first.status_code == 200 and first.text.startswith("<?xml")
    assert second.status_code == 503 and second.headers["Retry-After"] == "1"
    assert second.json()["detail"] == "1 renders are already in progress"
    assert health.status_code == 200


def test_lonlat_plot_at_the_antimeridian_is_drawn(client):
    pid = client.post("/v1/plans", json=scenario(origin={"lat": 80, "lon": 180})).json()["id"]
    r = client.get(f"/v1/plans/{pid}/plot.png", params={"axes": "lonlat"})
    assert r.status_code == 200 and r.content[:8] == b"\x89PNG\r\n\x1a\n"


# --- planning fairness ----------------------------------------------------------------------

class Gate:
    """A planning job that holds its worker until released, for scenarios named "hog"."""

    def __init__(self):
        self.release = threading.Event()
        self.started = threading.Semaphore(0)

    def __call__(self, data):
        if data.get("name") == "hog":
            self.started.release()
            self.release.wait(60)
        return plan_job(data)


def test_one_client_hogging_the_planner_gets_429_and_the_others_are_served(tmp_path):
    app = create_app(settings(tmp_path))
    gate = Gate()

    async def go():
        async with app.router.lifespan_context(app):
            app.state.runner.close()
            app.state.runner = PlanRunner("thread", 2, per_client=1, max_queued=3, job=gate)

            def client(host):
                return httpx.AsyncClient(transport=httpx.ASGITransport(app=app, client=(host, 5000)),
                                         base_url="http://testserver", timeout=60)
            async with client("10.0.0.1") as hog, client("10.0.0.2") as other:
                held = asyncio.create_task(hog.post("/v1/plans", json=scenario(name="hog")))
                await asyncio.to_thread(gate.started.acquire, True, 30)
                again = await hog.post("/v1/plans", json=scenario(name="hog"))
                served = await other.post("/v1/plans", json=scenario())
                gate.release.set()
                return await held, again, served

    held, again, served = asyncio.run(go())
    assert again.status_code == 429 and again.headers["Retry-After"] == "1"
    assert again.json()["error"] == "too_many_requests"
    assert served.status_code == 201 and held.status_code == 201


def test_with_tokens_fairness_follows_the_token_not_the_address(tmp_path):
    from api.auth import add_token
    auth = tmp_path / "tokens.json"
    hog_token, other_token = add_token(auth, "planner")[1], add_token(auth, "planner")[1]
    app = create_app(settings(tmp_path, auth_file=auth))
    gate = Gate()

    async def go():
        async with app.router.lifespan_context(app):
            app.state.runner.close()
            app.state.runner = PlanRunner("thread", 2, per_client=1, max_queued=3, job=gate)

            def client(token):  # both from one address, as behind one NAT or proxy
                return httpx.AsyncClient(transport=httpx.ASGITransport(app=app, client=("10.0.0.1", 5000)),
                                         base_url="http://testserver", timeout=60,
                                         headers={"Authorization": f"Bearer {token}"})
            async with client(hog_token) as hog, client(other_token) as other:
                held = asyncio.create_task(hog.post("/v1/plans", json=scenario(name="hog")))
                await asyncio.to_thread(gate.started.acquire, True, 30)
                again = await hog.post("/v1/plans", json=scenario(name="hog"))
                served = await other.post("/v1/plans", json=scenario())
                gate.release.set()
                return await held, again, served

    held, again, served = asyncio.run(go())
    assert again.status_code == 429
    assert served.status_code == 201 and held.status_code == 201


def test_the_runner_bounds_jobs_per_client_and_in_all():
    gate = Gate()
    runner = PlanRunner("thread", 1, per_client=2, max_queued=3, job=gate)
    hog = scenario(name="hog")

    async def go():
        jobs = [asyncio.create_task(runner.plan(hog, 60, client=c)) for c in ("a", "a", "b")]
        await asyncio.sleep(0)
        with pytest.raises(TooManyRequestsError):
            await runner.plan(hog, 60, client="a")
        with pytest.raises(OverloadedError):
            await runner.plan(hog, 60, client="c")
        assert dict(runner.in_flight) == {"a": 2, "b": 1}
        gate.release.set()
        plans = await asyncio.gather(*jobs)
        await asyncio.sleep(0)  # the release callbacks run on the loop
        return plans

    try:
        plans = asyncio.run(go())
    finally:
        runner.close()
    assert [p.status for p in plans] == ["ok"] * 3 and not runner.in_flight


# --- the index ------------------------------------------------------------------------------

def _old_index(data_dir: Path, plan: dict) -> None:
    """A data dir as the service wrote it before the summary columns (user_version 0)."""
    data_dir.mkdir(parents=True)
    db = sqlite3.connect(data_dir / "index.sqlite3")
    db.executescript("CREATE TABLE plans (id TEXT PRIMARY KEY, created REAL NOT NULL, name TEXT, "
                     "status TEXT NOT NULL, route TEXT, scenario TEXT NOT NULL, plan TEXT NOT NULL);")
    db.execute("INSERT INTO plans VALUES (?,?,?,?,?,?,?)",
               ("a" * 32, 1.0, "old", "ok", plan["route"], "{}", json.dumps(plan)))
    db.execute("INSERT INTO plans VALUES (?,?,?,?,?,?,?)", ("b" * 32, 2.0, "broken", "ok", "LS", "{}", "{not json"))
    db.commit()
    db.close()


def test_listing_reads_summary_columns_of_a_migrated_index(tmp_path):
    kind, plan = plan_job(scenario())
    assert kind == "ok"
    _old_index(tmp_path / "data", plan)
    store = Store(tmp_path / "data")
    try:
        total, rows = store.list_plans(0, 10)
    finally:
        store.close()
    # The second row's plan document is not JSON: a listing that parsed documents would fail.
    assert total == 2 and [r.name for r in rows] == ["old", "broken"]
    assert rows[0].intercept_time_s == plan["intercept"]["time_s"] and rows[1].intercept_time_s is None
    db = sqlite3.connect(tmp_path / "data" / "index.sqlite3")
    assert db.execute("PRAGMA user_version").fetchone()[0] == 1
    db.close()


def _corrupt(path: Path) -> None:
    db = sqlite3.connect(path)
    db.executescript("CREATE TABLE t (x TEXT); CREATE INDEX t_x ON t (x);")
    db.executemany("INSERT INTO t VALUES (?)", [("row %d " % i * 20,) for i in range(2000)])
    db.commit()
    db.close()
    raw = bytearray(path.read_bytes())
    raw[8192:8192 + 4096] = b"\xa5" * 4096  # one page of garbage in the middle of the b-trees
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("damage, words", [
    (lambda p: p.write_bytes(b""), "is empty (0 bytes)"),
    (_corrupt, "is corrupt"),
    (lambda p: p.write_bytes(b"not a database at all" * 100), "cannot be used"),
])
def test_a_bad_index_is_one_line_and_exit_2_for_serve(tmp_path, capsys, serve_env, damage, words):
    data = tmp_path / "data"
    data.mkdir()
    damage(data / "index.sqlite3")
    with pytest.raises(StorageError, match=re.escape(words)):
        Store(data)
    assert cli_main(["serve", "--port", "0", "--data-dir", str(data)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gcs serve: storage_error: ") and words in err[0]


def test_a_data_dir_that_is_a_file_is_exit_2(tmp_path, capsys, serve_env):
    (tmp_path / "file").write_text("x")
    assert cli_main(["serve", "--port", "0", "--data-dir", str(tmp_path / "file")]) == 2
    assert "cannot be used" in capsys.readouterr().err


def test_a_database_error_while_serving_is_503_storage_error(client, monkeypatch):
    def malformed(*_):
        raise sqlite3.DatabaseError("database disk image is malformed")
    monkeypatch.setattr(client.app.state.store, "list_plans", malformed)
    r = client.get("/healthz")
    assert r.status_code == 503 and r.json()["error"] == "storage_error"
    assert "database disk image is malformed" in r.json()["detail"] and "Retry-After" not in r.headers


# --- a real server: keep-alive after errors, slow bodies -----------------------------------

@contextmanager
def real_server(app):
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        for _ in range(600):
            if server.started:
                break
            threading.Event().wait(0.05)
        assert server.started
        yield sock.getsockname()[1]
    finally:
        server.should_exit = True
        thread.join(30)
        sock.close()


def _response(conn: socket.socket) -> tuple[int, dict, bytes]:
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = conn.recv(65536)
        if not chunk:
            raise ConnectionError("closed before a response")
        data += chunk
    head, rest = data.split(b"\r\n\r\n", 1)
    lines = head.decode().split("\r\n")
    headers = {k.lower(): v.strip() for k, v in (ln.split(":", 1) for ln in lines[1:])}
    while len(rest) < int(headers.get("content-length", 0)):
        rest += conn.recv(65536)
    return int(lines[0].split()[1]), headers, rest


def test_the_connection_stays_usable_after_every_kind_of_error(tmp_path):
    app = create_app(settings(tmp_path))

    @app.get("/boom")
    def boom():
        raise RuntimeError("a bug")

    bad = json.dumps(scenario(unit_m=1e300)).encode()
    requests = [
        b"GET /boom HTTP/1.1\r\nHost: testserver\r\n\r\n",
        b"POST /v1/plans HTTP/1.1\r\nHost: testserver\r\nContent-Type: application/json\r\nContent-Length: "
        + str(len(bad)).encode() + b"\r\n\r\n" + bad,
        b"GET /v1/plans/" + b"0" * 32 + b" HTTP/1.1\r\nHost: testserver\r\n\r\n",
        b"GET /healthz HTTP/1.1\r\nHost: testserver\r\n\r\n",
    ]
    with real_server(app) as port, socket.create_connection(("127.0.0.1", port), timeout=30) as conn:
        statuses = []
        for req in requests:
            conn.sendall(req)
            status, headers, body = _response(conn)
            statuses.append(status)
            assert headers.get("connection") != "close"
            if status >= 400:
                assert set(json.loads(body)) == {"error", "detail", "issues"}
    assert statuses == [500, 422, 404, 200]

    # The same through httpx: one client, one pooled connection, the first request failing.
    with real_server(app) as port, httpx.Client(base_url=f"http://127.0.0.1:{port}",
                                                limits=httpx.Limits(max_connections=1)) as c:
        assert c.get("/boom").json() == {"error": "internal", "detail": "internal error (RuntimeError)",
                                         "issues": []}
        assert c.get("/healthz").status_code == 200


def test_a_body_that_stops_arriving_is_408(tmp_path):
    app = create_app(settings(tmp_path, body_timeout_s=0.3))
    with real_server(app) as port, socket.create_connection(("127.0.0.1", port), timeout=30) as conn:
        conn.sendall(b"POST /v1/plans HTTP/1.1\r\nHost: testserver\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 1000\r\n\r\n{\"frame\":")
        status, headers, body = _response(conn)  # then nothing more is sent
    assert status == 408 and headers["connection"] == "close"
    assert json.loads(body) == {"error": "body_timeout", "detail": "request body not received within 0.3 s",
                                "issues": []}
