"""`gcs` exit codes come from gcs.errors.EXIT_CODES; anything else is one line and exit 1."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import gcs.commands.plan
from test_mission_plans import scaled_example

from gcs.cli import main
from gcs.errors import EXIT_CODES, GcsError, ScenarioError, TransferError, TransferFailure

ROOT = Path(__file__).resolve().parent.parent
EX1A = ROOT / "examples" / "ex1a.json"


def _instance(cls: type[GcsError]) -> GcsError:
    if issubclass(cls, ScenarioError):
        return cls([("pursuer.lat", "too big")])
    if issubclass(cls, TransferError):
        return cls("it went wrong", TransferFailure.TIMEOUT)
    return cls("it went wrong")


@pytest.mark.parametrize("cls", sorted(EXIT_CODES, key=lambda c: c.__name__), ids=lambda c: c.__name__)
def test_each_error_exits_with_its_code_and_one_line(cls, monkeypatch, capsys):
    err = _instance(cls)

    def fail(args):
        raise err

    monkeypatch.setattr(gcs.commands.plan, "run", fail)
    assert main(["plan", str(EX1A)]) == EXIT_CODES[cls]
    assert capsys.readouterr().err == f"gcs plan: {err.code}: {err.reason}\n"


def _scenario(tmp_path: Path, **change) -> str:
    sc = {**json.loads(EX1A.read_text()), **change}
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(sc))
    return str(path)


def test_real_failures_exit_with_the_documented_codes(tmp_path, capsys):
    assert main(["plan", _scenario(tmp_path, pursuer={"x": 0, "y": 0})]) == 2  # speed etc. missing
    assert "gcs plan: invalid_scenario: pursuer." in capsys.readouterr().err
    inside = _scenario(tmp_path, airspaces=[{"x": 0, "y": 0, "radius": 3}])
    assert main(["plan", inside]) == 3
    assert "gcs plan: infeasible: the pursuer starts inside airspace" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "missing.json")]) == 2
    assert "gcs plot: invalid_input:" in capsys.readouterr().err
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"nope")
    assert main(["replay", str(bad)]) == 1
    assert "gcs replay: log_error:" in capsys.readouterr().err
    sized = _scenario(tmp_path, **{k: v for k, v in scaled_example("ex1a").items() if k != "name"})
    assert main(["upload", sized, "--connect", "tcp:nowhere:1", "--no-log"]) == 6  # no such host
    assert "gcs upload: link_error:" in capsys.readouterr().err


def _bug(args):
    raise TypeError("unsupported operand\ntype(s)")


def test_an_unexpected_exception_is_one_line_and_exit_1(monkeypatch, capsys):
    monkeypatch.setattr(gcs.commands.plan, "run", _bug)
    monkeypatch.delenv("GCS_DEBUG", raising=False)
    assert main(["plan", str(EX1A)]) == 1
    assert capsys.readouterr().err == "gcs plan: internal error (TypeError): unsupported operand type(s)\n"


@pytest.mark.parametrize("argv, env", [(["--debug", "plan"], "0"), (["plan"], "1")])
def test_debug_shows_the_traceback(argv, env, monkeypatch, capsys):
    monkeypatch.setattr(gcs.commands.plan, "run", _bug)
    monkeypatch.setenv("GCS_DEBUG", env)
    assert main([*argv, str(EX1A)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):") and "in _bug" in err
    assert err.endswith("gcs plan: internal error (TypeError): unsupported operand type(s)\n")


def test_the_installed_command_prints_no_traceback_for_a_bad_file(tmp_path):
    # A directory where a file is expected: the error a user sees, from a real process.
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "export", str(tmp_path), "--format", "csv"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("gcs export: invalid_input: ")
