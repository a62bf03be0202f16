"""Hostile CLI input: one stderr line naming the problem, exit 2, never a traceback."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from test_mission_plans import scaled_example

from gcs.cli import main
from gcs.scenario import MAX_INPUT_BYTES

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
GCS = [sys.executable, "-m", "gcs.cli"]


def _fails(capsys, argv, *words) -> str:
    """Run `gcs argv`: exit 2 and one stderr line containing `words`; returns that line."""
    with pytest.raises(SystemExit) as exc:  # argparse errors exit; library errors return
        raise SystemExit(main(argv))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("usage:")
             and not line.startswith(" ")]
    assert len(lines) == 1, err
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def bad(tmp_path):
    def write(name: str, data: bytes) -> str:
        path = tmp_path / name
        path.write_bytes(data)
        return str(path)
    return write


@pytest.mark.parametrize("command", ["plan", "export", "plot", "upload"])
def test_random_bytes_invalid_utf8_and_deep_nesting(capsys, bad, command):
    extra = {"export": ["-f", "csv"], "plot": [], "plan": [], "upload": ["--connect", "udpout:127.0.0.1:9"]}[command]
    cases = [(bad("random.json", os.urandom(4096) + b"\xff"), "not UTF-8"),
             (bad("latin1.json", b'{"name": "caf\xe9"}'), "not UTF-8"),
             (bad("deep.json", b"[" * 100_000 + b"]" * 100_000), "nested too deeply"),
             (bad("digits.json", b"1" * 10_000), "not usable JSON"),
             (bad("text.json", b"hello"), "not JSON")]
    for path, words in cases:
        _fails(capsys, [command, path] + extra, words, path)


def test_huge_file_and_dev_zero_stop_at_the_cap(capsys, bad):
    big = bad("big.json", b" " * (MAX_INPUT_BYTES + 1))
    _fails(capsys, ["plan", big], "larger than 16 MiB")
    if os.path.exists("/dev/zero"):
        _fails(capsys, ["plan", "/dev/zero"], "/dev/zero", "larger than 16 MiB")
        _fails(capsys, ["export", "/dev/zero", "-f", "csv"], "larger than 16 MiB")


def test_a_file_just_under_the_cap_is_read(capsys, bad):
    body = b'{"pursuer": 1}'
    padded = bad("padded.json", body + b" " * (MAX_INPUT_BYTES - len(body)))
    # Read and parsed whole: the complaint is about the scenario's content, not its size.
    line = _fails(capsys, ["plan", padded], "invalid_scenario", "pursuer")
    assert "larger" not in line


def test_missing_file_and_directory(capsys, tmp_path):
    _fails(capsys, ["plan", str(tmp_path / "nope.json")], "cannot read", "nope.json")
    _fails(capsys, ["plan", str(tmp_path)], "cannot read")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "0", "-1", "soon"])
def test_time_budget_must_be_finite_and_positive(capsys, value):
    _fails(capsys, ["plan", str(EXAMPLES / "ex1a.json"), f"--time-budget={value}"], "--time-budget", value)


@pytest.mark.parametrize("argv, words", [
    (["serve", "--port", "99999"], ("--port", "99999")),
    (["serve", "--port=-1"], ("--port",)),
    (["serve", "--workers", "0"], ("--workers",)),
    (["upload", "x.json", "--timeout", "nan"], ("--timeout",)),
    (["upload", "x.json", "--timeout", "0"], ("--timeout",)),
    (["upload", "x.json", "--lim-bank", "120"], ("--lim-bank",)),
    (["upload", "x.json", "--home-amsl", "inf"], ("--home-amsl",)),
    (["upload", "x.json", "--source-component", "300"], ("--source-component",)),
    (["intercept", "--connect", "udpout:127.0.0.1:9", "--adsb", "C0FFEE", "--airspaces", "a.json",
      "--lim-bank", "95"], ("--lim-bank",)),
    (["intercept", "--connect", "udpout:127.0.0.1:9", "--adsb", "C0FFEE", "--airspaces", "a.json",
      "--profile", "copter"], ("--profile", "copter")),
    (["demo", "--speedup", "nan"], ("--speedup",)),
    (["demo", "--speedup", "0"], ("--speedup",)),
])
def test_numeric_options_are_checked(capsys, argv, words):
    _fails(capsys, argv, *words)


@pytest.mark.parametrize("argv", [["plan", "--out"], ["export", "-f", "csv", "--out"], ["plot", "--out"]])
def test_unwritable_output_is_one_line(capsys, tmp_path, argv):
    blocker = tmp_path / "file"
    blocker.write_text("")  # a directory cannot be made under a file, whoever runs the test
    out = str(blocker / "out.png")
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main([argv[0], str(EXAMPLES / "ex1a.json")] + argv[1:] + [out]))
    err = capsys.readouterr().err
    assert exc.value.code == 1 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and f"cannot write {out}" in err


# -- stdin, through the real entry point in a subprocess -----------------------------------

def _run(args, stdin) -> subprocess.CompletedProcess:
    return subprocess.run(GCS + args, stdin=stdin, capture_output=True, timeout=300)


def test_plan_reads_a_piped_or_dash_stdin(tmp_path):
    scenario = EXAMPLES / "ex1a.json"
    by_path = _run(["plan", str(scenario)], subprocess.DEVNULL)
    assert by_path.returncode == 0, by_path.stderr
    with open(scenario, "rb") as fh:
        piped = _run(["plan"], fh)
    with open(scenario, "rb") as fh:
        dash = _run(["plan", "-"], fh)
    assert piped.returncode == 0 and dash.returncode == 0, (piped.stderr, dash.stderr)
    plans = [json.loads(r.stdout) for r in (by_path, piped, dash)]
    # The same scenario planned (the solver's last digits may differ from run to run).
    assert len({(p["route"], p["mode"]) for p in plans}) == 1
    assert plans[1]["intercept"]["time_s"] == pytest.approx(plans[0]["intercept"]["time_s"], rel=1e-6)
    assert plans[2]["intercept"]["time_s"] == pytest.approx(plans[0]["intercept"]["time_s"], rel=1e-6)
    assert b"built-in" not in piped.stderr
    builtin = _run(["plan", str(Path(__file__).resolve().parent.parent / "gcs" / "data" / "bangladesh.json")],
                   subprocess.DEVNULL)
    assert json.loads(builtin.stdout)["intercept"]["time_s"] != pytest.approx(plans[1]["intercept"]["time_s"])
    # Other commands take "-" too: a plan document exported from stdin and from its file.
    plan_file = tmp_path / "plan.json"
    plan_file.write_bytes(by_path.stdout)
    from_file = _run(["export", str(plan_file), "-f", "csv", "--out", "-"], subprocess.DEVNULL)
    with open(plan_file, "rb") as fh:
        from_stdin = _run(["export", "-", "-f", "csv", "--out", "-"], fh)
    assert from_file.returncode == from_stdin.returncode == 0, from_stdin.stderr
    assert from_stdin.stdout == from_file.stdout and from_file.stdout.count(b"\n") > 3


def test_bad_stdin_is_one_line():
    r = subprocess.run(GCS + ["plan", "-"], input=b"\xff\xfe{", capture_output=True, timeout=300)
    assert r.returncode == 2 and b"Traceback" not in r.stderr
    assert r.stderr.decode().strip().splitlines() == ["gcs plan: invalid_scenario: stdin is not UTF-8 text (byte 0)"]
    with open("/dev/zero", "rb") as zero:
        r = _run(["plan"], zero)
    assert r.returncode == 2 and r.stderr.decode().strip().endswith("stdin is larger than 16 MiB")


def test_a_terminal_stdin_plans_the_builtin_scenario_and_says_so():
    pty = pytest.importorskip("pty")
    leader, follower = pty.openpty()
    try:
        r = subprocess.run(GCS + ["plan", "--format", "table"], stdin=follower, capture_output=True, timeout=300)
    finally:
        os.close(follower)
        os.close(leader)
    assert r.returncode == 0, r.stderr
    assert r.stderr.decode().strip() == "gcs plan: planning the built-in Bangladesh scenario"


def test_demo_with_an_unwritable_out_dir_is_one_line(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    scaled = tmp_path / "ex1a.json"
    scaled.write_text(json.dumps(scaled_example("ex1a")))
    code = main(["demo", "--scenario", str(scaled), "--out", str(blocker / "demo")])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == f"gcs demo: error: cannot write {blocker / 'demo' / 'plan.json'}: Not a directory"
