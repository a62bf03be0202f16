"""Session log files: written with gcs.session.log, read back with the plain mcap reader."""
from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import common as mavlink2

from gcs.errors import LogError, SessionBusyError
from gcs.session.log import (TOPICS, SessionWriter, location_fix, mavlink_record, read_session,
                             remove_stale_parts)


def test_written_session_reads_back_with_the_mcap_reader(tmp_path):
    path = tmp_path / "s.mcap"
    with SessionWriter(path) as log:
        log.write("/scenario", {"frame": "local", "x": 1.5})
        log.write("/plan/geojson", {"geojson": json.dumps({"type": "FeatureCollection", "features": []})})
        log.write("/vehicle/fix", location_fix(1_700_000_000_123_456_789, 23.7, 90.4, 120.0))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 3
        assert {c.topic for c in summary.channels.values()} == set(TOPICS)
        assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        fixes = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/vehicle/fix"])]
    assert fixes[0]["timestamp"] == {"sec": 1_700_000_000, "nsec": 123_456_789}
    assert len(fixes[0]["position_covariance"]) == 9
    log = read_session(path)
    assert log.schemas["/vehicle/fix"] == "foxglove.LocationFix"
    assert log.schemas["/plan/geojson"] == "foxglove.GeoJSON"
    assert isinstance(log.last("/plan/geojson")["geojson"], str)


def test_nan_fields_are_written_as_null_so_the_file_is_valid_json():
    with pytest.raises(ValueError):
        json.dumps(float("nan"), allow_nan=False)
    msg = mavlink2.MAVLink_mission_item_int_message(1, 1, 3, 16, 3, 0, 1, 0, 0, 0, float("nan"),
                                                    237000000, 904000000, 100.0, 0)
    msg.pack(mavlink2.MAVLink(None, srcSystem=255, srcComponent=190))
    rec = mavlink_record(msg).model_dump()
    assert rec["name"] == "MISSION_ITEM_INT" and rec["sysid"] == 255
    assert rec["raw"]  # the frame bytes as base64
    assert rec["fields"]["param4"] is None and rec["fields"]["x"] == 237000000


def test_appending_rewrites_the_file_and_keeps_earlier_messages(tmp_path):
    path = tmp_path / "s.mcap"
    with SessionWriter(path) as log:
        log.write("/plan", {"status": "ok"}, t_ns=1000)
    with SessionWriter(path) as log:
        assert log.copy_from(path) == 1
        log.write("/upload/status", {"state": "done"}, t_ns=10)  # clock stepped back
    got = read_session(path)
    assert got.counts()["/plan"] == 1 and got.counts()["/upload/status"] == 1
    times = [t for msgs in got.messages.values() for t, _ in msgs]
    assert sorted(times) == [1000, 1001]
    assert not (tmp_path / "s.mcap.part").exists()


def test_unfinished_part_file_leaves_the_previous_session_intact(tmp_path):
    path = tmp_path / "s.mcap"
    with SessionWriter(path) as log:
        log.write("/plan", {"status": "ok"})
    crashed = SessionWriter(path)  # never closed: stands for a process killed mid-session
    crashed.copy_from(path)
    crashed.write("/upload/status", {"state": "started"})
    assert read_session(path).counts()["/upload/status"] == 0
    with pytest.raises(LogError, match="not a readable MCAP|no MCAP summary"):
        read_session(crashed.part)


@pytest.mark.parametrize("data", [b"", b"not mcap", b"\x89MCAP0\r\n" + b"\x00" * 40])
def test_foreign_or_truncated_files_give_a_clear_error(tmp_path, data):
    path = tmp_path / "bad.mcap"
    path.write_bytes(data)
    with pytest.raises(LogError, match="bad.mcap"):
        read_session(path)


def test_unknown_topic_is_refused(tmp_path):
    with SessionWriter(tmp_path / "s.mcap") as log:
        with pytest.raises(LogError, match="unknown topic"):
            log.write("/nope", {})


def test_a_session_has_one_writer_and_only_dead_writers_parts_are_removed(tmp_path):
    path = tmp_path / "s.mcap"
    live = SessionWriter(path)
    live.write("/plan", {"status": "ok"})
    with pytest.raises(SessionBusyError, match="another process"):
        SessionWriter(path)
    assert remove_stale_parts(tmp_path, min_age_s=0) == []  # locked: a live writer's
    live.write("/plan", {"status": "ok"})  # the refused writer did not truncate it
    live.close()
    assert read_session(path).counts()["/plan"] == 2
    dead = tmp_path / "t.mcap.part"
    dead.write_bytes(b"partial")  # no lock: its writer is gone
    assert remove_stale_parts(tmp_path, min_age_s=0) == [dead] and not dead.exists()
