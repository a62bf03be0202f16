"""The service's live interceptions: start on a configured vehicle, watch by SSE, post fixes, abort."""
from __future__ import annotations

import json
import time

from fastapi.testclient import TestClient

from api.config import Settings
from api.main import create_app
from api.store import Store
from gcs.cli import main
from gcs.session.log import iter_messages
from live_cases import HOME, ICAO, offset
from sitl_mock import MockVehicle
from sitl_mock.autopilot import MODES
from sitl_mock.traffic import TargetScript

FAR = [{"lat": offset(-3000.0, -3000.0)[0], "lon": offset(-3000.0, -3000.0)[1], "radius_m": 300.0, "name": "far"},
       {"name": "far block", "polygon": [dict(zip(("lat", "lon"), offset(e, n)))
                                         for e, n in ((-3000.0, 2000.0), (-2500.0, 2000.0), (-2500.0, 2600.0))]}]


def _as_dict(record) -> dict:
    return record if isinstance(record, dict) else record.model_dump()


def _client(tmp_path, port: int) -> TestClient:
    cfg = [{"name": "plane1", "connect": f"udpout:127.0.0.1:{port}"}]
    return TestClient(create_app(Settings(data_dir=tmp_path, plan_executor="thread", link_timeout_s=5, vehicles=cfg)),
                      raise_server_exceptions=False)


def _events(c: TestClient, iid: str) -> list[tuple[str, dict]]:
    out, kind = [], None
    with c.stream("GET", f"/v1/intercepts/{iid}/events") as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                out.append((kind, json.loads(line[6:])))
    return out


def test_an_adsb_interception_runs_to_the_intercept_and_streams_its_events(tmp_path, capsys):
    lat, lon = offset(1500.0, 900.0)
    script = TargetScript(lat, lon, 270.0, 10.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=100.0)
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=6.0, target=script, seed=5) as v, \
            _client(tmp_path, v.port) as c:
        r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {"adsb_icao": f"{ICAO:X}"},
                                           "airspaces": FAR})
        assert r.status_code == 201, r.text
        iid = r.json()["id"]
        events = _events(c, iid)
        state = c.get(f"/v1/intercepts/{iid}").json()
        closest = v.traffic.closest_m
    phases = [d["phase"] for k, d in events if k == "state"]
    assert phases[-1] == "intercept" and "flying" in phases
    assert events[-1][0] == "end" and events[-1][1]["phase"] == "intercept"
    positions = [d for k, d in events if k == "position"]
    assert positions and "vehicle" in positions[-1] and "target" in positions[-1]
    assert state["phase"] == "intercept" and state["predicted_intercept"]["lat"] and state["error"] is None
    assert closest < 40.0
    log = tmp_path / "intercepts" / f"{iid}.mcap"
    started = next(r for _, _, r in iter_messages(log, ["/live/status"]))
    assert [a["name"] for a in _as_dict(started)["airspaces"]] == ["far", "far block"]  # polygons too
    assert "polygon" in _as_dict(started)["airspaces"][1]
    assert main(["replay", str(log)]) == 0  # the service's session replays like the CLI's
    assert "the same decisions and plans" in capsys.readouterr().out


def test_posted_observations_feed_the_loop_and_abort_stops_it(tmp_path):
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=1.0) as v, _client(tmp_path, v.port) as c:
        lat, lon = offset(5000.0, 5000.0)
        first = {"time": time.time(), "lat": lat, "lon": lon, "sigma_m": 5.0}
        r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {"observation": first}})
        assert r.status_code == 201, r.text
        iid = r.json()["id"]
        batch = [{"time": time.time() + 0.5 * k, "lat": lat, "lon": lon - 1e-5 * k, "sigma_m": 5.0} for k in range(1, 3)]
        assert c.post(f"/v1/intercepts/{iid}/observations", json=batch).json() == {"queued": 2}
        deadline = time.monotonic() + 20
        while c.get(f"/v1/intercepts/{iid}").json()["phase"] != "flying" and time.monotonic() < deadline:
            time.sleep(0.2)
        assert c.get(f"/v1/intercepts/{iid}").json()["phase"] == "flying"  # planned and started
        assert c.post(f"/v1/intercepts/{iid}/abort").status_code == 202
        events = _events(c, iid)
    assert events[-1][1]["phase"] == "aborted"
    assert events[-1][1]["observations"]["accepted"] >= 1


def test_bad_requests_name_the_field(tmp_path):
    with _client(tmp_path, 9) as c:
        r = c.post("/v1/intercepts", json={"vehicle": "nope", "target": {"adsb_icao": "C0FFEE"}})
        assert r.status_code == 422 and "nope" in r.text
        r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {}})
        assert r.status_code == 422 and "exactly one of adsb_icao and observation" in r.text
        r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {"adsb_icao": "XYZ"}})
        assert r.status_code == 422 and "adsb_icao" in r.text
        assert c.get("/v1/intercepts/none").status_code == 404
        assert c.post("/v1/intercepts/none/observations", json={"time": 1, "lat": 0, "lon": 0}).status_code == 404


def test_intercepts_are_records_in_the_index_and_survive_a_restart(tmp_path):
    """An aborted interception (RTL asked for) is listed and read back, with its plans and log,
    by a new service on the same data dir; one the service never finished reads as interrupted."""
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=1.0) as v:
        with _client(tmp_path, v.port) as c:
            lat, lon = offset(5000.0, 5000.0)
            first = {"time": time.time(), "lat": lat, "lon": lon, "sigma_m": 5.0}
            r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {"observation": first},
                                               "options": {"abort": "loiter"}})
            assert r.status_code == 201, r.text
            iid = r.json()["id"]
            assert c.get("/v1/intercepts").json()["items"][-1]["id"] == iid  # a record from the start
            deadline = time.monotonic() + 20
            while c.get(f"/v1/intercepts/{iid}").json()["phase"] != "flying" and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(2.0)  # airborne on its mission
            assert c.post(f"/v1/intercepts/{iid}/abort", json={"action": "rtl"}).status_code == 202
            ended = _events(c, iid)[-1][1]
            assert c.post(f"/v1/intercepts/{iid}/abort", json={"action": "home"}).status_code == 422
        mode = v.autopilot.mode
    assert ended["phase"] == "aborted" and ended["reason"].endswith("RTL (the way home and the loiter there are clear)")
    assert mode == MODES["RTL"]

    store = Store(tmp_path)  # what a crash left: a session whose last record said it was flying
    store.save_intercept("i9-1", 1.0, "plane1", {"id": "i9-1", "phase": "flying", "replans": 2}, [], None)
    store.close()
    with _client(tmp_path, 9) as c:  # a new service process on the same data dir
        listed = c.get("/v1/intercepts").json()
        assert listed["total"] == 2
        by_id = {it["id"]: it for it in listed["items"]}
        assert by_id[iid]["phase"] == "aborted" and by_id[iid]["log"] == f"intercepts/{iid}.mcap"
        assert by_id["i9-1"]["phase"] == "interrupted" and by_id["i9-1"]["replans"] == 2
        state = c.get(f"/v1/intercepts/{iid}").json()
        assert state["phase"] == "aborted" and state["vehicle"] == "plane1" and state["observations"]["accepted"] >= 1
        assert state["reason"] == ended["reason"] and state["created"] > 0
        assert c.get("/v1/intercepts/i9-1").json()["reason"] == "the service stopped while it was flying"
        plans = c.get(f"/v1/intercepts/{iid}/plans").json()
        assert plans and plans[0]["reason"] == "first plan" and plans[0]["plan"]["status"] == "ok"
        assert plans[0]["plan"]["verification"]["ok"] is True
        assert (tmp_path / state["log"]).stat().st_size > 0
        assert c.get("/v1/intercepts/nope").status_code == 404
        assert c.post(f"/v1/intercepts/{iid}/abort").status_code == 404  # not running here


def test_a_configured_vehicles_airframe_reaches_the_loop(tmp_path):
    """The turn deficit comes from the service's vehicle entry (never from the request)."""
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=1.0) as v:
        cfg = [{"name": "plane1", "connect": f"udpout:127.0.0.1:{v.port}", "turn_gain": 0.73, "l1_period_s": 15.0}]
        app = create_app(Settings(data_dir=tmp_path, plan_executor="thread", link_timeout_s=5, vehicles=cfg))
        with TestClient(app, raise_server_exceptions=False) as c:
            lat, lon = offset(5000.0, 5000.0)
            first = {"time": time.time(), "lat": lat, "lon": lon, "sigma_m": 5.0}
            r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {"observation": first},
                                               "options": {"turn_gain": 0.5}})
            assert r.status_code == 422 and "turn_gain" in r.text  # not a client's to set
            r = c.post("/v1/intercepts", json={"vehicle": "plane1", "target": {"observation": first}})
            assert r.status_code == 201, r.text
            iid = r.json()["id"]
            assert c.post(f"/v1/intercepts/{iid}/abort").status_code == 202
            _events(c, iid)
    started = next(r for _, _, r in iter_messages(tmp_path / "intercepts" / f"{iid}.mcap", ["/live/status"]))
    opts = _as_dict(started)["options"]
    assert opts["turn_gain"] == 0.73 and opts["l1_period_s"] == 15.0 and "roll_limit_deg" not in opts
