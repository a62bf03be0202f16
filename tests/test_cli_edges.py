"""What a new user meets at the command line: usage errors exit 2, help that reads as help,
figures with units, default file names, and a service that stops cleanly on SIGTERM."""
from __future__ import annotations

import io
import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from test_mission_plans import scaled_example

from gcs.cli import main
from gcs.commands.upload import ProgressLine
from gcs.errors import InfeasibleError
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
DATA = ROOT / "tests" / "data"


def _exit(argv: list[str]) -> int:
    """The exit code of `gcs ARGV`, whether argparse exits or main returns."""
    try:
        return main(argv)
    except SystemExit as done:
        return done.code


@pytest.mark.parametrize("argv, words", [
    (["replay", str(DATA / "ex1a.mcap"), "--resend"], "--resend needs --connect"),
    (["replay", str(DATA / "ex1a.mcap"), "--connect", "udpout:127.0.0.1:9"], "--connect is only used with --resend"),
    (["replay", str(DATA / "ex1a.mcap"), "--resend", "--connect", "http://x:1"], "unknown scheme 'http'"),
    (["upload", str(EXAMPLES / "ex1a.json")], "required: --connect"),
    (["upload", str(EXAMPLES / "ex1a.json"), "--connect", "udpout:host"], "expected udpout:HOST:PORT"),
    (["upload", str(EXAMPLES / "ex1a.json"), "--connect", "ftp:host:21"], "unknown scheme 'ftp'"),
    (["upload", str(EXAMPLES / "ex1a.json"), "--connect", "udpout:127.0.0.1:9", "--track", "5"],
     "--track records the flight after --start"),
    (["upload", str(EXAMPLES / "ex1a.json"), "--connect", "udpout:127.0.0.1:9", "--track", "nan"], "--track"),
    (["demo", "--speedup", "5000"], "--speedup"),
    (["plan", "--no-such-option"], "unrecognized arguments"),
    (["nonsense"], "invalid choice"),
])
def test_every_usage_error_exits_2_with_one_reason(capsys, argv, words):
    assert _exit(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_top_level_help_is_a_paragraph_for_users_with_the_exit_codes():
    out = subprocess.run([sys.executable, "-m", "gcs.cli", "--help"], capture_output=True, text=True,
                         timeout=60).stdout
    assert "gcs/commands" not in out and "subcommand under" not in out  # not the module docstring
    assert "interception of a moving target" in out and "gcs demo" in out
    assert "2 invalid scenario or usage" in out and "6 vehicle link" in out


def test_progress_on_a_pipe_is_one_line_per_stage_at_its_total():
    buf = io.StringIO()  # not a terminal
    line = ProgressLine(buf)
    for stage, done, total in [("connect", 0, 1), ("connect", 1, 1), ("upload mission", 0, 3),
                               ("upload mission", 1, 3), ("upload mission", 3, 3), ("verify mission", 0, 3),
                               ("verify mission", 2, 3), ("verify mission", 3, 3)]:
        line(stage, done, total)
    line.close()
    assert buf.getvalue().splitlines() == ["connect             1/1", "upload mission      3/3",
                                           "verify mission      3/3"]
    assert "\r" not in buf.getvalue()


def test_progress_on_a_terminal_counts_in_place():
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True
    buf = Tty()
    line = ProgressLine(buf)
    for done in range(3):
        line("upload mission", done, 2)
    line.close()
    assert buf.getvalue() == "".join(f"\rupload mission   {d:>4}/2" for d in range(3)) + "\n"


def test_replay_prints_rounded_figures_with_units_and_the_flight_time(capsys):
    from gcs.session.log import read_session
    log = read_session(DATA / "bangladesh-upload.mcap")
    plan = log.last("/plan")
    assert main(["replay", str(DATA / "bangladesh-upload.mcap")]) == 0
    out = capsys.readouterr().out
    # The figures of the logged plan, rounded and in km (not 360453.61443831294).
    assert (f"f {plan['f'] / 1000:.2f} km (pursuer {plan['pursuer_length'] / 1000:.2f} km + "
            f"target {plan['target_length'] / 1000:.2f} km)") in out
    assert f"intercept at {plan['intercept']['time_s']:.1f} s" in out
    fixes = log.all("/vehicle/fix")
    m = re.search(rf"{len(fixes)} fixes over ([0-9.]+) s of flight \(([0-9.]+) s of log time\)", out)
    assert m, out
    # The vehicle's own clock (time_boot_ms), not the log's wall clock: the mock flew at x50.
    assert float(m.group(1)) > 20 * float(m.group(2))
    assert "70 items acked, 0 retries, verified, started" in out
    assert main(["replay", str(DATA / "ex2c.mcap")]) == 0
    assert "f 45.357 units" in capsys.readouterr().out  # a local case has no metres


def test_resend_is_summarised_in_words(capsys):
    from sitl_mock import MockVehicle
    with MockVehicle("udpin:127.0.0.1:0", speedup=20) as vehicle:
        code = main(["replay", str(DATA / "bangladesh-upload.mcap"), "--resend",
                     "--connect", f"udpout:127.0.0.1:{vehicle.port}"])
    assert code == 0
    resend = [line for line in capsys.readouterr().out.splitlines() if line.startswith("resend")]
    assert len(resend) == 1 and re.fullmatch(r"resend    mission success, 70 items acked, \d+ retries in \d+\.\d\d s",
                                             resend[0]), resend


@pytest.mark.parametrize("frame, unit", [("wgs84", "m/s"), ("local", "units/s")])
def test_infeasible_speeds_are_given_in_the_scenarios_units(frame, unit):
    if frame == "wgs84":
        case = json.loads((EXAMPLES / "bangladesh.json").read_text())
        case["target"]["speed_mps"] = case["pursuer"]["speed_mps"]  # as fast: never caught
        case["target"]["heading_deg"] = 90.0  # flying away from the pursuer
        fast, slow = case["target"]["speed_mps"], case["pursuer"]["speed_mps"]
    else:
        case = json.loads((EXAMPLES / "ex1b.json").read_text())
        case["target"]["speed"], case["target"]["theta"] = 7.0, 0.4636476  # faster, running away
        fast, slow = case["target"]["speed"], case["pursuer"]["speed"]
    with pytest.raises(InfeasibleError) as err:
        plan_scenario(parse_scenario(case))
    assert f"the target ({fast:.6g} {unit}) is at least as fast as the pursuer ({slow:.6g} {unit})" in err.value.reason


@pytest.mark.parametrize("name, fmt, expected", [
    ("ex2c.plan.json", "qgc", "ex2c.plan"), ("ex2c.plan.json", "waypoints", "ex2c.waypoints"),
    ("ex2c.json", "geojson", "ex2c.geojson"), ("ex2c-upload.mcap", "csv", "ex2c-upload.csv"),
])
def test_export_names_come_from_the_input_without_its_suffixes(tmp_path, monkeypatch, capsys, name, fmt, expected):
    src = tmp_path / name
    if name.endswith(".mcap"):
        src.write_bytes((DATA / "ex2c.mcap").read_bytes())
    elif name.endswith(".plan.json"):  # a mission is built: at an aircraft's size (1 m turns are refused)
        scaled = tmp_path / "ex2c-m.json"
        scaled.write_text(json.dumps(scaled_example("ex2c")))
        assert main(["plan", str(scaled), "--out", str(src)]) == 0
    else:
        src.write_text((EXAMPLES / "ex2c.json").read_text())
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert main(["export", str(src), "-f", fmt]) == 0
    assert capsys.readouterr().err.strip() == f"wrote {expected}"
    assert (tmp_path / expected).stat().st_size > 0


def test_export_from_stdin_is_named_after_the_plan(tmp_path):
    scenario = (EXAMPLES / "ex2c.json").read_text()
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "export", "-", "-f", "geojson"], input=scenario,
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == "wrote ex2c.geojson" and (tmp_path / "ex2c.geojson").exists()


def test_table_says_the_clearance_is_to_the_margin_and_gives_the_distance_to_the_airspace():
    from gcs.outputs.table import format_table
    from gcs.scenario import load_scenario
    plan = plan_scenario(load_scenario(EXAMPLES / "bangladesh.json"))
    text = format_table(plan)
    assert "min clearance" not in text
    margins = {a.name: a.clearance_radius - a.radius for a in plan.airspaces}
    name, dist = min(((n, c + margins[n]) for n, c in plan.verification.clearance.items()), key=lambda p: p[1])
    assert f"clear of the safety margin by 0 km; {dist / 1000:.3g} km from the nearest airspace ({name}) itself" \
        in text
    assert dist > 500  # the path hugs the margin circle, well outside the airspace


def test_serve_stops_cleanly_on_sigterm(tmp_path):
    import httpx
    from test_api_e2e import Server
    server = Server(tmp_path / "data").start()
    proc = server.proc
    try:
        r = httpx.post(f"{server.url}/v1/plans", json=json.loads((EXAMPLES / "ex1a.json").read_text()), timeout=120)
        assert r.status_code == 201, r.text  # a plan went through the process pool
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        server.kill()
    # uvicorn shuts down (the lifespan closes the planning pool), then re-raises SIGTERM
    assert proc.returncode in (0, -signal.SIGTERM), err
    assert "leaked" not in err and "Traceback" not in err, err


def test_verifier_failures_name_their_unit():
    from gcs.planning.verify import verify
    from gcs.scenario import load_scenario
    plan = plan_scenario(load_scenario(EXAMPLES / "ex2c.json"))
    grown = [a.model_copy(update={"clearance_radius": a.clearance_radius + 0.5}) for a in plan.airspaces]
    rep = verify(plan.segments, plan.pursuer, plan.target, grown, plan.intercept.time_s)
    assert not rep.ok and any(re.fullmatch(r"path enters airspace \S+ by [\d.]+ units", f) for f in rep.failures)
    rep = verify(plan.segments, plan.pursuer, plan.target, grown, plan.intercept.time_s, unit="m")
    assert any(re.fullmatch(r"path enters airspace \S+ by [\d.]+ m", f) for f in rep.failures), rep.failures
