"""gcs.session.recorder against the in-process mock vehicle and a silent socket."""
from __future__ import annotations

import json
import shutil
import socket
from pathlib import Path

import pytest

from mcap.reader import make_reader

from gcs.errors import TransferError, TransferFailure
from gcs.mavlink import link
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from gcs.session.log import read_session
from gcs.session.records import LIVE_TOPICS, TOPICS, UploadDone, upload_status
from gcs.session.recorder import UploadOptions, record_upload
from gcs.session.replay import summarise
from sitl_mock import MockVehicle
from test_mission_plans import scaled_example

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
    # ex2d at an aircraft's size: the recorded unit-scale plan's 1 m turns cannot be commanded.
    return plan_scenario(parse_scenario(scaled_example("ex2d")))


def test_failed_upload_is_recorded_with_its_typed_failure_then_raised(tmp_path, silent_url):
    path = tmp_path / "s.mcap"
    shutil.copy(DATA / "ex2d.mcap", path)
    with pytest.raises(TransferError):
        record_upload(path, _plan(), UploadOptions(connect=silent_url, timeout_s=0.3))
    log = read_session(path)
    assert [s["state"] for s in log.all("/upload/status")] == ["started", "progress", "failed"]
    failed = log.last("/upload/status")
    assert (failed["code"], failed["failure"]) == ("transfer_failed", "no_heartbeat")
    assert "mission_result" not in failed  # only a NACK has one
    # The mission is built on connecting (with the vehicle's EAS2TAS): no HEARTBEAT, no mission.
    assert log.counts()["/plan"] == 1 and log.counts()["/mission"] == 0
    assert log.counts()["/mavlink/tx"] >= 1  # the heartbeats sent while waiting are logged too
    assert summarise(log)["uploads"] == [{k: failed[k] for k in ("state", "connect", "code", "error", "failure")}]


def test_a_nack_is_recorded_with_its_mission_result(tmp_path):
    from sitl_mock.testing import GroundClient, mavlink
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50) as mock, GroundClient(mock.port, compid=191) as other:
        # Another ground station holds a mission upload open: ArduPlane denies ours.
        assert other.hello() is not None
        other.send(mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
        assert other.recv(("MISSION_REQUEST", "MISSION_REQUEST_INT")) is not None
        with pytest.raises(TransferError) as err:
            record_upload(tmp_path / "n.mcap", _plan(), UploadOptions(connect=f"udpout:127.0.0.1:{mock.port}"))
    assert (err.value.failure, err.value.mission_result) == (TransferFailure.NACK, "MAV_MISSION_DENIED")
    failed = read_session(tmp_path / "n.mcap").last("/upload/status")
    assert (failed["failure"], failed["mission_result"]) == ("nack", "MAV_MISSION_DENIED")


def test_one_upload_with_start_and_tracking_opens_one_connection(tmp_path, monkeypatch):
    opened = []
    connect = link.Vehicle.connect.__func__

    def counting(cls, *args, **kwargs):
        opened.append(args[0])
        return connect(cls, *args, **kwargs)

    monkeypatch.setattr(link.Vehicle, "connect", classmethod(counting))
    plan = _plan()
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50, home=(plan.pursuer.lat, plan.pursuer.lon, 0.0),
                     heading_deg=plan.pursuer.heading_deg) as mock:
        url = f"udpout:127.0.0.1:{mock.port}"
        done = record_upload(tmp_path / "one.mcap", plan,
                             UploadOptions(connect=url, fence=True, start=True, track_s=1.0))
        peers = mock.peers
    assert opened == [url]
    assert len(peers) == 1  # upload, verify, start and telemetry all from one source port
    assert done.result.verified and done.result.started and done.track.positions > 0
    status = read_session(tmp_path / "one.mcap").last("/upload/status")
    assert status["track"]["positions"] == done.track.positions and status["messages"]["fix"] > 0


def test_lost_telemetry_after_start_is_reported_not_raised(tmp_path, monkeypatch):
    from gcs.mavlink.session import VehicleSession
    start = VehicleSession.start
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50) as mock:
        def start_then_vanish(self):  # the vehicle goes away right after MISSION_START
            start(self)
            mock.stop()

        monkeypatch.setattr(VehicleSession, "start", start_then_vanish)
        done = record_upload(tmp_path / "t.mcap", _plan(),
                             UploadOptions(connect=f"udpout:127.0.0.1:{mock.port}", start=True, track_s=1.0))
    assert done.result.started and done.track.reached is False  # the upload stands
    assert read_session(tmp_path / "t.mcap").last("/upload/status")["state"] == "done"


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
    assert summarise(log)["uploads"][-1]["items_acked"] == done.result.items_acked


def test_each_channel_registers_its_record_model_schema(tmp_path):
    with open(DATA / "ex2d.mcap", "rb") as f:
        old = {c.topic for c in make_reader(f).get_summary().channels.values()}
    path = tmp_path / "new.mcap"
    from gcs.session.recorder import record_plan
    record_plan(path, _plan())
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    got = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    # Files recorded before the live-interception channels existed hold all the others.
    assert set(got) == set(TOPICS) and old <= set(got)
    assert set(TOPICS) - old <= LIVE_TOPICS
    for topic, schema in got.items():
        name, want = TOPICS[topic]
        assert schema.name == name and schema.encoding == "jsonschema" and json.loads(schema.data) == want
    status = json.loads(got["/upload/status"].data)
    assert set(status["discriminator"]["mapping"]) == {"started", "progress", "done", "failed"}


def test_older_record_shapes_read_as_the_typed_records():
    # The demo once nested the outcome under "result", with the mission items in it.
    nested = {"state": "done", "connect": "udpout:127.0.0.1:1", "messages": {"tx": 3},
              "reached_intercept": True,
              "result": {"items_acked": 40, "retries": 2, "duration_s": 1.5, "verified": True, "started": False,
                         "mission": {"items": []}, "fence_items": [], "report": ["r"]}}
    done = upload_status(nested)
    assert isinstance(done, UploadDone) and (done.items_acked, done.retries, done.verified) == (40, 2, True)
    old_failed = {"state": "failed", "connect": "x", "code": "link_error", "error": "no HEARTBEAT"}
    assert upload_status(old_failed).failure is None
    assert upload_status({"state": "bogus"}) is None and upload_status([]) is None
