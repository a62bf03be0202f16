"""`gcs demo` end to end: a real subprocess, the real mock vehicle on loopback, every file checked."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib.image as mpimg
import pytest
from mcap.reader import make_reader
from pymavlink import mavwp

from gcs.commands.demo import (FILES, DemoOptions, ProgressBar, latlon_text, miss_distance, mission_start_ms,
                               run_demo, target_at)
from gcs.frame import Frame
from gcs.outputs.export import qgc_frame, qgc_mission_items
from gcs.mavlink.mission import build_mission
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import default_scenario
from gcs.session.replay import replay

ROOT = Path(__file__).resolve().parent.parent
SPEEDUP = "250"  # the 1081 s Bangladesh flight in about 5 s


def processes_mentioning(text: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text.encode() in (d / "cmdline").read_bytes():
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", "demo", "--out", str(out), "--speedup", SPEEDUP],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-3000:]
    assert processes_mentioning(str(out)) == []  # nothing left running
    return out, stdout, stderr


def test_demo_writes_every_file_and_a_summary(demo_dir):
    out, stdout, stderr = demo_dir
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    assert "route RS+RS+RS+S_T" in stdout and "miss distance:" in stdout
    assert "intercept waypoint reached" in stdout
    for name in FILES:
        assert str(out / name) in stdout
    assert "fly" in stderr and "100%" in stderr  # the progress bar


def test_demo_plan_verifies_and_exports_match_the_mission(demo_dir):
    out, _, _ = demo_dir
    plan = Plan.model_validate_json((out / "plan.json").read_text())
    assert plan.ok and plan.verification.ok is True
    assert json.loads((out / "plan.geojson").read_text()) == plan.geojson
    mission = build_mission(plan, arc_mode="loiter")
    doc = json.loads((out / "mission.plan").read_text())
    assert doc["fileType"] == "Plan" and qgc_mission_items(doc) == mission.items[1:]
    assert len(doc["geoFence"]["circles"]) == len(plan.airspaces)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out / "mission.waypoints")) == len(mission.items)
    for it in mission.items:
        wp = loader.wp(it.seq)
        assert (wp.command, wp.frame, round(wp.x * 1e7), round(wp.y * 1e7)) == \
            (it.command, qgc_frame(it.frame), it.x, it.y)  # the plain frame (3) in .waypoints
        assert wp.param1 == pytest.approx(it.param1) and wp.z == pytest.approx(it.z)


def test_demo_figures_and_session_log_read_back(demo_dir):
    out, _, _ = demo_dir
    img = mpimg.imread(str(out / "plot.png"))
    assert img.shape[1] >= 800 and img.shape[0] >= 600
    svg = (out / "plot.svg").read_text()
    ET.fromstring(svg)
    assert "flown track" in svg
    with open(out / "session.mcap", "rb") as f:
        reader = make_reader(f)
        counts: dict[str, int] = {}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    for topic in ("/scenario", "/plan", "/plan/geojson", "/mission", "/fence", "/upload/status"):
        assert counts.get(topic, 0) >= 1, topic
    assert counts["/vehicle/fix"] > 100 and counts["/mavlink/tx"] > 50 and counts["/mavlink/rx"] > 100


def test_replay_of_the_demo_session_reports_the_upload(demo_dir):
    out, _, _ = demo_dir
    plan = Plan.model_validate_json((out / "plan.json").read_text())
    n = len(build_mission(plan).items) + len(plan.airspaces)  # mission and one fence circle per airspace
    report = replay(out / "session.mcap")
    assert report.ok, report.drift[:5]
    (up,) = report.summary["uploads"]
    assert (up["state"], up["items_acked"], up["verified"], up["started"]) == ("done", n, True, True)
    assert up["retries"] >= 0
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "replay", str(out / "session.mcap")], cwd=out,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and f"{n} items acked, {up['retries']} retries, verified, started" in r.stdout, r.stdout


def test_demo_in_process_leaves_no_thread_and_measures_the_miss(tmp_path, monkeypatch):
    from gcs.mavlink import link
    opened, connect = [], link.Vehicle.connect.__func__
    monkeypatch.setattr(link.Vehicle, "connect", classmethod(lambda cls, *a, **k: opened.append(a) or connect(cls, *a, **k)))
    before = set(threading.enumerate())
    res = run_demo(DemoOptions(out_dir=tmp_path, speedup=float(SPEEDUP)), ProgressBar(open(os.devnull, "w")))
    assert len(opened) == 1  # upload, verify, start and the flight on one connection
    assert set(threading.enumerate()) <= before
    assert res.reached and res.miss is not None
    # The flight ends within a few hundred metres of the target at the planned time
    # (1 s between position reports at 222 m/s; guidance error on 10 km arcs).
    assert res.miss.at_intercept_m is not None and res.miss.at_intercept_m < 500
    assert res.miss.closest_m <= res.miss.at_intercept_m + 1e-6
    assert abs(res.miss.closest_t_s - res.plan.intercept.time_s) < 10
    # One vehicle connection for upload, verify, start and the flight.
    assert res.upload.started and res.upload.verified
    done = replay(res.files["session.mcap"]).summary["uploads"]
    assert [u["items_acked"] for u in done] == [res.upload.items_acked]


def test_latitude_and_longitude_are_printed_with_their_hemispheres():
    assert latlon_text(23.5, 90.25) == "23.500000 N, 90.250000 E"
    assert latlon_text(-33.8688, -70.5) == "33.868800 S, 70.500000 W"
    assert latlon_text(0.0, -0.000001) == "0.000000 N, 0.000001 W"


def planned_position(plan: Plan, t: float) -> tuple[float, float]:
    """(lat, lon) of the planned pursuer at mission time t, from the segment geometry.

    Past the intercept it continues on the target's track, as if it had caught it.
    """
    if t > plan.intercept.time_s:
        lat, lon = target_at(plan, t)
        return float(lat), float(lon)
    frame = Frame.from_doc(plan.frame)
    for seg in plan.segments:
        if seg.t_start <= t <= seg.t_end:
            w = (t - seg.t_start) / (seg.t_end - seg.t_start)
            if seg.type == "line":
                x = seg.start[0] + w * (seg.end[0] - seg.start[0])
                y = seg.start[1] + w * (seg.end[1] - seg.start[1])
            else:
                a0 = math.atan2(seg.start[1] - seg.center[1], seg.start[0] - seg.center[0])
                a = a0 + w * seg.length / seg.radius * (1 if seg.turn == "L" else -1)
                x, y = seg.center[0] + seg.radius * math.cos(a), seg.center[1] + seg.radius * math.sin(a)
            return frame.latlon((x, y))
    raise ValueError(t)


def test_miss_distance_of_the_planned_path_itself_is_near_zero():
    plan = plan_scenario(default_scenario())
    T = plan.intercept.time_s
    boot = 40_000.0  # armed 40 s after boot
    times = [0.0, 1.0, 2.0] + [T - 3 + k for k in range(4)] + [T + 0.5]
    track = [{"time_boot_ms": boot - 5000, "lat": plan.pursuer.lat, "lon": plan.pursuer.lon}]
    track += [{"time_boot_ms": boot + t * 1000, **dict(zip(("lat", "lon"), planned_position(plan, t)))}
              for t in times[1:]]
    assert mission_start_ms(plan, track) == pytest.approx(boot, abs=2.0)  # from the first moved report
    miss = miss_distance(plan, track)
    assert miss.at_intercept_m < 2.0 and miss.closest_m < 2.0
    assert miss.closest_t_s == pytest.approx(T, abs=0.01)
    # A track 3 s late misses by the target's and pursuer's relative motion over 3 s.
    late = [dict(p, time_boot_ms=p["time_boot_ms"] + 3000) if i > 1 else p for i, p in enumerate(track)]
    assert miss_distance(plan, late).at_intercept_m > 300


def test_progress_bar_prints_tenths_to_a_file_and_redraws_on_a_terminal():
    import io

    log = io.StringIO()
    bar = ProgressBar(log)
    for i in range(101):
        bar.update("fly", i / 100)
    bar.finish()
    lines = log.getvalue().splitlines()
    assert len(lines) == 11 and lines[0].startswith("fly") and lines[-1].endswith("100% ")

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    bar = ProgressBar(term)
    for i in range(101):
        bar.update("upload mission", i / 100)
    bar.update("verify", 1.0)
    bar.finish()
    text = term.getvalue()
    assert text.count("\n") == 2 and text.startswith("\rupload mission")  # one line per stage
    assert "upload mission   [##############################] 100%" in text
