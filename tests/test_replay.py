"""Replay of recorded sessions: the planner must reproduce every plan kept in tests/data.

Re-record them with `python tests/regenerate_data.py tests/data` after an intended
change of the planner's output (see docs/logs.md).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from gcs.cli import main as cli_main
from gcs.session.log import SessionWriter, read_session
from gcs.session.replay import compare, replay, resend

DATA = Path(__file__).resolve().parent / "data"
SESSIONS = sorted(DATA.glob("*.mcap"))


def test_reference_sessions_are_there():
    names = {p.stem for p in SESSIONS}
    assert {"bangladesh", "ex1a", "ex2d", "bangladesh-upload"} <= names


@pytest.mark.parametrize("path", SESSIONS, ids=[p.stem for p in SESSIONS])
def test_planner_reproduces_the_recorded_plan(path):
    report = replay(path)
    assert report.ok, "\n".join(str(d) for d in report.drift[:20])


def test_compare_reports_each_differing_field_by_path():
    a = {"f": 10.0, "segments": [{"length": 1.0, "turn": "L"}], "solver": {"timings": {"total_s": 0.1},
                                                                         "nlp": {"solve_s": 1, "iterations": 3}}}
    b = json.loads(json.dumps(a))
    b["f"] = 10.0 * (1 + 1e-12)                # within 1e-9 relative
    b["solver"]["timings"]["total_s"] = 9.0    # wall clock: ignored
    b["solver"]["nlp"]["solve_s"] = 7          # wall clock: ignored
    assert compare(a, b) == []
    b["segments"][0]["length"] = 1.0 + 1e-6
    b["segments"][0]["turn"] = "R"
    b["solver"]["nlp"]["iterations"] = 4
    assert [d.path for d in compare(a, b)] == ["segments[0].length", "segments[0].turn", "solver.nlp.iterations"]
    assert [d.path for d in compare({"x": [1, 2]}, {"x": [1]})] == ["x.length"]
    assert [d.path for d in compare({"x": 1}, {"y": 1})] == ["x", "y"]


def _tampered(tmp_path: Path, field: str, value) -> Path:
    src = DATA / "ex2d.mcap"
    log = read_session(src)
    out = tmp_path / "tampered.mcap"
    with SessionWriter(out) as w:
        for topic, msgs in log.messages.items():
            for t, obj in msgs:
                if topic == "/plan":
                    obj = {**obj, field: value}
                w.write(topic, obj, t)
    return out


def test_drift_is_reported_and_exits_non_zero(tmp_path, capsys):
    logged_f = read_session(DATA / "ex2d.mcap").last("/plan")["f"]
    path = _tampered(tmp_path, "f", logged_f * (1 + 1e-6))
    report = replay(path)
    assert [d.path for d in report.drift] == ["f"]
    assert cli_main(["replay", str(path)]) == 7
    out = capsys.readouterr().out
    assert "DRIFT in 1 field" in out and "f: logged" in out
    assert cli_main(["replay", str(DATA / "ex2d.mcap"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is True and doc["summary"]["route"] == read_session(DATA / "ex2d.mcap").last("/plan")["route"]


def test_summary_of_an_uploaded_session_has_outcome_and_telemetry():
    report = replay(DATA / "bangladesh-upload.mcap")
    s = report.summary
    assert s["uploads"] and s["uploads"][-1]["state"] == "done" and s["uploads"][-1]["verified"] is True
    t = s["telemetry"]
    assert t["fixes"] > 10 and t["log_s"] > 0
    # the vehicle's clock, not the log's: the mock flew at a speed-up, so far longer than the log lasts
    boot = [m["fields"]["time_boot_ms"] for m in read_session(DATA / "bangladesh-upload.mcap").all("/mavlink/rx")
            if m["name"] == "GLOBAL_POSITION_INT"]
    assert t["flight_s"] == pytest.approx((max(boot) - min(boot)) / 1000) and t["flight_s"] > 10 * t["log_s"]
    lat_lo, lat_hi = s["telemetry"]["lat"]
    assert 20 < lat_lo <= lat_hi < 26  # the flight is over Bangladesh
    assert s["messages"]["/mavlink/tx"] > 0 and s["messages"]["/mission"] == 1


def test_resend_uploads_the_logged_mission_item_for_item(tmp_path):
    from sitl_mock import MockVehicle
    logged = read_session(DATA / "bangladesh-upload.mcap").last("/mission")["items"]
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=20) as vehicle:
        out = resend(DATA / "bangladesh-upload.mcap", f"udpout:127.0.0.1:{vehicle.port}", timeout_s=5)
    assert out["mission"]["result"] == "success" and out["mission"]["items_acked"] == len(logged)


def test_replay_of_a_file_that_is_not_a_session_fails_cleanly(tmp_path, capsys):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"nope")
    assert cli_main(["replay", str(bad)]) == 1
    assert "not a readable MCAP session log" in capsys.readouterr().err
    empty = tmp_path / "empty.mcap"
    with SessionWriter(empty):
        pass
    assert cli_main(["replay", str(empty)]) == 1
    assert "no /scenario or /plan" in capsys.readouterr().err
    shutil.copy(DATA / "ex1a.mcap", tmp_path / "ok.mcap")
    assert cli_main(["replay", str(tmp_path / "ok.mcap"), "--resend"]) == 2  # --resend needs --connect
    assert "gcs replay: usage: --resend needs --connect URL" in capsys.readouterr().err
