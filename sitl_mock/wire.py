"""The MAVLink wire: dialect, framing and endpoint strings, chosen in one place.

The mock speaks MAVLink 2 with the ardupilotmega dialect. It imports the
generated dialect module directly instead of going through
``pymavlink.mavutil``, whose dialect is picked from environment variables at
import time.
"""
from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

SYSTEM_ID = 1
COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1


@dataclass(frozen=True)
class Endpoint:
    """A parsed ``udpin:HOST:PORT`` (listen) or ``udpout:HOST:PORT`` (send to) string."""

    host: str
    port: int

    @classmethod
    def parse(cls, url: str, scheme: str = "udpin") -> "Endpoint":
        what = "listen address" if scheme == "udpin" else "--out address"
        given, sep, rest = url.partition(":")
        host, sep2, port = rest.rpartition(":")
        if not sep or given != scheme or not sep2 or not host:
            raise ValueError(f"{what} {url!r}: expected {scheme}:HOST:PORT")
        try:
            port_n = int(port)
        except ValueError:
            raise ValueError(f"{what} {url!r}: port {port!r} is not a number") from None
        low = 0 if scheme == "udpin" else 1  # one cannot send to port 0
        if not low <= port_n <= 65535:
            raise ValueError(f"{what} {url!r}: port {port_n} out of range {low}-65535")
        return cls(host, port_n)


class _Sink:
    """File-like target for pymavlink's encoder: keeps the last packed frame."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


class Codec:
    """Encodes messages as system 1 / component 1 and decodes incoming datagrams."""

    def __init__(self) -> None:
        self._sink = _Sink()
        self._tx = mavlink.MAVLink(self._sink, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self._rx = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self._rx.robust_parsing = True  # skip garbage instead of raising

    def encode(self, msg) -> bytes:
        self._tx.send(msg)  # packs, writes to the sink and advances the sequence number
        return self._sink.frames.pop()

    def decode(self, datagram: bytes) -> list:
        """The messages in one UDP datagram. Each datagram is parsed on its own: a frame
        cut short by the datagram's end is dropped, so a header claiming more bytes than
        were sent cannot swallow the frames of later datagrams."""
        rx = self._rx
        try:
            msgs = rx.parse_buffer(datagram) or []
        finally:
            rx.buf, rx.buf_index = bytearray(), 0
            rx.expected_length = mavlink.HEADER_LEN_V1 + 2
        return [m for m in msgs if m.get_type() != "BAD_DATA"]
