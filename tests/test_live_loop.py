"""The live interception loop: its decisions with a scripted link, and acceptance on the mock."""
from __future__ import annotations

import dataclasses
import json
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.cli import main
from gcs.errors import VerificationError
from gcs.live.loop import InterceptLoop, LoopOptions, VehicleState
from gcs.live.observations import Observation
from gcs.live.path import ground_distance
from gcs.mavlink.airdata import resolve
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from gcs.session.log import SessionWriter, iter_messages, read_session
from live_cases import CASES, HOME, ICAO, fly, offset
from test_fence import _to_latlon, wavy_zone
from sitl_mock import MockVehicle
from sitl_mock.storage import FENCE
from sitl_mock.traffic import TargetScript


class ScriptedLink:
    """A vehicle flying north at 22 m/s from home, a target flying west: no sockets, its own clock."""

    def __init__(self):
        self.t = 0.0
        self.uploads, self.activations = [], []
        self.pending: list[tuple[float, Observation]] = []

    def advance(self, dt: float) -> None:
        self.t += dt
        lat, lon = offset(1100.0 - 10.0 * self.t, 2500.0 - 12.0 * self.t)
        self.pending.append((self.t, Observation(time=self.t - 1.0, lat=lat, lon=lon, sigma_m=10.0)))

    def poll(self, duration_s):
        self.advance(1.0)

    def now(self):
        return self.t

    def state(self):
        lat, lon = offset(22.0 * self.t, 0.0)
        return VehicleState(self.t, lat, lon, 100.0, 0.0, 0.0, 22.0, 0.0, armed=bool(self.activations))

    def observations(self):
        out, self.pending = self.pending, []
        return out

    def upload(self, mission, fence):
        self.uploads.append((mission, fence))
        self.t += 0.3

    def activate(self, mission, first, first_seq):
        self.activations.append((first, first_seq))
        self.t += 0.2

    def reached(self):
        return []

    def air(self, alt_rel_m):
        return resolve(alt_rel_m, home_position_amsl_m=1500.0)[0]


def _started(planner=None, fixes=5, **opts):
    link = ScriptedLink()
    loop = InterceptLoop(link, None, [], LoopOptions(**opts), planner=planner)
    for _ in range(fixes):
        link.advance(1.0)
        loop.take(link.t)
    assert loop.check(link.t) == ("replan", "first plan")
    assert loop.replan(link.t, "first plan")
    return link, loop


def test_first_plan_starts_the_mission_and_later_ones_use_mission_set_current():
    link, loop = _started()
    assert link.activations == [(True, 1)]
    plan = loop.active.plan
    assert plan.ok and plan.verification.ok
    # the next plan starts where the vehicle will be after the measured latency, along the
    # path it is flying: on the path, latency x speed further on than the vehicle
    scn, t_a, _ = loop.scenario(link.t)
    assert t_a - link.t == pytest.approx(loop.latency_s) and loop.latency_s < 2.0  # measured: 0.5 s
    path, here = loop.active.path, link.state()
    s_vehicle, _ = path.locate(here.lat, here.lon)
    s_start, off = path.locate(scn["pursuer"]["lat"], scn["pursuer"]["lon"])
    assert off < 0.5 and s_start - s_vehicle == pytest.approx(22.0 * loop.latency_s, abs=2.5)
    assert loop.replan(link.t, "test")
    assert link.activations == [(True, 1), (False, 1)] and loop.status.replans == 1


def test_a_plan_that_fails_verification_never_replaces_the_mission():
    calls = []

    def planner(scn):
        calls.append(scn)
        if len(calls) > 1:
            raise VerificationError("computed path failed verification: crosses airspace a0")
        return plan_scenario(parse_scenario(scn))

    link, loop = _started(planner)
    before = loop.active
    assert not loop.replan(link.t, "drift")
    assert loop.active is before and len(link.uploads) == 1
    # and it is not tried again at once: a planner out of time is out of time a second later too
    loop.estimate.x[2] += 10.0
    loop.check(link.t)
    action, reason = loop.check(link.t)
    assert action == "skip" and "planning failed 0.0 s ago (minimum 8 s)" in reason, reason


def test_drift_needs_confirmation_and_the_minimum_interval():
    link, loop = _started(fixes=30, confirm=2, min_interval_s=20.0)
    assert loop.check(link.t)[0] == "hold"
    loop.estimate.x[2] += 10.0  # the target suddenly seems 10 m/s faster east: a large drift
    action, reason = loop.check(link.t)
    assert action == "hold" and "waiting for confirmation" in reason
    action, reason = loop.check(link.t)
    assert action == "skip" and "minimum 20 s" in reason
    assert loop.status.time_to_intercept_s > 20.0 + loop.opt.cutoff_s + 2 * loop.latency_s  # the interval ends first


def test_the_bar_shrinks_toward_the_cutoff_to_the_final_threshold_or_the_sigma():
    """Far out a drift within max(R_min / 4, 2 sigma) is held; over the last late_s before the
    cutoff the bar falls to max(R_min / 10, 1 sigma), since a drift left then is the miss."""
    loop = InterceptLoop(ScriptedLink(), None, [], LoopOptions(min_turn_radius_m=150.0, late_s=60.0))
    assert loop.bar(100.0, 5.0) == 37.5 and loop.bar(60.0, 30.0) == 60.0
    assert loop.bar(30.0, 5.0) == pytest.approx((37.5 + 15.0) / 2) and loop.bar(30.0, 30.0) == 45.0
    assert loop.bar(0.0, 5.0) == 15.0 and loop.bar(-3.0, 20.0) == 20.0
    old = InterceptLoop(ScriptedLink(), None, [], LoopOptions(min_turn_radius_m=150.0, late_s=0.0))
    assert old.bar(0.0, 5.0) == 37.5 and old.bar(0.0, 30.0) == 60.0  # as logs from before the shrinking bar
    assert InterceptLoop(ScriptedLink(), None, [], LoopOptions(threshold_m=math.inf)).bar(0.0, 1.0) == math.inf


def test_the_last_re_plan_before_the_cutoff_may_come_inside_the_minimum_interval_once():
    """When waiting out the minimum interval would pass the cutoff, a confirmed drift is re-planned
    at once (the last re-plan); the mission it makes is not replaced inside the interval again."""
    link, loop = _started(fixes=30, confirm=2, min_interval_s=1000.0)
    loop.estimate.x[2] += 10.0
    assert loop.check(link.t)[0] == "hold"
    action, reason = loop.check(link.t)
    assert action == "replan" and "the last re-plan before the cutoff" in reason, reason
    assert loop.replan(link.t, reason) and loop.active.last
    loop.estimate.x[3] += 10.0  # and now north: drifts again
    assert loop.check(link.t)[0] == "hold"
    action, reason = loop.check(link.t)
    assert action == "skip" and "minimum 1000 s" in reason, reason


def test_a_replacing_mission_skips_a_short_first_loiter_the_vehicle_may_have_passed():
    """ArduPlane leaves a loiter only when heading for the next waypoint, so a vehicle past the end
    of a short first arc when the mission becomes active would circle once more: a leading loiter
    ending within one latency of where the vehicle will be is skipped (its chord flown instead)."""
    link, loop = _started(fixes=30)
    m = loop.active.mission
    wp = m.items[2]
    arc = dataclasses.replace(wp, command=mavlink.MAV_CMD_NAV_LOITER_TURNS, eta_s=0.65)
    short = dataclasses.replace(m, items=[m.items[0], m.items[1], arc] + [dataclasses.replace(i, seq=i.seq + 1)
                                                                         for i in m.items[2:]])
    loop.latency_s = 1.0
    # the arc ends 0.65 s in; the vehicle, 0.2 s early at the upload, may be 0.8 s in when it is active
    assert loop._first_item(short, -0.2) == 3
    assert loop._first_item(short, -0.5) == 1  # 0.5 s early it is flown, from DO_CHANGE_SPEED
    longer = dataclasses.replace(short, items=[*short.items[:2], dataclasses.replace(arc, eta_s=5.0), *short.items[3:]])
    assert loop._first_item(longer, 2.0) == 1
    straight = dataclasses.replace(short, items=[*short.items[:2], dataclasses.replace(
        arc, command=mavlink.MAV_CMD_NAV_WAYPOINT), *short.items[3:]])
    assert loop._first_item(straight, 100.0) == 1  # a first waypoint is passed by ArduPlane, never circled


@pytest.mark.parametrize("name", ["turn", "speed", "both"])
def test_acceptance_on_the_mock(name):
    """Target turning 60 degrees and/or speeding up 30 % halfway, seen at 1 Hz with 10 m noise
    and 1 s latency: the vehicle passes within 25 m of the true target, never inside the airspace."""
    r = fly(CASES[name], speedup=4.0)
    assert r.outcome == "intercept"
    assert r.closest_m <= 25.0, (r.closest_m, r.uploads)
    assert r.breaches == 0
    assert r.replans >= 1 and any("drift" in u["reason"] for u in r.uploads)
    assert sum(v for k, v in r.observations.items() if k != "accepted") == 0


def _airspaces(tmp_path):
    lat, lon = offset(-3000.0, -3000.0)
    path = tmp_path / "airspaces.json"
    path.write_text(json.dumps([{"lat": lat, "lon": lon, "radius_m": 300.0, "name": "far"}]))
    return path


def test_cli_intercepts_an_adsb_target_and_logs_the_session(tmp_path, capsys):
    lat, lon = offset(1500.0, 900.0)
    script = TargetScript(lat, lon, 270.0, 10.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=100.0)
    log = tmp_path / "live.mcap"
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=6.0, target=script, seed=3) as v:
        code = main(["intercept", "--connect", f"udpout:127.0.0.1:{v.port}", "--adsb", f"{ICAO:X}",
                     "--airspaces", str(_airspaces(tmp_path)), "--log", str(log), "--timeout", "300",
                     "--final-threshold", "12"])
        closest = v.traffic.closest_m
    out = capsys.readouterr()
    assert code == 0, out
    assert out.out.startswith("intercept:")
    assert closest < 40.0
    s = read_session(log)
    status = s.last("/live/status")
    assert status["phase"] == "intercept" and status["observations"]["accepted"] > 10
    fixes = s.all("/target/fix")
    assert fixes and all(f["frame_id"] == "target" for f in fixes)
    assert s.all("/vehicle/fix") and s.all("/vehicle/state") and s.all("/target/estimate")
    assert s.all("/plan/geojson") and s.all("/live/upload")[0]["reason"] == "first plan"
    assert {d["action"] for d in s.all("/live/decision")} >= {"replan", "stop"}
    assert s.all("/live/status")[0]["options"]["final_threshold_m"] == 12.0
    checks = [d for d in s.all("/live/decision") if "bar_m" in d]  # each check's bar, down to 12 m at the cutoff
    assert checks and min(d["bar_m"] for d in checks) >= 12.0 - 1e-9
    # every replacement is started by the MISSION_SET_CURRENT message, the first mission by MISSION_START
    set_current = [m for m in s.all("/mavlink/tx") if m["name"] == "MISSION_SET_CURRENT"]
    assert (len(set_current) >= 1) == (len(s.all("/live/upload")) > 1)

    # The loop re-run from the log makes the same decisions and plans ...
    capsys.readouterr()
    assert main(["replay", str(log)]) == 0
    out = capsys.readouterr().out
    assert "the same decisions and plans" in out
    assert f"{len(s.all('/live/upload'))} plans re-run" in out
    # ... and a log whose inputs were changed does not.
    tampered = tmp_path / "tampered.mcap"
    with SessionWriter(tampered) as w:
        moved = False
        for topic, t_ns, obj in iter_messages(log):
            if topic == "/target/observation" and not moved and obj.get("dropped") is None and obj["t"] > 20:
                obj = {**obj, "lat": obj["lat"] + 0.001}  # 111 m north, once
                moved = True
            w.write(topic, obj, t_ns)
    assert main(["replay", str(tampered)]) == 7
    assert "DIFFERENCES" in capsys.readouterr().out


def test_cli_says_and_logs_the_fence_zones_it_simplified_or_left_out(tmp_path, capsys):
    # A 500-vertex zone 3 km west and 60 small circles 8-11 km south: more than ArduPlane's fence holds.
    zone = [{"lat": lat, "lon": lon} for lat, lon in _to_latlon(HOME[:2], wavy_zone(0.0, -3500.0))]
    circles = [dict(zip(("lat", "lon"), offset(-8000.0 - 50.0 * k, 0.0)), radius_m=20.0, name=f"c{k:02d}")
               for k in range(60)]
    airspaces = tmp_path / "airspaces.json"
    airspaces.write_text(json.dumps([{"name": "wavy", "polygon": zone}] + circles))
    lat, lon = offset(1500.0, 900.0)
    script = TargetScript(lat, lon, 270.0, 10.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=100.0)
    log = tmp_path / "live.mcap"
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=8.0, target=script, seed=3) as v:
        code = main(["intercept", "--connect", f"udpout:127.0.0.1:{v.port}", "--adsb", f"{ICAO:X}",
                     "--airspaces", str(airspaces), "--log", str(log), "--timeout", "300"])
        stored = v.mission(FENCE)
    out = capsys.readouterr()
    assert code == 0, out
    said = [line.removeprefix("  - ") for line in out.err.splitlines() if line.startswith("  - fence: ")]
    assert said[0].startswith("fence: ") and " zones (1 simplified), the nearest the path first" in said[0]
    assert any(line.startswith("fence: wavy (") and "goes up as" in line and "m² added" in line for line in said)
    left = [line for line in said if " left out: " in line]
    assert left and all(line.startswith("fence: c") for line in left)
    s = read_session(log)
    assert s.all("/live/upload")[0]["fence_report"] == said
    assert [(i["command"], i["x"], i["y"]) for i in s.all("/fence")[0]["items"]] == \
           [(i.command, i.x, i.y) for i in stored]
    kinds = [i.command for i in stored]
    assert kinds.count(mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION) == len(circles) - len(left)
    n = kinds.count(mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    assert 3 <= n <= 83 and f"goes up as {n} vertices" in said[1]
    assert all("fence_report" not in u for u in s.all("/live/upload")[1:])  # only the first upload has a fence


def test_cli_takes_the_target_from_a_track_file(tmp_path, capsys):
    track = tmp_path / "track.jsonl"
    lines = []
    for k in range(400):
        lat, lon = offset(1500.0, 900.0 - 10.0 * k)
        lines.append(json.dumps({"time": 1767225600 + k, "lat": lat, "lon": lon, "sigma_m": 3.0}))
    lines.insert(5, lines[4])  # a repeated fix: dropped and counted
    track.write_text("\n".join(lines) + "\n")
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=6.0) as v:
        code = main(["intercept", "--connect", f"udpout:127.0.0.1:{v.port}", "--track", str(track),
                     "--airspaces", str(_airspaces(tmp_path)), "--timeout", "300"])
    out = capsys.readouterr()
    assert code == 0, out
    assert "duplicate 1" in out.out


def test_cli_refuses_bad_airspaces_with_the_field(tmp_path, capsys):
    bad = tmp_path / "a.json"
    bad.write_text(json.dumps([{"lat": 0, "lon": 0, "radius_m": -5}]))
    code = main(["intercept", "--connect", "udpout:127.0.0.1:9", "--adsb", "C0FFEE", "--airspaces", str(bad)])
    err = capsys.readouterr().err
    assert code != 0 and "airspaces[0].radius_m" in err


def test_the_upload_deadline_is_per_upload_not_for_the_session():
    from gcs.errors import TransferError
    from gcs.live.link import MavlinkLink
    from gcs.mavlink.mission import build_mission

    lat, lon = offset(1500.0, 900.0)
    plan = plan_scenario(parse_scenario({
        "pursuer": {"lat": HOME[0], "lon": HOME[1], "heading_deg": 0, "speed_mps": 22, "min_turn_radius_m": 100},
        "target": {"lat": lat, "lon": lon, "heading_deg": 270, "speed_mps": 10}}))
    mission = build_mission(plan)
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=1.0, delay_ms=300.0) as v:
        link = MavlinkLink(f"udpout:127.0.0.1:{v.port}", upload_deadline_s=1.0)
        try:
            link.poll(2.0)  # longer than one upload's deadline: the session itself has none
            with pytest.raises(TransferError, match="deadline passed"):
                link.upload(mission, None)  # 0.6 s per item round trip: cannot finish in 1 s
            link.upload_deadline_s = 30.0
            link.upload(mission, None)  # the next upload has its own deadline again
            assert [i.command for i in v.mission()[1:]] == [i.command for i in mission.items[1:]]
        finally:
            link.close()


def test_the_loop_plans_true_airspeed_and_commands_it_with_the_measured_eas2tas():
    """Home 1,500 m above sea level: the mock flies EAS 22 m/s as TAS 22 x k. The loop plans
    that TAS and commands it as TAS / k with k measured on the link once the vehicle flies."""
    from gcs.live.link import MavlinkLink
    from gcs.mavlink.airdata import isa_eas2tas
    from live_cases import _Capture

    home = (HOME[0], HOME[1], 1500.0)
    lat, lon = offset(1500.0, 900.0)
    script = TargetScript(lat, lon, 270.0, 10.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=1600.0)
    rec = _Capture()
    with MockVehicle("udpin:127.0.0.1:0", home=home, heading_deg=0.0, start_alt_m=100.0, speedup=6.0,
                     airspeed_mps=22.0, target=script, seed=5) as v:
        link = MavlinkLink(f"udpout:127.0.0.1:{v.port}", adsb_icao=ICAO)
        try:
            loop = InterceptLoop(link, None, [], LoopOptions(min_turn_radius_m=100.0, timeout_s=300.0,
                                                             min_interval_s=4.0), recorder=rec)
            assert loop.run() == "intercept"
        finally:
            link.close()
        closest = v.traffic.closest_m
    k = isa_eas2tas(1600.0)
    uploads = [r for t, r in rec.records if t == "/live/upload"]
    missions = [r for t, r in rec.records if t == "/mission"]
    plans = [r for t, r in rec.records if t == "/plan"]
    assert plans[0].pursuer.speed_mps == pytest.approx(22.0 * k, abs=0.1)  # TAS, not the EAS VFR_HUD shows
    assert closest < 40.0
    measured = [u for u in uploads if u.eas2tas["source"] == "measured"]
    assert measured, [u.eas2tas for u in uploads]
    for u, m in zip(uploads, missions):
        assert u.eas2tas["ratio"] == pytest.approx(k, abs=0.01)
        speed = next(i for i in m.items if i.command == 178).param2  # DO_CHANGE_SPEED
        assert speed == pytest.approx(22.0, abs=0.1)  # TAS / k: the EAS the vehicle flew


def test_the_loop_plans_in_the_wind_the_vehicle_reports_and_times_the_path_through_it():
    link = ScriptedLink()
    state = link.state

    def windy():
        s = state()
        s.wind_from_deg, s.wind_mps = 270.0, 6.0  # from the west: the vehicle flies a crosswind
        return s

    link.state = windy
    loop = InterceptLoop(link, None, [], LoopOptions())
    for _ in range(5):
        link.advance(1.0)
        loop.take(link.t)
    scn, _, _ = loop.scenario(link.t)
    assert scn["wind"] == {"speed_mps": 6.0, "from_deg": 270.0}
    assert loop.replan(link.t, "first plan")
    plan = loop.active.plan
    assert plan.wind is not None and plan.verification.ok
    # Progress is timed with the plan's own segment times, which the wind makes differ from
    # distance / airspeed; at the start the time to go is the planned intercept time.
    path = loop.active.path
    assert path.time_to_intercept(0.0) == pytest.approx(plan.intercept.time_s, abs=0.05)
    assert abs(path.intercept_s / plan.pursuer.speed_mps - plan.intercept.time_s) > 1.0
    loop.opt.wind = False
    assert "wind" not in loop.scenario(link.t)[0]


def test_a_vehicle_off_its_path_is_replanned_from_where_it_is_even_near_the_intercept():
    """ArduPlane may fly a loiter's circle once more: off its path by more than R_min / 2, the
    vehicle's progress says nothing about its arrival, so the cutoff does not hold it to the
    mission, and the next plan starts from its own position and course."""
    link, loop = _started(fixes=30, confirm=1, min_interval_s=0.001, cutoff_s=1e6)
    on_path = link.state

    def off():
        s = on_path()
        lat, lon = offset(22.0 * link.t, -300.0)  # 300 m west of where it should be (the path bends east)
        s.lat, s.lon = lat, lon
        return s

    loop.estimate.x[2] += 10.0  # a large drift
    assert "too close to replace the mission" in loop.check(link.t)[1]  # on its path: the cutoff holds
    link.state = off
    link.t += 1.0
    action, reason = loop.check(link.t)
    assert action == "replan" and reason.startswith("off its path by 3"), reason
    scn, _, _ = loop.scenario(link.t)
    here = link.state()
    ahead = ground_distance(here.lat, here.lon, scn["pursuer"]["lat"], scn["pursuer"]["lon"])
    assert ahead == pytest.approx(22.0 * loop.latency_s, abs=1.0) and scn["pursuer"]["heading_deg"] == 0.0


class WindyLink(ScriptedLink):
    """The scripted vehicle in a 10 m/s wind from the west, as its WIND message would report."""

    def state(self):
        s = super().state()
        return VehicleState(s.t, s.lat, s.lon, s.alt_m, s.home_amsl_m, s.ve, s.vn, s.heading_deg, armed=s.armed,
                            wind_from_deg=270.0, wind_mps=10.0)


def test_the_loop_plans_for_the_vehicles_limits_so_its_circles_in_wind_are_stored_loiters():
    from gcs.mavlink.mission import build_mission
    from gcs.mavlink.profiles import upload_limits
    link = WindyLink()
    loop = InterceptLoop(link, None, [], LoopOptions(min_turn_radius_m=150.0))
    for _ in range(5):
        link.advance(1.0)
        loop.take(link.t)
    assert loop.replan(link.t, "first plan")
    plan, mission = loop.active.plan, loop.active.mission
    air = link.air(100.0)
    assert plan.wind is not None and plan.wind.speed_mps == 10.0
    # the limits at the ratio the mission is built with (here 1,500 m up: loiters flown x1.10)
    assert plan.limits == upload_limits("ardupilot-plane", 100.0, eas2tas=air.ratio)
    assert plan.limits.loiter_radius_scale == pytest.approx(air.ratio ** 2) and air.ratio > 1.04
    assert any(n.startswith("planned for the ardupilot-plane vehicle's limits") for n in plan.notes)
    arcs = [s for s in plan.segments if s.type == "arc" and s.role != "exit"]
    loiters = [i for i in mission.items if i.command == 18]  # LOITER_TURNS
    assert arcs and mission.fallbacks == 0 and len(loiters) == len(arcs)
    # each commanded in whole metres (or tens) and flown, scaled, on the planned ground circle
    for arc, item in zip(arcs, loiters):
        assert abs(item.param3) == round(abs(item.param3))
        assert abs(item.param3) * plan.limits.loiter_radius_scale == pytest.approx(arc.radius_m, abs=1e-3)
    # The same scenario planned without the limits: its enlarged turn, 150 m x (32/22)^2 = 317.4 m, would be
    # commanded 271.4 m, stored in tens of metres: no loiter flies it.
    loose = plan_scenario(parse_scenario(plan.scenario))
    assert build_mission(loose, home_amsl_m=0.0, eas2tas=air).fallbacks > 0
