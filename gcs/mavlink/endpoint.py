"""Connection strings: the one parser (CLI, configured vehicles), and the pymavlink connection built from one.

Accepted: `udpin:HOST:PORT` (listen), `udpout:HOST:PORT` (send), `udp:HOST:PORT` (pymavlink's
legacy spelling of udpin), `tcp:HOST:PORT` (connect), and `serial:PATH[:BAUD]`. HOST is an IPv4
literal or a host name (labels of 1-63 letters, digits and hyphens, 253 characters in all), PORT
1-65535. Refused, with the reason:

- `tcpin:` and `udpbcast:`: the first hands the vehicle role to whoever connects first, the second
  sends the mission to every host on the subnet; neither says which aircraft gets it.
- bare paths, `COM1`, anything else pymavlink would open: its `mavlink_connection` treats an existing
  file whose path contains `/bin/` or ends in `.elf` as a program and runs it, and other files as logs.
  Nothing here calls `mavlink_connection`: `connect` builds `mavudp`, `mavtcp` or `mavserial` itself.
- a serial PATH that is not a serial port: it must be an absolute path to a character device that
  is a terminal *and* that the kernel lists under /sys/class/tty/NAME with a `device` link (a
  hardware driver: USB CDC-ACM, FTDI/CP210x, a UART). Pseudo-terminals (/dev/pts/N, /dev/ptmx),
  virtual consoles (/dev/ttyN, /dev/tty, /dev/console) and other character devices (/dev/null,
  /dev/mem) have none. It is checked before the device is opened.

Every refusal is a LinkError raised before any socket or file is opened; a host name is resolved
(to IPv4: pymavlink's UDP and TCP are IPv4) only when connecting, and the address it resolved to
is what is connected to.
"""
from __future__ import annotations

import ipaddress
import os
import re
import socket
import stat
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavutil

from gcs.errors import LinkError

SCHEMES = ("udpin", "udpout", "udp", "tcp", "serial")
REFUSED = {
    "tcpin": "tcpin: would accept whichever peer connects first as the vehicle",
    "udpbcast": "udpbcast: would broadcast the mission to every host on the subnet",
}
DEFAULT_BAUD = 57600
SYS_TTY = Path("/sys/class/tty")
_LABEL = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9-]*[A-Za-z0-9])?$")


@dataclass(frozen=True)
class Endpoint:
    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_url(url: str, *, serial: bool = True) -> Endpoint:
    """The Endpoint of a connection string, or a LinkError naming what is wrong with it.

    `serial=False` refuses serial ports (for strings from the network, if any ever are).
    """
    if not isinstance(url, str) or not url.strip():
        raise LinkError("connection string is empty")
    bad = next((c for c in url if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:
        raise LinkError(f"connection string contains the control character {bad!r}")
    url = url.strip()
    if len(url) > 300:
        raise LinkError(f"connection string is {len(url)} characters long (at most 300)")
    scheme, sep, rest = url.partition(":")
    if not sep or url.startswith(("/", ".", "~")):
        raise LinkError(f"connection string {url!r} has no scheme: use udpin:HOST:PORT, udpout:HOST:PORT, "
                        "udp:HOST:PORT, tcp:HOST:PORT or serial:/dev/PORT[:BAUD]")
    if scheme in REFUSED:
        raise LinkError(f"connection string {url!r} is refused ({REFUSED[scheme]})")
    if scheme not in SCHEMES:
        raise LinkError(f"connection string {url!r}: unknown scheme {scheme!r} (use one of {', '.join(SCHEMES)})")
    if scheme == "serial":
        if not serial:
            raise LinkError(f"connection string {url!r}: serial ports are not accepted here")
        return _serial(url, rest)
    host, _, port = rest.rpartition(":")
    if not host:
        raise LinkError(f"connection string {url!r}: expected {scheme}:HOST:PORT")
    if not port.isascii() or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise LinkError(f"connection string {url!r}: port {port!r} is not a number 1-65535")
    _check_host(url, host)
    return Endpoint(scheme, host=host, port=int(port))


def _check_host(url: str, host: str) -> None:
    try:
        ip = ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        ip = None
    if ip is not None:
        if ip.version != 4:
            raise LinkError(f"connection string {url!r}: IPv6 is not supported (pymavlink's UDP and TCP are IPv4)")
        return
    if len(host) > 253:
        raise LinkError(f"connection string {url!r}: host name is {len(host)} characters (at most 253)")
    for label in host.rstrip(".").split("."):
        if not label:
            raise LinkError(f"connection string {url!r}: host {host!r} has an empty label")
        if len(label) > 63:
            raise LinkError(f"connection string {url!r}: host label {label[:20]!r}... is {len(label)} "
                            "characters (at most 63)")
        if not _LABEL.match(label):
            raise LinkError(f"connection string {url!r}: host label {label!r} may hold only letters, digits "
                            "and inner hyphens")


def _serial(url: str, rest: str) -> Endpoint:
    device, _, baud = rest.rpartition(":") if rest.rpartition(":")[2].isdigit() else (rest, "", "")
    if baud and not 50 <= int(baud) <= 12_000_000:
        raise LinkError(f"connection string {url!r}: baud rate {baud} is not 50-12000000")
    if not device:
        raise LinkError(f"connection string {url!r}: no serial device")
    check_serial_port(device)
    return Endpoint("serial", device=os.path.realpath(device), baud=int(baud or DEFAULT_BAUD))


def check_serial_port(device: str) -> None:
    """LinkError unless `device` is a serial port (the rule in the module docstring); opens nothing."""
    if not os.path.isabs(device):
        raise LinkError(f"serial device {device!r} is not an absolute path (e.g. /dev/ttyUSB0)")
    real = os.path.realpath(device)
    try:
        st = os.stat(real)
    except OSError as err:
        raise LinkError(f"serial device {device!r}: {err.strerror}") from None
    if not stat.S_ISCHR(st.st_mode):
        raise LinkError(f"serial device {device!r} is not a character device")
    entry = SYS_TTY / os.path.basename(real)
    try:
        listed = (entry / "dev").read_text().strip() == f"{os.major(st.st_rdev)}:{os.minor(st.st_rdev)}"
    except OSError:
        listed = False
    if not listed:
        raise LinkError(f"serial device {device!r} is not a serial port (the kernel lists no tty for it: "
                        "a pseudo-terminal or another kind of device)")
    if not (entry / "device").exists():
        raise LinkError(f"serial device {device!r} is a console or virtual terminal, not a serial port "
                        "(no hardware behind it)")


def connect(ep: Endpoint, *, source_system: int, source_component: int, connect_timeout_s: float,
            label: str = "") -> mavutil.mavfile:
    """The pymavlink connection for `ep`, built directly (never through mavlink_connection)."""
    label = label or str(ep)
    ids = {"source_system": source_system, "source_component": source_component}
    try:
        if ep.scheme == "serial":
            check_serial_port(ep.device)  # again: the device may have changed since it was parsed
            return mavutil.mavserial(ep.device, baud=ep.baud, autoreconnect=False, **ids)
        addr = _resolve(ep, label)
        if ep.scheme == "tcp":
            return _Tcp(f"{addr}:{ep.port}", connect_timeout_s, **ids)
        return mavutil.mavudp(f"{addr}:{ep.port}", input=ep.scheme in ("udpin", "udp"), **ids)
    except LinkError:
        raise
    except socket.timeout:
        raise LinkError(f"cannot open {label}: TCP connect timed out after {connect_timeout_s:g} s") from None
    except Exception as err:  # OSError, serial.SerialException, ...
        raise LinkError(f"cannot open {label}: {getattr(err, 'strerror', None) or err}") from None


def _resolve(ep: Endpoint, label: str) -> str:
    try:
        infos = socket.getaddrinfo(ep.host, ep.port, socket.AF_INET,
                                   socket.SOCK_STREAM if ep.scheme == "tcp" else socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as err:
        raise LinkError(f"cannot open {label}: its host name does not resolve ({err})") from None
    return infos[0][4][0]


class _Tcp(mavutil.mavtcp):
    """mavtcp whose connect has a timeout (pymavlink's blocks for the kernel's SYN retries,
    about two minutes, with retries and sleeps on top)."""

    def __init__(self, device: str, connect_timeout_s: float, **ids):
        self.connect_timeout_s = connect_timeout_s
        super().__init__(device, autoreconnect=False, retries=0, **ids)

    def do_connect(self):
        self.port = socket.create_connection(self.destination_addr, timeout=self.connect_timeout_s)
        self.port.setblocking(False)
        mavutil.set_close_on_exec(self.port.fileno())
        self.port.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def reconnect(self):
        pass  # no autoreconnect: a lost connection is a LinkError for the transfer to report

