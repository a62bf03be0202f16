"""End to end: `gcs serve` and the mock vehicle as real subprocesses on 127.0.0.1.

Every subprocess is killed in a finally; every wait has a deadline.
"""
from __future__ import annotations

import asyncio
import json
import os
import random
import select
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import httpx
from mcap.reader import make_reader

from gcs.session.log import TOPICS, read_session
from gcs.session.records import LIVE_TOPICS
from test_mission_plans import scaled_example
from upload_wait import events, finished, sse

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
BANGLADESH_HOME = "22.7376833,89.057125,10"


def scenario(name: str) -> dict:
    return json.loads((EXAMPLES / f"{name}.json").read_text())


def _stop(proc: subprocess.Popen, sig=signal.SIGTERM) -> None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


class Server:
    def __init__(self, data_dir: Path, env: dict[str, str] | None = None, args: tuple[str, ...] = ()):
        self.data_dir = data_dir
        self.args = args
        self.env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
        self.proc: subprocess.Popen | None = None
        self.url = ""

    def start(self) -> "Server":
        # Port 0: the server binds a free port and prints it on its first line.
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gcs.cli", "serve", "--port", "0", "--data-dir", str(self.data_dir), *self.args],
            cwd=ROOT, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], 60)
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith("listening on http://"):
            _stop(self.proc, signal.SIGKILL)
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()[-2000:]}")
        self.url = line.split()[-1]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and self.proc.poll() is None:
            try:
                if httpx.get(f"{self.url}/healthz", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                time.sleep(0.1)
        _stop(self.proc, signal.SIGKILL)
        raise RuntimeError(f"server did not answer: {self.proc.stderr.read()[-2000:]}")

    def kill(self) -> None:
        if self.proc is not None:
            _stop(self.proc, signal.SIGKILL)

    def stop(self) -> None:
        if self.proc is not None:
            _stop(self.proc)


def vehicles(**urls: str) -> str:
    """GCS_VEHICLES for the server: the vehicles its uploads may name."""
    return json.dumps([{"name": n, "connect": u} for n, u in urls.items()])


@contextmanager
def server(data_dir: Path, args: tuple[str, ...] = (), **env: str):
    s = Server(data_dir, env, args)
    try:
        yield s.start()
    finally:
        s.stop()  # SIGTERM: a clean shutdown also ends its planning processes


@contextmanager
def mock_vehicle(*args: str):
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--listen", "udpin:127.0.0.1:0", *args],
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 30)
        line = proc.stdout.readline() if ready else ""
        if not line.startswith("listening on udpin:127.0.0.1:"):
            raise RuntimeError(f"mock vehicle did not start: {line!r}")
        yield int(line.rsplit(":", 1)[1])
    finally:
        _stop(proc, signal.SIGKILL)


def test_bangladesh_upload_and_flight_are_in_the_session_log(tmp_path):
    with mock_vehicle("--speedup", "50", "--home", BANGLADESH_HOME) as port, \
            server(tmp_path / "data", GCS_VEHICLES=vehicles(mock=f"udpout:127.0.0.1:{port}")) as srv:
        plan = httpx.post(f"{srv.url}/v1/plans", json=scenario("bangladesh"), timeout=30).json()
        r = httpx.post(f"{srv.url}/v1/plans/{plan['id']}/uploads", timeout=30,
                       json={"vehicle": "mock", "start": True, "fence": True, "track_s": 4})
        assert r.status_code == 202, r.text
        assert r.json()["state"] == "started" and r.json()["ok"] is False and r.json()["vehicle"] == "mock"
        assert r.headers["location"] == f"/v1/uploads/{r.json()['id']}"
        seen = events(srv.url, r.json()["id"])
        kinds = [k for k, _ in seen]
        assert kinds[-1] == "done" and kinds.count("done") == 1 and "position" in kinds, kinds
        stages = [d["stage"] for k, d in seen if k == "progress"]
        assert stages[0] == "connect" and {"upload mission", "upload fence", "verify mission"} <= set(stages)
        fixes = [d for k, d in seen if k == "position"]
        assert all(20 < f["lat"] < 26 and 86 < f["lon"] < 93 for f in fixes)  # around the Bangladesh home
        up = httpx.get(f"{srv.url}{r.headers['location']}").json()
        assert seen[-1][1].items() <= up.items() and up["mission"]["items"]  # the event leaves the mission out
        assert up["state"] == "done" and up["verified"] is True and up["started"] is True and up["ok"] is True
        assert [u["id"] for u in httpx.get(f"{srv.url}/v1/plans/{plan['id']}/uploads").json()] == [up["id"]]
        log_bytes = httpx.get(f"{srv.url}/v1/plans/{plan['id']}/log.mcap", timeout=30).content
    path = tmp_path / "session.mcap"
    path.write_bytes(log_bytes)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        by_topic: dict[str, list] = {t: [] for t in topics}
        for _, channel, message in reader.iter_messages():
            by_topic[channel.topic].append((message.log_time, json.loads(message.data)))
    assert topics == set(TOPICS)
    assert all(by_topic[t] for t in TOPICS if t not in LIVE_TOPICS), {t: len(m) for t, m in by_topic.items()}
    n_items = len(by_topic["/mission"][0][1]["items"])
    n_fence = len(by_topic["/fence"][0][1]["items"])
    tx = [m["name"] for _, m in by_topic["/mavlink/tx"]]
    rx = [m["name"] for _, m in by_topic["/mavlink/rx"]]
    assert tx.count("MISSION_ITEM_INT") >= n_items + n_fence
    assert tx.count("MISSION_COUNT") >= 2 and tx.count("COMMAND_LONG") >= 3
    assert rx.count("MISSION_ACK") >= 2 and "GLOBAL_POSITION_INT" in rx
    assert up["items_acked"] == n_items + n_fence
    fixes = by_topic["/vehicle/fix"]
    stamps = [m["timestamp"]["sec"] * 10**9 + m["timestamp"]["nsec"] for _, m in fixes]
    assert stamps == sorted(stamps) and [t for t, _ in fixes] == sorted(t for t, _ in fixes)
    assert len(fixes) == rx.count("GLOBAL_POSITION_INT")
    states = [m["state"] for _, m in by_topic["/upload/status"]]
    assert states[0] == "started" and states[-1] == "done" and set(states[1:-1]) == {"progress"}
    stages = {m["stage"] for _, m in by_topic["/upload/status"] if m["state"] == "progress"}
    assert {"connect", "upload mission", "upload fence", "verify mission"} <= stages


def test_sigkill_during_an_upload_loses_no_acknowledged_plan(tmp_path):
    data = tmp_path / "data"
    with mock_vehicle("--speedup", "2", "--home", BANGLADESH_HOME) as port:
        with server(data, GCS_VEHICLES=vehicles(mock=f"udpout:127.0.0.1:{port}")) as srv:
            ids = [httpx.post(f"{srv.url}/v1/plans", json=scenario(n), timeout=30).json()["id"]
                   for n in ("ex1a", "ex2c", "bangladesh")]
            upload = httpx.post(f"{srv.url}/v1/plans/{ids[2]}/uploads", timeout=30,
                                json={"vehicle": "mock", "start": True, "track_s": 60})
            assert upload.status_code == 202, upload.text
            part = data / "sessions" / f"{ids[2]}.mcap.part"
            deadline = time.monotonic() + 30
            while not part.exists() and time.monotonic() < deadline:
                time.sleep(0.05)
            assert part.exists(), "the upload never started writing its session"
            time.sleep(0.5)  # well into the transfer
            workers = _children(srv.proc.pid)
            assert workers, "the server should plan in worker processes"
            srv.kill()
            deadline = time.monotonic() + 10
            while any(_alive(p) for p in workers) and time.monotonic() < deadline:
                time.sleep(0.1)
            assert not any(_alive(p) for p in workers), "planning processes outlived the killed server"
        with server(data) as srv:
            for pid in ids:
                got = httpx.get(f"{srv.url}/v1/plans/{pid}", timeout=10)
                assert got.status_code == 200 and got.json()["id"] == pid
            sessions = sorted((data / "sessions").iterdir())
            assert [p.name for p in sessions] == sorted(f"{i}.mcap" for i in ids)  # the part file is gone
            for p in sessions:
                log = read_session(p)
                assert log.counts()["/plan"] == 1
            # The interrupted upload left its write-ahead records: the session's "started"
            # record (the part file with the rest is gone) and the index row, now reported
            # as interrupted: the vehicle may hold the mission, or be flying it.
            statuses = read_session(data / "sessions" / f"{ids[2]}.mcap").all("/upload/status")
            assert [(s["state"], s["connect"]) for s in statuses] == [("started", "vehicle:mock")]
            uploads = httpx.get(f"{srv.url}/v1/plans/{ids[2]}/uploads", timeout=10).json()
            assert [(u["state"], u["ok"], u["vehicle"]) for u in uploads] == [("interrupted", False, "mock")]
            assert "udpout" not in json.dumps(uploads)
            assert httpx.get(f"{srv.url}/v1/uploads/{upload.json()['id']}", timeout=10).json() == uploads[0]


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"  # a zombie has exited; only its parent's wait is missing


def _perturbed(rng: random.Random, name: str) -> dict:
    sc = scenario(name)
    sc["target"]["x"] += rng.uniform(-0.3, 0.3)
    sc["target"]["y"] += rng.uniform(-0.3, 0.3)
    sc["name"] = f"{name}-{rng.randrange(10**6)}"
    return sc


def test_fifty_concurrent_posts_all_plan_and_verify(tmp_path):
    rng = random.Random(7)
    names = sorted(p.stem for p in EXAMPLES.glob("ex*.json"))
    bodies = [_perturbed(rng, names[i % len(names)]) for i in range(50)]

    async def post_all(url: str) -> list[httpx.Response]:
        async with httpx.AsyncClient(base_url=url, timeout=120) as client:
            return await asyncio.gather(*(client.post("/v1/plans", json=b) for b in bodies))

    # All 50 come from one address: lift its in-flight cap (fairness is tested in test_api_bounds.py).
    with server(tmp_path / "data", GCS_CLIENT_PLANS="50", GCS_MAX_PLANS_QUEUED="64") as srv:
        responses = asyncio.run(post_all(srv.url))
        assert [r.status_code for r in responses] == [201] * 50, [r.text for r in responses if r.status_code != 201][:2]
        plans = [r.json() for r in responses]
        assert all(p["verification"]["ok"] is True for p in plans)
        assert len({p["id"] for p in plans}) == 50
        assert len({(p["route"], round(p["f"], 9)) for p in plans}) == 50  # 50 different answers
        for body, plan in zip(bodies, plans):
            assert plan["scenario"]["target"]["x"] == body["target"]["x"]
        assert httpx.get(f"{srv.url}/v1/plans", params={"limit": 100}).json()["total"] == 50


def test_upload_to_a_silent_vehicle_is_504_in_bounded_time(tmp_path):
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))  # bound, so nothing answers and nothing errors either
    try:
        with server(tmp_path / "data", GCS_LINK_TIMEOUT_S="1",
                    GCS_VEHICLES=vehicles(silent=f"udpout:127.0.0.1:{silent.getsockname()[1]}")) as srv:
            pid = httpx.post(f"{srv.url}/v1/plans", json=scaled_example("ex1a"), timeout=30).json()["id"]
            r = httpx.post(f"{srv.url}/v1/plans/{pid}/uploads", timeout=30, json={"vehicle": "silent"})
            assert r.status_code == 202, r.text
            up = finished(lambda path: httpx.get(f"{srv.url}{path}", timeout=10).json(), r.json()["id"], 30)
            assert up["state"] == "failed" and up["status"] == 504 and up["error"] == "transfer_failed"
            failed = httpx.get(f"{srv.url}/v1/plans/{pid}/uploads").json()
            assert failed == [up]
            # A stream opened after the end replays the upload, then ends.
            seen = events(srv.url, up["id"])
            assert seen[0] == ("progress", {"stage": "connect", "done": 0, "total": 1})
            assert [k for k, _ in seen] == ["progress", "failed"] and seen[1][1].items() <= up.items()
            log = httpx.get(f"{srv.url}/v1/plans/{pid}/log.mcap").content
        path = tmp_path / "s.mcap"
        path.write_bytes(log)
        statuses = read_session(path).all("/upload/status")
        assert [s["state"] for s in statuses] == ["started", "progress", "failed"]  # failed while connecting
        assert statuses[-1]["failure"] == "no_heartbeat"
    finally:
        silent.close()


def _crowded(seed: int) -> dict:
    """ex2d with 64 small airspaces: the slowest planning the scenario model allows here."""
    rng = random.Random(seed)
    sc = scenario("ex2d")
    air: list[dict] = []
    while len(air) < 64:
        x, y = rng.uniform(-30, 60), rng.uniform(-30, 60)
        if x * x + y * y > 36 and all((x - a["x"]) ** 2 + (y - a["y"]) ** 2 > 16 for a in air):
            air.append({"x": x, "y": y, "radius": 1.0})
    return {**sc, "airspaces": air, "mode": "avoid"}


# What a slow plan may end with on a busy machine (docs/api.md, "Errors"): its own time budget
# ran out (422 timeout), or no worker finished it within budget + grace (503 overloaded).
PLAN_OUTCOMES = {201: None, 422: "timeout", 503: "overloaded"}


def test_planning_does_not_block_other_requests(tmp_path):
    done: list[tuple[str, httpx.Response]] = []

    async def go(url: str) -> None:
        async with httpx.AsyncClient(base_url=url, timeout=120) as client:
            async def plan(i: int):
                done.append(("plan", await client.post("/v1/plans", json=_crowded(i))))

            async def health():
                await asyncio.sleep(0.05)  # the plans are in the workers by now
                done.append(("healthz", await client.get("/healthz")))

            await asyncio.gather(*(plan(i) for i in range(6)), health())

    # One client sends all six: lift its in-flight cap (fairness is tested in test_api_bounds.py).
    with server(tmp_path / "data", GCS_CLIENT_PLANS="6", GCS_MAX_PLANS_QUEUED="8") as srv:
        asyncio.run(go(srv.url))
    # Six plans of 64 airspaces queue on two planning processes; the event loop is free,
    # so the health check is answered while they are still queued. How many of them
    # finish within their budget depends on the machine's load, so each may end in any
    # documented outcome, but in one of them, with a verified plan or a clear error.
    assert [kind for kind, _ in done] == ["healthz"] + ["plan"] * 6
    assert done[0][1].status_code == 200
    for _, r in done[1:]:
        assert r.status_code in PLAN_OUTCOMES, r.text
        if r.status_code == 201:
            assert r.json()["verification"]["ok"] is True
        else:
            assert r.json()["error"] == PLAN_OUTCOMES[r.status_code], r.text
            assert r.status_code != 503 or r.headers["Retry-After"] == "1"


def test_uploads_beyond_the_slots_are_refused_at_once(tmp_path):
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    url = f"udpout:127.0.0.1:{silent.getsockname()[1]}"

    async def go(base: str) -> list[int]:
        async with httpx.AsyncClient(base_url=base, timeout=60) as client:
            ids = [(await client.post("/v1/plans", json=scaled_example(n))).json()["id"] for n in ("ex1a", "ex1b")]
            first = await client.post(f"/v1/plans/{ids[0]}/uploads", json={"vehicle": "silent"})
            # The first one holds the only slot, waiting for a heartbeat, until it times out.
            second = await client.post(f"/v1/plans/{ids[1]}/uploads", json={"vehicle": "silent"})
            health = await client.get("/healthz")  # other routes are not starved meanwhile
            state = (await client.get(f"/v1/uploads/{first.json()['id']}")).json()["state"]
            return [first.status_code, second.status_code, health.status_code, state]

    try:
        with server(tmp_path / "data", GCS_MAX_UPLOADS="1", GCS_LINK_TIMEOUT_S="3",
                    GCS_VEHICLES=vehicles(silent=url)) as srv:
            assert asyncio.run(go(srv.url)) == [202, 503, 200, "started"]
    finally:
        silent.close()


def _gcs(*args: str) -> str:
    r = subprocess.run([sys.executable, "-m", "gcs.cli", *args], cwd=ROOT, capture_output=True, text=True,
                       timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_tokens_roles_and_host_names_on_a_real_server(tmp_path):
    auth = str(tmp_path / "auth.json")
    token = {role: _gcs("token", "add", "--role", role, "--auth-file", auth).splitlines()[-1]
             for role in ("viewer", "planner", "operator")}

    def as_(role: str) -> dict:
        return {"Authorization": f"Bearer {token[role]}"}

    with server(tmp_path / "data", args=("--auth-file", auth)) as srv:
        r = httpx.get(f"{srv.url}/v1/plans", timeout=10)
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert httpx.post(f"{srv.url}/v1/plans", json=scenario("ex1a"), headers=as_("viewer"),
                          timeout=10).status_code == 403
        r = httpx.post(f"{srv.url}/v1/plans", json=scenario("ex1a"), headers=as_("planner"), timeout=30)
        assert r.status_code == 201, r.text
        plan = f"{srv.url}/v1/plans/{r.json()['id']}"
        assert httpx.get(plan, headers=as_("viewer"), timeout=10).json()["route"] == r.json()["route"]
        assert httpx.post(f"{plan}/uploads", json={}, headers=as_("planner"), timeout=10).status_code == 403
        # The operator gets past authentication to validation (an empty body contacts no vehicle).
        assert httpx.post(f"{plan}/uploads", json={}, headers=as_("operator"), timeout=10).status_code == 422
        r = httpx.get(f"{srv.url}/healthz", headers={"Host": "rebound.example"}, timeout=10)
        assert r.status_code == 400 and r.json()["error"] == "bad_host"
        # Revoking a token takes effect on the running server.
        _gcs("token", "revoke", "--auth-file", auth, "viewer-1")
        assert httpx.get(plan, headers=as_("viewer"), timeout=10).status_code == 401
        assert httpx.get(plan, headers=as_("operator"), timeout=10).status_code == 200


def test_upload_event_streams_are_bounded_and_resume(tmp_path):
    auth = str(tmp_path / "auth.json")
    token = {role: _gcs("token", "add", "--role", role, "--auth-file", auth).splitlines()[-1]
             for role in ("viewer", "operator")}
    viewer, operator = ({"Authorization": f"Bearer {token[r]}"} for r in ("viewer", "operator"))
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))  # the upload waits for a heartbeat until the link timeout
    try:
        with server(tmp_path / "data", args=("--auth-file", auth), GCS_MAX_EVENT_STREAMS="1",
                    GCS_MAX_STREAM_S="1.5", GCS_LINK_TIMEOUT_S="6",
                    GCS_VEHICLES=vehicles(silent=f"udpout:127.0.0.1:{silent.getsockname()[1]}")) as srv:
            pid = httpx.post(f"{srv.url}/v1/plans", json=scaled_example("ex1a"), headers=operator,
                             timeout=30).json()["id"]
            up = httpx.post(f"{srv.url}/v1/plans/{pid}/uploads", headers=operator, timeout=30,
                            json={"vehicle": "silent"}).json()
            url = f"{srv.url}/v1/uploads/{up['id']}/events"
            assert httpx.get(url, timeout=10).status_code == 401
            assert httpx.get(f"{srv.url}/v1/uploads/999/events", headers=viewer, timeout=10).status_code == 404
            seen: list[tuple[str, dict, str]] = []
            with httpx.stream("GET", url, headers=viewer, timeout=10) as first:
                assert first.status_code == 200
                second = httpx.get(url, headers=viewer, timeout=10)  # one stream at a time here
                assert second.status_code == 503 and second.json()["error"] == "overloaded"
                seen += sse(first.iter_lines())  # ends by itself at the stream's lifetime
            assert [k for k, _, _ in seen] == ["progress", "expired"]
            deadline = time.monotonic() + 30
            while seen[-1][0] == "expired":  # resume where it stopped until the upload ends
                assert time.monotonic() < deadline
                with httpx.stream("GET", url, headers={**viewer, "Last-Event-ID": seen[-1][2]}, timeout=10) as r:
                    assert r.status_code == 200  # the slot came back when the last stream ended
                    seen += sse(r.iter_lines())
            kinds = [k for k, _, _ in seen if k != "expired"]
            assert kinds == ["progress", "failed"]  # nothing repeated across the reconnects
            assert seen[-1][1]["status"] == 504 and seen[-1][1]["failure"] == "no_heartbeat"
    finally:
        silent.close()
