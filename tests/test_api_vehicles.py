"""Vehicles are configured, never sent; uploads are written ahead and their outcome after."""
from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.config import Settings, read_vehicles_file
from api.main import create_app
from api.store import Store
from gcs.errors import LinkError
from gcs.mavlink import session as vehicle_session
from gcs.mavlink.link import Vehicle
from gcs.session.log import read_session
from sitl_mock.vehicle import MockVehicle
from test_mission_plans import scaled_example
from upload_wait import finished

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SECRET_URL = "udpout:127.0.0.1:1"  # configured, never shown


def scenario(name: str = "ex1a") -> dict:
    return scaled_example(name)  # an aircraft's size: unit-scale turns of 1 m cannot be commanded


@pytest.fixture
def mock():
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50) as v:
        yield v


def make_client(data_dir: Path, **vehicles: str) -> TestClient:
    cfg = [{"name": n, "connect": u, "description": f"the {n}"} for n, u in vehicles.items()]
    return TestClient(create_app(Settings(data_dir=data_dir, plan_executor="thread", link_timeout_s=2,
                                          vehicles=cfg)), raise_server_exceptions=False)


def test_vehicles_are_listed_by_name_without_their_urls(tmp_path):
    with make_client(tmp_path, plane1=SECRET_URL, plane2="tcp:10.1.2.3:5760") as c:
        r = c.get("/v1/vehicles")
    assert r.status_code == 200
    assert r.json() == [{"name": "plane1", "description": "the plane1"}, {"name": "plane2", "description": "the plane2"}]
    assert "127.0.0.1" not in r.text and "10.1.2.3" not in r.text


@pytest.fixture
def evil(tmp_path):
    marker = tmp_path / "marker"
    (tmp_path / "bin").mkdir()
    script = tmp_path / "bin" / "evil.sh"
    script.write_text(f"#!/bin/sh\ntouch {marker}\n")
    script.chmod(0o755)
    return marker, script


def test_a_connect_string_in_the_body_is_refused_before_any_socket(tmp_path, evil, monkeypatch):
    marker, script = evil
    with make_client(tmp_path / "data", plane1=SECRET_URL) as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
        opened = []
        monkeypatch.setattr(socket, "socket", lambda *a, **k: opened.append(a) or (_ for _ in ()).throw(OSError()))
        for connect in (str(script), f"/usr/bin/../..{script}", f"serial:/bin/../..{script}", "bin/evil.sh",
                        "tcp:10.0.0.1:22", "tcpin:0.0.0.0:80", "udpin:0.0.0.0:69", "udpout:127.0.0.1:14550"):
            for body in ({"connect": connect}, {"connect": connect, "vehicle": "plane1"}):
                r = c.post(f"/v1/plans/{pid}/uploads", json=body)
                assert r.status_code == 422, r.text
                assert "gcs serve --vehicle NAME=URL" in r.json()["detail"]
        assert c.get(f"/v1/plans/{pid}/uploads").json() == []  # refused before anything was recorded
    assert opened == [] and not marker.exists()


def test_an_unknown_vehicle_is_422_naming_the_configured_ones(tmp_path, evil):
    marker, script = evil
    with make_client(tmp_path / "data", plane1=SECRET_URL, plane2=SECRET_URL) as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
        for name in ("plane3", "bin/evil.sh", "/usr/bin/../../tmp/evil", "serial:/bin/../x", "tcp:10.0.0.1:22"):
            r = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": name})
            assert r.status_code == 422, r.text
            assert r.json()["issues"] == [{"loc": "vehicle",
                                           "msg": f"no vehicle named {name!r}; configured: plane1, plane2"}]
        assert c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": str(script)}).status_code == 422
    with make_client(tmp_path / "other") as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
        r = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "plane1"})
        assert r.status_code == 422 and "none is configured (gcs serve --vehicle NAME=URL)" in r.json()["detail"]
    assert not marker.exists()


def test_an_upload_names_the_vehicle_and_neither_the_index_nor_the_log_holds_its_url(tmp_path, mock):
    url = f"udpout:127.0.0.1:{mock.port}"
    with make_client(tmp_path, mock=url) as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
        r = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "mock"})
        assert r.status_code == 202, r.text
        assert (r.json()["state"], r.json()["vehicle"]) == ("started", "mock")
        up = finished(lambda path: c.get(path).json(), r.json()["id"])
        assert (up["state"], up["vehicle"], up["verified"]) == ("done", "mock", True)
        listed = c.get(f"/v1/plans/{pid}/uploads").json()
        assert [(u["state"], u["ok"], u["vehicle"]) for u in listed] == [("done", True, "mock")]
        log = c.get(f"/v1/plans/{pid}/log.mcap").content
    assert url.encode() not in log and url not in json.dumps(listed)
    path = tmp_path / "got.mcap"
    path.write_bytes(log)
    statuses = read_session(path).all("/upload/status")
    assert statuses[0]["connect"] == "vehicle:mock" and statuses[0]["options"]["vehicle"] == "mock"
    assert statuses[-1]["state"] == "done" and statuses[-1]["connect"] == "vehicle:mock"


def test_a_link_error_names_the_vehicle_not_its_url(tmp_path):
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    url = f"udpout:127.0.0.1:{silent.getsockname()[1]}"
    try:
        with make_client(tmp_path, quiet=url) as c:
            pid = c.post("/v1/plans", json=scenario()).json()["id"]
            r = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "quiet"})
            assert r.status_code == 202, r.text
            up = finished(lambda path: c.get(path).json(), r.json()["id"])
            assert up["status"] == 504 and up["detail"] == "no HEARTBEAT from vehicle 'quiet' within 2 s"
            assert url not in c.get(f"/v1/plans/{pid}/uploads").text
    finally:
        silent.close()


# --- write-ahead ------------------------------------------------------------------------
def test_the_upload_is_recorded_before_the_vehicle_is_contacted(tmp_path, monkeypatch):
    seen = {}

    def contact(url, **kwargs):
        store = Store(tmp_path)
        seen["rows"] = store.list_uploads(pid)
        store.close()
        seen["log"] = read_session(tmp_path / "sessions" / f"{pid}.mcap").all("/upload/status")
        raise LinkError("the vehicle is unreachable")

    monkeypatch.setattr(Vehicle, "connect", staticmethod(contact))
    with make_client(tmp_path, plane1=SECRET_URL) as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
        r = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "plane1"})
        assert r.status_code == 202, r.text
        assert finished(lambda path: c.get(path).json(), r.json()["id"])["status"] == 504
        after = c.get(f"/v1/plans/{pid}/uploads").json()
    # At the moment of contact: the index row and the session's finished "started" record.
    # (It reads as running from another connection because this process still holds the upload.)
    assert [(u["state"], u["vehicle"]) for u in seen["rows"]] in ([("started", "plane1")],
                                                                   [("interrupted", "plane1")])
    assert [s["state"] for s in seen["log"]] == ["started"]
    assert [(u["state"], u["error"], u["status"]) for u in after] == [("failed", "link_error", 504)]
    statuses = read_session(tmp_path / "sessions" / f"{pid}.mcap").all("/upload/status")
    assert [s["state"] for s in statuses] == ["started", "progress", "failed"]


def test_an_unexpected_exception_is_a_500_that_leaves_both_records(tmp_path, mock, monkeypatch):
    def broken(self, **kwargs):
        raise RuntimeError("a bug after connecting")

    monkeypatch.setattr(vehicle_session.VehicleSession, "run", broken)
    with make_client(tmp_path, mock=f"udpout:127.0.0.1:{mock.port}") as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
        r = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "mock"})
        assert r.status_code == 202, r.text
        up = finished(lambda path: c.get(path).json(), r.json()["id"])
        assert up["status"] == 500 and up["error"] == "internal"
        listed = c.get(f"/v1/plans/{pid}/uploads").json()
    assert [(u["state"], u["error"], u["status"]) for u in listed] == [("failed", "internal", 500)]
    statuses = read_session(tmp_path / "sessions" / f"{pid}.mcap").all("/upload/status")
    assert statuses[0]["state"] == "started" and statuses[-1]["state"] == "failed"
    assert statuses[-1]["error"] == "internal error (RuntimeError)"


def test_a_started_upload_without_an_outcome_reads_as_interrupted_after_a_restart(tmp_path):
    with make_client(tmp_path, plane1=SECRET_URL) as c:
        pid = c.post("/v1/plans", json=scenario()).json()["id"]
    store = Store(tmp_path)
    store.begin_upload(pid, {"vehicle": "plane1"})  # what a SIGKILL during the upload leaves
    store.close()
    with make_client(tmp_path, plane1=SECRET_URL) as c:
        listed = c.get(f"/v1/plans/{pid}/uploads").json()
    assert [(u["state"], u["ok"], u["vehicle"]) for u in listed] == [("interrupted", False, "plane1")]


# --- configuration ----------------------------------------------------------------------
def test_a_vehicles_file_is_read_and_its_mistakes_named(tmp_path):
    good = tmp_path / "vehicles.toml"
    good.write_text('[[vehicle]]\nname = "plane1"\nconnect = "udpout:10.0.0.7:14550"\ndescription = "Skywalker"\n'
                    '[[vehicle]]\nname = "bench"\nconnect = "tcp:localhost:5760"\n')
    assert [(v.name, v.connect, v.description) for v in read_vehicles_file(good)] == [
        ("plane1", "udpout:10.0.0.7:14550", "Skywalker"), ("bench", "tcp:localhost:5760", "")]
    settings = Settings(data_dir=tmp_path, vehicles=[{"name": "extra", "connect": SECRET_URL}], vehicles_file=good)
    assert [v.name for v in settings.vehicles] == ["extra", "plane1", "bench"]
    for text, why in (('[[vehicle]]\nname = "a"\nconnect = "/usr/bin/../../tmp/evil"\n', "no scheme"),
                      ('[[vehicle]]\nname = "a b"\nconnect = "udpout:h:1"\n', "vehicle 1: name"),
                      ('[[vehicle]]\nname = "a"\nconnect = "tcpin:0.0.0.0:80"\n', "refused"),
                      ('[[vehicle]]\nname = "a"\nconnect = "udp:h:1"\nurl = "x"\n', "url"),
                      ('[vehicles]\n', r"expected \[\[vehicle\]\] tables"),
                      ('[[vehicle]\n', "is not TOML")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ValueError, match=why):
            read_vehicles_file(bad)
    with pytest.raises(ValueError, match="plane1 is configured more than once"):
        Settings(data_dir=tmp_path, vehicles=[{"name": "plane1", "connect": SECRET_URL}], vehicles_file=good)


def test_gcs_serve_refuses_a_bad_vehicle_with_one_line(tmp_path, monkeypatch, capsys, evil):
    from gcs.cli import main as cli
    marker, script = evil
    # serve puts its flags in the environment: a copy, so nothing leaks into other tests
    monkeypatch.setattr(os, "environ", dict(os.environ))
    (tmp_path / "v.toml").write_text('[[vehicle]]\nname = "p"\nconnect = "udpout:10.0.0.1:0"\n')
    for args, why in ((["--vehicle", f"a={script}"], "vehicle 1.connect: connection string"),
                      (["--vehicle", f"a=serial:/usr/bin/../..{script}"], "is not a character device"),
                      (["--vehicle", "a"], "is not NAME=URL"),
                      (["--vehicle", "a=tcpin:0.0.0.0:80"], "refused"),
                      (["--vehicles", str(tmp_path / "v.toml")], "port '0' is not a number 1-65535"),
                      (["--vehicles", str(tmp_path / "none.toml")], "No such file")):
        code = cli(["serve", "--port", "0", "--data-dir", str(tmp_path / "d"), *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and why in err[0], (args, err)
        for var in ("GCS_VEHICLES", "GCS_VEHICLES_FILE", "GCS_UPLOAD_DEADLINE_S"):
            monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("GCS_UPLOAD_DEADLINE_S", "inf")
    assert cli(["serve", "--port", "0", "--data-dir", str(tmp_path / "d")]) == 2
    assert "GCS_UPLOAD_DEADLINE_S" in capsys.readouterr().err
    assert not marker.exists()
