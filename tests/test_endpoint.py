"""The one connection-string parser: what it accepts, what it refuses (before any socket or file
is opened), and that nothing reaches pymavlink's program-running branch."""
from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from gcs.cli import main as cli
from gcs.errors import LinkError
from gcs.mavlink.endpoint import Endpoint, parse_url
from gcs.mavlink.link import Vehicle

LONG_LABEL = "a" * 64


@pytest.mark.parametrize("url, why", [
    ("", "empty"),
    ("udpout:a..b:1", "empty label"),
    (f"udpout:{LONG_LABEL}.example:1", "at most 63"),
    ("udpout:" + "a." * 130 + "b:1", "at most 253"),
    ("udpout:host\x00name:14550", "control character"),
    ("udpout:host\nname:14550", "control character"),
    ("udpout:-bad-.example:1", "letters, digits"),
    ("udpout:ex_ample:1", "letters, digits"),
    ("udpout:127.0.0.1", "HOST:PORT"),
    ("udpout:127.0.0.1:0", "1-65535"),
    ("udpin:0.0.0.0:65536", "1-65535"),
    ("tcp:127.0.0.1:८०", "1-65535"),  # Devanagari digits are digits to str.isdigit
    ("tcp:[::1]:5760", "IPv6"),
    ("tcpin:0.0.0.0:80", "first"),
    ("udpbcast:255.255.255.255:14550", "broadcast"),
    ("bogus:1", "unknown scheme"),
    ("ws:host:1", "unknown scheme"),
    ("/dev/ttyUSB0", "no scheme"),
    ("COM3", "no scheme"),
    ("./bin/evil", "no scheme"),
    ("serial:", "no serial device"),
    ("serial:/dev/ttyUSB0:9", "baud rate"),
    ("serial:dev/ttyUSB0", "absolute"),
    ("serial:/dev/nonexistent-gcs-test", "No such file"),
    ("serial:/dev/null", "not a serial port"),
    ("serial:/dev/ptmx", "console or virtual terminal"),
])
def test_refused_connection_strings_name_the_problem(url, why):
    with pytest.raises(LinkError, match=why):
        parse_url(url)


def test_accepted_connection_strings():
    assert parse_url("udpout:127.0.0.1:14550") == Endpoint("udpout", "127.0.0.1", 14550)
    assert parse_url("udpin:0.0.0.0:14550").host == "0.0.0.0"
    assert parse_url("udp:localhost:14550").scheme == "udp"
    assert parse_url("tcp:sitl.example.org:5760") == Endpoint("tcp", "sitl.example.org", 5760)
    assert parse_url(" tcp:" + "a" * 63 + ".b:65535 ").port == 65535  # 63 is the longest label
    assert str(parse_url("tcp:localhost:5760")) == "tcp:localhost:5760"


def test_a_pseudo_terminal_is_not_a_serial_port():
    master, slave = os.openpty()
    try:
        with pytest.raises(LinkError, match="not a serial port"):
            parse_url(f"serial:{os.ttyname(slave)}:57600")
    finally:
        os.close(master)
        os.close(slave)


def test_a_virtual_console_is_not_a_serial_port():
    if not os.path.exists("/dev/tty0"):
        pytest.skip("no /dev/tty0 here")
    with pytest.raises(LinkError, match="console or virtual terminal"):
        parse_url("serial:/dev/tty0")


# --- pymavlink runs files whose path contains /bin/ or ends in .elf ------------------------
@pytest.fixture
def evil(tmp_path, monkeypatch):
    """Scripts that would create `marker` if anything ran them; cwd is tmp_path."""
    marker = tmp_path / "marker"
    (tmp_path / "bin").mkdir()
    paths = []
    for name in ("evil", "evil.elf", "evil.sh"):
        p = tmp_path / "bin" / name
        p.write_text(f"#!/bin/sh\ntouch {marker}\n")
        p.chmod(0o755)
        paths.append(p)
    monkeypatch.chdir(tmp_path)
    return marker, paths


def spellings(path: Path) -> list[str]:
    up = "/usr/bin/../.." + str(path)  # resolves to path, and contains /bin/
    rel = os.path.relpath(path)
    return [str(path), up, f"serial:{path}", f"serial:{up}", f"serial:/bin/../..{path}:57600",
            rel, f"./{rel}", f"serial:{rel}", f"serial:./{rel}", f"udp:{path}", f"tcp:{path}:1"]


def test_no_spelling_of_a_script_path_runs_it(evil):
    marker, paths = evil
    for path in paths:
        for url in spellings(path):
            with pytest.raises(LinkError):
                parse_url(url)
            with pytest.raises(LinkError):
                Vehicle.connect(url, timeout_s=0.2)
    assert not marker.exists()


def test_gcs_upload_refuses_script_paths_as_usage_errors(evil, capsys):
    """`--connect` is checked by argparse before anything is read or opened: exit 2, usage and
    one error line naming the connection string, never a traceback."""
    marker, paths = evil
    for url in spellings(paths[0])[:6]:
        with pytest.raises(SystemExit) as stop:
            cli(["upload", "plan.json", "--connect", url, "--no-log"])
        err = capsys.readouterr().err
        assert stop.value.code == 2, err
        assert "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith("gcs upload: error: argument --connect:"), last
        assert "connection string" in last or "serial device" in last
    assert not marker.exists()


# --- refused before any socket is opened --------------------------------------------------
@pytest.fixture
def sockets(monkeypatch):
    """socket.socket replaced by one that records the call and fails."""
    calls = []

    def no_socket(*args, **kwargs):
        calls.append(args)
        raise OSError(99, "sockets are disabled in this test")

    monkeypatch.setattr(socket, "socket", no_socket)
    return calls


@pytest.mark.parametrize("url", ["tcpin:0.0.0.0:80", "udpbcast:255.255.255.255:14550", "udpout:a..b:1",
                                 "tcp:10.0.0.1:0", "udpin:0.0.0.0:99999", "tcp:" + LONG_LABEL + ":80",
                                 "udpout:x\x00y:1", "serial:/dev/null", "/usr/bin/../../tmp/evil"])
def test_refused_strings_open_no_socket(url, sockets):
    with pytest.raises(LinkError):
        Vehicle.connect(url, timeout_s=0.2)
    assert sockets == []


def test_accepted_strings_do_reach_the_socket(sockets):
    # The control for the test above: the patched socket is the one the link uses.
    for url in ("udpout:127.0.0.1:14550", "tcp:127.0.0.1:5760"):
        with pytest.raises(LinkError, match="sockets are disabled"):
            Vehicle.connect(url, timeout_s=0.2)
    assert len(sockets) == 2


def test_a_tcp_connect_that_gets_no_answer_times_out_on_its_own():
    # A listener whose accept queue (backlog 0) is full drops further SYNs, as a
    # filtering firewall does: the connect waits for its own timeout, not the kernel's.
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(0)
    filler = socket.create_connection(srv.getsockname())
    try:
        with pytest.raises(LinkError, match=r"TCP connect timed out after 0\.3 s"):
            Vehicle.connect(f"tcp:127.0.0.1:{srv.getsockname()[1]}", timeout_s=5, connect_timeout_s=0.3)
    finally:
        filler.close()
        srv.close()
