"""`gcs upload` end to end: CLI subprocess against the mock vehicle run as a subprocess."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_mission_plans import scaled_example

from gcs.mavlink.mission import build_fence, build_mission
from gcs.mavlink.profiles import upload_limits
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
MOCK_HOME_AMSL_M = 584.0  # sitl_mock's default home elevation


@pytest.fixture(scope="module")
def ex2a(tmp_path_factory) -> str:
    """The paper's ex2a at an aircraft's size (its unit-scale 1 m turns cannot be commanded)."""
    path = tmp_path_factory.mktemp("scenarios") / "ex2a.json"
    path.write_text(json.dumps(scaled_example("ex2a")))
    return str(path)


def gcs(*args, cwd: Path, timeout=60, command="upload"):
    """`gcs upload ...` run in `cwd` (where its session log goes by default)."""
    return subprocess.run([sys.executable, "-m", "gcs.cli", command, *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


@pytest.fixture(scope="module")
def mock_url():
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--listen", "udpin:127.0.0.1:0",
                             "--speedup", "50"], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline().strip()  # "listening on udpin:127.0.0.1:PORT"
        assert line.startswith("listening on udpin:"), line
        port = int(line.rsplit(":", 1)[1])
        yield f"udpout:127.0.0.1:{port}"
    finally:
        proc.kill()
        proc.wait(timeout=10)


def for_the_mock(path: str):
    """The scenario planned as `gcs upload` plans it for the mock: ArduPlane's limits with the
    loiter radii scaled for the mock's home (584 m AMSL, its HOME_POSITION; parked, no ratio measured)."""
    scn = load_scenario(path)
    limits = upload_limits("ardupilot-plane", scn.altitude_m(), home_amsl_m=MOCK_HOME_AMSL_M)
    return plan_scenario(scn, limits=limits)


def test_upload_scenario_with_fence_prints_progress_and_summary(mock_url, tmp_path, ex2a):
    plan = for_the_mock(ex2a)
    n, n_fence = len(build_mission(plan, home_amsl_m=MOCK_HOME_AMSL_M).items), len(build_fence(plan))
    r = gcs(ex2a, "--connect", mock_url, "--fence", "--no-log", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"uploaded {n} mission items + {n_fence} fence items" in r.stdout
    assert "verified yes" in r.stdout and "retries 0" in r.stdout
    # stderr is a pipe: one whole line per stage, each at its total, no carriage returns
    assert "\r" not in r.stderr
    assert r.stderr.splitlines() == [f"{'connect':<16} {1:>4}/1", f"{'upload mission':<16} {n:>4}/{n}",
                                     f"{'upload fence':<16} {n_fence:>4}/{n_fence}",
                                     f"{'verify mission':<16} {n:>4}/{n}", f"{'verify fence':<16} {n_fence:>4}/{n_fence}"]
    assert "session log" not in r.stdout and list(tmp_path.iterdir()) == []  # --no-log


def test_upload_writes_a_session_log_named_after_the_input_never_over_another(mock_url, tmp_path, ex2a):
    plan = for_the_mock(ex2a)
    n, n_fence = len(build_mission(plan, home_amsl_m=MOCK_HOME_AMSL_M).items), len(build_fence(plan))
    first = gcs(ex2a, "--connect", mock_url, "--fence", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert "session log: ex2a-upload.mcap\n" in first.stdout
    second = gcs(ex2a, "--connect", mock_url, cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    assert "session log: ex2a-upload-2.mcap (ex2a-upload.mcap exists)" in second.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ex2a-upload-2.mcap", "ex2a-upload.mcap"]
    # The log is a whole session: the plan replays, and the upload's outcome is summarised.
    r = gcs("ex2a-upload.mcap", "--json", cwd=tmp_path, command="replay")
    assert r.returncode == 0, r.stdout + r.stderr
    doc = json.loads(r.stdout)
    assert doc["ok"] is True
    (up,) = doc["summary"]["uploads"]
    assert (up["state"], up["items_acked"], up["verified"], up["retries"]) == ("done", n + n_fence, True, 0)


def test_explicit_log_file_is_appended_to(mock_url, tmp_path, ex2a):
    log = tmp_path / "mine.mcap"
    for _ in range(2):
        r = gcs(ex2a, "--connect", mock_url, "--log", str(log), cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    from gcs.session.log import read_session
    session = read_session(log)
    assert session.counts()["/plan"] == 1
    assert [s["state"] for s in session.all("/upload/status") if s["state"] != "progress"] == \
        ["started", "done", "started", "done"]


def test_upload_plan_document_as_waypoints_with_json_result(mock_url, tmp_path, ex2a):
    plan = plan_scenario(load_scenario(ex2a))
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan.model_dump(mode="json")))
    r = gcs(str(path), "--connect", mock_url, "--arc-mode", "waypoints", "--json", "--no-verify", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["log"] == "plan-upload.mcap" and (tmp_path / "plan-upload.mcap").exists()
    assert doc["verified"] is None and doc["mission"]["arc_mode"] == "waypoints"
    assert not any(i["command"] == 18 for i in doc["mission"]["items"])
    assert all("eta_s" in i for i in doc["mission"]["items"])


def test_bangladesh_upload_reports_its_fallbacks(mock_url, tmp_path):
    r = gcs(str(ROOT / "examples" / "bangladesh.json"), "--connect", mock_url, "--no-log", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "arcs as waypoints instead of loiters: 3" in r.stdout
    assert r.stdout.count("cannot be stored") == 3


def test_no_vehicle_is_a_link_error_exit_recorded_in_the_log(tmp_path, ex2a):
    r = gcs(ex2a, "--connect", "udpout:127.0.0.1:9", "--timeout", "1", cwd=tmp_path)
    assert r.returncode == 6
    assert "transfer_failed: no HEARTBEAT" in r.stderr and "Traceback" not in r.stderr
    assert "session log: ex2a-upload.mcap" in r.stderr
    from gcs.session.log import read_session
    failed = read_session(tmp_path / "ex2a-upload.mcap").last("/upload/status")
    assert (failed["state"], failed["failure"]) == ("failed", "no_heartbeat")


def test_bad_connection_string_is_a_usage_error_before_planning(tmp_path, ex2a):
    r = gcs(ex2a, "--connect", "udpout:nowhere", cwd=tmp_path)
    assert r.returncode == 2 and "argument --connect" in r.stderr and "expected udpout:HOST:PORT" in r.stderr
    r = gcs(ex2a, "--connect", "http://127.0.0.1:80", cwd=tmp_path)
    assert r.returncode == 2 and "unknown scheme 'http'" in r.stderr
    assert not list(tmp_path.iterdir())  # nothing planned, no session log


def test_connect_is_required_and_help_says_what_it_is(tmp_path, ex2a):
    r = gcs(ex2a, cwd=tmp_path)
    assert r.returncode == 2 and "the following arguments are required: --connect" in r.stderr
    help_text = gcs("--help", cwd=tmp_path).stdout
    assert "--connect URL" in help_text and "udpout:HOST:PORT" in help_text


def test_track_without_start_is_a_usage_error(tmp_path, ex2a):
    r = gcs(ex2a, "--connect", "udpout:127.0.0.1:9", "--track", "30", cwd=tmp_path)
    assert r.returncode == 2 and "gcs upload: usage: --track records the flight after --start" in r.stderr


def test_a_damaged_log_is_kept_and_the_upload_refused_before_the_vehicle(mock_url, tmp_path, ex2a):
    log = tmp_path / "mine.mcap"
    assert gcs(ex2a, "--connect", mock_url, "--log", str(log), cwd=tmp_path).returncode == 0
    cut = log.read_bytes()[:-200]  # truncated, as by a full disk
    log.write_bytes(cut)
    r = gcs(ex2a, "--connect", mock_url, "--log", str(log), cwd=tmp_path)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 1 and err == [f"session log: {log} (damaged: not changed)", err[1]]
    assert err[1].startswith("gcs upload: session_damaged: the session log cannot be read (truncated or corrupt")
    assert log.read_bytes() == cut and not log.with_name("mine.mcap.part").exists()


def test_bad_plan_document_names_the_field(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps({"status": "ok", "segments": [{"type": "line", "start": [0, 0]}]}))
    r = gcs(str(path), "--connect", "udpout:127.0.0.1:9", cwd=tmp_path)
    assert r.returncode == 2
    assert "segments[0]" in r.stderr and "Traceback" not in r.stderr


def test_missing_file_is_a_scenario_error(tmp_path):
    r = gcs(str(tmp_path / "nope.json"), "--connect", "udpout:127.0.0.1:9", cwd=tmp_path)
    assert r.returncode == 2 and "cannot read" in r.stderr


def test_the_session_record_says_which_airspeed_ratio_was_commanded(mock_url, tmp_path, ex2a):
    from gcs.session.log import read_session
    log = tmp_path / "k.mcap"
    r = gcs(ex2a, "--connect", mock_url, "--log", str(log), "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    k = result["mission"]["eas2tas"]
    assert k["source"] == "measured" and k["ratio"] > 1.0  # the mock's home is 584 m above sea level
    recorded = read_session(log).last("/mission")
    assert recorded["eas2tas"] == k and any("EAS2TAS" in line for line in recorded["report"])
    assert any("measured" in line for line in read_session(log).last("/upload/status")["report"])


def test_a_unit_scale_example_is_refused_before_any_vehicle_suggesting_unit_m(tmp_path):
    r = gcs(str(ROOT / "examples" / "ex1a.json"), "--connect", "udpout:127.0.0.1:9", "--timeout", "1",
            "--no-log", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "WP_LOITER_RAD" in r.stderr and "unit_m" in r.stderr and "HEARTBEAT" not in r.stderr
