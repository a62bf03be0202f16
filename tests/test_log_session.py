"""gcs.session.recorder against the in-process mock vehicle and a silent socket."""
from __future__ import annotations

import json
import shutil
import socket
from pathlib import Path

import pytest

from gcs.errors import LinkError
from gcs.mavlink.link import Vehicle
from gcs.session.log import SessionWriter, read_session
from gcs.plan import Plan
from gcs.session.recorder import UploadOptions, Recorder, _track, record_upload

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture
def silent_url():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        yield f"udpout:127.0.0.1:{s.getsockname()[1]}"
    finally:
        s.close()


def _plan() -> Plan:
    return Plan.model_validate(read_session(DATA / "ex2d.mcap").last("/plan"))


def test_failed_upload_is_recorded_then_raised(tmp_path, silent_url):
    path = tmp_path / "s.mcap"
    shutil.copy(DATA / "ex2d.mcap", path)
    with pytest.raises(LinkError):
        record_upload(path, _plan(), UploadOptions(connect=silent_url, timeout_s=0.3))
    log = read_session(path)
    assert [s["state"] for s in log.all("/upload/status")] == ["started", "progress", "failed"]
    assert log.last("/upload/status")["code"] == "link_error"
    assert log.counts()["/plan"] == 1 and log.counts()["/mission"] == 1  # built before the link failed
    assert log.counts()["/mavlink/tx"] >= 1  # the heartbeats sent while waiting are logged too


def test_lost_telemetry_after_start_is_reported_not_raised(tmp_path, silent_url):
    with SessionWriter(tmp_path / "t.mcap") as log:
        track = _track(Vehicle, UploadOptions(connect=silent_url, timeout_s=0.3, track_s=1), 5, Recorder(log))
    assert track["positions"] == 0 and "HEARTBEAT" in track["error"]


def test_upload_with_fence_records_both_item_lists(tmp_path):
    from sitl_mock import MockVehicle
    path = tmp_path / "s.mcap"
    shutil.copy(DATA / "ex2d.mcap", path)
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=20) as vehicle:
        done = record_upload(path, _plan(), UploadOptions(connect=f"udpout:127.0.0.1:{vehicle.port}", fence=True))
    log = read_session(path)
    fence = log.last("/fence")["items"]
    assert len(fence) == len(_plan().airspaces) and all(i["mission_type"] == 1 for i in fence)
    assert done.result.items_acked == len(log.last("/mission")["items"]) + len(fence)
    status = log.last("/upload/status")
    assert status["state"] == "done" and status["verified"] is True and "mission" not in status
    assert json.loads(log.last("/plan/geojson")["geojson"]) == _plan().geojson
