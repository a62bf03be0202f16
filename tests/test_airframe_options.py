"""The airframe's turn deficit (docs/mavlink.md "Turn deficit") asked for from the CLI and the service.

`gcs upload --turn-gain G --l1-period S --roll-limit DEG` plans for the loiter widening and commands
loiters tighter, read back from the mock over UDP on 127.0.0.1; turns past the roll limit are refused
before the vehicle is touched; the session log records the options only when they are given.
"""
from __future__ import annotations

import json

import pytest

from sitl.cases import crossing
from sitl.mock import MOCK_START

from gcs.cli import main
from gcs.mavlink.link import Vehicle
from gcs.mavlink.profiles import get_profile
from gcs.plan import Plan
from gcs.session.log import read_session
from sitl_mock import MockVehicle

TURN = ["--turn-gain", "0.73", "--l1-period", "15", "--roll-limit", "65"]


def _upload(tmp_path, url: str, name: str, extra: list[str], capsys) -> tuple[dict, Plan, dict]:
    path, log = tmp_path / "crossing.json", tmp_path / f"{name}.mcap"
    path.write_text(json.dumps(crossing(MOCK_START)))
    assert main(["upload", str(path), "--connect", url, "--log", str(log), "--json", *extra]) == 0
    doc = json.loads(capsys.readouterr().out)
    session = read_session(log)
    started = [r for r in session.all("/upload/status") if r.get("state") == "started"]
    return doc, Plan.model_validate(session.last("/plan")), started[-1]["options"]


def _loiters(items) -> list[float]:
    return [abs(i.param3) for i in items if i.command == 18]  # LOITER_TURNS radii as stored


def test_upload_with_the_airframe_commands_loiters_tighter_and_records_the_options(tmp_path, capsys):
    with MockVehicle("udpin:127.0.0.1:0", speedup=10.0, turn_gain=0.73, l1_period_s=15.0) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        plain, plain_plan, plain_opts = _upload(tmp_path, url, "plain", [], capsys)
        doc, plan, opts = _upload(tmp_path, url, "airframe", TURN, capsys)
        with Vehicle.connect(url, timeout_s=5) as link:
            held = link.download()
    assert doc["verified"] is True and doc["mission"]["fallbacks"] == 0

    ratio = doc["mission"]["eas2tas"]["ratio"]
    alt, airspeed = float(plan.pursuer.alt_m), doc["mission"]["airspeed_mps"]
    prof = get_profile(eas2tas=ratio, turn_gain=0.73, l1_period_s=15.0, roll_limit_deg=65.0)
    # Planned for the widening at the planned true airspeed (22 m/s), so circles land on stored loiters.
    assert plan.limits.loiter_widening_m2 == pytest.approx(prof._widening_m2(22.0)) and \
        plan.limits.loiter_widening_m2 > 100.0
    assert plain_plan.limits.loiter_widening_m2 == 0.0

    arcs = [s for s in plan.segments if s.type == "arc" and s.role != "exit"]
    radii = _loiters(held)  # what the vehicle stores, read back
    assert len(radii) == len(arcs) >= 2
    for arc, r in zip(arcs, radii):  # each flies the planned circle once widened by the airframe's turn
        assert prof.flown_radius(r, alt, airspeed) == pytest.approx(arc.radius_m, abs=0.6)
    # Without the options, the same arcs are commanded for the EAS2TAS^2 scaling alone: wider.
    scale = plain_plan.limits.loiter_radius_scale
    plain_arcs = [s for s in plain_plan.segments if s.type == "arc" and s.role != "exit"]
    plain_radii = [abs(d["param3"]) for d in plain["mission"]["items"] if d["command"] == 18]
    for arc, r in zip(plain_arcs, plain_radii):
        assert r * scale == pytest.approx(arc.radius_m, abs=0.6)
    assert plain_radii[0] == 140.0 and radii[0] == 134.0  # the 150 m start turn at 22 m/s, 684 m AMSL

    assert {k: opts[k] for k in ("turn_gain", "l1_period_s", "roll_limit_deg")} == \
        {"turn_gain": 0.73, "l1_period_s": 15.0, "roll_limit_deg": 65.0}
    assert not {"turn_gain", "l1_period_s", "roll_limit_deg"} & set(plain_opts)  # unset: omitted
    assert any("turn gain 0.73" in line and "within ROLL_LIMIT_DEG 65 deg" in line for line in doc["report"])


def test_a_turn_past_the_roll_limit_is_refused_naming_the_turn_before_the_vehicle_is_changed(tmp_path, capsys):
    path = tmp_path / "crossing.json"
    path.write_text(json.dumps(crossing(MOCK_START)))
    with MockVehicle("udpin:127.0.0.1:0", speedup=10.0) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        code = main(["upload", str(path), "--connect", url, "--no-log", "--turn-gain", "0.73", "--l1-period", "15",
                     "--roll-limit", "20"])
        with Vehicle.connect(url, timeout_s=5) as link:
            held = link.download()
    err = capsys.readouterr().err
    assert code == 2  # ScenarioError, as every refused mission
    # 150 m at 22 m/s needs atan(22^2 / (g 150 0.73)) = 24.3 deg; the widest turn 20 deg flies is 186 m
    assert "the tightest turn (segment 0, 150.0 m at 22.00 m/s" in err and "24.3 deg of bank at turn gain 0.73" in err
    assert "ROLL_LIMIT_DEG of 20 deg" in err and "at least 186 m" in err
    assert len(held) <= 1  # nothing uploaded (the home item at most)


@pytest.mark.parametrize("flag, value, why", [("--turn-gain", "0.1", "outside 0.3..1"),
                                               ("--turn-gain", "nan", "not a finite number"),
                                               ("--l1-period", "0", "outside 1..60"),
                                               ("--roll-limit", "90", "outside 5..89")])
def test_bad_airframe_values_are_usage_errors_naming_the_option(flag, value, why, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["upload", str(tmp_path / "x.json"), "--connect", "udpout:127.0.0.1:9", flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}" in err and why in err


def test_plan_with_a_profile_and_the_airframe_plans_for_the_loiter_widening(tmp_path, capsys):
    path = tmp_path / "crossing.json"
    path.write_text(json.dumps(crossing(MOCK_START)))
    assert main(["plan", str(path), "--profile", "ardupilot-plane", "--turn-gain", "0.73", "--l1-period", "15"]) == 0
    plan = Plan.model_validate_json(capsys.readouterr().out)
    assert plan.limits.loiter_widening_m2 == pytest.approx(
        get_profile(turn_gain=0.73, l1_period_s=15.0)._widening_m2(22.0))
    # The airframe describes a vehicle: without --profile it is a usage error, not silently ignored.
    assert main(["plan", str(path), "--turn-gain", "0.73"]) == 2
    err = capsys.readouterr().err
    assert "--turn-gain" in err and "add --profile ardupilot-plane" in err
    with pytest.raises(SystemExit):  # the roll limit is checked on missions: gcs plan builds none
        main(["plan", str(path), "--profile", "ardupilot-plane", "--roll-limit", "65"])


def test_intercept_passes_the_airframe_to_the_loop_and_its_log(tmp_path, monkeypatch):
    from gcs.commands import intercept
    from gcs.live.loop import LoopOptions, options_from_record, options_record
    seen = {}

    class Loop:
        def __init__(self, link, source, airspaces, opts, **kw):
            seen["opts"] = opts
            self.status, self.gate = type("S", (), {"latencies": [], "reason": "test", "replans": 0})(), \
                type("G", (), {"counts": lambda self: {}})()

        def run(self):
            return "intercept"

    class Link:
        def __init__(self, *a, **kw):
            pass

        def close(self):
            pass

    monkeypatch.setattr(intercept, "InterceptLoop", Loop)
    monkeypatch.setattr(intercept, "MavlinkLink", Link)
    zones = tmp_path / "zones.json"
    zones.write_text(json.dumps([{"lat": 47.0, "lon": 8.1, "radius_m": 200.0}]))
    base = ["intercept", "--connect", "udpout:127.0.0.1:9", "--adsb", "abc123", "--airspaces", str(zones)]
    assert main(base + TURN) == 0
    opts = seen["opts"]
    assert (opts.turn_gain, opts.l1_period_s, opts.roll_limit_deg) == (0.73, 15.0, 65.0)
    assert options_from_record(json.loads(json.dumps(options_record(opts)))) == opts
    assert main(base) == 0
    rec = options_record(seen["opts"])
    assert not {"turn_gain", "l1_period_s", "roll_limit_deg"} & set(rec)  # unset: omitted, as older logs
    assert options_from_record(rec) == seen["opts"] == LoopOptions(min_turn_radius_m=100.0)


def test_the_loop_plans_its_missions_for_the_airframe():
    from test_live_loop import ScriptedLink

    from gcs.live.loop import InterceptLoop, LoopOptions
    scn = crossing(MOCK_START)
    told = InterceptLoop(ScriptedLink(), None, [], LoopOptions(turn_gain=0.73, l1_period_s=15.0, roll_limit_deg=65.0))
    plain = InterceptLoop(ScriptedLink(), None, [], LoopOptions())
    assert told.airframe() == {"turn_gain": 0.73, "l1_period_s": 15.0, "roll_limit_deg": 65.0}
    assert told._plan(scn).limits.loiter_widening_m2 == pytest.approx(
        get_profile(turn_gain=0.73, l1_period_s=15.0)._widening_m2(22.0))
    assert plain.airframe() == {} and plain._plan(scn).limits.loiter_widening_m2 == 0.0


def test_configured_vehicles_carry_the_airframe_and_refuse_bad_values(tmp_path):
    from api.config import VehicleConfig, read_vehicles_file
    v = VehicleConfig(name="sitl", connect="udpout:127.0.0.1:5760", turn_gain=0.73, l1_period_s=15, roll_limit_deg=65)
    assert v.airframe() == {"turn_gain": 0.73, "l1_period_s": 15.0, "roll_limit_deg": 65.0}
    assert VehicleConfig(name="plain", connect="udpout:127.0.0.1:5760").airframe() == {}
    f = tmp_path / "vehicles.toml"
    f.write_text('[[vehicle]]\nname = "sitl"\nconnect = "udpout:127.0.0.1:5760"\nturn_gain = 0.1\n')
    with pytest.raises(ValueError, match=r"vehicle 1: turn_gain: Input should be greater than or equal to 0.3"):
        read_vehicles_file(f)


def test_an_http_upload_to_a_configured_airframe_commands_its_loiters_tighter(tmp_path):
    from fastapi.testclient import TestClient

    from api.config import Settings
    from api.main import create_app
    from upload_wait import finished
    with MockVehicle("udpin:127.0.0.1:0", speedup=50.0) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        settings = Settings(data_dir=tmp_path, plan_executor="thread", link_timeout_s=5,
                            vehicles=[{"name": "plain", "connect": url},
                                      {"name": "sitl", "connect": url, "turn_gain": 0.73, "l1_period_s": 15.0,
                                       "roll_limit_deg": 65.0}])
        with TestClient(create_app(settings), raise_server_exceptions=False) as c:
            r = c.post("/v1/plans?profile=ardupilot-plane", json=crossing(MOCK_START))
            assert r.status_code == 201, r.text
            pid, radii = r.json()["id"], {}
            # Planned for the airframe too (query options, as profile's): the loiter widening at 22 m/s.
            widened = c.post("/v1/plans?profile=ardupilot-plane&turn_gain=0.73&l1_period_s=15", json=crossing(MOCK_START))
            assert widened.status_code == 201, widened.text
            limits = c.get(f"/v1/plans/{widened.json()['id']}").json()["limits"]
            assert limits["loiter_widening_m2"] == pytest.approx(get_profile(turn_gain=0.73, l1_period_s=15.0)
                                                                 ._widening_m2(22.0))
            for query, field in (("turn_gain=0.1&profile=ardupilot-plane", "turn_gain"), ("turn_gain=0.73", "turn_gain")):
                bad = c.post(f"/v1/plans?{query}", json=crossing(MOCK_START))
                assert bad.status_code == 422 and field in bad.text, bad.text
            for name, plan_id in (("plain", pid), ("sitl", widened.json()["id"])):
                up = c.post(f"/v1/plans/{plan_id}/uploads", json={"vehicle": name})
                assert up.status_code == 202, up.text
                done = finished(lambda path: c.get(path).json(), up.json()["id"])
                assert done["state"] == "done", done
                with Vehicle.connect(url, timeout_s=5) as link:  # what the vehicle stores
                    radii[name] = _loiters(link.download())
            # A client cannot set the airframe: the body refuses fields it does not know.
            bad = c.post(f"/v1/plans/{pid}/uploads", json={"vehicle": "plain", "turn_gain": 0.73})
            assert bad.status_code == 422
    # Both commanded for home at sea level (an HTTP upload builds before contacting the vehicle): the
    # configured airframe's loiters are tighter, by the widening 22 m/s gives at turn gain 0.73.
    prof = get_profile(turn_gain=0.73, l1_period_s=15.0)
    assert len(radii["sitl"]) == len(radii["plain"]) >= 2 and radii["sitl"][0] < radii["plain"][0]
    assert prof.widened(radii["sitl"][0], 22.0) == pytest.approx(radii["plain"][0], abs=1.5)


def test_the_demo_flies_the_airframe_on_the_mock_with_loiters_commanded_for_it(tmp_path):
    import os

    from gcs.commands.demo import DemoOptions, ProgressBar, run_demo
    path = tmp_path / "crossing.json"
    path.write_text(json.dumps(crossing(MOCK_START)))
    airframe = {"turn_gain": 0.73, "l1_period_s": 15.0, "roll_limit_deg": 65.0}
    res = run_demo(DemoOptions(out_dir=tmp_path / "out", scenario=path, speedup=20.0, airframe=airframe),
                   ProgressBar(open(os.devnull, "w")))
    assert res.reached and res.upload.verified
    # The mock's home is at sea level: loiters are scaled by EAS2TAS^2 at 100 m and widened by the turn.
    m, prof = res.upload.mission, get_profile(eas2tas=res.upload.mission.eas2tas.ratio, **airframe)
    arcs = [s for s in res.plan.segments if s.type == "arc" and s.role != "exit"]
    radii = _loiters(m.items)
    assert len(radii) == len(arcs) >= 2
    for arc, r in zip(arcs, radii):
        assert prof.flown_radius(r, 100.0, m.airspeed_mps) == pytest.approx(arc.radius_m, abs=0.6)
    opts = [r for r in read_session(res.files["session.mcap"]).all("/upload/status") if r.get("state") == "started"]
    assert {k: opts[-1]["options"][k] for k in airframe} == airframe


def test_export_builds_the_mission_upload_would_send_for_the_airframe(tmp_path, capsys):
    path = tmp_path / "crossing.json"
    path.write_text(json.dumps(crossing(MOCK_START)))
    out = {}
    for name, extra in (("plain", []), ("airframe", TURN[:4])):
        assert main(["export", str(path), "-f", "qgc", "-o", str(tmp_path / f"{name}.plan"), *extra]) == 0
        items = json.loads((tmp_path / f"{name}.plan").read_text())["mission"]["items"]
        out[name] = [abs(i["params"][2]) for i in items if i.get("command") == 18]
    # The scenario planned without a vehicle, home at sea level assumed: the 150 m start turn at 22 m/s is
    # commanded 149 m for the EAS2TAS^2 scaling alone, 142 m once the airframe's widening is added.
    assert out["plain"][0] == 149.0 and out["airframe"][0] == 142.0
    assert main(["export", str(path), "-f", "qgc", "-o", str(tmp_path / "x.plan"), *TURN[:4], "--roll-limit", "10"]) == 2
    assert "ROLL_LIMIT_DEG of 10 deg" in capsys.readouterr().err
