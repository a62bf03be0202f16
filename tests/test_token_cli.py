"""`gcs token add|list|revoke` and `gcs serve`'s refusals (nothing here binds a non-loopback address)."""
from __future__ import annotations

import hashlib
import json
import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from api.auth import TokenSet, read_auth_file
from gcs.cli import main

ROOT = Path(__file__).resolve().parent.parent


def gcs(*args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "GCS_AUTH_FILE"}
    return subprocess.run([sys.executable, "-m", "gcs.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, env={**env, "PYTHONPATH": str(ROOT)})


def test_token_add_prints_the_token_once_and_stores_only_its_hash(tmp_path):
    path = tmp_path / "auth.json"
    r = gcs("token", "add", "--role", "operator", "--auth-file", str(path), "--name", "ops")
    assert r.returncode == 0, r.stderr
    token = r.stdout.splitlines()[-1]
    assert token.startswith("gcs_") and len(token) >= 40 and token.strip() == token
    assert r.stdout.count(token) == 1
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    text = path.read_text()
    assert token not in text and token[4:] not in text
    [record] = read_auth_file(path).tokens
    assert (record.name, record.role) == ("ops", "operator")
    assert record.sha256 == hashlib.sha256(token.encode()).hexdigest()
    assert TokenSet(path).lookup(token) == record
    assert TokenSet(path).lookup(token[:-1] + ("A" if token[-1] != "A" else "B")) is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["auth.json"]  # no temporary file left


def test_tokens_are_listed_without_secrets_and_revoked_by_name(tmp_path, capsys):
    path = str(tmp_path / "auth.json")
    assert main(["token", "add", "--role", "viewer", "--auth-file", path]) == 0
    assert main(["token", "add", "--role", "viewer", "--auth-file", path]) == 0
    assert main(["token", "add", "--role", "planner", "--auth-file", path, "--name", "ci"]) == 0
    tokens = [line for line in capsys.readouterr().out.splitlines() if line.startswith("gcs_")]
    assert len(set(tokens)) == 3
    assert main(["token", "list", "--auth-file", path]) == 0
    listing = capsys.readouterr().out
    assert [line.split("\t")[:2] for line in listing.splitlines()] == [
        ["viewer-1", "viewer"], ["viewer-2", "viewer"], ["ci", "planner"]]
    assert not any(t in listing for t in tokens) and "sha256" not in listing
    assert main(["token", "revoke", "--auth-file", path, "viewer-1"]) == 0
    assert [t.name for t in read_auth_file(Path(path)).tokens] == ["viewer-2", "ci"]
    assert TokenSet(Path(path)).lookup(tokens[0]) is None
    assert TokenSet(Path(path)).lookup(tokens[1]).name == "viewer-2"
    assert stat.S_IMODE(Path(path).stat().st_mode) == 0o600


@pytest.mark.parametrize("args, message", [
    (["add", "--role", "viewer", "--name", "ci"], "exists already"),
    (["add", "--role", "viewer", "--name", "../x"], "token name"),
    (["revoke", "nobody"], "no token named 'nobody'"),
])
def test_bad_token_operations_are_one_line_and_leave_the_file_alone(tmp_path, capsys, args, message):
    path = tmp_path / "auth.json"
    assert main(["token", "add", "--role", "planner", "--auth-file", str(path), "--name", "ci"]) == 0
    before = path.read_bytes()
    capsys.readouterr()
    assert main(["token", *args[:1], "--auth-file", str(path), *args[1:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert path.read_bytes() == before


def test_a_malformed_auth_file_is_named_not_overwritten(tmp_path, capsys):
    path = tmp_path / "auth.json"
    path.write_text(json.dumps({"version": 1, "tokens": [{"name": "x", "role": "admin", "sha256": "00",
                                                          "created": 0}]}))
    assert main(["token", "add", "--role", "viewer", "--auth-file", str(path)]) == 2
    assert "malformed" in capsys.readouterr().err
    assert "admin" in path.read_text()


def test_an_unknown_role_is_a_usage_error():
    r = gcs("token", "add", "--role", "admin", "--auth-file", "/nonexistent/auth.json")
    assert r.returncode == 2 and "invalid choice" in r.stderr


# -- gcs serve refusals ----------------------------------------------------------------------

@pytest.fixture
def no_socket(monkeypatch):
    """Fails the test if `gcs serve` creates any socket (it must refuse before binding)."""
    opened = []

    def refuse(*args, **kwargs):
        opened.append(args)
        raise AssertionError("gcs serve opened a socket")

    monkeypatch.setattr(socket, "socket", refuse)
    for key in ("GCS_AUTH_FILE", "GCS_ALLOWED_HOSTS"):
        monkeypatch.delenv(key, raising=False)
    return opened


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.10", "", "gcs.example"])
def test_open_mode_refuses_a_non_loopback_address_without_binding(tmp_path, capsys, no_socket, host):
    assert main(["serve", "--host", host, "--port", "0", "--data-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--auth-file" in err
    assert no_socket == [] and "GCS_ALLOWED_HOSTS" not in os.environ


def test_a_missing_auth_file_is_refused_before_binding(tmp_path, capsys, no_socket):
    assert main(["serve", "--host", "0.0.0.0", "--auth-file", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gcs token add" in err and no_socket == []


def test_serve_on_a_public_address_without_tokens_exits_2_with_one_line(tmp_path):
    r = gcs("serve", "--host", "0.0.0.0", "--port", "0", "--data-dir", str(tmp_path))
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("gcs serve: refusing")
