"""Talking to a vehicle: a thin socket loop that drives the gcs.mavlink.transfer state machines.

The MAVLink dialect (ardupilotmega) and the wire version (MAVLink 2) are chosen here
and only here: every connection gets its own v2 encoder, so pymavlink's process-wide
dialect (set from environment variables) does not matter. pymavlink messages exist
only at the wire; the rest of gcs sees MissionItem and the transfer messages.
"""
from __future__ import annotations

import math

import time
from dataclasses import dataclass
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.mavlink import transfer as tr
from gcs.mavlink.airdata import (STEADY_SAMPLES, WIND_SAMPLES, AirSample, Measurement, WindReading, air_sample,
                                 measure, mean_wind, MIN_AIRSPEED_MPS)
from gcs.mavlink.endpoint import Endpoint, connect as open_endpoint, parse_url
from gcs.errors import LinkError, TransferError, TransferFailure
from gcs.mavlink.items import FENCE, MISSION, MissionItem, same_frame
from gcs.mavlink.profiles import Profile, get_profile

OnMessage = Callable[[str, Any], None]
Progress = Callable[[str, int, int], None]

GCS_SYSTEM = 255
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190
HEARTBEAT_PERIOD_S = 1.0
POLL_S = 0.05
CONNECT_TIMEOUT_S = 5.0  # a TCP connect (a host that drops SYNs would otherwise hold us ~2 min)
AIR_DATA_INTERVAL_US = 100_000  # 10 Hz of GLOBAL_POSITION_INT, VFR_HUD and WIND while measuring
AIR_DATA_MESSAGES = (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_VFR_HUD,
                     mavlink.MAVLINK_MSG_ID_WIND)

__all__ = ["Endpoint", "TransferResult", "Vehicle", "differences", "parse_url"]

@dataclass
class AirData:
    """What `Vehicle.air_data` saw: home elevation and the measured TAS / EAS ratio, each None if not."""

    home_amsl_m: float | None
    measured: Measurement | None
    samples: int  # GLOBAL_POSITION_INT samples with VFR_HUD and WIND to pair them with


@dataclass
class TransferResult:
    result: str
    items_acked: int
    retries: int
    duration_s: float
    confirmed_by_download: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def differences(sent: list[MissionItem], got: list[MissionItem], profile: Profile,
                mission_type: int = MISSION) -> list[str]:
    """How a read-back differs from what the profile says the vehicle stores.

    Item 0 of a mission is the vehicle's own home and is not compared; *_INT frames
    compare equal to their float twins (a download may report either).
    """
    if len(sent) != len(got):
        return [f"the vehicle holds {len(got)} items, {len(sent)} were uploaded"]
    out = []
    for s, g in zip(sent, got):
        if mission_type == MISSION and s.seq == 0:
            continue
        want = profile.stored(s)
        for name in ("seq", "command", "param1", "param2", "param3", "param4", "x", "y", "z",
                     "mission_type"):
            a, b = getattr(want, name), getattr(g, name)
            if a != b:
                out.append(f"item {s.seq}: {name} expected {a!r}, read back {b!r}")
        if not same_frame(want.frame, g.frame):
            out.append(f"item {s.seq}: frame expected {want.frame}, read back {g.frame}")
    return out


class Vehicle:
    """One MAVLink connection to one vehicle (found by its HEARTBEAT)."""

    def __init__(self, conn, endpoint: Endpoint, *, on_message: OnMessage | None = None,
                 timing: tr.Timing | None = None, clock: Callable[[], float] = time.monotonic,
                 profile: str = "ardupilot-plane", label: str = "", deadline: float | None = None):
        self.conn = conn
        self.endpoint = endpoint
        self.label = label or f"a vehicle on {endpoint}"  # how errors name the vehicle (a configured name hides its URL)
        self.on_message = on_message
        self.timing = timing or tr.Timing()
        self.clock = clock
        # Absolute `clock` time by which everything on this connection ends (None: only the
        # operations' own bounds); a vehicle that answers slowly cannot stretch it.
        self.deadline = deadline
        self.profile = get_profile(profile)
        self.target_system = 0
        self.target_component = 0
        self.heartbeat: dict[str, int] = {}
        self.reached: list[int] = []
        self._next_heartbeat = 0.0

    # --- connection ---------------------------------------------------------------------
    @classmethod
    def connect(cls, url: str | Endpoint, *, timeout_s: float = 10.0, on_message: OnMessage | None = None,
                source_system: int = GCS_SYSTEM, source_component: int = GCS_COMPONENT,
                timing: tr.Timing | None = None, profile: str = "ardupilot-plane", label: str = "",
                connect_timeout_s: float = CONNECT_TIMEOUT_S, deadline_s: float | None = None,
                clock: Callable[[], float] = time.monotonic) -> "Vehicle":
        """Open `url` (parsed by gcs.mavlink.endpoint) and wait for a vehicle's HEARTBEAT.

        `deadline_s` bounds everything done on the connection from now on (connecting,
        transfers, commands; not `track`, which has its own timeout).
        """
        ep = url if isinstance(url, Endpoint) else parse_url(url)
        deadline = None if deadline_s is None else clock() + deadline_s
        if deadline_s is not None:
            connect_timeout_s = max(0.1, min(connect_timeout_s, deadline_s))
        conn = open_endpoint(ep, source_system=source_system, source_component=source_component,
                             connect_timeout_s=connect_timeout_s, label=label)
        # The one place the dialect and MAVLink 2 are chosen.
        conn.mav = mavlink.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
        conn.mav.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        conn.first_byte = False
        vehicle = cls(conn, ep, on_message=on_message, timing=timing, profile=profile, label=label,
                      clock=clock, deadline=deadline)
        try:
            vehicle._wait_heartbeat(timeout_s)
        except BaseException:
            vehicle.close()
            raise
        return vehicle

    def __enter__(self) -> "Vehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass

    def _wait_heartbeat(self, timeout_s: float) -> None:
        deadline = self.clock() + timeout_s
        if self.deadline is not None and self.deadline < deadline:
            deadline, timeout_s = self.deadline, max(0.0, self.deadline - self.clock())
        while self.clock() < deadline:
            self._heartbeat_if_due()
            msg = self._recv(min(POLL_S * 4, max(0.0, deadline - self.clock())))
            if msg is None or msg.get_type() != "HEARTBEAT" or msg.type == mavlink.MAV_TYPE_GCS:
                continue
            self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
            self.heartbeat = {"type": msg.type, "autopilot": msg.autopilot, "base_mode": msg.base_mode,
                              "custom_mode": msg.custom_mode, "system_status": msg.system_status}
            return
        raise TransferError(f"no HEARTBEAT from {self.label} "
                            f"within {timeout_s:g} s", TransferFailure.NO_HEARTBEAT)

    # --- wire ---------------------------------------------------------------------------
    def _send(self, msg) -> None:
        try:
            self.conn.mav.send(msg)
        except OSError as err:
            raise LinkError(f"send failed to {self.label}: {err}") from None
        if self.on_message:
            self.on_message("tx", msg)

    def _heartbeat_if_due(self) -> None:
        now = self.clock()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + HEARTBEAT_PERIOD_S
            self._send(self.conn.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                      0, 0, mavlink.MAV_STATE_ACTIVE))

    def _recv(self, timeout_s: float):
        try:
            msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        except OSError as err:
            raise LinkError(f"receive failed from {self.label}: {err}") from None
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if self.on_message:
            self.on_message("rx", msg)
        return msg

    def _for_us(self, msg) -> bool:
        if self.target_system and msg.get_srcSystem() != self.target_system:
            return False
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        me = self.conn.mav
        return ts in (0, me.srcSystem) and tc in (0, me.srcComponent)

    def _decode(self, msg) -> tr.Message | None:
        kind = msg.get_type()
        if kind not in ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_COUNT", "MISSION_ITEM_INT",
                        "MISSION_ITEM", "MISSION_ACK", "COMMAND_ACK") or not self._for_us(msg):
            return None
        mt = getattr(msg, "mission_type", 0)
        if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            return tr.Request(msg.seq, mt)
        if kind == "MISSION_COUNT":
            return tr.Count(msg.count, mt)
        if kind == "MISSION_ACK":
            return tr.Ack(msg.type, mt)
        if kind == "COMMAND_ACK":
            return tr.CommandAck(msg.command, msg.result)
        if kind == "MISSION_ITEM":
            # A non-finite degree value stays as it is, for the transfer to refuse with its seq.
            x, y = (round(v * 1e7) if math.isfinite(v) else v for v in (msg.x, msg.y))
        else:
            x, y = msg.x, msg.y
        return tr.Item(MissionItem(msg.seq, msg.command, msg.frame, msg.param1, msg.param2, msg.param3,
                                   msg.param4, x, y, msg.z, msg.current, msg.autocontinue, mt))

    def _encode(self, m: tr.Message):
        mav, ts, tc = self.conn.mav, self.target_system, self.target_component
        if isinstance(m, tr.Count):
            return mav.mission_count_encode(ts, tc, m.count, m.mission_type)
        if isinstance(m, tr.Item):
            i = m.item
            return mav.mission_item_int_encode(ts, tc, i.seq, i.frame, i.command, i.current, i.autocontinue,
                                               i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z,
                                               i.mission_type)
        if isinstance(m, tr.Ack):
            return mav.mission_ack_encode(ts, tc, m.result, m.mission_type)
        if isinstance(m, tr.RequestList):
            return mav.mission_request_list_encode(ts, tc, m.mission_type)
        if isinstance(m, tr.Request):
            return mav.mission_request_int_encode(ts, tc, m.seq, m.mission_type)
        if isinstance(m, tr.ClearAll):
            return mav.mission_clear_all_encode(ts, tc, m.mission_type)
        if isinstance(m, tr.Command):
            return mav.command_long_encode(ts, tc, m.command, m.confirmation, *m.params)
        raise TypeError(f"cannot encode {m!r}")

    def _run(self, op: tr.Operation, progress: Callable[[tr.Operation], None] | None = None):
        op.deadline = self.deadline
        for m in op.start():
            self._send(self._encode(m))
        while not op.done:
            self._heartbeat_if_due()
            raw = self._recv(POLL_S)
            decoded = self._decode(raw) if raw is not None else None
            out = op.on_message(decoded) if decoded is not None else []
            out += op.tick()
            for m in out:
                self._send(self._encode(m))
            if progress:
                progress(op)
        return op

    # --- mission protocol ---------------------------------------------------------------
    def upload(self, items: list[MissionItem], mission_type: int = MISSION,
               progress: Progress | None = None) -> TransferResult:
        t0 = self.clock()
        op = tr.Upload(items, self.clock, self.timing, mission_type)
        kind = tr.MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
        self._run(op, (lambda o: progress(f"upload {kind}", o.items_acked, len(items))) if progress else None)
        confirmed = False
        if op.result is tr.Result.UNCONFIRMED:
            # The final ACK was lost: the vehicle's copy decides.
            diffs = differences(items, self.download(mission_type), self.profile, mission_type)
            if diffs:
                # The last item or the ACK went missing and the vehicle's copy is not ours:
                # the transfer did not complete in time.
                raise TransferError(f"{kind} upload unconfirmed (no MISSION_ACK) and the read-back "
                                    f"differs: {'; '.join(diffs[:3])}", TransferFailure.TIMEOUT)
            confirmed = True
        elif op.result is not tr.Result.SUCCESS:
            raise op.error()
        return TransferResult(op.result.value, len(items), op.retries, self.clock() - t0, confirmed)

    def download(self, mission_type: int = MISSION, progress: Progress | None = None,
                 stage: str = "download") -> list[MissionItem]:
        """The vehicle's items; `progress(stage, received, count)` as they come."""
        def report(op: tr.Download) -> None:
            if progress and op.expected is not None:
                progress(stage, len(op.items), op.expected)

        op = self._run(tr.Download(self.clock, self.timing, mission_type, capacity=self._capacity(mission_type)),
                       report if progress else None)
        if op.result is not tr.Result.SUCCESS:
            raise op.error()
        return op.items

    def _capacity(self, mission_type: int) -> int:
        """The most items of `mission_type` a vehicle of this profile stores (MAVLink's uint16 if unknown)."""
        lim = self.profile.limits()
        return {MISSION: lim.mission_items, FENCE: lim.fence_items}.get(mission_type) or 65535

    def verify(self, items: list[MissionItem], mission_type: int = MISSION,
               progress: Progress | None = None) -> None:
        """Download and compare with what was uploaded; TransferError if the vehicle holds other items."""
        kind = tr.MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
        back = self.download(mission_type, progress, f"verify {kind}")
        diffs = differences(items, back, self.profile, mission_type)
        if diffs:
            # The vehicle accepted the upload but stores something else: it refused our items
            # in effect, though no MISSION_ACK said so (hence no mission_result).
            raise TransferError(f"{tr.MISSION_TYPE_NAMES.get(mission_type, mission_type)} read-back differs "
                                f"from the upload: {'; '.join(diffs[:5])}", TransferFailure.NACK)

    def clear(self, mission_type: int = MISSION) -> None:
        op = self._run(tr.Clear(self.clock, self.timing, mission_type))
        if op.result is not tr.Result.SUCCESS:
            raise op.error()

    def command(self, command: int, params: tuple[float, ...], label: str) -> None:
        op = self._run(tr.CommandOp(command, params, self.clock, self.timing, label))
        if op.result is not tr.Result.SUCCESS:
            raise op.error()

    def start(self) -> None:
        """AUTO mode, arm, then MAV_CMD_MISSION_START from the first item."""
        self.command(mavlink.MAV_CMD_DO_SET_MODE,
                     (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, self.profile.auto_mode), "set mode AUTO")
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,), "arm")
        self.command(mavlink.MAV_CMD_MISSION_START, (0, 0), "mission start")

    def _stream(self, msg_id: int) -> None:
        """Ask for message `msg_id` at AIR_DATA_INTERVAL_US (MAV_CMD_SET_MESSAGE_INTERVAL)."""
        self._send(self.conn.mav.command_long_encode(self.target_system, self.target_component,
                                                     mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                                     AIR_DATA_INTERVAL_US, 0, 0, 0, 0, 0))

    def _window_end(self, window_s: float) -> float:
        """When a listening window of `window_s` ends: never after the session's deadline."""
        end = self.clock() + window_s
        return end if self.deadline is None else min(end, self.deadline)

    def _messages(self, end: float):
        """The vehicle's messages until the clock reaches `end`, keeping the heartbeat going."""
        while self.clock() < end:
            self._heartbeat_if_due()
            msg = self._recv(POLL_S)
            if msg is not None and not (self.target_system and msg.get_srcSystem() != self.target_system):
                yield msg

    def air_data(self, window_s: float, wind: tuple[float, float] | None = None) -> AirData:
        """Ask for HOME_POSITION and the air-data streams, and listen up to `window_s` (wall time).

        True airspeed is ground velocity minus the vehicle's WIND estimate, or minus `wind`
        (speed m/s, compass degrees it blows from) when given: the wind a plan was made for.

        Stops early once home is known and either the ratio is measured (airdata.measure) or
        the aircraft is evidently not flying (STEADY_SAMPLES samples below flying speed).
        The streams stay at 10 Hz afterwards (tracking benefits); nothing here fails: a vehicle
        that does not answer leaves both figures None.
        """
        for msg_id in AIR_DATA_MESSAGES:
            self._stream(msg_id)
        mav, ts, tc = self.conn.mav, self.target_system, self.target_component
        self._send(mav.command_long_encode(ts, tc, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                           mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0))
        home: float | None = None
        hud = None
        given = None if wind is None else _WindMsg(wind[1], wind[0])
        reported = None
        samples: list[AirSample] = []
        found: Measurement | None = None
        slow = 0
        for msg in self._messages(self._window_end(window_s)):
            kind = msg.get_type()
            if kind == "HOME_POSITION":
                home = msg.altitude * 1e-3
            elif kind == "VFR_HUD":
                hud = msg
            elif kind == "WIND":
                reported = msg
            elif kind == "GLOBAL_POSITION_INT" and hud is not None and (given or reported) is not None:
                samples.append(air_sample(msg, hud, given or reported))
                slow = slow + 1 if hud.airspeed < MIN_AIRSPEED_MPS else 0
                found = measure(samples) if len(samples) >= STEADY_SAMPLES else None
            if home is not None and (found is not None or slow >= STEADY_SAMPLES):
                break
        return AirData(home, found, len(samples))

    def read_wind(self, window_s: float) -> WindReading:
        """The vehicle's wind estimate: WIND messages (asked for at 10 Hz) over up to `window_s` of wall
        time, averaged (airdata.mean_wind); stops after WIND_SAMPLES of them.

        No WIND message in the window is a LinkError: the wind is then unknown, never taken as calm
        (a vehicle that reports calm sends WIND with speed 0).
        """
        self._stream(mavlink.MAVLINK_MSG_ID_WIND)
        got: list[tuple[float, float]] = []
        for msg in self._messages(self._window_end(window_s)):
            if msg.get_type() == "WIND" and math.isfinite(msg.direction) and math.isfinite(msg.speed) \
                    and msg.speed >= 0:
                got.append((float(msg.direction), float(msg.speed)))
                if len(got) >= WIND_SAMPLES:
                    break
        if not got:
            raise LinkError(f"no WIND message from {self.label} within {window_s:g} s: the wind is unknown, "
                            "not calm (an ArduPilot vehicle streams WIND, ardupilotmega id 168; give the wind "
                            "in the scenario instead)")
        return mean_wind(got, self.label)

    def set_current(self, seq: int) -> None:
        """The MISSION_SET_CURRENT message (no reply; MISSION_CURRENT shows it). ArduPlane in AUTO
        starts item `seq` from where the aircraft is, unlike MAV_CMD_DO_SET_MISSION_CURRENT."""
        self._send(self.conn.mav.mission_set_current_encode(self.target_system, self.target_component, seq))

    def listen(self, duration_s: float) -> None:
        """Receive (each message to `on_message`) and keep the heartbeat going for `duration_s`."""
        deadline = self.clock() + duration_s
        while True:
            self._heartbeat_if_due()
            self._recv(min(POLL_S, max(0.0, deadline - self.clock())))
            if self.clock() >= deadline:
                return

    def track(self, until_seq: int, timeout_s: float,
              on_position: Callable[[dict], None] | None = None) -> list[dict]:
        """GLOBAL_POSITION_INT samples until MISSION_ITEM_REACHED >= until_seq, or timeout."""
        out: list[dict] = []
        for msg in self._messages(self.clock() + timeout_s):
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                pos = {"time_boot_ms": msg.time_boot_ms, "lat": msg.lat * 1e-7, "lon": msg.lon * 1e-7,
                       "alt_m": msg.relative_alt * 1e-3, "alt_amsl_m": msg.alt * 1e-3,
                       "vx_mps": msg.vx * 0.01, "vy_mps": msg.vy * 0.01, "vz_mps": msg.vz * 0.01,
                       "heading_deg": None if msg.hdg == 65535 else msg.hdg * 0.01}
                out.append(pos)
                if on_position:
                    on_position(pos)
            elif kind == "MISSION_ITEM_REACHED":
                self.reached.append(msg.seq)
                if msg.seq >= until_seq:
                    break
        return out


@dataclass(frozen=True)
class _WindMsg:
    """A wind given as the WIND message carries it (direction it comes from, degrees; speed)."""

    direction: float
    speed: float
    speed_z: float = 0.0

